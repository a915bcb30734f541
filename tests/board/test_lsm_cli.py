"""The ``lsm`` console script against a booted board: deploy prints the live
endpoints (and a plain UDP client can then inject), run writes traces and a plot;
bad arguments and a missing board get one line and a non-zero exit."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from spinn_emu.consts import CpuState
from host_tools import controller as ctl
from host_tools.transport import ScpConnection

pytestmark = pytest.mark.board
SCRIPT = os.path.join(os.path.dirname(sys.executable), "lsm")


def lsm(*args, timeout=300, cwd=None):
    return subprocess.run([SCRIPT, *args], capture_output=True, text=True, timeout=timeout,
                          cwd=cwd)


def test_deploy_prints_and_saves_the_live_endpoints(booted_board, tmp_path):
    live = tmp_path / "live.json"
    r = lsm("deploy", "--board", booted_board.host, "--n", "200", "--live", str(live))
    assert r.returncode == 0, r.stderr
    assert f"raw EIEIO to {booted_board.host}:" in r.stdout
    assert "live output: exc, inh, readout" in r.stdout
    ep = json.loads(live.read_text())
    assert ep["injectors"]["inp"][2] == 10 and ep["live_tag"] == 1
    r = lsm("deploy", "--board", booted_board.host, "--n", "200", "--live", str(live))
    assert r.returncode == 0, r.stderr                 # deploying again replaces it
    with ScpConnection(booted_board.host) as conn:     # it runs until stopped
        assert ctl.count_state(conn, 60, CpuState.CPU_STATE_RUN) == 5
        ctl.stop_application(conn, 60)


def test_run_closes_the_loop_and_writes_traces_and_a_plot(booted_board, tmp_path):
    r = lsm("run", "--board", booted_board.host, "--n", "200", "--seconds", "1",
            "--controller", "demo", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "ran 1 s" in r.stdout
    d = np.load(tmp_path / "lsm_run.npz")
    assert d["theta_ms"].shape == (1000,) and d["states"].shape == (50, 200)
    assert list(d["labels"]) == ["exc", "inh", "readout"]
    res = d["spike_population"] < 2                     # the reservoir's spikes add up
    assert np.isclose(res.sum(), d["states"].sum() * 0.02) and d["spike_tick"].max() < 1000
    assert (tmp_path / "lsm_run.png").stat().st_size > 10000


@pytest.mark.parametrize("args, words", [
    (("run", "--n", "3"), ("--n", "at least 10")),
    (("run", "--encoding", "morse"), ("--encoding", "morse")),
    (("learn", "--board", "127.0.0.254"), ("no board at 127.0.0.254",)),
])
def test_bad_arguments_and_no_board_get_one_line(args, words):
    r = lsm(*args, timeout=60)
    assert r.returncode != 0
    err = [ln for ln in r.stderr.splitlines() if "error" in ln]
    assert len(err) == 1 and "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert w in err[0], err[0]
