"""Routing across several chips inside one tick (issue 3).

A Poisson population on (0,0) drives LIF neurons on (1,1), once over the
direct NE link and once relayed E to (1,0) then N to (1,1). Spikes must
arrive in the tick they were sent either way, so the neurons' membrane
traces and spikes are identical, and the router counters of all three
chips show the hops. Runs are paced fast (the engine's other pacing)."""
import numpy as np
import pytest

from spinn_emu.protocol import regions as L
from host_tools.mapping import rules
from host_tools import controller as ctl
from host_tools.loader import (load_regions, poisson_regions, population_regions, read_channel,
                               read_spikes)
from host_tools.transport import ScpConnection

pytestmark = pytest.mark.board
SRC_KEY, DST_KEY = 0x00100000, 0x00200000
N, TICKS = 10, 300
E, NE, N_LINK = 0, 1, 2
CORE1 = 1 << (6 + 1)
COUNTERS = 0xE1000300


def counters(conn, x, y):
    raw = conn.read(x, y, COUNTERS, 16)
    return [int.from_bytes(raw[i:i + 4], "little") for i in range(0, 16, 4)]   # LOC_MC, EXT_MC, ...


def run(conn, app_id, relay):
    src = rules.SynapticSource(SRC_KEY, 0xFFFFFF00, rows=[[rules.Synapse(i, 2000, 1, 0)] for i in range(N)],
                           n_neurons=N)
    lif = population_regions("lif", [{}] * N, base_key=DST_KEY, sources=[src], shifts=(4, 4),
                             record=("v", "spikes"), run_ticks=TICKS, pacing=L.PACING_FAST)
    lay = load_regions(conn, 1, 1, 1, app_id, lif)
    load_regions(conn, 0, 0, 1, app_id, poisson_regions([150.0] * N, base_key=SRC_KEY, seed=11,
                                                        run_ticks=TICKS, pacing=L.PACING_FAST))
    ctl.load_routes(conn, 0, 0, [(SRC_KEY, 0xFFFFFF00, 1 << (E if relay else NE))], app_id)
    if relay:
        ctl.load_routes(conn, 1, 0, [(SRC_KEY, 0xFFFFFF00, 1 << N_LINK)], app_id)
    ctl.load_routes(conn, 1, 1, [(SRC_KEY, 0xFFFFFF00, CORE1)], app_id)
    before = {c: counters(conn, *c) for c in ((0, 0), (1, 0), (1, 1))}
    ctl.run_to_pause(conn, {"poisson": {(0, 0): [1]}, "lif": {(1, 1): [1]}}, app_id)
    spikes = read_spikes(conn, 1, 1, lay, "lif", N)
    times, v = L.parse_matrix_records(read_channel(conn, 1, 1, lay, L.PopulationRegion.RECORDING, 0), N)
    after = {c: counters(conn, *c) for c in before}
    ctl.stop_application(conn, app_id)
    delta = {c: [a - b for a, b in zip(after[c], before[c])] for c in before}
    return spikes, times, v, delta


@pytest.fixture(scope="module")
def runs(booted_board):
    with ScpConnection(booted_board.host) as conn:
        return run(conn, 51, relay=False), run(conn, 52, relay=True)


def test_relayed_spikes_arrive_in_the_same_tick(runs):
    (s1, t1, v1, _), (s2, t2, v2, _) = runs
    assert len(t1) == TICKS and list(t1) == list(t2) == list(range(TICKS))
    assert np.array_equal(v1, v2)                  # every membrane word, every tick
    assert s1 == s2 and len(s1) > 0                # and the same output spikes
    assert not np.all(v1 == v1[0])                 # the input really moved V


def test_router_counters_show_the_hops(runs):
    (_, _, _, direct), (_, _, _, relay) = runs
    LOC_MC, EXT_MC = 0, 1
    sent = relay[(0, 0)][LOC_MC]
    assert sent > 0 and sent == direct[(0, 0)][LOC_MC]
    assert relay[(1, 0)][EXT_MC] == sent           # relayed through (1,0)
    assert relay[(1, 1)][EXT_MC] == sent           # and delivered at (1,1)
    assert direct[(1, 0)][EXT_MC] == 0             # the direct route skips (1,0)
    assert direct[(1, 1)][EXT_MC] == sent
