"""SDRAM region codecs: golden words derived from the C structs (FEC data_specification.h,
sPyNNaker neuron.c / synapses.c / population_table.h / neuron_recording.h,
spike_source_poisson.c), round trips, and the parsers' refusals."""
import hashlib
import struct

import numpy as np
import pytest

from spinn_emu.core.kernels import izk as Z
from spinn_emu.core.kernels import lif as LIF
from spinn_emu.core.kernels import poisson as P
from spinn_emu.protocol import regions as L
from host_tools.mapping import rules
from spinn_emu.protocol.errors import ProtocolError


def words(*w):
    return struct.pack(f"<{len(w)}I", *w)


def u32s(raw):
    return list(np.frombuffer(raw, "<u4"))


# --- region ids (sPyNNaker 7.4.1 population_machine_vertex.REGIONS) -------------------

def test_population_region_ids_are_spynnaker_741():
    assert [(r.name, r.value) for r in L.PopulationRegion] == [
        ("SYSTEM", 0), ("CORE_PARAMS", 1), ("NEURON_PARAMS", 2), ("CURRENT_SOURCE_PARAMS", 3),
        ("SYNAPSE_PARAMS", 4), ("POPULATION_TABLE", 5), ("SYNAPTIC_MATRIX", 6),
        ("SYNAPSE_DYNAMICS", 7), ("STRUCTURAL_DYNAMICS", 8), ("NEURON_RECORDING", 9),
        ("PROVENANCE_DATA", 10), ("PROFILING", 11), ("CONNECTOR_BUILDER", 12),
        ("NEURON_BUILDER", 13), ("BIT_FIELD_FILTER", 14), ("RECORDING", 15),
        ("INITIAL_VALUES", 16)]
    assert [r.value for r in L.PoissonRegion] == list(range(8))
    assert L.PoissonRegion.SPIKE_HISTORY == 3 and L.PoissonRegion.EXPANDER == 7


# --- pointer table --------------------------------------------------------------------

def test_region_table_golden():
    data = words(1, 2)
    t = L.build_region_table({0: L.region_desc(0x61000190, data)})
    assert len(t) == L.REGION_TABLE_SIZE == 8 + 32 * 12
    assert t[:20] == bytes.fromhex(
        "d60a13ad"      # magic 0xAD130AD6
        "00000100"      # version 0x00010000
        "90010061"      # region 0 pointer 0x61000190
        "03000000"      # checksum 1 + 2
        "02000000")     # n_words 2
    assert t[20:] == bytes(L.REGION_TABLE_SIZE - 20)
    descs = L.parse_region_table(t)
    assert descs[0] == L.RegionDesc(0x61000190, 3, 2) and descs[0].used and descs[0].size == 8
    assert not descs[1].used


def test_checksum_wraps_at_32_bits():
    assert L.region_checksum(words(0xFFFFFFFF, 2)) == 1
    assert L.region_checksum(b"") == 0
    with pytest.raises(ProtocolError, match="whole number of words"):
        L.region_checksum(b"\x01\x02\x03")


def test_region_table_refuses_bad_magic_version_and_checksum():
    t = bytearray(L.build_region_table({}))
    t[0] ^= 1
    with pytest.raises(ProtocolError, match="magic"):
        L.parse_region_table(bytes(t))
    t = bytearray(L.build_region_table({}))
    t[4:8] = words(0x00020000)
    with pytest.raises(ProtocolError, match="version"):
        L.parse_region_table(bytes(t))
    with pytest.raises(ProtocolError, match="392 needed"):
        L.parse_region_table(b"\0" * 10)
    d = L.region_desc(0x61000000, words(5, 6))
    L.verify_region(3, d, words(5, 6))
    with pytest.raises(ProtocolError, match="region 3 .*checksum 0x0000000b does not match"):
        L.verify_region(3, d, words(5, 7))
    L.verify_region(3, L.RegionDesc(0x61000000, 123, 0), words(9))   # n_words 0: unchecked


