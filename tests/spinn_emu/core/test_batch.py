"""A worker's compiled batch of cores (spinn_emu/core/batch.py) does exactly what the
same kernels do one by one: identical state, counters, recordings and packets, tick
after tick, for neuron cores and Poisson sources together, with the kernels' arrays
moved into the batch's arenas (and their pinned recording with them); live injectors
and gatherers take and give their packets through it."""
from types import SimpleNamespace

import numpy as np

from spinn_emu.core.batch import CoreBatch, thread_partition
from spinn_emu.core.kernels import injector as li
from host_tools.mapping import rules
from spinn_emu.router.mc import FLAG_SHIFT, MAX_BOARD_HOPS
from tests.spinn_emu.core.kernels import test_neuron_core as NC
from tests.spinn_emu.core.kernels import test_poisson_core as PC

S = rules.Synapse
N = 40
TICKS = 300


class Slot:
    """What the batch needs of an AppCore: kernel, time_base, chip.index, p."""

    def __init__(self, kernel, p, time_base=0):
        self.kernel, self.p, self.time_base = kernel, p, time_base
        self.chip = kernel.core.chip
        self.chip.index = 0


def _neuron_regions():
    """N LIF neurons driven over threshold, each exciting the next (its own spikes come
    back to it, one tick later), and a Poisson population's packets exciting all."""
    params = [dict(v=-65.0, v_rest=-65.0, cm=1.0, tau_m=20.0, i_offset=0.4 + 0.02 * i,
                   v_reset=-70.0, tau_refrac=2.0, v_thresh=-50.0, tau_syn_E=5.0, isyn_exc=0.0,
                   tau_syn_I=5.0, isyn_inh=0.0) for i in range(N)]
    own = rules.SynapticSource(NC.KEY, NC.MASK, rows=[[S((i + 1) % N, 300, 1, 0)] for i in range(N)])
    pois = rules.SynapticSource(PC.KEY, NC.MASK, n_neurons=3,
                            rows=[[S(j, 200, 2, 0) for j in range(0, N, 3)]] * 3)
    return NC.network(params, [own, pois], rates=NC.ALL)


def _deliveries(keys, pls, flags, p_of):
    """The rows mc_route_chips would make for one chip whose packets all stay there."""
    rows = np.zeros((len(keys), 4), np.int64)
    for i, (k, pl, f) in enumerate(zip(keys, pls, flags)):
        rows[i] = (i, k, pl, p_of(int(k)) | (int(f) << FLAG_SHIFT))
    blocks = np.array([[0, 0, 0, len(keys)]], np.int64)
    return rows, blocks


