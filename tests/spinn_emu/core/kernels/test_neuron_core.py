"""The lif / izk tick kernels end to end: regions built with the host builders, written
into a chip Memory behind a pointer table and vcpu user0, run the way the tick engine
drives them (tick, route, receive, end_tick), checked against the bit-exact kernels
driven directly and against the golden traces."""
import json

import numpy as np
import pytest

from spinn_emu.consts import SDRAM_BASE_USER, SDRAM_SYS, VCPU_BASE, VCPU_SIZE
from spinn_emu.core.aplx import KERNELS, kernel_class
from spinn_emu.core.app_core import KernelError
from spinn_emu.core.kernels import izk as Z
from spinn_emu.core.kernels import lif as LIF
from spinn_emu.core.kernels.deliveries import as_rows
from spinn_emu.core.kernels.exp_synapse import SYN_INIT_EXC
from spinn_emu.core.kernels.fixed import decay_s1615
from spinn_emu.core.kernels.neuron_core import IzkNeuronCore, LifNeuronCore
from spinn_emu.core.tick_kernel import PacketSink
from spinn_emu.memory import Memory, SarkHeap
from spinn_emu.golden import DEFAULT_DIR as GOLDEN     # the project's own set, tests/golden
from spinn_emu.protocol import regions as L
from host_tools.mapping import rules

R = L.PopulationRegion
S = rules.Synapse
BASE = 0x61000000
KEY = 0x00010000            # this core's neurons: KEY + (i << 4) | colour
SRC = 0x00020000            # a remote source population
MASK = 0xFFFF0000
ALL = {"v": 1, "gsyn_exc": 1, "gsyn_inh": 1, "spikes": 1}



class FakeChip:
    def __init__(self):
        self.mem = Memory()
        self.sdram_heap = SarkHeap(self.mem, SDRAM_BASE_USER, SDRAM_SYS)
        # the block BASE's regions lie in, allocated as a host would (app 0)
        assert self.sdram_heap.alloc(BASE + 0x1000000 - SDRAM_BASE_USER, 0)


class FakeCore:
    """What a tick kernel uses of AppCore: chip.mem, chip.sdram_heap, vcpu, app_id, log."""

    def __init__(self, p=1):
        self.chip = FakeChip()
        self.p = p
        self.vcpu = VCPU_BASE + VCPU_SIZE * p
        self.app_id = 30
        self.overruns = 0
        self.iobuf = []

    def log(self, text):
        self.iobuf.append(text)


def network(neurons, sources=(), *, model="lif", shifts=(5, 5), rates=None, rec_neurons=None,
            max_delay=16, ncb=4, key=KEY, buffer=256, space=1 << 16, n_channels=5,
            max_atoms=256, regions=None):
    n = len(neurons)
    pt, mat = rules.build_synaptic_data(list(sources), max_atoms_per_core=max_atoms,
                                    max_delay_slots=max_delay)
    build = {"lif": L.build_lif_params, "izk": L.build_izk_params,
             "lif_cond": L.build_lif_cond_params}[model]
    out = {
        R.SYSTEM: L.build_system_region(model, pacing=L.PACING_FAST),
        R.CORE_PARAMS: L.build_core_params(
            n, shifts, None if key is None else rules.neuron_keys(key, n, ncb), ncb, max_atoms),
        R.NEURON_PARAMS: build(neurons),
        R.CURRENT_SOURCE_PARAMS: L.build_current_source_params(),
        R.SYNAPSE_PARAMS: L.build_synapse_params(shifts, max_delay, max_atoms,
                                                 incoming_spike_buffer_size=buffer),
        R.POPULATION_TABLE: pt,
        R.SYNAPTIC_MATRIX: mat,
        R.NEURON_RECORDING: L.build_neuron_recording(n, rates or {}, rec_neurons, model=model),
        R.PROVENANCE_DATA: L.NEURON_PROVENANCE_SIZE,
        R.RECORDING: L.build_recording_header([space] * n_channels),
    }
    out.update(regions or {})
    return {k: v for k, v in out.items() if v is not None}


def load(regions, core=None):
    core = core or FakeCore()
    lay = L.layout_regions(BASE, regions)
    for addr, data in lay.writes:
        core.chip.mem.write(addr, data)
    core.chip.mem.write_word(core.vcpu + 112, BASE)
    return core, lay


def make(regions, model="lif"):
    core, lay = load(regions)
    k = kernel_class(model)(core)
    k.initialise()
    return k, core, lay


