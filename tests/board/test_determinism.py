"""Determinism (issue 3): with no live input, the same network and seed give
bit-identical spikes whatever the process scheduling, and whether paced in
real time or run fast."""
import pytest

from spinn_emu.consts import CpuState, Signal
from spinn_emu.protocol import regions as L
from host_tools import controller as ctl
from host_tools import application as app
from host_tools.machine import discover_machine
from host_tools.mapping import map_network
from host_tools.transport import ScpConnection
from lsm_app.reservoir import lsm_network

pytestmark = [pytest.mark.board, pytest.mark.slow]
TICKS = 300


def run(host, app_id, pacing):
    with ScpConnection(host) as conn:
        m = map_network(lsm_network(seed=5), discover_machine(conn), pacing=pacing,
                        run_ticks=TICKS)
        n = app.load(conn, m, app_id)
        ctl.send_signal(conn, Signal.SIG_SYNC0, app_id)
        ctl.wait_for_state(conn, app_id, CpuState.CPU_STATE_PAUSE, n, timeout=300)
        out = app.spikes(conn, m, "exc").tolist(), app.spikes(conn, m, "inh").tolist()
        ctl.stop_application(conn, app_id)
    return out


def test_fast_fast_and_real_time_give_the_same_spikes(booted_board):
    a = run(booted_board.host, 70, L.PACING_FAST)
    b = run(booted_board.host, 71, L.PACING_FAST)
    c = run(booted_board.host, 72, L.PACING_REAL_TIME)
    assert len(a[0]) > 100                      # the reservoir is active
    assert a == b == c


def test_every_worker_count_gives_the_same_spikes():
    """Issue 7: the chips placed on 1, 2 or 4 worker processes (one, two or four
    chips each, exchanging deliveries in memory or between processes), a worker's
    cores on one thread or shared among two, in both pacings: bit-identical spikes."""
    import os
    from tests.conftest import Board, new_host
    two = str(min(2, os.cpu_count() or 1))
    runs = {}
    for workers, threads in ((1, "1"), (1, two), (2, None), (4, None)):
        b = Board(new_host(), workers=workers,
                  extra=("--threads", threads) if threads else ())
        try:
            runs[workers, threads, "fast"] = run(b.host, 73, L.PACING_FAST)
            if workers == 2 or threads == two:
                runs[workers, threads, "real time"] = run(b.host, 74, L.PACING_REAL_TIME)
        finally:
            assert b.stop() == 0, b.output()
        assert f"on {workers} workers" in b.output()
        if threads:
            assert f"({threads} thread" in b.output()
        b.cleanup()
    first = runs[1, "1", "fast"]
    assert len(first[0]) > 100
    for key, spikes in runs.items():
        assert spikes == first, key