def test_batch_equals_the_cores_run_one_by_one():
    src = [[(200.0, 0.0, None)], [(500.0, 0.0, None)], [(50.0, 0.0, None)]]
    nk1, ncore1, nlay1 = NC.make(_neuron_regions())
    pk1, pcore1, play1 = PC.make(PC.regions(src))
    nk2, ncore2, nlay2 = NC.make(_neuron_regions())
    pk2, pcore2, play2 = PC.make(PC.regions(src))
    # one by one (the Python path) ...
    sent1 = []
    for t in range(TICKS):
        pkeys, ppls, pflags = PC.step(pk1, t)
        sink = NC.PacketSink()
        nk1.tick(t, sink)
        keys, _, _ = sink.arrays()
        nk1.receive(t, np.concatenate([pkeys, keys]),
                    np.concatenate([ppls, np.zeros(len(keys), np.uint32)]),
                    np.concatenate([pflags, np.zeros(len(keys), np.uint8)]))
        nk1.end_tick(t)
        sent1.append((pkeys.tolist(), keys.tolist()))
    # ... and as a batch (the Poisson core is core 1, the neuron core core 2)
    b = CoreBatch([Slot(pk2, 1), Slot(nk2, 2)], [0])
    assert np.shares_memory(nk2.ring, b.arenas[2]) and np.shares_memory(pk2.model.seed,
                                                                          b.arenas[1])
    sent2 = []
    chips = np.array([0], np.int64)
    for t in range(TICKS):
        b.tick(t)
        n = int(b.start[-1])
        keys, pls, flags = b.out_keys[:n], b.out_payloads[:n], b.out_flags[:n]
        rows, blocks = _deliveries(keys, pls, flags, lambda k: 1 << 2)
        b.receive(t, rows, blocks, chips)
        a = int(b.start[1])
        sent2.append((keys[:a].tolist(), keys[a:n].tolist()))
    assert sent1 == sent2
    assert sum(len(x[1]) for x in sent1) > 100, "the network should fire"
    for a1, a2 in zip(nk1.tick_args(), nk2.tick_args()):
        if a1.dtype != np.uint8 or a1.size < 1000:          # all but the recording backing
            assert np.array_equal(a1, a2)
    assert np.array_equal(nk1.k, nk2.k) and np.array_equal(nk1.ring, nk2.ring)
    assert np.array_equal(pk1.model.src, pk2.model.src)
    assert np.array_equal(pk1.model.seed, pk2.model.seed)
    assert nk1.ticks_run == nk2.ticks_run == TICKS
    assert pk1.spikes_generated == pk2.spikes_generated > 0
    # the recordings as the host reads them, through memory (pinned in the arena)
    for i in range(4):
        assert NC.channel(ncore1, nlay1, i) == NC.channel(ncore2, nlay2, i)
    assert PC.records(pcore1, play1, 3)[0] == PC.records(pcore2, play2, 3)[0]
    # stopping unpins: the bytes stay in SDRAM
    before = NC.channel(ncore2, nlay2, 3)
    nk2.stop()
    assert NC.channel(ncore2, nlay2, 3) == before
    assert not nk2.recording._pinned


def test_thread_partition_shares_the_cost_and_keeps_engine_order():
    part = thread_partition([5, 1, 4, 2, 3, 1], 2)
    n = part[0] - 1
    assert n == 2
    mine = [part[part[h]:part[h + 1]].tolist() for h in range(n)]
    assert sorted(sum(mine, [])) == list(range(6))
    assert all(m == sorted(m) for m in mine)
    costs = [5, 1, 4, 2, 3, 1]
    loads = [sum(costs[j] for j in m) for m in mine]
    assert max(loads) - min(loads) <= 1
    one = thread_partition([3, 2], 1)
    assert one.tolist() == [2, 4, 0, 1]
    assert thread_partition([], 2).tolist() == [3, 3, 3]


def _run_alone(threads, ticks=TICKS, per_call=7):
    """batch_run over a one-chip board whose every packet goes to core 2 (the neuron
    core); -> the arenas and the router counters after ``ticks`` ticks."""
    src = [[(200.0, 0.0, None)], [(500.0, 0.0, None)], [(50.0, 0.0, None)]]
    nk, _, _ = NC.make(_neuron_regions())
    pk, _, _ = PC.make(PC.regions(src))
    b = CoreBatch([Slot(pk, 1), Slot(nk, 2)], [0], threads=threads)
    zero = np.zeros(1, np.uint32)
    to_core_2 = np.array([1 << (6 + 2)], np.uint32)    # one entry matching every key
    counters = np.zeros((1, 32), np.uint32)[:, 4:20]
    bounds = np.array([0, 2], np.int64)
    for t in range(0, ticks, per_call):
        b.run(t, min(per_call, ticks - t), bounds, np.zeros(1, np.int64),
              np.full((1, 6), -1, np.int64), np.array([0, 1], np.int64), zero, zero,
              to_core_2, MAX_BOARD_HOPS, counters)
    return [a.copy() for a in b.arenas], counters.copy(), nk.k.copy()