def step(k, t, extra=()):
    """One tick as the engine runs it; the core's own spikes are routed back to it."""
    sink = PacketSink()
    k.tick(t, sink)
    keys, pls, flags = sink.arrays()
    if extra:
        ek = np.array([e[0] for e in extra], np.uint32)
        ep = np.array([e[1] if len(e) > 1 else 0 for e in extra], np.uint32)
        ef = np.array([len(e) > 1 for e in extra], np.uint8)
        keys, pls, flags = (np.concatenate([keys, ek]), np.concatenate([pls, ep]),
                            np.concatenate([flags, ef]))
    k.receive(t, keys, pls, flags)
    k.end_tick(t)
    return sink.arrays()[0]


def channel(core, lay, i):
    mem = core.chip.mem
    hdr = lay.addresses[R.RECORDING]
    n = mem.read_word(hdr)
    chans = L.parse_recording_header(mem.read(hdr, 4 + 12 * n))
    ch = chans[i]
    return ch, mem.read(ch.data, ch.size) if ch.size else b""


def ring_index(slot, syn_type, neuron, n_slots=16, peak=256):
    return (slot % n_slots) * 2 * peak + syn_type * peak + neuron


def test_kernels_are_registered():
    assert kernel_class("lif") is LifNeuronCore and kernel_class("izk") is IzkNeuronCore
    assert "poisson" in KERNELS


# --- the 2-neuron network -----------------------------------------------------------------

def test_spike_reaches_neuron_1_with_a_one_tick_delay():
    neurons = [dict(i_offset=2.0), dict()]
    w = 1000
    src = rules.SynapticSource(KEY, MASK, rows=[[S(1, w, 1, 0)], []])
    k, core, lay = make(network(neurons, [src], rates=ALL))
    assert core.iobuf[0].startswith("lif: 2 neurons (peak 256), 2 synapse types, shifts [5, 5]")

    # the reference: lif_tick driven directly, with the ring-buffer slot we expect
    ref = LIF.lif_initialise(LIF.lif_host_words([{**L.LIF_DEFAULTS, **p} for p in neurons]), 2)
    syns = np.zeros(4, np.uint16)                 # [type * 2 + neuron], n_peak 2
    rec, spk = ref.new_record(), ref.new_spiked()
    shifts = np.array([5, 5], np.uint32)
    pending, spike_ticks, v_rec, exc1 = 0, [], [], []
    for t in range(40):
        syns[:] = 0
        syns[1] = pending                          # exc slot of neuron 1
        ref.tick(syns, shifts, rec, spk)
        sent = step(k, t)
        assert np.array_equal(k.neurons.state, ref.state), t
        assert np.array_equal(k.rec, rec) and np.array_equal(k.spiked, spk), t
        assert list(sent) == ([KEY | (t & 15)] if spk[0] else []), t
        assert spk[1] == 0
        pending = w if spk[0] else 0
        if spk[0]:
            spike_ticks.append(t)
        v_rec.append(rec[LIF.REC_V].copy())
        exc1.append(int(rec[LIF.REC_EXC, 1]))
    T = spike_ticks[0]
    assert T == 9                                   # golden lif/iofs_2p0: first spike at 9
    # neuron 1's isyn changes at T+1 by exactly one transferred weight
    expected = int(decay_s1615(np.int32(w << 5), np.uint32(ref.syn[SYN_INIT_EXC, 1])))
    assert exc1[T] == 0 and exc1[T + 1] == expected > 0

    # the recordings in SDRAM
    ch, data = channel(core, lay, 0)
    times, vals = L.parse_matrix_records(data, 2)
    assert list(times) == list(range(40)) and np.array_equal(vals, np.array(v_rec))
    ch, data = channel(core, lay, 1)
    assert L.parse_matrix_records(data, 2)[1][:, 1].tolist() == exc1
    ch, data = channel(core, lay, 3)
    assert [(t, list(i)) for t, i in L.parse_spike_records(data, 2)] == [
        (t, [0]) for t in spike_ticks]
    ch, data = channel(core, lay, 4)                 # packets-per-timestep: {t, last tick's}
    ppt = L.parse_packets_per_timestep(data)
    assert ppt[:, 0].tolist() == list(range(40))
    assert ppt[:, 1].tolist() == [0] + [int(t in spike_ticks) for t in range(39)]

    # provenance at the end of the run
    k.pause(39)
    prov = L.parse_provenance(core.chip.mem.read(lay.addresses[R.PROVENANCE_DATA],
                                                 L.NEURON_PROVENANCE_SIZE))
    n = len(spike_ticks)
    assert prov["ticks_run"] == 40 and prov["current_timer_tick"] == 39
    assert prov["spikes_sent"] == n == prov["packets_received"] == prov["n_spikes_processed"]
    assert prov["n_pre_synaptic_events"] == n and prov["n_saturations"] == 0
    assert prov["n_dmas_complete"] == n


