"""The tick log's anatomy of overruns (spinn_emu.ticklog): each run of overrun ticks
sorted by its first tick, and the CLI's one-line errors."""
import numpy as np
import pytest

from spinn_emu.ticklog import COLUMNS, main, overrun_anatomy


def _log(rows):
    """Rows of (start lateness, wall, CPU) in us -> a tick log, ticks 1 ms apart."""
    out = []
    for i, (late, wall, cpu) in enumerate(rows):
        due = 100.0 + i * 0.001
        out.append((due, due + late * 1e-6, due + (late + wall) * 1e-6, cpu * 1e-6,
                    cpu * 0.6e-6, cpu * 0.3e-6, 40))
    return np.array(out)


def test_each_run_is_sorted_by_its_first_tick():
    rows = [(5, 300, 290)] * 3
    rows += [(900, 400, 390), (200, 900, 380)]       # late start, then its catch-up
    rows += [(5, 300, 290)] * 2
    rows += [(10, 1100, 1050)]                        # heavy
    rows += [(5, 300, 290)]
    rows += [(10, 1200, 400)]                         # preempted (wall >> CPU)
    rows += [(5, 300, 290), (290, 750, 700)]          # heavy: 290 us late is on time
    a = overrun_anatomy(_log(rows))
    assert a["ticks"] == len(rows) and len(COLUMNS) == 7
    assert a["overruns"] == 5 and a["runs"] == 4
    assert a["by_cause"] == {"late": 1, "heavy": 2, "preempted": 1, "other": 0}
    assert a["heavy_ticks"] == 2 and a["heavy_compiled_us"] == pytest.approx(0.6 * 875)


def test_no_overruns():
    a = overrun_anatomy(_log([(5, 300, 290)] * 10))
    assert (a["overruns"], a["runs"], a["heavy_compiled_us"]) == (0, 0, None)


def test_cli(tmp_path, capsys):
    np.save(tmp_path / "worker_0_ticks_12.npy", _log([(5, 300, 290), (10, 1100, 1050)]))
    assert main([str(tmp_path)]) == 0
    assert "2 ticks, 1 overran in 1 runs" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        main([str(tmp_path / "nothing")])
    assert e.value.code == 2
    (tmp_path / "bad.npy").write_bytes(b"not numpy")
    with pytest.raises(SystemExit):
        main([str(tmp_path / "bad.npy")])
    assert "not a tick log" in capsys.readouterr().err