def test_threads_share_batch_run_and_give_the_same_state():
    """batch_run on 2 threads (the grouping by chip, then each core's receive of tick t
    and timer callback of tick t + 1 in one parallel step; the two cores on different
    threads, each writing its packets into its own room, closed up afterwards: the
    Poisson core sends fewer than its room holds, so the neuron core's packets move)
    against 1: the same state, recordings and router counts, bit for bit, whatever the
    ticks per call."""
    assert CoreBatch([Slot(PC.make(PC.regions([[(1.0, 0.0, None)]]))[0], 1)], [0],
                     threads=2).threads == 1        # one core: nothing to share
    a1, c1, k1 = _run_alone(1)
    a2, c2, k2 = _run_alone(2)
    a3, c3, _ = _run_alone(2, per_call=1)
    assert k1[0] > 100                           # synaptic events: the network fired
    assert np.array_equal(c1, c2) and np.array_equal(c1, c3) and c1.any()
    for x, y, z in zip(a1, a2, a3):
        assert np.array_equal(x, y) and np.array_equal(x, z)


def _run_paced(threads, ticks=TICKS):
    """The tick-at-a-time path (CoreBatch.tick / receive, as paced ticks run), with
    the batch's threads shared if ``threads`` > 1 (as for a heavy batch) -> arenas."""
    src = [[(200.0, 0.0, None)], [(500.0, 0.0, None)], [(50.0, 0.0, None)]]
    nk, _, _ = NC.make(_neuron_regions())
    pk, _, _ = PC.make(PC.regions(src))
    b = CoreBatch([Slot(pk, 1), Slot(nk, 2)], [0], threads=threads)
    assert not b.share_paced                        # two small cores: not heavy
    b.share_paced = threads > 1
    chips = np.array([0], np.int64)
    sent = []
    for t in range(ticks):
        b.tick(t)
        n = int(b.start[-1])
        keys, pls, flags = b.out_keys[:n], b.out_payloads[:n], b.out_flags[:n]
        sent.append((keys.tolist(), b.start.tolist()))
        rows, blocks = _deliveries(keys, pls, flags, lambda k: 1 << 2)
        b.receive(t, rows, blocks, chips)
    return [a.copy() for a in b.arenas], sent


def test_heavy_batches_share_paced_ticks_and_give_the_same_state():
    """A heavy batch (PACED_THREADS_COST) shares its threads in paced ticks too: each
    core's timer callback and spike processing on its thread, the packets closed up in
    core order -- the same packets and state as on one thread, bit for bit."""
    a1, s1 = _run_paced(1)
    a2, s2 = _run_paced(2)
    assert s1 == s2 and sum(len(k) for k, _ in s1) > 100
    for x, y in zip(a1, a2):
        assert np.array_equal(x, y)


def _live_io_batch(capacity=None):
    """A batch of a live injector (core 1) and a gatherer (core 3) on one chip whose
    table sends every packet to core 3; -> (batch, injector, gatherer, sent SDP)."""
    from tests.spinn_emu.core.kernels import test_gatherer as TG
    from tests.spinn_emu.core.kernels import test_injector as TI
    inj = TI.injector()
    inj.core = SimpleNamespace(chip=SimpleNamespace(), p=1)
    g, sent = TG.gatherer(**({} if capacity is None else {"capacity": capacity}))
    for k in (inj, g):
        k.fec, k._initialised = False, True
    return CoreBatch([Slot(inj, 1), Slot(g, 3)], [0]), inj, g, sent


def _run_live(b, t, k):
    zero = np.zeros(1, np.uint32)
    to_core_3 = np.array([1 << (6 + 3)], np.uint32)
    return b.run(t, k, np.array([0, 2], np.int64), np.zeros(1, np.int64),
                 np.full((1, 6), -1, np.int64), np.array([0, 1], np.int64), zero, zero,
                 to_core_3, MAX_BOARD_HOPS, np.zeros((1, 32), np.uint32)[:, 4:20])