def test_izk_core_matches_izk_tick_and_records_u():
    neurons = [dict(i_offset=10.0), dict(i_offset=5.0, a=0.1, b=0.2, c=-65.0, d=2.0)]
    k, core, lay = make(network(neurons, model="izk", rates={**ALL, "u": 1}, n_channels=6),
                        model="izk")
    ref = Z.izk_initialise(Z.izk_host_words([{**L.IZK_DEFAULTS, **p} for p in neurons]), 2)
    syns = np.zeros(4, np.uint16)
    rec, spk = ref.new_record(), ref.new_spiked()
    us, spikes = [], []
    for t in range(100):
        ref.tick(syns, np.array([5, 5], np.uint32), rec, spk)
        step(k, t)
        assert np.array_equal(k.neurons.state, ref.state), t
        us.append(rec[Z.REC_U].copy())
        spikes += [(t, list(np.nonzero(spk)[0]))] if spk.any() else []
    assert spikes
    _, data = channel(core, lay, 3)                  # u, our 4th variable
    assert np.array_equal(L.parse_matrix_records(data, 2)[1], np.array(us))
    _, data = channel(core, lay, 4)
    assert [(t, list(i)) for t, i in L.parse_spike_records(data, 2)] == spikes


# --- ring buffer: saturation, lateness, keys ------------------------------------------------

def test_saturation_is_clamped_and_counted():
    src = rules.SynapticSource(SRC, MASK, rows=[[S(0, 0x8000, 2, 0)] * 3])
    k, core, lay = make(network([{}], [src]))
    step(k, 0, [(SRC | 0,)])
    idx = ring_index(2, 0, 0)
    assert k.ring[idx] == 0xFFFF
    p = k.provenance()
    assert p["n_saturations"] == 2 and p["n_pre_synaptic_events"] == 3     # 0x8000, 0x10000+
    k.receive(0, np.array([SRC], np.uint32), np.array([2], np.uint32), np.array([1], np.uint8))
    p = k.provenance()
    assert k.ring[idx] == 0xFFFF and p["n_saturations"] == 8 and p["n_pre_synaptic_events"] == 9
    assert p["spikes_received"] == 3 and p["packets_received"] == 2
    # the saturated slot enters isyn at tick 2
    init = k.neurons.syn[SYN_INIT_EXC, 0]
    step(k, 1)
    step(k, 2)
    assert k.rec[LIF.REC_EXC, 0] == decay_s1615(np.int32(0xFFFF << 5), init)
    assert k.ring[idx] == 0                          # consumed


def test_colour_lateness_shifts_the_slot_and_skips_short_delays():
    delays = [1, 2, 3, 5, 16]
    src = rules.SynapticSource(SRC, MASK, rows=[[S(j, 100 + j, d, 0) for j, d in enumerate(delays)]])
    k, core, lay = make(network([{}] * 5, [src]))
    for t in range(11):
        step(k, t, [(SRC | ((10 - 2) & 15),)] if t == 10 else ())
    # processed at 10 with lateness 2: slot = 10 - 2 + delay; delays 1 and 2 are skipped
    nz = {int(i): int(k.ring[i]) for i in np.nonzero(k.ring)[0]}
    assert nz == {ring_index(11, 0, 2): 102, ring_index(13, 0, 3): 103,
                  ring_index(8 + 16, 0, 4): 104}
    p = k.provenance()
    assert p["n_skipped_synapses"] == 2 and p["max_late_spike"] == 2
    assert p["n_late_spikes"] == 0          # the C counts colour_delay & 1
    assert p["spikes_late"] == 1            # ours counts every late spike
    k.receive(10, np.array([SRC | 9], np.uint32), np.zeros(1, np.uint32), np.zeros(1, np.uint8))
    p = k.provenance()
    assert p["n_late_spikes"] == 1 and p["n_skipped_synapses"] == 3 and p["spikes_late"] == 2
    # the inputs arrive when their delay says: neuron 2 at tick 11, neuron 3 at 13, 4 at 24
    seen = {}
    for t in range(11, 26):
        step(k, t)
        for j in np.nonzero(k.rec[LIF.REC_EXC])[0]:
            seen.setdefault(int(j), t)
    # neuron 1 only from the lateness-1 spike: 10 - 1 + 2
    assert seen == {1: 11, 2: 11, 3: 13, 4: 24}