def test_layout_regions_aligns_and_reserves():
    lay = L.layout_regions(0x61000000, {0: words(1, 2, 3), 10: 136, 2: words(7)})
    assert lay.table_address == 0x61000000
    assert all(a % 16 == 0 for a in lay.addresses.values())
    assert lay.addresses[0] >= 0x61000000 + L.REGION_TABLE_SIZE
    assert lay.addresses[0] < lay.addresses[2] < lay.addresses[10]
    t = L.parse_region_table(lay.writes[0][1])
    assert lay.writes[0][0] == 0x61000000
    assert t[0] == L.RegionDesc(lay.addresses[0], 6, 3)
    assert t[10] == L.RegionDesc(lay.addresses[10], 0, 0)        # reserved, not written
    assert lay.total_size >= lay.addresses[10] + 136 - 0x61000000
    assert dict(lay.writes[1:]) == {lay.addresses[0]: words(1, 2, 3), lay.addresses[2]: words(7)}


# --- system region ---------------------------------------------------------------------

def test_system_region_golden_and_round_trip():
    raw = L.build_system_region("lif", timer_period_us=2000, time_scale_factor=2,
                                run_ticks=500, pacing=L.PACING_FAST)
    magic = int(hashlib.md5(b"lif").hexdigest()[:8], 16)
    assert raw == words(magic, 2000, 3, 2, 500, 1)   # control port 3 = RUNNING_COMMAND_SDP_PORT
    s = L.parse_system_region(raw, "lif")
    assert s.control_sdp_port == L.RUNNING_COMMAND_SDP_PORT == 3
    assert (s.timer_period_us, s.time_scale_factor, s.run_ticks, s.pacing, s.dt_us) == (
        2000, 2, 500, 1, 1000.0)
    with pytest.raises(ProtocolError, match="not 'izk'"):
        L.parse_system_region(raw, "izk")
    with pytest.raises(ProtocolError, match="24 needed"):
        L.parse_system_region(raw[:12])
    with pytest.raises(ProtocolError, match="pacing 7"):
        L.parse_system_region(words(magic, 1000, 1, 1, 0, 7))
    assert s.flags == 0


def test_system_region_flags_word():
    """The optional 7th word: FLAG_RECORDING_PER_RUN (host_tools.pynn's runs)."""
    from spinn_emu.protocol.regions.system import FLAG_RECORDING_PER_RUN
    magic = int(hashlib.md5(b"lif").hexdigest()[:8], 16)
    raw = L.build_system_region("lif", flags=FLAG_RECORDING_PER_RUN)
    assert raw == words(magic, 1000, 3, 1, 0, 0, 1)
    assert L.parse_system_region(raw, "lif").flags == FLAG_RECORDING_PER_RUN
    with pytest.raises(ProtocolError, match="flags 0x6"):
        L.parse_system_region(words(magic, 1000, 3, 1, 0, 0, 6))
    with pytest.raises(ProtocolError, match="only 0x1"):
        L.build_system_region("lif", flags=2)


# --- core params / synapse params -------------------------------------------------------

def test_core_params_golden():
    keys = rules.neuron_keys(0x00010000, 2, 4)
    assert keys == [0x00010000, 0x00010010]
    raw = L.build_core_params(2, (5, 6), keys)
    assert raw == words(1, 2, 256, 4, 2, 5, 6, 0x00010000, 0x00010010)
    cp = L.parse_core_params(raw)
    assert (cp.has_key, cp.n_neurons, cp.n_neurons_peak, cp.n_colour_bits,
            cp.ring_buffer_shifts, list(cp.keys)) == (True, 2, 256, 4, (5, 6), keys)
    assert L.build_core_params(1, (0, 0), None, max_atoms_per_core=1) == words(
        0, 1, 2, 4, 2, 0, 0, 0)                 # get_n_bits(1) = 1: peak 2


@pytest.mark.parametrize("mutate, why", [
    (lambda w: w.__setitem__(1, 257), "257 neurons, at most 256"),
    (lambda w: w.__setitem__(1, 0), "0 neurons"),
    (lambda w: w.__setitem__(2, 3), "not a power of two"),
    (lambda w: w.__setitem__(4, 3), "3 synapse types"),
    (lambda w: w.__setitem__(0, 2), "has_key 2"),
    (lambda w: w.__setitem__(7, 0x00010003), "colour bits set"),
    (lambda w: w.__setitem__(5, 40), "shift 40"),
    (lambda w: w.pop(), "at least 9"),
])
def test_core_params_refusals(mutate, why):
    w = u32s(L.build_core_params(2, (5, 5), rules.neuron_keys(0x00010000, 2)))
    mutate(w)
    with pytest.raises(ProtocolError, match=why):
        L.parse_core_params(words(*w))