def test_injector_and_gatherer_in_the_batch_send_each_ticks_packets():
    """Events queued for several ticks go out at their ticks, are routed to the
    gatherer and leave, after one compiled call of all those ticks, as each tick's
    own packets (sPyNNaker's 0x38nn, timestamp = the tick)."""
    from spinn_emu.protocol.eieio import encode_key32_timestamp_packets
    from tests.spinn_emu.core.kernels import test_injector as TI
    b, inj, g, sent = _live_io_batch()
    assert [c.kernel for c, _ in b.gatherers] == [g]
    TI._queue(inj, [(None, 10, None), (2, 20, None), (2, 21, None), (4, 40, None)])
    assert _run_live(b, 0, 6) == 6
    b.flush()
    want = (encode_key32_timestamp_packets([10], 0) + encode_key32_timestamp_packets([20, 21], 2)
            + encode_key32_timestamp_packets([40], 4))
    assert [m.data for m in sent] == want
    assert inj.qsc[li.Q_SENT] == 4 and g.n_events == 4


def test_a_call_of_several_ticks_stops_before_a_gatherer_overflows():
    """A gatherer holding half its buffer ends the compiled call after that tick;
    nothing is lost, the next call goes on."""
    from spinn_emu.protocol.eieio import encode_key32_timestamp_packets
    from tests.spinn_emu.core.kernels import test_injector as TI
    b, inj, g, sent = _live_io_batch(capacity=8)
    TI._queue(inj, [(t, 100 * t + i, None) for t in range(6) for i in range(3)])
    assert _run_live(b, 0, 6) == 2          # 3 + 3 > 8 / 2: the second tick is the last
    b.flush()
    assert _run_live(b, 2, 4) == 2
    b.flush()
    assert _run_live(b, 4, 2) == 2
    b.flush()
    want = sum((encode_key32_timestamp_packets([100 * t + i for i in range(3)], t)
                for t in range(6)), [])
    assert [m.data for m in sent] == want and g.dropped == 0


def test_each_core_takes_its_rows_where_they_are_in_routing_order():
    """chip_orders puts each local chip's rows in routing order; a core's receive then
    takes, where they are, the rows with its core bit set: for random runs of core
    sets, blocks and chips, each core gets what was routed to it, in that order, and
    a full buffer counts the rest lost."""
    from spinn_emu.core.batch import chip_orders
    from spinn_emu.core.kernels import gatherer as lg
    from spinn_emu.router.mc import mc_chip_order
    rng = np.random.default_rng(3)
    chips = np.array([0, 2, 5], np.int64)
    for _ in range(30):
        sets = rng.integers(0, 1 << 18, 3)
        rows, blocks, a = [], [], 0
        for src in range(3):
            for dst in (0, 2, 5, 7):                     # 7: not a local chip
                n = int(rng.integers(0, 30))
                for i in range(n):
                    cores = int(sets[rng.integers(0, 3)]) if rng.random() < 0.8 \
                        else int(rng.integers(0, 1 << 18))
                    rows.append((i, int(rng.integers(0, 1 << 32)), 0, cores))
                blocks.append((src, dst, a, a + n))
                a += n
        rows = np.array(rows or np.zeros((0, 4)), np.int64).reshape(-1, 4)
        blocks = np.array(blocks, np.int64)
        order, cstart = chip_orders(rows, blocks, chips)
        for s, chip in enumerate(chips):
            idx = np.zeros(len(rows) + 1, np.int64)
            n = mc_chip_order(rows, blocks, chip, np.zeros(len(blocks) + 1, np.int64),
                              np.zeros(len(rows) + 1, np.int64), idx)
            assert order[cstart[s]:cstart[s + 1]].tolist() == idx[:n].tolist()
            for p in (0, 5, 17):
                want = [int(rows[r, 1]) for r in idx[:n] if rows[r, 3] >> p & 1]
                gsc = np.zeros(lg.N_GSC, np.int64)
                gkeys = np.zeros(max(1, len(want) - 2), np.uint32)
                lg.gatherer_receive(7, rows, order[cstart[s]:cstart[s + 1]], p, gsc, gkeys,
                                    np.zeros(gkeys.size, np.uint32))
                kept = min(len(want), gkeys.size)
                assert gkeys[:gsc[lg.G_N]].tolist() == want[:kept]
                assert gsc[lg.G_LOST] == len(want) - kept
