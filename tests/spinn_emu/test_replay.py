"""``python -m spinn_emu.replay --against REV``: the lockstep A/B of docs/performance.md
§11-§12, batch_run of a git revision of the package and of this one over the same
ticks of a captured batch, taking turns."""
import importlib

import numpy as np
import pytest

from spinn_emu import replay as R
from spinn_emu.core.batch import CoreBatch
from tests.spinn_emu.core.test_batch import Slot, _neuron_regions
from tests.spinn_emu.core.kernels import test_neuron_core as NC
from tests.spinn_emu.core.kernels import test_poisson_core as PC


def _capture():
    """What SPINN_EMU_CAPTURE writes, for a one-chip batch of a Poisson and a LIF core
    whose every packet goes to the LIF core."""
    nk, _, _ = NC.make(_neuron_regions())
    pk, _, _ = PC.make(PC.regions([[(200.0, 0.0, None)], [(500.0, 0.0, None)]]))
    b = CoreBatch([Slot(pk, 1), Slot(nk, 2)], [0])
    zero = np.zeros(1, np.uint32)
    return {"tick": 0, "cfg": b.cfg, "dirs": b.dirs, "arenas": [a.copy() for a in b.arenas],
            "n_out": b.out_keys.size, "capacity": list(b.capacity),
            "table": (np.array([0, 1], np.int64), zero, zero,
                      np.array([1 << (6 + 2)], np.uint32)),
            "nb": np.full((1, 6), -1, np.int64), "local": np.zeros(1, np.int64),
            "bounds": np.array([0, 2], np.int64)}


@pytest.mark.slow
def test_against_the_checked_out_revision_ends_in_the_same_state():
    old = importlib.import_module(R.old_package("HEAD") + ".core.batch")
    assert old.__name__.startswith("spinn_emu_at_") and old.CoreBatch is not CoreBatch
    to, tn, same = R.lockstep(_capture(), old, 200)
    assert same and len(to) == len(tn) == 7         # 200 ticks, 32 a call


def test_a_revision_git_does_not_know_is_one_clear_line():
    with pytest.raises(SystemExit, match="not a revision"):
        R.old_package("no-such-revision-0123")


def test_lockstep_sees_a_batch_that_does_something_else():
    """A 'revision' whose batch_run runs one tick whatever it is asked is told apart
    at its first call."""
    cap = _capture()

    class Skipping:
        __name__ = "skipping"
        thread_partition = staticmethod(R.B.thread_partition)

        class batch_run:
            py_func = R.B.batch_run.py_func

            def __new__(cls, *a):
                return R.B.batch_run(*a[:1], 1, *a[2:])      # one tick, whatever asked

    to, tn, same = R.lockstep(cap, Skipping, 64)
    assert not same


def test_paced_times_each_tick_and_counts_its_packets():
    """``--paced``: one tick a call, each timed with the packets its cores sent; the
    same packets back to back and paced (the pacing changes no state); a period is kept
    (a lower bound only: sleeps end late, never early)."""
    import time
    fast, pk = R.paced(_capture(), 40, 0.0)
    t0 = time.monotonic()
    slow, pk2 = R.paced(_capture(), 20, 0.002)
    assert time.monotonic() - t0 >= 0.038
    assert fast.shape == (40,) and (fast > 0).all() and pk.sum() > 0
    assert np.array_equal(pk[:20], pk2)
    r = R.paced_summary(fast, pk)
    assert len(r["us"]) == len(r["packets"]) == 5 and 0 <= r["over_1ms"] <= 1
    flat = R.paced_summary(fast, np.full(40, 3))         # one packet count: no slope
    assert flat["per_packet_us"] == 0


def test_paced_arguments_out_of_range_are_one_line(capsys):
    for argv in (["x", "--paced", "-1"], ["x", "--paced", "1", "--skip", "5", "--ticks", "5"]):
        with pytest.raises(SystemExit) as e:
            R.main(argv)
        assert e.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and ("--paced" in err[0] or "--skip" in err[0])