def test_synapse_params_golden():
    raw = L.build_synapse_params((5, 5), max_delay_slots=16)
    assert raw == words(256, 2, 8, 1, 4, 0, 256, 5, 5)
    sp = L.parse_synapse_params(raw)
    assert (sp.ring_buffer_bits, sp.n_delay_slots, sp.drop_late_packets) == (13, 16, False)
    assert L.build_synapse_params((1, 2), max_delay_slots=32, max_atoms_per_core=100,
                                  drop_late_packets=True) == words(100, 2, 7, 1, 5, 1, 256, 1, 2)
    with pytest.raises(ProtocolError, match="MAX_RING_BUFFER_BITS"):
        L.parse_synapse_params(L.build_synapse_params((5, 5), max_delay_slots=64))
    with pytest.raises(ProtocolError, match="log_n_neurons 7"):
        L.parse_synapse_params(words(256, 2, 7, 1, 4, 0, 256, 5, 5))
    with pytest.raises(ProtocolError, match="buffer size 0"):
        L.parse_synapse_params(words(256, 2, 8, 1, 4, 0, 0, 5, 5))


def test_ring_buffer_shift_rule():
    # chip-and-kernels §3.5 example: 100 x 1 nA -> shift 7, weight 1 nA -> 256
    assert rules.ring_buffer_shift(100) == 7
    assert rules.weight_to_int(1.0, 7) == 256
    assert [rules.ring_buffer_shift(w) for w in (0, 1, 3, 4)] == [0, 1, 2, 3]
    assert L.get_n_bits(0) == 0 and L.get_n_bits(1) == 1 and L.get_n_bits(16) == 4
    assert L.get_n_bits(17) == 5 and L.get_n_bits(256) == 8


# --- neuron params: same words as the kernels' host encoders ----------------------------

def test_lif_and_izk_param_words_match_kernel_encoders():
    rng = np.random.default_rng(3)
    lifs = [{**L.LIF_DEFAULTS, "i_offset": float(rng.uniform(0, 2)),
             "tau_m": float(rng.uniform(5, 30)), "v": float(rng.uniform(-70, -55)),
             "tau_refrac": 2.0, "isyn_exc": 0.25} for _ in range(5)]
    for steps, dt in ((1, 1.0), (2, 0.1)):
        assert L.lif_param_words(lifs, steps, dt) == LIF.lif_host_words(lifs, steps, dt)
    izks = [{**L.IZK_DEFAULTS, "a": 0.1, "d": 8.0, "i_offset": float(x)} for x in (0, 5, 10)]
    assert L.izk_param_words(izks) == Z.izk_host_words(izks)
    assert len(L.build_lif_params(lifs)) == 4 * L.neuron_params_n_words(5) == 4 * LIF.lif_n_words(5)
    assert L.lif_param_words([{}]) == LIF.lif_host_words([L.LIF_DEFAULTS])   # defaults fill in
    with pytest.raises(ProtocolError, match="words, 31 expected"):
        L.parse_neuron_params(L.build_lif_params(lifs[:1]), 2)
    with pytest.raises(ProtocolError, match="n_steps_per_timestep is 0"):
        L.parse_neuron_params(words(0, *L.lif_param_words(lifs[:1])[1:]), 1)
    with pytest.raises(ProtocolError, match="S1615 range"):
        L.build_lif_params([{"v": 70000.0}])


# --- master population table and synaptic matrix ----------------------------------------

