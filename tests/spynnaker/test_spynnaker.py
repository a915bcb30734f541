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
CONFIG = """[Machine]
machineName = {host}
version = 3
enable_advanced_monitor_support = False
enable_reinjection = False
"""


def spynnaker_python():
    exe = os.environ.get("SPINN_EMU_SPYNNAKER_PYTHON") or str(ROOT / ".venv-spynnaker/bin/python")
    if not Path(exe).exists():
        if os.environ.get("SPINN_EMU_SPYNNAKER_PYTHON"):
            pytest.fail(f"SPINN_EMU_SPYNNAKER_PYTHON={exe} does not exist")
        pytest.skip("sPyNNaker 7.4.1 venv not found (make test creates .venv-spynnaker)")
    return exe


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


def expected_lif_spikes(spike_times, connections, n, ticks):
    """The same network through our bit-exact IF_curr_exp kernel, independently of the
    board: a source spike at T with delay d reaches the ring buffer at T + d.
    sPyNNaker 7.4.1 chooses ring-buffer shift 3 for these weights (max input 5 nA)."""
    sys.path.insert(0, str(ROOT))
    from host_tools.mapping.rules import weight_to_int
    from spinn_emu.core.kernels import lif as L
    from spinn_emu.protocol.regions.neuron import lif_param_words
    shift = 3
    core = L.lif_initialise(lif_param_words([{}] * n), n)
    ring = np.zeros((ticks + 64, 2, n), np.int64)
    for pre, post, w, d in connections:
        for t in spike_times[pre]:
            ring[int(t) + int(d), 0, post] += weight_to_int(w, shift)
    shifts = np.array([shift, 0], np.uint32)
    rec, spiked = core.new_record(), core.new_spiked()
    out = [[] for _ in range(n)]
    for t in range(ticks):
        syns = np.minimum(ring[t], 0xFFFF).astype(np.uint16).reshape(-1)
        core.tick(syns, shifts, rec, spiked)
        for i in np.nonzero(spiked)[0]:
            out[i].append(float(t))
    return out


def _script_constants():
    ns = {}
    src = (HERE / "script_array_lif.py").read_text()
    for name in ("SPIKE_TIMES", "CONNECTIONS"):
        line = next(ln for ln in src.splitlines() if ln.startswith(name + " ="))
        ns[name] = eval(line.split("=", 1)[1])          # literal lists of the script
    return ns


def test_array_to_lif_returns_the_kernels_spikes_and_v(tmp_path):
    c = _script_constants()
    res, log = run_script("script_array_lif.py", tmp_path)
    want = expected_lif_spikes(c["SPIKE_TIMES"], c["CONNECTIONS"], 20, 100)
    assert res["spikes"] == want
    assert sum(map(len, want)) >= 4                 # the test means something
    v = np.array(res["v"])
    assert v.shape == (100, 20)
    assert v[0, 0] == -65.0 and v[:, 19].tolist() == [-65.0] * 100   # unconnected neuron
    assert v[12, 0] > -65.0                          # the first input, at 10 + 1 ms
    for name in ("neuron_expander", "synapse_expander", "reverse_iptag_multicast_source",
                 "IF_curr_exp"):
        assert f"binary '{name}' emulated" in log
