"""The mapping pipeline's steps (host_tools/mapping), each on its own, on machine
descriptions (no board): partition, place, keys, connectors, synaptic matrices,
routing trees and minimisation; then the whole pipeline checked against what it
was given."""
import itertools

import numpy as np
import pytest

from spinn_emu.machine import Machine
from spinn_emu.protocol import regions as L
from host_tools.mapping import map_network
from host_tools.mapping.keys import KEY_MASK, allocate_keys
from host_tools.mapping.minimise import TableTooLarge, minimise
from host_tools.mapping.partition import DTCM, atoms_per_core, dtcm_bytes, partition
from host_tools.mapping.place import place
from host_tools.mapping.routing import Net, RoutingEntry, follow, route
from host_tools.mapping.synapses import synaptic_block, synaptic_data
from host_tools.network import (AllToAll, FixedNumberPost, FixedNumberPre, FixedProbability,
                                FromList, Network, NetworkError, OneToOne, Population,
                                Projection)


def net_of(*pops, projs=(), seed=1):
    return Network(list(pops), list(projs), seed=seed).validate()


# --- partition, place, keys -------------------------------------------------------

def test_partition_cuts_core_sized_slices_within_dtcm():
    net = net_of(Population("a", "lif", 600), Population("in", "injector", 300),
                 Population("p", "poisson", 10))
    sl = partition(net)
    assert [(s.pop.label, s.lo, s.hi) for s in sl] == [
        ("a", 0, 256), ("a", 256, 512), ("a", 512, 600), ("in", 0, 300), ("p", 0, 10)]
    assert [s.index for s in sl] == list(range(5))
    assert dtcm_bytes("lif", atoms_per_core("lif")) <= DTCM
    assert atoms_per_core("lif", {"lif": 5000}) < 5000           # DTCM, not the request


def test_place_puts_live_io_on_the_ethernet_chip_and_spreads_or_fills_the_rest():
    m = Machine.spinn3()
    net = net_of(Population("a", "lif", 1000), Population("in", "injector", 5),
                 Population("b", "lif", 10, live_output=True))
    sl = partition(net)
    pl, gatherer = place(sl, m, "spread", live_output=True)
    assert gatherer == ((0, 0), 1)
    inj = next(s for s in sl if s.pop.model == "injector")
    assert pl[inj.index] == ((0, 0), 2)
    chips = [pl[s.index][0] for s in sl if s.pop.label == "a"]
    assert len(set(chips)) == 4                                  # one slice per chip
    pl2, _ = place(sl, m, "fill", live_output=True)
    assert {pl2[s.index][0] for s in sl if s.pop.model != "injector"} == {(0, 0)}
    cores = list(pl.values()) + [gatherer]
    assert len(set(cores)) == len(cores) and all(p != 0 for _, p in cores)


def test_place_skips_dead_cores_and_says_when_the_machine_is_full():
    m = Machine("m", 1, 1, ((0, 0),), {(0, 0): ()}, dead_cores={(0, 0): (1, 2)})
    sl = partition(net_of(Population("a", "lif", 256 * 3)))
    pl, _ = place(sl, m)
    assert sorted(p for _, p in pl.values()) == [3, 4, 5]
    with pytest.raises(NetworkError, match="needs 16 more cores, the machine has 15 free"):
        place(partition(net_of(Population("a", "lif", 256 * 16))), m)


def test_keys_are_disjoint_blocks_with_colour_bits_except_for_injectors():
    sl = partition(net_of(Population("a", "lif", 600), Population("in", "injector", 9)))
    keys = allocate_keys(sl)
    bases = [k for k, _, _ in keys.values()]
    assert len(set(b & KEY_MASK for b in bases)) == len(bases)
    assert all(k & ~m == 0 for k, m, _ in keys.values())
    assert [c for _, _, c in keys.values()] == [4, 4, 4, 0]
    assert 255 << 4 | 15 < 1 << 12                # neuron 255, colour 15 inside the block


# --- connectors -------------------------------------------------------------------