def test_master_pop_entry_and_address_list_golden():
    e = L.PopTableEntry(key=0x00010000, mask=0xFFFF0000, start=3, count=2, n_colour_bits=4,
                        core_mask=0xF, mask_shift=8, n_neurons=256, n_words=8)
    al = [L.AddressListEntry(0x120, 5), L.AddressListEntry(None, 5)] * 3
    pad = [L.PopTableEntry(0x00000000, 0xFFFF0000, 0, 1, 0, 0, 0, 1, 1)]
    raw = L.build_pop_table(pad + [e], al)
    w = u32s(raw)
    assert w[:2] == [2, 6]
    assert w[7:12] == [
        0x00010000,     # key
        0xFFFF0000,     # mask
        0x00028003,     # count 2 (31:16) | n_colour_bits 4 (15:13) | start 3 (12:0)
        0x0008000F,     # mask_shift 8 (31:16) | core_mask 0xF (15:0)
        0x00080100]     # n_words 8 (31:16) | n_neurons 256 (15:0)
    assert w[12] == 0x00001204          # address 0x120 / 16 = 0x12 (31:8) | row_length-1 (7:0)
    assert w[13] == 0xFFFFFF04          # the invalid placeholder
    t = L.parse_pop_table(raw)
    assert t.entries() == pad + [e]
    assert t.address_list() == al
    # the construct definition decodes the same words
    c = L.MasterPopEntryStruct.parse(raw[8 + 20:8 + 40])
    assert (c.key, c.w2.start, c.w2.n_colour_bits, c.w2.count, c.w3.core_mask, c.w3.mask_shift,
            c.w4.n_neurons, c.w4.n_words) == (0x10000, 3, 4, 2, 0xF, 8, 256, 8)


def test_pop_table_refusals():
    e1 = L.PopTableEntry(0x00020000, 0xFFFF0000, 0, 1, n_neurons=4, n_words=1)
    e0 = L.PopTableEntry(0x00010000, 0xFFFF0000, 0, 1, n_neurons=4, n_words=1)
    al = [L.AddressListEntry(0, 1)]
    with pytest.raises(ProtocolError, match="sorted by key"):
        L.build_pop_table([e1, e0], al)
    w = u32s(L.build_pop_table([e0, e1], al))
    w[2:7], w[7:12] = w[7:12], w[2:7]                 # swap the entries behind the builder
    with pytest.raises(ProtocolError, match="out of key order"):
        L.parse_pop_table(words(*w))
    with pytest.raises(ProtocolError, match="outside its mask"):
        L.parse_pop_table(L.build_pop_table([L.PopTableEntry(0x00010001, 0xFFFF0000, 0, 1,
                                                             n_neurons=1)], al))
    with pytest.raises(ProtocolError, match="beyond the 1-item list"):
        L.parse_pop_table(L.build_pop_table([L.PopTableEntry(0x10000, 0xFFFF0000, 0, 2,
                                                             n_neurons=1)], al))
    with pytest.raises(ProtocolError, match="need 8"):
        L.parse_pop_table(L.build_pop_table([e0], al) + words(0))
    with pytest.raises(ProtocolError, match="multiple of 16"):
        L.build_pop_table([e0], [L.AddressListEntry(8, 1)])


def test_fixed_synapse_word_golden():
    # weight 256 (31:16) | delay 1 (12:9) | type 1 (8) | index 7 (7:0), 256 neurons, 16 slots
    assert L.fixed_synapse_word(256, 1, 1, 7) == 0x01000307
    # delay = D (16) sets bit 13, just above the 4-bit delay field (acts as delay 0 = D)
    assert L.fixed_synapse_word(1, 16, 0, 0) == 0x00012000
    for bad in (dict(weight=1 << 16), dict(delay=0), dict(delay=17), dict(index=256)):
        args = dict(weight=1, delay=1, synapse_type=0, index=0) | bad
        with pytest.raises(ProtocolError):
            L.fixed_synapse_word(**args)


def test_build_synaptic_data_layout():
    s = rules.Synapse
    a = rules.SynapticSource(0x00020000, 0xFFFF0000, rows=[[s(1, 10, 2, 0), s(0, 11, 1, 1)], []])
    b = rules.SynapticSource(0x00010000, 0xFFFF0000, rows=[[s(2, 5)]] * 3)
    b2 = rules.SynapticSource(0x00010000, 0xFFFF0000, rows=[[], [], [s(3, 7)]])   # same source
    pt_raw, mat_raw = rules.build_synaptic_data([a, b, b2])
    t = L.parse_pop_table(pt_raw)
    assert list(t.key) == [0x00010000, 0x00020000]
    assert list(t.count) == [2, 1] and list(t.start) == [0, 2]
    assert list(t.n_neurons) == [3, 2] and list(t.n_words) == [1, 1]
    assert list(t.addr_row_length) == [1, 1, 2]
    assert all(o % 16 == 0 for o in t.addr_offset)
    m = u32s(mat_raw)
    o = int(t.addr_offset[2]) // 4                   # source a: 2 rows of 2 + 3 words
    assert m[o:o + 10] == [0, 2, 0, (10 << 16) | (2 << 9) | 1, (11 << 16) | (1 << 9) | 256 | 0,
                           0, 0, 0, 0, 0]
    o = int(t.addr_offset[1]) // 4                   # b2, row 2
    assert m[o + 8:o + 12] == [0, 1, 0, (7 << 16) | (1 << 9) | 3]
    with pytest.raises(ProtocolError, match="exceeds POP_TABLE_MAX_ROW_LENGTH"):
        rules.build_synaptic_data([rules.SynapticSource(0, 0, rows=[[s(0, 1)] * 257])])