def test_lateness_wraps_through_the_colour_mask():
    src = rules.SynapticSource(SRC, MASK, rows=[[S(0, 7, 3, 0)]])
    k, _, _ = make(network([{}], [src]))
    step(k, 0)
    step(k, 1, [(SRC | 15,)])                        # sent at tick -1 (colour 15): late by 2
    assert int(np.nonzero(k.ring)[0][0]) == ring_index(2, 0, 0)
    assert k.provenance()["max_late_spike"] == 2
    # a source without colour bits is never late
    src0 = rules.SynapticSource(SRC, MASK, rows=[[S(0, 7, 1, 0)], [S(0, 9, 1, 1)]], n_colour_bits=0)
    k, _, _ = make(network([{}], [src0]))
    for t in range(5):
        step(k, t, [(SRC | 1,)] if t == 4 else ())
    assert {int(i): int(k.ring[i]) for i in np.nonzero(k.ring)[0]} == {ring_index(5, 1, 0): 9}
    assert k.provenance()["max_late_spike"] == 0


def test_core_index_bits_select_the_source_row():
    # source: 4 cores x 16 neurons; key | core (11:8) | neuron (7:4) | colour (3:0)
    rows = [[] for _ in range(64)]
    rows[35] = [S(1, 77, 1, 0)]                      # core 2, neuron 3
    src = rules.SynapticSource(0x00030000, 0xFFFFF000, rows=rows, n_neurons=16, core_mask=0xF,
                           mask_shift=8)
    k, _, _ = make(network([{}, {}], [src]))
    step(k, 0, [(0x00030000 | (2 << 8) | (3 << 4),), (0x00030000 | (2 << 8) | (4 << 4),),
                (0x00030000 | (4 << 8) | (4 << 4),)])
    assert {int(i): int(k.ring[i]) for i in np.nonzero(k.ring)[0]} == {ring_index(1, 0, 1): 77}
    p = k.provenance()
    assert p["n_spikes_processed"] == 2 and p["rows_out_of_range"] == 1   # core 4 = row 68


def test_unmatched_keys_and_invalid_addresses_are_counted():
    pt = L.build_pop_table([L.PopTableEntry(SRC, MASK, 0, 1, n_neurons=1, n_words=1)],
                           [L.AddressListEntry(None, 1)])
    k, _, _ = make(network([{}], regions={R.POPULATION_TABLE: pt, R.SYNAPTIC_MATRIX: bytes(16)}))
    step(k, 0, [(0x00990000,), (SRC,)])
    p = k.provenance()
    assert p["n_invalid_pop_table_hits"] == 1 and p["n_ghost_searches"] == 1
    assert p["n_spikes_processed"] == 0


def test_input_buffer_overflow():
    src = rules.SynapticSource(SRC, MASK, rows=[[S(0, 1, 1, 0)]])
    k, _, _ = make(network([{}], [src]))
    step(k, 0, [(SRC, 300)])                       # a payload packet: 300 copies of the key
    p = k.provenance()
    assert p["n_buffer_overflows"] == 45 and p["max_size_input_buffer"] == 255   # 256 - 1
    assert p["n_spikes_processed"] == 255 and k.ring[ring_index(1, 0, 0)] == 255
    assert p["n_dmas_complete"] == 1                 # the same row again needs no new DMA
    step(k, 1, [(SRC, 0)])                           # payload 0 adds nothing
    assert k.provenance()["n_spikes_processed"] == 255


def test_no_key_sends_nothing():
    k, core, lay = make(network([dict(i_offset=2.0)], key=None, rates={"spikes": 1}))
    sent = [step(k, t) for t in range(20)]
    assert all(len(s) == 0 for s in sent)
    _, data = channel(core, lay, 3)
    assert [t for t, _ in L.parse_spike_records(data, 1)] == [9]


# --- recording details ------------------------------------------------------------------