def test_connectors_make_what_they_promise():
    rng = np.random.default_rng(0)
    i, j = AllToAll(allow_self=False).connect(5, 5, rng, True)
    assert len(i) == 20 and not (i == j).any()
    i, j = OneToOne().connect(7, 7, rng, False)
    assert (i == j).all() and len(i) == 7
    i, j = FixedNumberPre(3, allow_self=False).connect(10, 10, rng, True)
    assert (np.bincount(j, minlength=10) == 3).all() and not (i == j).any()
    assert all(len(set(i[j == q])) == 3 for q in range(10))
    i, j = FixedNumberPost(4).connect(6, 9, rng, False)
    assert (np.bincount(i, minlength=6) == 4).all()
    i, j = FixedProbability(0.25).connect(400, 300, rng, False)
    assert abs(len(i) / (400 * 300) - 0.25) < 0.01
    i, j = FromList(((0, 1), (2, 0))).connect(3, 3, rng, False)
    assert i.tolist() == [0, 2] and j.tolist() == [1, 0]
    with pytest.raises(NetworkError, match="outside"):
        FromList(((0, 5),)).connect(3, 3, rng, False)
    with pytest.raises(NetworkError, match="only 9 neurons"):
        FixedNumberPre(10, allow_self=False).connect(10, 10, rng, True)


# --- synaptic matrices ------------------------------------------------------------

def decode(pt_bytes, mat_bytes, n_pre_of):
    """{(key, pre local, post local, weight, delay, type)} from a pop table and matrix."""
    pt = L.parse_pop_table(pt_bytes)
    w = np.frombuffer(mat_bytes, "<u4")
    out = set()
    for e in range(len(pt)):
        for a in range(int(pt.start[e]), int(pt.start[e] + pt.count[e])):
            off, rl = int(pt.addr_offset[a]) // 4, int(pt.addr_row_length[a])
            for k in range(int(pt.n_neurons[e])):
                row = w[off + k * (rl + 3): off + (k + 1) * (rl + 3)]
                wt, d, t, idx = L.split_fixed_synapse_words(row[3:3 + int(row[1])])
                out |= {(int(pt.key[e]), k, int(i), int(a), int(b) & 0xF, int(c))
                        for a, b, c, i in zip(wt, d, t, idx)}
    return out


def test_synaptic_block_and_data_hold_exactly_the_synapses():
    rng = np.random.default_rng(3)
    want, blocks = set(), []
    for key, n_pre in ((0x2000, 40), (0x1000, 7)):
        n = 300
        pre = rng.integers(0, n_pre, n)
        post = rng.integers(0, 256, n)
        w = rng.integers(0, 0x10000, n)
        d = rng.integers(1, 16, n)
        t = rng.integers(0, 2, n)
        rl, words = synaptic_block(pre, post, w, d, t, n_pre)
        assert rl == np.bincount(pre).max()
        blocks.append((key, KEY_MASK, 4, n_pre, rl, words))
        want |= {(key, a, b, c, e, f) for a, b, c, e, f in zip(pre.tolist(), post.tolist(),
                                                               w.tolist(), d.tolist(), t.tolist())}
    pt, mat = synaptic_data(blocks)
    assert decode(pt, mat, None) == want
    assert L.parse_pop_table(pt).key.tolist() == [0x1000, 0x2000]        # sorted by key


# --- routing ----------------------------------------------------------------------

def test_trees_reach_exactly_their_targets_over_several_hops_without_defaultable_entries():
    m = Machine.mesh(4, 1)                       # a line: (0,0)-(1,0)-(2,0)-(3,0)
    net = Net(0x1000, KEY_MASK, (0, 0), {((3, 0), 5)}, "far")
    tables = route([net], m)
    # the middle chips pass it on by default routing: no entry there
    assert {c: len(e) for c, e in tables.items()} == {(0, 0): 1, (1, 0): 0, (2, 0): 0,
                                                      (3, 0): 1}
    assert follow(tables, m, 0x1000, (0, 0)) == {((3, 0), 5)}
    net2 = Net(0x2000, KEY_MASK, (1, 0), {((0, 0), 1), ((3, 0), 2), ((1, 0), 3)}, "fork")
    tables = route([net, net2], m)
    assert follow(tables, m, 0x2000, (1, 0)) == {((0, 0), 1), ((3, 0), 2), ((1, 0), 3)}
    assert follow(tables, m, 0x1000, (0, 0)) == {((3, 0), 5)}


