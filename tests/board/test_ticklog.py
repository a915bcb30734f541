"""SPINN_EMU_TICKLOG (a developer aid, docs/performance.md §10): a board started with
it writes each real-time session's paced ticks, which spinn_emu.ticklog reads."""
import glob

import numpy as np
import pytest

from spinn_emu.consts import CpuState, Signal
from spinn_emu.protocol import regions as L
from spinn_emu.ticklog import COLUMNS, overrun_anatomy
from host_tools import controller as ctl
from host_tools import application as app
from host_tools.machine import discover_machine
from host_tools.mapping import map_network
from host_tools.transport import ScpConnection
from lsm_app.reservoir import lsm_network
from tests.conftest import Board, new_host

pytestmark = [pytest.mark.board, pytest.mark.slow]
TICKS = 300


def test_a_real_time_session_leaves_its_tick_log(tmp_path, monkeypatch):
    monkeypatch.setenv("SPINN_EMU_TICKLOG", str(tmp_path))
    b = Board(new_host(), booted=True)
    workers = len(b.workers())
    try:
        with ScpConnection(b.host) as conn:
            m = map_network(lsm_network(seed=5), discover_machine(conn),
                            pacing=L.PACING_REAL_TIME, run_ticks=TICKS)
            n = app.load(conn, m, 75)
            ctl.send_signal(conn, Signal.SIG_SYNC0, 75)
            ctl.wait_for_state(conn, 75, CpuState.CPU_STATE_PAUSE, n, timeout=120)
            ctl.stop_application(conn, 75)
    finally:
        assert b.stop() == 0, b.output()
        b.cleanup()
    logs = [np.load(f) for f in sorted(glob.glob(str(tmp_path / "worker_*_ticks_*.npy")))]
    assert logs, "no tick log written"
    for rows in logs:
        assert rows.shape[1] == len(COLUMNS) and 0 < rows.shape[0] <= TICKS
        due, start, end, cpu = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]
        assert np.all(end >= start) and np.all(cpu >= 0)
        steps = np.diff(due) / 0.001                     # paced at a tick per ms
        assert np.all(steps > 0.5) and np.allclose(steps, np.round(steps))
        a = overrun_anatomy(rows)
        assert a["ticks"] == rows.shape[0] and sum(a["by_cause"].values()) == a["runs"]
    if workers == 1:
        # a worker alone on the board paces every tick itself (the log's exact case)
        assert TICKS - 1 <= logs[0].shape[0] and np.allclose(np.diff(logs[0][:, 0]), 0.001)
