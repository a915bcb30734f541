"""Unmodified sPyNNaker 1!7.4.1 against a freshly started board (docs/spynnaker.md).

sPyNNaker pins its own numpy and PyNN, so it lives in a venv of its own
(``.venv-spynnaker``, made by ``make test``; ``SPINN_EMU_SPYNNAKER_PYTHON`` names its
python). The script runs there as a user would run it, with the config of
docs/spynnaker.md in its HOME; nothing of spinn_emu is imported by it.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import Board, new_host

pytestmark = [pytest.mark.interop, pytest.mark.board, pytest.mark.slow]

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
#: the two lines a user adds (docs/spynnaker.md); sPyNNaker's defaults otherwise, so
#: the extra monitors and the data speed-up gatherer carry the big reads and writes
CONFIG = """[Machine]
machineName = {host}
version = 3
"""


def spynnaker_python():
    exe = os.environ.get("SPINN_EMU_SPYNNAKER_PYTHON") or str(ROOT / ".venv-spynnaker/bin/python")
    if not Path(exe).exists():
        if os.environ.get("SPINN_EMU_SPYNNAKER_PYTHON"):
            pytest.fail(f"SPINN_EMU_SPYNNAKER_PYTHON={exe} does not exist")
        pytest.skip("sPyNNaker 7.4.1 venv not found (make test creates .venv-spynnaker)")
    return str(Path(exe).absolute())      # the script runs in its own HOME


def run_script(script, tmp_path, timeout=600):
    py = spynnaker_python()
    host = new_host()
    board = Board(host, booted=False)
    try:
        home = tmp_path / "home"
        home.mkdir()
        (home / ".spynnaker.cfg").write_text(CONFIG.format(host=host))
        env = dict(os.environ, HOME=str(home))
        env.pop("PYTHONPATH", None)
        p = subprocess.run([py, str(HERE / script)], cwd=home, env=env, capture_output=True,
                           text=True, timeout=timeout)
        out = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")]
        assert p.returncode == 0 and out, (
            f"sPyNNaker exited {p.returncode}\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}\n"
            f"board:\n{board.output()[-2000:]}")
        return json.loads(out[-1][len("RESULT "):]), board.output()
    finally:
        assert board.stop() == 0, board.output()
        board.cleanup()


def expected_spikes(spike_times, connections, n, ticks, shift, model="lif", params=None,
                    inhibitory=(), shift_inh=0, weight_scale=1.0):
    """The same network through our bit-exact kernel, independently of the board: a
    source spike at T with delay d reaches the ring buffer at T + d; weights enter the
    ring buffer as sPyNNaker writes them, ``rint(|w| * scale * 2^(15 - shift))``
    (``scale`` 1024 for conductances)."""
    sys.path.insert(0, str(ROOT))
    from host_tools.mapping.rules import weight_to_int
    from spinn_emu.protocol.regions import neuron as N
    params = params or [{}] * n
    if model == "lif":
        from spinn_emu.core.kernels import lif as K
        core = K.lif_initialise(N.lif_param_words(params), n)
    elif model == "lif_cond":
        from spinn_emu.core.kernels import lif_cond as K
        core = K.lif_cond_initialise(N.lif_cond_param_words(params), n)
    else:
        from spinn_emu.core.kernels import izk as K
        core = K.izk_initialise(N.izk_param_words(params), n)
    ring = np.zeros((ticks + 64, 2, n), np.int64)
    for rt, conns, sh in ((0, connections, shift), (1, inhibitory, shift_inh)):
        for pre, post, w, d in conns:
            for t in spike_times[pre]:
                ring[int(t) + int(d), rt, post] += weight_to_int(w * weight_scale, sh)
    shifts = np.array([shift, shift_inh], np.uint32)
    rec, spiked = core.new_record(), core.new_spiked()
    out = [[] for _ in range(n)]
    for t in range(ticks):
        syns = np.minimum(ring[t], 0xFFFF).astype(np.uint16).reshape(-1)
        core.tick(syns, shifts, rec, spiked)
        for i in np.nonzero(spiked)[0]:
            out[i].append(float(t))
    return out


def _script_constants(script="script_array_lif.py", names=("SPIKE_TIMES", "CONNECTIONS")):
    ns = {}
    src = (HERE / script).read_text()
    for name in names:
        line = next(ln for ln in src.splitlines() if ln.startswith(name + " ="))
        ns[name] = eval(line.split("=", 1)[1])          # literal lists of the script
    return ns


def test_array_to_lif_returns_the_kernels_spikes_and_v(tmp_path):
    c = _script_constants()
    res, log = run_script("script_array_lif.py", tmp_path)
    want = expected_spikes(c["SPIKE_TIMES"], c["CONNECTIONS"], 20, 100, res["shifts"][0])
    assert res["spikes"] == want
    assert sum(map(len, want)) >= 4                 # the test means something
    v = np.array(res["v"])
    assert v.shape == (100, 20)
    assert v[0, 0] == -65.0 and v[:, 19].tolist() == [-65.0] * 100   # unconnected neuron
    assert v[12, 0] > -65.0                          # the first input, at 10 + 1 ms
    for name in ("neuron_expander", "synapse_expander", "reverse_iptag_multicast_source",
                 "IF_curr_exp"):
        assert f"binary '{name}' emulated" in log


def test_izhikevich(tmp_path):
    c = _script_constants("script_izk.py", ("SPIKE_TIMES", "CONNECTIONS", "I_OFFSET"))
    res, log = run_script("script_izk.py", tmp_path)
    params = [dict(i_offset=i) for i in c["I_OFFSET"]]
    want = expected_spikes(c["SPIKE_TIMES"], c["CONNECTIONS"], 3, 100, res["shifts"][0],
                           model="izk", params=params)
    assert res["spikes"] == want
    assert want[0] and want[2]                       # driven and tonic neurons spike
    assert "binary 'IZK_curr_exp' emulated" in log


def test_delays_beyond_the_ring_buffer_use_delay_extensions(tmp_path):
    c = _script_constants("script_delays.py")
    res, log = run_script("script_delays.py", tmp_path)
    want = expected_spikes(c["SPIKE_TIMES"], c["CONNECTIONS"], 256, 400, res["shifts"][0])
    assert res["spikes"] == want
    assert [len(x) for x in want[:4]] == [1, 1, 1, 1]
    assert "binary 'delay_extension' emulated" in log


def test_two_runs_continue_one_simulation(tmp_path):
    c = _script_constants("script_two_runs.py")
    res, log = run_script("script_two_runs.py", tmp_path)
    assert res["t"] == [100.0, 200.0]
    want = expected_spikes(c["SPIKE_TIMES"], c["CONNECTIONS"], 4, 200, res["shifts"][0])
    assert res["spikes"] == want
    assert any(t > 100 for x in want for t in x)     # spikes in the second run too


def run_on_nest(script, tmp_path, timeout=600):
    """The same script on NEST (pyNN.nest in the sPyNNaker venv), no board."""
    py = spynnaker_python()
    if subprocess.run([py, "-c", "import nest"], capture_output=True).returncode:
        pytest.skip("nest-simulator is not in the sPyNNaker venv")
    env = dict(os.environ, PYNN_SIMULATOR="pyNN.nest", HOME=str(tmp_path))
    env.pop("PYTHONPATH", None)
    p = subprocess.run([py, str(HERE / script)], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=timeout)
    out = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")]
    assert p.returncode == 0 and out, f"NEST exited {p.returncode}\n{p.stderr[-3000:]}"
    return json.loads(out[-1][len("RESULT "):])


def test_poisson_sources_through_an_expanded_fixed_probability_projection(tmp_path):
    res, log = run_script("script_poisson_lif.py", tmp_path)
    ref = run_on_nest("script_poisson_lif.py", tmp_path)
    n_src, t_s = len(res["src_counts"]), res["t_ms"] / 1000.0
    rate = sum(res["src_counts"]) / (n_src * t_s)
    sigma = (20.0 / (n_src * t_s)) ** 0.5                # Poisson error of the mean rate
    assert n_src == 1000
    assert abs(rate - 20.0) < 4 * sigma, rate
    assert sum(res["counts"]) > 0
    # the mean post rates agree with NEST's within 4 standard errors of the difference
    # (each from its per-neuron spread, which holds the Poisson and connectivity noise)
    rb = np.array(res["counts"]) / t_s
    rn = np.array(ref["counts"]) / t_s
    se = (rb.var() / rb.size + rn.var() / rn.size) ** 0.5
    assert abs(rb.mean() - rn.mean()) < 4 * se, (rb.mean(), rn.mean(), se)
    assert 25.0 < rn.mean() < 40.0                   # the regime the script is meant for
    v0 = res["v0"]                                   # drawn by the neuron expander
    assert len(v0) == 5 and len(set(v0)) == 5 and all(-65.0 <= v <= -55.0 for v in v0)
    for name in ("spike_source_poisson", "synapse_expander"):
        assert f"binary '{name}' emulated" in log


def test_live_injection_and_live_output_with_spynnaker_live_spikes_connection(tmp_path):
    res, log = run_script("script_live.py", tmp_path)
    recorded = sorted((int(t), i) for i, ts in enumerate(res["recorded"]) for t in ts)
    live = sorted(tuple(x) for x in res["live"])
    # each injected spike (at 0.3, 0.6, 0.9 s wall clock) makes its neuron fire once
    assert [len(ts) for ts in res["recorded"]] == [2, 2]
    assert live == recorded                          # the live output is the recording
    for name in ("reverse_iptag_multicast_source", "live_packet_gather", "IF_curr_exp"):
        assert f"binary '{name}' emulated" in log


def test_if_cond_exp(tmp_path):
    c = _script_constants("script_cond.py", ("SPIKE_TIMES", "EXC", "INH"))
    res, log = run_script("script_cond.py", tmp_path)
    params = [dict(i_offset=i) for i in (0.0, 0.0, 1.0)]
    want = expected_spikes(c["SPIKE_TIMES"], c["EXC"], 3, 100, res["shifts"][0],
                           model="lif_cond", params=params, inhibitory=c["INH"],
                           shift_inh=res["shifts"][1], weight_scale=1024.0)
    assert res["spikes"] == want
    assert want[0] and want[2]
    ge = np.array(res["gsyn_exc"])
    assert ge[:6, 0].tolist() == [0.0] * 6 and ge[7, 0] > 0      # conductance from tick 6
    assert "binary 'IF_cond_exp' emulated" in log


def test_reset_repeats_the_first_run(tmp_path):
    res, log = run_script("script_reset.py", tmp_path)
    assert res["a"] == [[17.0, 66.0], [27.0], [], []]
    assert res["b"] == res["a"]