@pytest.mark.parametrize("machine", [Machine.spinn3(), Machine.mesh(3, 3), Machine.mesh(5, 1)])
def test_random_nets_route_to_exactly_their_targets(machine):
    rng = np.random.default_rng(7)
    cores = [(c, p) for c in machine.chips for p in range(1, 18)]
    nets = []
    for k in range(60):
        src = machine.chips[rng.integers(len(machine.chips))]
        tg = {cores[i] for i in rng.choice(len(cores), rng.integers(1, 12), replace=False)}
        nets.append(Net((k + 1) << 12, KEY_MASK, src, tg, f"n{k}"))
    tables = route(nets, machine)
    for net in nets:
        assert follow(tables, machine, net.key | 0x35, net.source) == net.targets


# --- minimisation -----------------------------------------------------------------

def equivalent(before, after, keys, protected=()):
    """Every key routes the same (first match) and protected keys stay unmatched."""
    def look(table, k):                     # the router's first match
        return next((e.route for e in table if k & e.mask == e.key), None)
    for k in keys:
        assert look(after, k) == look(before, k), hex(k)
    for k, _ in protected:
        assert look(after, k) is None, hex(k)


def test_minimise_merges_entries_of_one_route_and_keeps_every_key_s_route():
    rng = np.random.default_rng(11)
    routes = [1 << 6, 1 << 7, 1 << 2 | 1 << 9]
    table = [RoutingEntry((s + 1) << 12, KEY_MASK, routes[rng.integers(3)]) for s in range(300)]
    protected = [((301 + s) << 12, KEY_MASK) for s in range(20)]
    small = minimise(table, 150, protected)
    assert len(small) <= 150                  # 3 random routes: ~130 (rig: ~135)
    keys = [e.key | o for e in table for o in (0, 0x7F, 0xFFF)]
    equivalent(table, small, keys, protected)
    assert minimise(table, 400) == table                    # fits already: untouched


