"""spinn_host's live I/O library: spikes injected by (population, neuron) into two
injector populations come back, through the neurons they drive, as (population,
neuron, tick) from two live output populations, by iterator and by callback; any
UDP client can inject on the injector's reverse-IP-tag port."""
import socket
import struct
import time

from spinn_emu.consts import CpuState, Signal
from spinn_emu.protocol import regions as L
from host_tools import application as app
from host_tools import controller as ctl
from host_tools.live import LiveConnection
from host_tools.machine import discover_machine
from host_tools.mapping import map_network
from host_tools.network import Network, OneToOne, Population, Projection
from host_tools.transport import ScpConnection

APP = 61


def network():
    # each injected id makes its target neuron spike within a few ticks
    quiet = {"tau_refrac": 2.0}
    return Network(seed=1, populations=[
        Population("cmd_a", "injector", 20),
        Population("cmd_b", "injector", 10, port=23500),
        Population("out_a", "lif", 20, params=quiet, live_output=True),
        Population("out_b", "izk", 10, live_output=True),
    ], projections=[
        Projection("cmd_a", "out_a", OneToOne(), 30.0),
        Projection("cmd_b", "out_b", OneToOne(), 60.0),
    ]).validate()


def collect(it_or_list, want, timeout=5.0):
    end = time.monotonic() + timeout
    got = []
    while time.monotonic() < end and not want <= {(p, n) for p, n, _ in got}:
        got += it_or_list()
    return got


def test_spikes_in_by_population_and_neuron_come_back_by_population_and_neuron(
        booted_board):
    with ScpConnection(booted_board.host) as conn:
        m = map_network(network(), discover_machine(conn), run_ticks=0,
                        pacing=L.PACING_REAL_TIME)
        n = app.load(conn, m, APP)
        with LiveConnection(booted_board.host, m, conn) as live:
            assert live.ports["cmd_b"] == 23500 and live.ports["cmd_a"] != 23500
            ctl.send_signal(conn, 4, APP)                          # SYNC0
            time.sleep(0.2)
            live.send("cmd_a", [3, 7])
            live.send("cmd_b", [5])
            got = collect(live.receive, {("out_a", 3), ("out_a", 7), ("out_b", 5)})
            assert {("out_a", 3), ("out_a", 7), ("out_b", 5)} <= {(p, q) for p, q, _ in got}
            assert all(isinstance(t, int) and t > 0 for _, _, t in got)
            assert {(p, q) for p, q, _ in got} <= {("out_a", 3), ("out_a", 7), ("out_b", 5)}
            # a plain UDP client on the injector's port, and the callback API
            batches = []
            live.on_spikes(batches.append)
            raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            raw.sendto(struct.pack("<BBH", 1, 0, 9), (booted_board.host, 23500))
            raw.close()
            end = time.monotonic() + 5
            while time.monotonic() < end and ("out_b", 9) not in {
                    (p, q) for b in batches for p, q, _ in b}:
                time.sleep(0.05)
            assert ("out_b", 9) in {(p, q) for b in batches for p, q, _ in b}
        ctl.stop_application(conn, APP)
        assert n == 5                                   # 4 slices and the gatherer


def test_poisson_rates_change_while_the_board_runs(booted_board):
    """A live_rates Poisson population starts silent; rates set for two sources while
    it runs make exactly those two spike, from then on (sPyNNaker's live Poisson
    control: rate packets through a control injector)."""
    net = Network(seed=3, populations=[
        Population("drive", "poisson", 8, rate=0.0, live_rates=True, max_rate=200.0,
                   record={"spikes": "all"}),
        Population("cells", "lif", 8, record={"spikes": "all"}),
    ], projections=[Projection("drive", "cells", OneToOne(), 5.0)]).validate()
    with ScpConnection(booted_board.host) as conn:
        m = map_network(net, discover_machine(conn), run_ticks=1500,
                        pacing=L.PACING_REAL_TIME)
        n = app.load(conn, m, APP + 1)
        with LiveConnection(booted_board.host, m, conn) as live:
            ctl.send_signal(conn, Signal.SIG_SYNC0, APP + 1)
            time.sleep(0.5)
            t_change = 400                  # ticks before the change: at least this many
            live.set_rates("drive", {2: 150.0, 5: 150.0})
            ctl.wait_for_state(conn, APP + 1, CpuState.CPU_STATE_PAUSE, n - 1, timeout=30)
        drive = app.spikes(conn, m, "drive")
        cells = app.spikes(conn, m, "cells")
        ctl.stop_application(conn, APP + 1)
    assert set(drive[:, 0].tolist()) == {2, 5}
    assert drive[:, 1].min() >= t_change and len(drive) > 100
    assert set(cells[:, 0].tolist()) <= {2, 5} and len(cells) > 10