def test_sampling_rates_subsets_and_accumulated_spike_bits():
    neurons = [dict(i_offset=2.0), dict(i_offset=3.0), dict(i_offset=1.5)]
    rates = {"v": 2, "spikes": 3}
    k, core, lay = make(network(neurons, rates=rates, rec_neurons={"v": [1, 2]}))
    vs, spk = [], []
    for t in range(60):
        step(k, t)
        vs.append(k.rec[LIF.REC_V, 1:].copy())
        spk.append(k.spiked.copy())
    times, vals = L.parse_matrix_records(channel(core, lay, 0)[1], 2)
    assert list(times) == list(range(0, 60, 2))
    assert np.array_equal(vals, np.array(vs[::2]))
    for i in (1, 2):
        assert channel(core, lay, i)[0].size == 0     # gsyn not recorded
    # spike records at 0, 3, 6, ...: OR of the spikes since the previous record
    exp = []
    for t in range(0, 60, 3):
        window = spk[t:t + 1] if t == 0 else spk[t - 2:t + 1]
        ids = sorted(set(int(i) for s in window for i in np.nonzero(s)[0]))
        if ids:
            exp.append((t, ids))
    got = [(t, list(i)) for t, i in L.parse_spike_records(channel(core, lay, 3)[1], 3)]
    assert got == exp and len(exp) > 5


def test_full_recording_channel_sets_missing():
    k, core, lay = make(network([{}], rates={"v": 1}, space=16))
    for t in range(5):
        step(k, t)
    ch, data = channel(core, lay, 0)
    assert ch.size == 16 and ch.missing and len(L.parse_matrix_records(data, 1)[0]) == 2
    assert ch.data >= SDRAM_BASE_USER                # allocated from the SDRAM heap


# --- bad regions ------------------------------------------------------------------------

def _row_region(words):
    pt = L.build_pop_table([L.PopTableEntry(SRC, MASK, 0, 1, n_neurons=1, n_words=1)],
                           [L.AddressListEntry(0, 2)])
    return {R.POPULATION_TABLE: pt,
            R.SYNAPTIC_MATRIX: np.array(words + [0] * (5 - len(words)), "<u4").tobytes()}


BAD = [
    ("too many neurons", dict(neurons=257),
     r"region 1 \(core params\): core params: 257 neurons, at most 256"),
    ("wrong kernel's system region", {R.SYSTEM: L.build_system_region("izk")}, "not 'lif'"),
    ("synapse params for 128 atoms", {R.SYNAPSE_PARAMS: L.build_synapse_params(
        (5, 5), 16, 128)},
     r"log_n_neurons 7 \(peak 128\) disagrees with core params n_neurons_peak 256"),
    ("shifts differ", {R.SYNAPSE_PARAMS: L.build_synapse_params((4, 5))},
     r"shifts differ: core params \(5, 5\), synapse params \(4, 5\)"),
    ("ring buffer too big", {R.SYNAPSE_PARAMS: L.build_synapse_params((5, 5), 64)},
     "MAX_RING_BUFFER_BITS"),
    ("neuron params for 3", {R.NEURON_PARAMS: L.build_lif_params([{}] * 3)},
     r"region 2 .*46 words, 31 expected for 2 neurons"),
    ("no neuron params", {R.NEURON_PARAMS: None}, r"region 2 \(neuron params\) is missing"),
    ("current source", {R.CURRENT_SOURCE_PARAMS: np.array([1], "<u4").tobytes()},
     "current sources are not supported"),
    ("expander data", {R.CONNECTOR_BUILDER: bytes(8)}, "expander"),
    ("4 recorded variables", {R.NEURON_RECORDING: L.build_neuron_recording(
        2, {"u": 1}, model="izk")}, "4 variables"),
    ("2 recording channels", {R.RECORDING: L.build_recording_header([64, 64])},
     "2 recording channels, 4 needed"),
    ("plastic row", _row_region([3, 0, 0]), "region 6 .*plastic region of 3 words"),
    ("row longer than its length", _row_region([0, 3, 0]), "3 fixed synapses"),
    ("target beyond the core", _row_region([0, 1, 0, (1 << 16) | (1 << 9) | 5]),
     "targets neuron 5, but the core has 2"),
    ("junk above the delay field", _row_region([0, 1, 0, (1 << 16) | (1 << 14) | (1 << 9)]),
     "inconsistent delay bits"),
    ("address beyond the matrix", {R.POPULATION_TABLE: L.build_pop_table(
        [L.PopTableEntry(SRC, MASK, 0, 1, n_neurons=1, n_words=1)],
        [L.AddressListEntry(4096, 1)])}, "beyond the 0-byte synaptic matrix"),
    ("unsorted pop table", {R.POPULATION_TABLE: np.array(
        [2, 1, 0x20000, MASK, 0x10000, 0, 1, 0x10000, MASK, 0x10000, 0, 1, 0], "<u4").tobytes()},
     "out of key order"),
]