# --- recording ----------------------------------------------------------------------------

def test_neuron_recording_golden():
    raw = L.build_neuron_recording(3, {"v": 1, "spikes": 2}, {"spikes": [0, 2]})
    assert u32s(raw) == [
        3, 1,                               # n_vars, n_bitfield_vars
        1, 3, 4, 0x00010000, 0x00030002,    # v: rate 1, 3 recorded, 4 bytes, idx 0,1,2,(3)
        0, 0, 4, 0, 0,                      # gsyn_exc off
        0, 0, 4, 0, 0,                      # gsyn_inh off
        2, 2, 0x00020000, 0x00020001]       # spikes: rate 2, 2 recorded, idx 0,2,1,(2)
    mv, bv = L.parse_neuron_recording(raw, 3)
    assert [v.rate for v in mv] == [1, 0, 0] and list(mv[0].indices) == [0, 1, 2]
    assert (bv[0].rate, bv[0].n_recording, list(bv[0].indices)) == (2, 2, [0, 2, 1])
    izk = L.build_neuron_recording(2, {"u": 1}, model="izk")
    assert u32s(izk)[0] == 4
    assert len(L.parse_neuron_recording(izk, 2, max_vars=4)[0]) == 4
    with pytest.raises(ProtocolError, match="4 variables"):
        L.parse_neuron_recording(izk, 2, max_vars=3)
    with pytest.raises(ProtocolError, match="cannot record"):
        L.build_neuron_recording(2, {"u": 1})
    with pytest.raises(ProtocolError, match="words, 21 expected"):
        L.parse_neuron_recording(raw + words(0), 3)
    bad = u32s(raw)
    bad[4] = 2
    with pytest.raises(ProtocolError, match="element size 2"):
        L.parse_neuron_recording(words(*bad), 3)


def test_recording_header_and_decoders():
    assert L.build_recording_header([100, 0, 8]) == words(3, 100, 0, 0, 0, 0, 0, 8, 0, 0)
    ch = L.parse_recording_header(words(2, 100, 0x80000010, 0x60300000, 0, 0, 0))
    assert ch[0] == L.RecordingChannel(100, 16, True, 0x60300000)
    assert ch[1] == L.RecordingChannel(0)
    assert L.recording_channel_words(ch[0]) == (100, 0x80000010, 0x60300000)
    # spikes of 33 recorded neurons: 2 bitfield words per record
    spk = words(5, 0b101, 0, 9, 0, 1)
    assert [(t, list(i)) for t, i in L.parse_spike_records(spk, 33)] == [(5, [0, 2]), (9, [32])]
    t, v = L.parse_matrix_records(words(0, 10, 0xFFFFFFFF, 1, 11, 12), 2)
    assert list(t) == [0, 1] and v.tolist() == [[10, -1], [11, 12]]
    recs = L.parse_poisson_spike_records(words(3, 2, 0b11, 0b01, 4, 1, 0b10), 2)
    assert [(t, list(c)) for t, c in recs] == [(3, [2, 1]), (4, [0, 1])]
    with pytest.raises(ProtocolError, match="truncated"):
        L.parse_poisson_spike_records(words(3, 2, 1), 2)


