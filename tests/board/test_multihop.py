"""Any topology, any number of routers in one tick (issue 7): on a synthetic 3x1
line (``--board mesh:3x1``: (0,0) - (1,0) - (2,0), no wrap-around, so (0,0) and
(2,0) are not neighbours), a Poisson source on (0,0) drives LIF neurons on (2,0)
through the router of (1,0). The same source one hop away, on (1,0), gives the
same membrane traces and spikes: packets cross both routers in the tick they
were sent. Each router's counters show its hop. With every chip on a worker of
its own and with all on one."""
import numpy as np
import pytest

from spinn_emu.protocol import regions as L
from host_tools.mapping import rules
from host_tools import controller as ctl
from host_tools.loader import (load_regions, poisson_regions, population_regions, read_channel,
                               read_spikes)
from host_tools.machine import discover_machine
from host_tools.transport import ScpConnection
from tests.conftest import Board, new_host

pytestmark = pytest.mark.board
SRC_KEY, DST_KEY = 0x00100000, 0x00200000
N, TICKS = 10, 200
EAST = 0
CORE1 = 1 << (6 + 1)
COUNTERS = 0xE1000300                           # LOC_MC, EXT_MC, ... (router diagnostics)


def counters(conn, x, y):
    raw = conn.read(x, y, COUNTERS, 8)
    return int.from_bytes(raw[0:4], "little"), int.from_bytes(raw[4:8], "little")


def run(conn, app_id, src_chip):
    src = rules.SynapticSource(SRC_KEY, 0xFFFFFF00, rows=[[rules.Synapse(i, 2000, 1, 0)] for i in range(N)],
                           n_neurons=N)
    lif = population_regions("lif", [{}] * N, base_key=DST_KEY, sources=[src], shifts=(4, 4),
                             record=("v", "spikes"), run_ticks=TICKS, pacing=L.PACING_FAST)
    lay = load_regions(conn, 2, 0, 1, app_id, lif)
    load_regions(conn, *src_chip, 1, app_id, poisson_regions(
        [150.0] * N, base_key=SRC_KEY, seed=11, run_ticks=TICKS, pacing=L.PACING_FAST))
    for x in range(src_chip[0], 2):              # east along the line to (2,0)
        ctl.load_routes(conn, x, 0, [(SRC_KEY, 0xFFFFFF00, 1 << EAST)], app_id)
    ctl.load_routes(conn, 2, 0, [(SRC_KEY, 0xFFFFFF00, CORE1)], app_id)
    chips = [(0, 0), (1, 0), (2, 0)]
    before = {c: counters(conn, *c) for c in chips}
    ctl.run_to_pause(conn, {"poisson": {src_chip: [1]}, "lif": {(2, 0): [1]}}, app_id)
    spikes = read_spikes(conn, 2, 0, lay, "lif", N)
    _, v = L.parse_matrix_records(read_channel(conn, 2, 0, lay, L.PopulationRegion.RECORDING, 0), N)
    after = {c: counters(conn, *c) for c in chips}
    ctl.stop_application(conn, app_id)
    delta = {c: tuple(a - b for a, b in zip(after[c], before[c])) for c in chips}
    return spikes, v, delta


@pytest.mark.parametrize("workers", [1, 3])
def test_two_routers_in_one_tick_on_a_line(workers):
    b = Board(new_host(), extra=("--board", "mesh:3x1"), workers=workers)
    try:
        with ScpConnection(b.host) as conn:
            m = discover_machine(conn)
            assert m.chips == ((0, 0), (1, 0), (2, 0))
            assert m.links == {(0, 0): (0,), (1, 0): (0, 3), (2, 0): (3,)}
            one_hop = run(conn, 50, (1, 0))
            two_hops = run(conn, 51, (0, 0))
    finally:
        assert b.stop() == 0, b.output()
    s1, v1, d1 = one_hop
    s2, v2, d2 = two_hops
    assert len(s2) > 0 and np.any(v2 != v2[0])
    assert s1 == s2
    assert np.array_equal(v1, v2)
    n = d2[(0, 0)][0]                            # packets sent: LOC_MC of (0,0)
    assert n > 100
    assert d2[(1, 0)] == (0, n)                  # the relay router: EXT_MC only
    assert d2[(2, 0)] == (0, n)
    assert d1[(0, 0)] == (0, 0) and d1[(1, 0)] == (n, 0) and d1[(2, 0)] == (0, n)
    assert f"on {workers} workers" in b.output()
    b.cleanup()