@pytest.mark.parametrize("what, change, why", BAD, ids=[b[0] for b in BAD])
def test_bad_regions_are_refused_with_a_reason(what, change, why):
    change = dict(change)
    neurons = [{}] * change.pop("neurons", 2)
    if R.SYNAPTIC_MATRIX not in change and R.POPULATION_TABLE in change:
        change[R.SYNAPTIC_MATRIX] = None
    core, lay = load(network(neurons, regions=change))
    with pytest.raises(KernelError, match=why):
        LifNeuronCore(core).initialise()


def test_corrupted_region_fails_its_checksum():
    core, lay = load(network([{}, {}]))
    addr = lay.addresses[R.NEURON_PARAMS] + 8
    core.chip.mem.write_word(addr, core.chip.mem.read_word(addr) ^ 1)
    with pytest.raises(KernelError, match=r"region 2 \(neuron params\): region 2 .*checksum"):
        LifNeuronCore(core).initialise()


def test_user0_must_point_at_a_pointer_table():
    core, lay = load(network([{}]))
    core.chip.mem.write_word(core.vcpu + 112, BASE + 0x10000)      # zeros there
    with pytest.raises(KernelError, match="magic 0x00000000"):
        LifNeuronCore(core).initialise()
    core.chip.mem.write_word(core.vcpu + 112, 0)
    with pytest.raises(KernelError, match="user0 = 0x00000000"):
        LifNeuronCore(core).initialise()


def test_system_region_sets_the_timing_contract():
    k, _, _ = make(network([{}], regions={R.SYSTEM: L.build_system_region(
        "lif", timer_period_us=2000, time_scale_factor=2, run_ticks=50)}))
    assert (k.timer_period_us, k.time_scale_factor, k.run_ticks, k.fast) == (2000, 2, 50, False)


# --- golden traces through the whole pipeline -----------------------------------------------

def _golden(rel):
    path = GOLDEN / rel
    assert path.is_file(), f"golden trace {path} is missing"
    with open(path, encoding="utf-8") as f:
        return json.load(f)


@pytest.mark.parametrize("model, rel", [("lif", "lif/syn_shift5.json"),
                                        ("lif", "lif/lsm_default_drive.json"),
                                        ("izk", "izk/default_syn_shift3.json")])
def test_golden_drive_through_rows_and_ring_buffer(model, rel):
    """Each tick's golden ring-buffer value becomes one synapse (delay 1) of its own source
    neuron, whose key is sent the tick before: the recorded V, isyn and spikes must equal
    the golden outputs bit for bit."""
    case = _golden(rel)
    n = int(case["n_ticks"])
    inp = case["inputs"]
    w_exc, w_inh = inp["w_int_exc"][:n], inp["w_int_inh"][:n]
    build = L.lif_param_words if model == "lif" else L.izk_param_words
    assert build([case["params"]], 1, case.get("dt_ms", 1.0)) == case["host_param_words"]
    rows = ([[S(0, w, 1, 0)] if w else [] for w in w_exc]
            + [[S(0, w, 1, 1)] if w else [] for w in w_inh])
    src = rules.SynapticSource(SRC, MASK, rows=rows)
    rates = dict(ALL, **({"u": 1} if model == "izk" else {}))
    k, core, lay = make(network([case["params"]], [src], model=model, rates=rates,
                                shifts=(inp["shift_exc"], inp["shift_inh"]), n_channels=6),
                        model=model)
    def keys_for(t):            # the spikes that fill slot t, sent in tick t - 1
        return [SRC | ((i * n + t) << 4) | ((t - 1) & 15) for i, w in enumerate((w_exc, w_inh))
                if t < n and w[t]]

    first = np.array(keys_for(0), np.uint32)    # slot 0: received "in tick -1"
    k.receive(-1, first, np.zeros(first.size, np.uint32), np.zeros(first.size, np.uint8))
    for t in range(n):
        step(k, t, [(key,) for key in keys_for(t + 1)])
    out = case["outputs"]
    names = ["v", "isyn_exc", "isyn_inh"] + (["u"] if model == "izk" else [])
    for i, name in enumerate(names):
        times, vals = L.parse_matrix_records(channel(core, lay, i)[1], 1)
        assert list(times) == list(range(n))
        assert vals[:, 0].tolist() == out[name], name
    spikes = L.parse_spike_records(channel(core, lay, len(names))[1], 1)
    assert [t for t, _ in spikes] == out["spike_ticks"]
    assert k.provenance()["n_saturations"] == 0


# --- on a real chip: AppCore loads the image, the kernel initialises or goes to RTE -------

def _iobuf(chip, p):
    ptr = chip.mem.read_word(VCPU_BASE + VCPU_SIZE * p + 88)
    return chip.mem.read(ptr + 16, chip.mem.read_word(ptr + 12)).decode()