def test_a_table_that_cannot_fit_says_so():
    # every entry a route of its own: nothing can merge
    table = [RoutingEntry((s + 1) << 12, KEY_MASK, 1 << (6 + s % 18) | (s // 18) << 2)
             for s in range(40)]
    with pytest.raises(TableTooLarge, match=r"of chip \(0, 0\) needs \d+ entries after "
                                            r"minimisation \(from 40\); the router has 5 free"):
        minimise(table, 5, where=" of chip (0, 0)")


# --- the whole pipeline ------------------------------------------------------------

def lsm_like(n_exc=400, n_inh=100, seed=4):
    return net_of(
        Population("in", "poisson", 10, rate=20.0),
        Population("exc", "lif", n_exc, record={"spikes": "all"}),
        Population("inh", "lif", n_inh, live_output=True),
        projs=[Projection("in", "exc", FixedProbability(0.3), 2.0),
               Projection("exc", "exc", FixedProbability(0.05), 0.1, delay=3.0),
               Projection("exc", "inh", FixedNumberPre(10), 0.2),
               Projection("inh", "exc", FixedProbability(0.05), 0.4, receptor="inhibitory")],
        seed=seed)


@pytest.mark.parametrize("machine, placer", [(Machine.spinn3(), "spread"),
                                             (Machine.mesh(4, 1), "spread"),
                                             (Machine.mesh(2, 2), "fill")])
def test_map_network_loads_every_connection_and_routes_every_slice_to_its_targets(
        machine, placer):
    from host_tools.mapping.synapses import connections
    net = lsm_like()
    m = map_network(net, machine, placer=placer)
    # the same connections, drawn again from the same seed
    rng = np.random.default_rng([net.seed, 1])
    want = set()
    for pr in net.projections:
        i, j, w, d = connections(net, pr, rng)
        t = 1 if pr.receptor == "inhibitory" else 0
        sh = m.shifts[pr.post][t]
        wi = np.rint(w * 2.0 ** (15 - sh)).astype(int)
        want |= {(pr.pre, a, pr.post, b, c, e, t)
                 for a, b, c, e in zip(i.tolist(), j.tolist(), wi.tolist(), d.tolist())}
    by_key = {m.keys[s.index][0]: s for s in m.slices}
    got = set()
    for q in m.slices:
        reg = m.regions[q.index]
        if L.PopulationRegion.POPULATION_TABLE not in reg or q.pop.model != "lif":
            continue
        for key, a, b, w, d, t in decode(reg[L.PopulationRegion.POPULATION_TABLE],
                                         reg[L.PopulationRegion.SYNAPTIC_MATRIX], None):
            s = by_key[key]
            got.add((s.pop.label, s.lo + a, q.pop.label, q.lo + b, w, d, t))
    assert got == want
    assert m.n_synapses == len(want)
    # routes: each slice's packets reach the cores of the slices it has synapses on
    for s in m.slices:
        targets = {m.where(q) for q in m.slices
                   if any(g[0] == s.pop.label and s.lo <= g[1] < s.hi and g[2] == q.pop.label
                          and q.lo <= g[3] < q.hi for g in got)}
        if s.pop.live_output:
            targets.add(m.gatherer)
        assert follow(m.tables, machine, m.keys[s.index][0] | 0x11, m.where(s)[0]) == targets


def test_long_delays_are_refused_naming_the_projection():
    net = net_of(Population("a", "lif", 10), Population("b", "lif", 10),
                 projs=[Projection("a", "b", AllToAll(), 1.0, delay=20.0, label="slow")])
    with pytest.raises(NetworkError, match="projection slow: delay 20 ms is outside 1...16 ms"):
        map_network(net, Machine.spinn3())


def test_the_same_seed_maps_the_same_network_bit_for_bit():
    a = map_network(lsm_like(), Machine.spinn3())
    b = map_network(lsm_like(), Machine.spinn3())
    assert a.regions.keys() == b.regions.keys()
    for k in a.regions:
        assert a.regions[k] == b.regions[k]
    assert a.tables == b.tables


def test_pairs_of_steps_compose(tmp_path):
    """Every placer gives a mapping whose tables fit and whose cores are distinct."""
    for placer, machine in itertools.product(("spread", "fill"), (Machine.spinn3(),)):
        m = map_network(lsm_like(1200, 300), machine, placer=placer)
        used = list(m.placements.values()) + [m.gatherer]
        assert len(set(used)) == len(used)
        assert all(len(t) <= 1023 for t in m.tables.values())


def test_busy_cores_are_left_alone_and_sdram_is_checked():
    net = lsm_like()
    busy = {(0, 0): list(range(1, 17))}                  # another application holds (0,0)
    m = map_network(net, Machine.spinn3(), busy_cores=busy)
    assert all(m.where(s)[0] != (0, 0) or m.where(s)[1] == 17 for s in m.slices)
    with pytest.raises(NetworkError, match=r"needs \d+ bytes of SDRAM; chip \(\d, \d\) has a "
                                           r"largest free block of 1000"):
        map_network(net, Machine.spinn3(), sdram={c: 1000 for c in Machine.spinn3().chips})


def test_partition_makes_smaller_slices_when_the_synaptic_matrix_would_not_fit():
    from host_tools.mapping.partition import SDRAM_PER_CORE, incoming_bytes_per_neuron
    dense = net_of(Population("a", "lif", 20000), Population("b", "lif", 1000),
                   projs=[Projection("a", "b", AllToAll(), 0.01)])
    sl = [s for s in partition(dense) if s.pop.label == "b"]
    per = incoming_bytes_per_neuron(dense, dense.population("b"))
    assert per == 8 * 20000
    assert max(s.n for s in sl) * per <= SDRAM_PER_CORE and max(s.n for s in sl) < 256
    assert sum(s.n for s in sl) == 1000


def test_recording_channels_are_sized_to_the_run():
    from host_tools.loader import MIN_RECORD_SPACE, recording_spaces
    sp = recording_spaces("lif", 256, ("spikes", "v"), {"v": [0, 1, 2]}, 10_000, 5)
    assert sp == [4 * 10_000 * 4, 0, 0, 4 * 10_000 * 9, 0]      # v of 3, spikes of 256
    assert recording_spaces("izk", 10, ("spikes",), None, 100, 6) == \
        [0, 0, 0, MIN_RECORD_SPACE, 0, 0]
    assert recording_spaces("lif", 10, ("spikes",), None, 0, 5)[3] == 1 << 20   # endless
