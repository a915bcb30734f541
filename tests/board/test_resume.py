"""Run, pause, resume (issue 3): cores pause when the run time is reached;
SDP port 3 CMD_RUNTIME (FEC simulation control) sets a new run time and
puts them in the next sync state (SYNC1 after a SYNC0 start); the SYNC1
signal resumes them and time carries on where it stopped."""
import pytest

from spinn_emu.consts import CpuState, Signal
from spinn_emu.protocol import regions as L
from spinn_emu.protocol.scp import ScpRequest, encode_request
from spinn_emu.protocol.sdp import SdpMessage
from spinn_emu.protocol.simulation import CMD_RUNTIME, SIMULATION_CONTROL_PORT
from host_tools import controller as ctl
from host_tools import application as app
from host_tools.mapping import map_network
from host_tools.network import FixedProbability, Network, Population, Projection
from host_tools.machine import discover_machine
from host_tools.transport import ScpConnection

pytestmark = pytest.mark.board
APP = 90


def test_pause_new_runtime_and_resume(booted_board):
    net = Network([Population("src", "poisson", 20, rate=100.0),
                   Population("dst", "lif", 50, record={"spikes": "all", "v": "all"})],
                  [Projection("src", "dst", FixedProbability(0.5), 2.0)], seed=2)

    def spikes():
        return [(t, i) for i, t in app.spikes(conn, m, "dst").tolist()]
    with ScpConnection(booted_board.host) as conn:
        m = map_network(net, discover_machine(conn), pacing=L.PACING_FAST, run_ticks=100)
        n = app.load(conn, m, APP)
        ctl.send_signal(conn, Signal.SIG_SYNC0, APP)
        ctl.wait_for_state(conn, APP, CpuState.CPU_STATE_PAUSE, n, timeout=60)
        first = spikes()
        assert first and max(t for t, _ in first) < 100
        for s in m.slices:             # new runtime to every core, on its SDP port 3
            # FEC: run until 250, starting at 100
            req = encode_request(ScpRequest(CMD_RUNTIME, 1, 250, 0, 100, b"\0\0\0\0"))
            (x, y), p = m.where(s)
            conn.send_sdp(SdpMessage(0x07, 0, (SIMULATION_CONTROL_PORT << 5) | p, 0xFF,
                                     x, y, 0, 0, req))
        ctl.wait_for_state(conn, APP, CpuState.CPU_STATE_SYNC1, n)
        ctl.send_signal(conn, Signal.SIG_SYNC1, APP)
        ctl.wait_for_state(conn, APP, CpuState.CPU_STATE_PAUSE, n, timeout=60)
        both = spikes()
        prov = [q for lab, q in app.provenance(conn, m).items() if lab.startswith("dst")]
        ctl.stop_application(conn, APP)
    assert both[:len(first)] == first                    # the first run's record is kept
    later = [t for t, _ in both[len(first):]]
    assert later and min(later) >= 100 and max(later) < 250   # time went on from 100
    assert prov[0]["ticks_run"] == 250