@pytest.mark.parametrize("bad", [False, True], ids=["good", "bad"])
def test_lif_image_on_a_chip(tmp_path, bad):
    from spinn_emu.chip import ChipConfig, lone_chip
    from spinn_emu.consts import CpuState
    from spinn_emu.core.aplx import build_image
    chip = lone_chip(ChipConfig(1, 1, str(tmp_path), booted=True))
    try:
        p, app = 3, 30
        src = rules.SynapticSource(SRC, MASK, rows=[[S(0, 5, 1, 0)]])
        regs = network([{}, {}], [src], rates=ALL,
                       regions={R.SYNAPSE_PARAMS: L.build_synapse_params((4, 5))} if bad else None)
        size = L.layout_regions(0, regs).total_size
        base = chip.sdram_heap.alloc(size, app, 200 + p)
        for addr, data in L.layout_regions(base, regs).writes:
            chip.mem.write(addr, data)
        chip.mem.write_word(VCPU_BASE + VCPU_SIZE * p + 112, base)
        chip.mem.write(SDRAM_SYS, build_image("lif"))
        chip.cores[p].load(app, False, SDRAM_SYS)
        chip.run_due()               # the kernel's start-up runs after the load command
        text = _iobuf(chip, p)
        if bad:
            assert chip.cpu_state(p) == CpuState.CPU_STATE_RTE
            assert "RTE: lif: ring-buffer shifts differ" in text
        else:
            assert chip.cpu_state(p) == CpuState.CPU_STATE_SYNC0
            assert "lif: 2 neurons (peak 256)" in text
            k = chip.cores[p].kernel
            hdr = L.parse_recording_header(chip.mem.read(k.recording.addr, 4 + 12 * 5))
            assert all(chip.sdram_heap.block_size(c.data) == c.space for c in hdr)
    finally:
        chip.close()


def test_recording_channels_that_overlap_are_refused_and_leave_nothing_pinned():
    """The compiled tick appends to pinned SDRAM: two channels a host points at the
    same bytes get RTE with the reason, and the channels pinned before it are let go."""
    addr = BASE + 0x800000                      # inside the allocated block
    hdr = np.array([5] + [4096, 0, addr] * 5, "<u4").tobytes()
    core, lay = load(network([{}] * 2, regions={R.RECORDING: hdr}))
    with pytest.raises(KernelError, match="recording channel 1 at .* overlaps another"):
        LifNeuronCore(core).initialise()
    assert core.chip.mem.pin(addr, 4096) is not None          # nothing left pinned there


# --- the master population table: the last entry tried first ---------------------------

def test_pop_table_ordered_accepts_ascending_ranges_only():
    from spinn_emu.core.kernels.neuron_core import pop_table_ordered as ordered
    a = lambda *xs: np.array(xs, np.int64)       # noqa: E731
    assert ordered(a(0x10000, 0x20000), a(0xFFFF0000, 0xFFFFF000))
    assert ordered(a(), a())
    assert not ordered(a(0x20000, 0x10000), a(0xFFFF0000, 0xFFFF0000))     # descending
    assert not ordered(a(0x10000, 0x10800), a(0xFFFF0000, 0xFFFFF800))     # overlapping
    assert not ordered(a(0x10000,), a(0xFFFF00F0,))                        # mask with a gap
    assert not ordered(a(0x10001,), a(0xFFFF0000,))                        # key bit outside


