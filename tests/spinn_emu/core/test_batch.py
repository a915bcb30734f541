"""A worker's compiled batch of cores (spinn_emu/core/batch.py) does exactly what the
same kernels do one by one: identical state, counters, recordings and packets, tick
after tick, for neuron cores and Poisson sources together, with the kernels' arrays
moved into the batch's arenas (and their pinned recording with them)."""
import numpy as np

from spinn_emu.core.batch import CoreBatch
from host_tools.mapping import rules
from spinn_emu.router.mc import FLAG_SHIFT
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
    b = CoreBatch([Slot(pk2, 1), Slot(nk2, 2)], [0], 18)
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
