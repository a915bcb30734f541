"""spinn_host's routing on the board: the tables read back from every router route
each slice's keys to exactly the cores that need them (walked entry by entry, as the
routers do), and a network whose tables need more than 1,024 entries before
minimisation (every neuron's key routed on its own) runs with the spikes of the
same network routed one entry per slice."""
import numpy as np

from spinn_emu.protocol import regions as L
from host_tools import application as app
from host_tools import controller as ctl
from host_tools.machine import discover_machine
from host_tools.mapping import map_network
from host_tools.mapping.routing import RoutingEntry, follow
from host_tools.network import FixedProbability, Network, Population, Projection
from host_tools.transport import ScpConnection

TICKS = 300


def network():
    return Network(seed=5, populations=[
        Population("in", "poisson", 30, rate=30.0),
        Population("exc", "lif", 1000, params={"i_offset": 0.6}, record={"spikes": "all"},
                   live_output=True),
        Population("inh", "lif", 200, record={"spikes": "all"}),
    ], projections=[
        Projection("in", "exc", FixedProbability(0.2), 1.5),
        Projection("exc", "exc", FixedProbability(0.03), 0.3, delay=2.0),
        Projection("exc", "inh", FixedProbability(0.05), 0.4),
        Projection("inh", "exc", FixedProbability(0.05), 0.6, receptor="inhibitory"),
    ]).validate()


def run(conn, m, app_id):
    n = app.load(conn, m, app_id)
    tables = {c: [RoutingEntry(k, mk, r) for k, mk, r, a in ctl.read_routes(conn, *c)
                  if a == app_id] for c in m.machine.chips}
    app.run(conn, m, app_id, n, TICKS)
    spikes = {lab: app.spikes(conn, m, lab) for lab in ("exc", "inh")}
    ctl.stop_application(conn, app_id)
    return tables, spikes


def test_read_back_tables_route_exactly_and_minimised_tables_give_the_same_spikes(
        booted_board):
    with ScpConnection(booted_board.host) as conn:
        machine = discover_machine(conn)
        per_slice = map_network(network(), machine, run_ticks=TICKS, pacing=L.PACING_FAST)
        per_neuron = map_network(network(), machine, run_ticks=TICKS, pacing=L.PACING_FAST,
                                 entries_per_neuron=True)
        t1, s1 = run(conn, per_slice, 51)
        t2, s2 = run(conn, per_neuron, 52)
    assert max(len(v) for v in per_neuron.unminimised.values()) > 1024
    for m, tables in ((per_slice, t1), (per_neuron, t2)):
        assert tables == m.tables                         # loaded as mapped, in order
        assert all(len(v) <= 1023 for v in tables.values())
        for s in m.slices:
            targets = set()
            for q in m.slices:
                reg = m.regions[q.index]
                pt = reg.get(L.PopulationRegion.POPULATION_TABLE)
                if pt is not None and m.keys[s.index][0] in L.parse_pop_table(pt).key:
                    targets.add(m.where(q))
            if s.pop.live_output:
                targets.add(m.gatherer)
            base = m.keys[s.index][0]
            for i in (0, s.n // 2, s.n - 1):
                key = base | (i << m.keys[s.index][2]) | 7
                assert follow(tables, machine, key, m.where(s)[0]) == targets, (s.label, i)
    for lab in ("exc", "inh"):
        assert len(s1[lab]) > 100
        assert np.array_equal(s1[lab], s2[lab]), lab