def test_provenance_fields():
    assert len(L.FEC_PROVENANCE_FIELDS) == 6
    assert len(L.SPYNNAKER_NEURON_PROVENANCE_FIELDS) == 4 + 10 + 6 + 2
    assert L.NEURON_PROVENANCE_FIELDS[4] == "timer_tic_has_overrun"
    assert L.NEURON_PROVENANCE_FIELDS[6:8] == ("current_timer_tick", "n_tdma_misses")
    raw = L.build_provenance({"n_saturations": 7, "ticks_run": 3}, L.NEURON_PROVENANCE_FIELDS)
    assert len(raw) == L.NEURON_PROVENANCE_SIZE
    p = L.parse_provenance(raw)
    assert p["n_saturations"] == 7 and p["ticks_run"] == 3 and p["n_late_spikes"] == 0


# --- Poisson ------------------------------------------------------------------------------

def test_poisson_params_match_the_golden_host_words():
    # golden/poisson/rate_0p5hz.json host_global_words (numpy seed 101, 4 sources)
    seed = L.mars_kiss_seed(101)
    assert seed == [2217915231, 2373142027, 2450998609, 597902827]
    raw = L.build_poisson_params(4, seed, keys=[(i + 1) << 8 for i in range(4)],
                                 max_spikes_per_tick=rules.poisson_max_spikes_per_tick(0.5))
    assert u32s(raw) == [1, 0, 4294967, 65536, 328, 327680, 0, 4, 1, 4, *seed,
                         0x100, 0x200, 0x300, 0x400]
    g = L.parse_poisson_params(raw)
    assert g.words() == u32s(raw)[:14] and list(g.keys) == [0x100, 0x200, 0x300, 0x400]
    sp = L.build_poisson_params(1, seed, cutoff_encoding="spynnaker741")
    assert u32s(sp)[4:6] == [655, 655360]            # what the 7.4.1 host writes (U1616)


def test_mars_kiss_seed_and_max_spikes_match_the_kernel_and_goldens():
    for s in (0, 1, 12, 101, 2 ** 31):
        assert L.mars_kiss_seed(s) == P.create_mars_kiss_seed(s)
    # host_global_words[8] of the golden Poisson cases
    for rate, m in ((0.5, 1), (30, 2), (300, 4), (5000, 14), (20000, 36)):
        assert rules.poisson_max_spikes_per_tick(rate) == m


def test_poisson_rates_and_expander():
    forever = L.DURATION_FOREVER_U3232
    assert forever == 18446744069414584320
    assert L.poisson_rate_entry(0.5) == (2147483648, 0, forever)
    src = [[(10.0, 0.0, None)], [(10.0, 0.0, None)], [(5.0, 0.0, 100.0), (50.0, 100.0, None)]]
    rates = L.build_poisson_rates(src)
    w = u32s(rates)
    assert w[:8] == [1, 0, 0, 10, 0, 0, 0, 0xFFFFFFFF]   # n, index, rate lo/hi, start, duration
    parsed = L.parse_poisson_rates(rates, 3)
    assert parsed[2] == [L.poisson_rate_entry(5.0, 0.0, 100.0), L.poisson_rate_entry(50.0, 100.0)]
    exp = L.build_poisson_expander(src)
    assert u32s(exp)[:3] == [1, 2, 2]                  # changed, 2 items, first covers 2 sources
    assert L.parse_poisson_expander(exp, 3) == (True, parsed)
    with pytest.raises(ProtocolError, match="describe 3 sources, the parameters say 4"):
        L.parse_poisson_expander(exp, 4)
    with pytest.raises(ProtocolError, match="run past"):
        L.parse_poisson_rates(rates[:-4], 3)
    with pytest.raises(ProtocolError, match="0 rates"):
        L.parse_poisson_rates(words(0, 0), 1)
    assert L.parse_poisson_sdram_edge(L.build_poisson_sdram_edge()) == (0, 0, 0)


def test_poisson_params_refusals():
    seed = L.mars_kiss_seed(1)
    w = u32s(L.build_poisson_params(2, seed, keys=[0x100, 0x200]))
    for i, v, why in ((11, 0, "seed y is 0"), (0, 3, "has_key 3"), (2, 0, "seconds_per_tick"),
                      (4, 0x7FFFFFFF, "slow cutoff above fast"), (14, 0x101, "colour bits set"),
                      (7, 5, "at least 19")):
        bad = list(w)
        bad[i] = v
        with pytest.raises(ProtocolError, match=why):
            L.parse_poisson_params(words(*bad))