def _random_table(rng, ordered):
    """A master population table, address list and rows for ``_receive``: ``ordered``
    gives ascending non-overlapping ranges, else ranges that overlap and masks with
    gaps (the plain binary search's answer must be kept)."""
    from spinn_emu.core.kernels import neuron_core as nc
    n_pt = int(rng.integers(1, 9))
    if ordered:
        keys = np.sort(rng.choice(1 << 12, n_pt, replace=False)).astype(np.int64) << 16
        masks = np.full(n_pt, 0xFFFF0000, np.int64) | (rng.integers(0, 2, n_pt) << 15)
        masks[keys & 0x8000 != 0] = 0xFFFF8000
    else:
        keys = np.sort(rng.integers(0, 8, n_pt)).astype(np.int64) << 16
        masks = rng.choice([0xFFFF0000, 0xFFF00000, 0xFFFF00F0], n_pt).astype(np.int64)
        keys &= masks
    counts = rng.integers(1, 3, n_pt)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n_al = int(counts.sum())
    n_nn = 8
    rows_per = n_nn * 2
    pt = np.array([keys, masks, starts, counts, np.full(n_pt, 4), np.full(n_pt, 1),
                   np.full(n_pt, 11), np.full(n_pt, n_nn)], np.int64)
    al = np.array([rng.integers(0, 4, n_al) != 0, np.arange(n_al) * rows_per,
                   rng.integers(rows_per // 2, rows_per + 1, n_al)], np.int64)
    lengths = rng.integers(0, 6, n_al * rows_per)
    row_off = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    # weight (31:16), delay (7:4 of the index word: tib = 4 + 1), type (4), neuron (3:0)
    row_words = (rng.integers(1, 0x3000, row_off[-1]) << 16 | rng.integers(0, 16, row_off[-1])
                 << 5 | rng.integers(0, 32, row_off[-1])).astype(np.uint32)
    cf = np.zeros(nc.N_CF, np.int64)
    cf[nc.CF_TIB], cf[nc.CF_DELAY_MASK], cf[nc.CF_DMS] = 5, 15, 15 << 5
    cf[nc.CF_RB_MASK], cf[nc.CF_CAPACITY] = 511, 63
    return pt, al, row_off, row_words, cf


@pytest.mark.parametrize("ordered", [True, False])
def test_last_entry_first_changes_nothing(ordered):
    """Spike processing tries the last spike's table entry first only when the table
    is ordered; ring buffer and every counter are those of the binary search alone."""
    from spinn_emu.core.kernels import neuron_core as nc
    rng = np.random.default_rng(7 if ordered else 8)
    processed = 0
    for _ in range(40):
        pt, al, row_off, row_words, cf = _random_table(rng, ordered)
        assert nc.pop_table_ordered(pt[0], pt[1]) == ordered or not ordered
        src = rng.integers(0, pt.shape[1], 80)
        keys = (pt[0, src] | rng.integers(0, 0x90, 80) | rng.integers(0, 2, 80) << 11
                | (rng.integers(0, 8, 80) == 0) << 27).astype(np.uint32)
        keys = np.sort(keys) if rng.integers(2) else keys          # runs of one source
        flags = (rng.integers(0, 5, 80) == 0).astype(np.uint8)
        payloads = rng.integers(0, 4, 80).astype(np.uint32)
        out = []
        for flag in (0, nc.pop_table_ordered(pt[0], pt[1])):
            c = cf.copy()
            c[nc.CF_PT_ORDERED] = flag
            ring, k = np.zeros(512, np.uint16), np.zeros(nc.N_K, np.int64)
            for t in range(3):
                nc._receive(np.int64(t), *as_rows(keys, payloads, flags), pt, al, row_off,
                            row_words, ring, c, k, np.zeros((4, 63), np.int64))
            out.append((ring.copy(), k.copy()))
        assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
        processed += out[0][1][nc.K_PROCESSED]
    assert processed > 1000


def test_nested_entries_keep_the_binary_search_answer():
    """A broad entry holding a narrower one (not ordered): after a spike of the broad
    entry, a spike of the narrow one still goes to the narrow one's rows."""
    from spinn_emu.core.kernels import neuron_core as nc
    pt = np.array([[0x00000, 0x10000, 0x30000], [0xFFF00000, 0xFFFF0000, 0xFFFF0000],
                   [0, 1, 2], [1, 1, 1], [0, 0, 0], [0, 0, 0], [0, 0, 0], [16, 16, 16]],
                  np.int64)
    assert not nc.pop_table_ordered(pt[0], pt[1])
    al = np.array([[1, 1, 1], [0, 16, 32], [16, 16, 16]], np.int64)
    row_off = np.arange(49, dtype=np.int64)              # one synapse a row
    row_words = np.array([(1 + r) << 16 | (1 << 5) for r in range(48)], np.uint32)
    cf = np.zeros(nc.N_CF, np.int64)
    cf[nc.CF_TIB], cf[nc.CF_DELAY_MASK], cf[nc.CF_DMS] = 5, 15, 15 << 5
    cf[nc.CF_RB_MASK], cf[nc.CF_CAPACITY] = 511, 63
    cf[nc.CF_PT_ORDERED] = nc.pop_table_ordered(pt[0], pt[1])
    ring, k = np.zeros(512, np.uint16), np.zeros(nc.N_K, np.int64)
    keys = np.array([0x00003, 0x10002], np.uint32)         # entry 0 row 3, entry 1 row 2
    nc._receive(np.int64(0), *as_rows(keys), pt, al, row_off, row_words, ring, cf, k,
                np.zeros((4, 63), np.int64))
    assert ring[32] == 4 + 19                              # rows 3 and 16 + 2 (slot 1)
