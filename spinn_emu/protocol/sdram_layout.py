"""SDRAM regions of the computing kernels: the data-spec pointer table and every region layout.

Shared by the emulator (chip side: ``parse_*``) and the host tools (``build_*``). Pure
codecs: bytes in, numbers out and back; no memory access, no numba. Every parser raises
:class:`~spinn_emu.protocol.errors.ProtocolError` naming the problem. The byte-offset
tables of every region are in ``docs/regions.md``.

Where sPyNNaker 1!7.4.1 / SpiNNFrontEndCommon 1!7.4.1 have a layout for the same data we
use theirs (cited per section); where we differ it is said so.

* **Pointer table** (FEC ``data_specification.h``, ``data_specification.c``): vcpu
  ``user0`` points at ``{magic 0xAD130AD6, version 0x00010000, 32 x {pointer, checksum,
  n_words}}``; checksum = 32-bit wrapping sum of the region's ``n_words`` words; a region
  with pointer 0 or n_words 0 is not checked. Deviation: FEC zeroes checksum and n_words
  after checking; we leave the table as the host wrote it (the parsers use n_words as the
  region size) and check again at every initialisation.
* **Region ids**: :class:`PopulationRegion` (sPyNNaker 7.4.1
  ``PopulationMachineVertex.REGIONS`` = C ``regions.h``) and :class:`PoissonRegion`
  (``SpikeSourcePoissonMachineVertex._PoissonSpikeSourceRegions``).
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Iterable, Mapping, Sequence

import numpy as np
from construct import Array, BitsInteger, BitStruct, ByteSwapped, Const, Int32ul, Struct

from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.protocol.fixed_encoding import s1615, u032, u1616, u3232

# ---------------------------------------------------------------------------
# Region ids
# ---------------------------------------------------------------------------


class PopulationRegion(IntEnum):
    """Regions of a combined neuron+synapse core (sPyNNaker 7.4.1
    ``population_machine_vertex.py`` ``REGIONS``; C ``neuron/regions.h``)."""
    SYSTEM = 0
    CORE_PARAMS = 1
    NEURON_PARAMS = 2
    CURRENT_SOURCE_PARAMS = 3
    SYNAPSE_PARAMS = 4
    POPULATION_TABLE = 5
    SYNAPTIC_MATRIX = 6
    SYNAPSE_DYNAMICS = 7
    STRUCTURAL_DYNAMICS = 8
    NEURON_RECORDING = 9
    PROVENANCE_DATA = 10
    PROFILING = 11
    CONNECTOR_BUILDER = 12
    NEURON_BUILDER = 13
    BIT_FIELD_FILTER = 14
    RECORDING = 15
    INITIAL_VALUES = 16


class PoissonRegion(IntEnum):
    """Regions of a SpikeSourcePoisson core (sPyNNaker 7.4.1
    ``spike_source_poisson_machine_vertex.py`` ``_PoissonSpikeSourceRegions``)."""
    SYSTEM = 0
    POISSON_PARAMS = 1
    RATES = 2
    SPIKE_HISTORY = 3
    PROVENANCE = 4
    PROFILER = 5
    SDRAM_EDGE_PARAMS = 6
    EXPANDER = 7


class SpikeArrayRegion(IntEnum):
    """Regions of our SpikeSourceArray core ("array"; our own layout, docs/regions.md:
    sPyNNaker sends SpikeSourceArray spikes through its reverse IP tag source binary)."""
    SYSTEM = 0
    SPIKE_ARRAY_PARAMS = 1
    PROVENANCE = 2


def _words(raw, what: str) -> np.ndarray:
    raw = bytes(raw)
    if len(raw) % 4:
        raise ProtocolError(f"{what}: {len(raw)} bytes is not a whole number of words")
    return np.frombuffer(raw, dtype="<u4").astype(np.uint32)


def _need(words: np.ndarray, n: int, what: str) -> None:
    if words.size < n:
        raise ProtocolError(f"{what}: {words.size} words, at least {n} needed")


def _pack(words) -> bytes:
    return np.asarray([int(w) & 0xFFFFFFFF for w in words], dtype="<u4").tobytes()


def get_n_bits(n_values: int) -> int:
    """sPyNNaker ``utility_calls.get_n_bits``: bits to express ``n_values`` values
    (0 -> 0, 1 -> 1, else ceil(log2(n)))."""
    if n_values <= 0:
        return 0
    if n_values == 1:
        return 1
    return int(math.ceil(math.log2(n_values)))


def bit_field_words(n_bits: int) -> int:
    """spinn_common ``get_bit_field_size``: words holding ``n_bits`` bits."""
    return (n_bits + 31) // 32


# ---------------------------------------------------------------------------
# The data-spec pointer table (FEC data_specification.h)
# ---------------------------------------------------------------------------

DSG_MAGIC = 0xAD130AD6          #: ``DATA_SPECIFICATION_MAGIC_NUMBER``
DSG_VERSION = 0x00010000        #: ``DATA_SPECIFICATION_VERSION`` (1.0)
N_REGIONS = 32                  #: ``N_REGIONS`` in data_specification.c

RegionDescStruct = Struct(
    "pointer" / Int32ul,        # 0 region address (0 = unused)
    "checksum" / Int32ul,       # 4 wrapping 32-bit sum of the n_words words
    "n_words" / Int32ul,        # 8 valid words (0 = not checked)
)
RegionTableStruct = Struct(
    "magic" / Const(DSG_MAGIC, Int32ul),
    "version" / Const(DSG_VERSION, Int32ul),
    "regions" / Array(N_REGIONS, RegionDescStruct),
)
REGION_TABLE_SIZE = RegionTableStruct.sizeof()   #: 392 bytes


@dataclass(frozen=True)
class RegionDesc:
    """One ``region_desc_t``."""
    pointer: int = 0
    checksum: int = 0
    n_words: int = 0

    @property
    def used(self) -> bool:
        return self.pointer != 0

    @property
    def size(self) -> int:
        return 4 * self.n_words


def region_checksum(data) -> int:
    """``verify_checksum``'s sum: the region's little-endian words added mod 2**32."""
    w = _words(data, "region data")
    return int(w.astype(np.uint64).sum() & 0xFFFFFFFF)


def region_desc(pointer: int, data) -> RegionDesc:
    """The table entry for ``data`` (bytes, a whole number of words) placed at ``pointer``."""
    return RegionDesc(pointer, region_checksum(data), len(data) // 4)


def build_region_table(descs: Mapping[int, RegionDesc]) -> bytes:
    """The 392-byte pointer table; regions not in ``descs`` are all zero."""
    regions = [dict(pointer=0, checksum=0, n_words=0) for _ in range(N_REGIONS)]
    for rid, d in descs.items():
        if not 0 <= int(rid) < N_REGIONS:
            raise ProtocolError(f"region id {rid} outside 0..{N_REGIONS - 1}")
        regions[int(rid)] = dict(pointer=d.pointer & 0xFFFFFFFF, checksum=d.checksum & 0xFFFFFFFF,
                                 n_words=d.n_words & 0xFFFFFFFF)
    return RegionTableStruct.build(dict(regions=regions))


def parse_region_table(raw) -> tuple[RegionDesc, ...]:
    """-> 32 :class:`RegionDesc`; ProtocolError on a wrong magic or version."""
    raw = bytes(raw)
    if len(raw) < REGION_TABLE_SIZE:
        raise ProtocolError(f"region table: {len(raw)} bytes, {REGION_TABLE_SIZE} needed")
    w = _words(raw[:8], "region table")
    if int(w[0]) != DSG_MAGIC:
        raise ProtocolError(f"region table magic 0x{int(w[0]):08x} != 0x{DSG_MAGIC:08x} "
                            "(user0 does not point at a data-spec pointer table)")
    if int(w[1]) != DSG_VERSION:
        raise ProtocolError(f"region table version 0x{int(w[1]):08x} != 0x{DSG_VERSION:08x}")
    t = RegionTableStruct.parse(raw[:REGION_TABLE_SIZE])
    return tuple(RegionDesc(r.pointer, r.checksum, r.n_words) for r in t.regions)


def verify_region(rid: int, desc: RegionDesc, data) -> None:
    """ProtocolError unless ``data`` (the region's n_words words) sums to the checksum."""
    if desc.pointer == 0 or desc.n_words == 0:
        return
    s = region_checksum(data)
    if s != desc.checksum:
        raise ProtocolError(f"region {rid} ({desc.n_words} words at 0x{desc.pointer:08x}): "
                            f"checksum 0x{desc.checksum:08x} does not match computed sum 0x{s:08x}")


@dataclass(frozen=True)
class RegionLayout:
    """Where :func:`layout_regions` put things: write each ``(address, bytes)`` of
    ``writes`` and set vcpu user0 to ``table_address``."""
    table_address: int
    total_size: int
    addresses: dict
    writes: list


def layout_regions(base: int, regions: Mapping[int, object], align: int = 16) -> RegionLayout:
    """Place the pointer table at ``base`` and each region after it, ``align``-aligned.

    ``regions[rid]`` is ``bytes`` (written, checksummed) or an ``int`` (that many bytes
    reserved, not written: n_words 0, e.g. provenance or the Poisson rates region).
    A host allocates ``total_size`` bytes at ``base`` first (FEC uses SDRAM tag 200 + core).
    """
    addr = base + REGION_TABLE_SIZE
    descs, addresses, writes = {}, {}, []
    for rid in sorted(regions):
        addr = (addr + align - 1) // align * align
        val = regions[rid]
        if isinstance(val, (bytes, bytearray, memoryview)):
            data = bytes(val)
            if len(data) % 4:
                raise ProtocolError(f"region {rid}: {len(data)} bytes is not whole words")
            descs[rid] = region_desc(addr, data)
            writes.append((addr, data))
            size = len(data)
        else:
            size = int(val)
            descs[rid] = RegionDesc(addr, 0, 0)
        addresses[rid] = addr
        addr += max(size, 4)
    table = build_region_table(descs)
    writes.insert(0, (base, table))
    return RegionLayout(base, addr - base, addresses, writes)


# ---------------------------------------------------------------------------
# Fixed-point host encoders (spinn_emu.protocol.fixed_encoding, shared with kernels/fixed.py)
# ---------------------------------------------------------------------------

encode_u032 = u032      #: float -> U032 word, half-even on the decimal string, range-checked
encode_u1616 = u1616    #: float -> U1616 word, half-even on the decimal string, range-checked
encode_u3232 = u3232    #: float -> U3232 (64-bit), ``numpy.round(v * 2**32)`` as the 7.4.1 host


def encode_s1615(value) -> int:
    """float -> S1615 word (0..2**32-1), half-even on the decimal string, range-checked."""
    return s1615(value) & 0xFFFFFFFF


# ---------------------------------------------------------------------------
# SYSTEM region (both kernels): FEC's simulation header + our timing contract
# ---------------------------------------------------------------------------

PACING_REAL_TIME = 0
PACING_FAST = 1
#: spinnman ``SDP_PORTS.RUNNING_COMMAND_SDP_PORT`` (3; INPUT_BUFFERING is 1, OUTPUT_BUFFERING
#: 2): FEC's simulation control port, also what the app core listens on
RUNNING_COMMAND_SDP_PORT = 3

SystemStruct = Struct(
    # -- FEC simulation_utilities.get_simulation_header_array (3 words) --
    "application_magic_number" / Int32ul,   # 0 first 32 bits of md5(binary name)
    "timer_period_us" / Int32ul,            # 4 hardware timer period = dt_us * time_scale_factor
    "control_sdp_port" / Int32ul,           # 8 RUNNING_COMMAND_SDP_PORT (3)
    # -- ours (FEC's C struct has an unused 4th word here; the 7.4.1 host writes 3) --
    "time_scale_factor" / Int32ul,          # 12 >= 1; dt_us = timer_period_us / tsf
    "run_ticks" / Int32ul,                  # 16 0 = run until stopped
    "pacing" / Int32ul,                     # 20 0 real time, 1 as fast as possible
)
SYSTEM_REGION_SIZE = SystemStruct.sizeof()   #: 24 bytes


def application_magic(kernel: str) -> int:
    """Our ``application_magic_number``: first 32 bits of md5(kernel name), the rule FEC
    applies to the binary name (``pacman.utilities.utility_calls.md5``)."""
    return int(hashlib.md5(kernel.encode()).hexdigest()[:8], 16)


@dataclass(frozen=True)
class SystemConfig:
    application_magic_number: int
    timer_period_us: int
    control_sdp_port: int
    time_scale_factor: int
    run_ticks: int
    pacing: int

    @property
    def dt_us(self) -> float:
        return self.timer_period_us / self.time_scale_factor


def build_system_region(kernel: str, timer_period_us: int = 1000, time_scale_factor: int = 1,
                        run_ticks: int = 0, pacing: int = PACING_REAL_TIME) -> bytes:
    """The SYSTEM region for ``kernel`` ("lif", "izk", "poisson").

    ``timer_period_us`` is FEC's hardware timer period, i.e. the simulation time step in
    µs already multiplied by ``time_scale_factor`` (wall-clock µs per tick in real time).
    """
    if time_scale_factor < 1 or timer_period_us < 1:
        raise ProtocolError("timer_period_us and time_scale_factor must be >= 1")
    if pacing not in (PACING_REAL_TIME, PACING_FAST):
        raise ProtocolError(f"pacing {pacing} is neither 0 (real time) nor 1 (fast)")
    return SystemStruct.build(dict(
        application_magic_number=application_magic(kernel), timer_period_us=timer_period_us,
        control_sdp_port=RUNNING_COMMAND_SDP_PORT, time_scale_factor=time_scale_factor,
        run_ticks=run_ticks, pacing=pacing))


def parse_system_region(raw, kernel: str | None = None) -> SystemConfig:
    raw = bytes(raw)
    if len(raw) < SYSTEM_REGION_SIZE:
        raise ProtocolError(f"system region: {len(raw)} bytes, {SYSTEM_REGION_SIZE} needed "
                            "(FEC's 3-word header + time_scale_factor, run_ticks, pacing)")
    s = SystemStruct.parse(raw[:SYSTEM_REGION_SIZE])
    if kernel is not None and s.application_magic_number != application_magic(kernel):
        raise ProtocolError(f"system region application magic 0x{s.application_magic_number:08x}"
                            f" is not {kernel!r}'s 0x{application_magic(kernel):08x}")
    if s.timer_period_us == 0:
        raise ProtocolError("system region: timer period 0")
    if s.time_scale_factor == 0:
        raise ProtocolError("system region: time_scale_factor 0")
    if s.pacing not in (PACING_REAL_TIME, PACING_FAST):
        raise ProtocolError(f"system region: pacing {s.pacing} is neither 0 nor 1")
    return SystemConfig(s.application_magic_number, s.timer_period_us, s.control_sdp_port,
                        s.time_scale_factor, s.run_ticks, s.pacing)


# ---------------------------------------------------------------------------
# CORE_PARAMS (sPyNNaker population_machine_neurons._write_neuron_core_parameters,
# C neuron.c struct neuron_core_parameters)
# ---------------------------------------------------------------------------

MAX_NEURONS_PER_CORE = 256       #: sPyNNaker 7.x default / POP_TABLE_MAX_ROW_LENGTH
N_EXP_SYNAPSE_TYPES = 2
DEFAULT_N_COLOUR_BITS = 4

CoreParamsHeader = Struct(
    "has_key" / Int32ul,              # 0
    "n_neurons" / Int32ul,            # 4 n_neurons_to_simulate
    "n_neurons_peak" / Int32ul,       # 8 2**get_n_bits(max_atoms_per_core)
    "n_colour_bits" / Int32ul,        # 12
    "n_synapse_types" / Int32ul,      # 16
    # then ring_buffer_shifts[n_synapse_types], keys[n_neurons]
)


@dataclass(frozen=True)
class CoreParams:
    has_key: bool
    n_neurons: int
    n_neurons_peak: int
    n_colour_bits: int
    ring_buffer_shifts: tuple
    keys: np.ndarray

    @property
    def n_synapse_types(self) -> int:
        return len(self.ring_buffer_shifts)


def neuron_keys(base_key: int, n_neurons: int, n_colour_bits: int = DEFAULT_N_COLOUR_BITS) -> list:
    """PACMAN ``get_keys``: ``base_key + (i << n_colour_bits)`` for each neuron."""
    return [(base_key + (i << n_colour_bits)) & 0xFFFFFFFF for i in range(n_neurons)]


def n_neurons_peak(max_atoms_per_core: int) -> int:
    return 1 << get_n_bits(max_atoms_per_core)


def build_core_params(n_neurons: int, ring_buffer_shifts: Sequence[int], keys=None,
                      n_colour_bits: int = DEFAULT_N_COLOUR_BITS,
                      max_atoms_per_core: int = MAX_NEURONS_PER_CORE) -> bytes:
    """CORE_PARAMS region. ``keys=None``: no key (the core sends nothing, has_key 0)."""
    if keys is not None and len(keys) != n_neurons:
        raise ProtocolError(f"core params: {len(keys)} keys for {n_neurons} neurons")
    hdr = CoreParamsHeader.build(dict(
        has_key=int(keys is not None), n_neurons=n_neurons,
        n_neurons_peak=n_neurons_peak(max_atoms_per_core), n_colour_bits=n_colour_bits,
        n_synapse_types=len(ring_buffer_shifts)))
    return hdr + _pack(ring_buffer_shifts) + _pack(keys if keys is not None else [0] * n_neurons)


def parse_core_params(raw, max_neurons: int = MAX_NEURONS_PER_CORE) -> CoreParams:
    w = _words(raw, "core params")
    _need(w, 5, "core params")
    has_key, n, peak, ncb, nst = (int(x) for x in w[:5])
    if has_key not in (0, 1):
        raise ProtocolError(f"core params: has_key {has_key} is neither 0 nor 1")
    if n == 0:
        raise ProtocolError("core params: 0 neurons")
    if n > max_neurons:
        raise ProtocolError(f"core params: {n} neurons, at most {max_neurons} per core")
    if peak & (peak - 1) or peak < n:
        raise ProtocolError(f"core params: n_neurons_peak {peak} is not a power of two >= {n}")
    if ncb > 16:
        raise ProtocolError(f"core params: {ncb} colour bits (at most 16)")
    if nst != N_EXP_SYNAPSE_TYPES:
        raise ProtocolError(f"core params: {nst} synapse types, exponential synapses have 2")
    _need(w, 5 + nst + n, f"core params for {n} neurons and {nst} synapse types")
    shifts = tuple(int(x) for x in w[5:5 + nst])
    for s in shifts:
        if s > 31:
            raise ProtocolError(f"core params: ring-buffer shift {s} > 31")
    keys = w[5 + nst:5 + nst + n].copy()
    if has_key and ncb and np.any(keys & np.uint32((1 << ncb) - 1)):
        i = int(np.nonzero(keys & np.uint32((1 << ncb) - 1))[0][0])
        raise ProtocolError(f"core params: key 0x{int(keys[i]):08x} of neuron {i} has its "
                            f"{ncb} colour bits set")
    return CoreParams(bool(has_key), n, peak, ncb, shifts, keys)


# ---------------------------------------------------------------------------
# NEURON_PARAMS: the host words of docs/kernels.md (lif.py / izk.py layouts)
# ---------------------------------------------------------------------------

#: IF_curr_exp defaults (sPyNNaker builds/if_curr_exp_base.py; chip-and-kernels §3.10)
LIF_DEFAULTS = dict(v=-65.0, v_rest=-65.0, cm=1.0, tau_m=20.0, i_offset=0.0, v_reset=-65.0,
                    tau_refrac=0.1, v_thresh=-50.0, tau_syn_E=5.0, isyn_exc=0.0,
                    tau_syn_I=5.0, isyn_inh=0.0)
#: IZK_curr_exp defaults (builds/izk_curr_exp_base.py)
IZK_DEFAULTS = dict(a=0.02, b=0.2, c=-65.0, d=2.0, v=-70.0, u=-14.0, i_offset=0.0,
                    v_thresh=30.0, tau_syn_E=5.0, isyn_exc=0.0, tau_syn_I=5.0, isyn_inh=0.0)

LIF_NEURON_WORDS = 9
IZK_NEURON_WORDS = 9
SYN_PARAM_WORDS = 5


def neuron_params_n_words(n: int) -> int:
    """Words of the NEURON_PARAMS region for n LIF or IZK neurons (both 9 + 1 + 5 per neuron)."""
    return 1 + n * (LIF_NEURON_WORDS + 1 + SYN_PARAM_WORDS)


def _syn_words(p, dt_ms):
    s = encode_s1615
    return [s(p["tau_syn_E"]), s(p["isyn_exc"]), s(p["tau_syn_I"]), s(p["isyn_inh"]), s(dt_ms)]


def lif_param_words(neurons: Sequence[Mapping], n_steps: int = 1, dt_ms: float = 1.0) -> list:
    """What sPyNNaker 7.x writes for IF_curr_exp neurons (PyNN names; missing keys take
    :data:`LIF_DEFAULTS`)::

        [n_steps] + n * [V, V_rest, c_m, tau_m, I_offset, V_reset, tau_refrac, 0, dt]
                  + n * [v_thresh] + n * [tau_syn_E, isyn_exc, tau_syn_I, isyn_inh, dt]
    """
    s = encode_s1615
    ps = [{**LIF_DEFAULTS, **p} for p in neurons]
    out = [n_steps]
    for p in ps:
        out += [s(p["v"]), s(p["v_rest"]), s(p["cm"]), s(p["tau_m"]), s(p["i_offset"]),
                s(p["v_reset"]), s(p["tau_refrac"]), 0, s(dt_ms)]
    out += [s(p["v_thresh"]) for p in ps]
    for p in ps:
        out += _syn_words(p, dt_ms)
    return out


def izk_param_words(neurons: Sequence[Mapping], n_steps: int = 1, dt_ms: float = 1.0) -> list:
    """IZK_curr_exp host words (missing keys take :data:`IZK_DEFAULTS`)::

        [n_steps] + n * [A, B, C, D, V, U, I_offset, dt, next_h = dt]
                  + n * [v_thresh] + n * [tau_syn_E, isyn_exc, tau_syn_I, isyn_inh, dt]
    """
    s = encode_s1615
    ps = [{**IZK_DEFAULTS, **p} for p in neurons]
    out = [n_steps]
    for p in ps:
        out += [s(p["a"]), s(p["b"]), s(p["c"]), s(p["d"]), s(p["v"]), s(p["u"]),
                s(p["i_offset"]), s(dt_ms), s(dt_ms)]
    out += [s(p["v_thresh"]) for p in ps]
    for p in ps:
        out += _syn_words(p, dt_ms)
    return out


def build_lif_params(neurons: Sequence[Mapping], n_steps: int = 1, dt_ms: float = 1.0) -> bytes:
    return _pack(lif_param_words(neurons, n_steps, dt_ms))


def build_izk_params(neurons: Sequence[Mapping], n_steps: int = 1, dt_ms: float = 1.0) -> bytes:
    return _pack(izk_param_words(neurons, n_steps, dt_ms))


def parse_neuron_params(raw, n_neurons: int) -> np.ndarray:
    """-> the uint32 host words, checked for size and n_steps (the model maths is the kernel's)."""
    w = _words(raw, "neuron params")
    need = neuron_params_n_words(n_neurons)
    if w.size != need:
        raise ProtocolError(f"neuron params: {w.size} words, {need} expected for {n_neurons} "
                            "neurons (1 + 15 per neuron)")
    if w[0] == 0:
        raise ProtocolError("neuron params: n_steps_per_timestep is 0")
    return w


def build_current_source_params() -> bytes:
    """CURRENT_SOURCE_PARAMS with no current sources (``[0]``); nothing else is supported."""
    return _pack([0])


# ---------------------------------------------------------------------------
# SYNAPSE_PARAMS (population_machine_synapses._write_synapse_parameters; synapses.c)
# ---------------------------------------------------------------------------

MAX_RING_BUFFER_BITS = 14       #: sPyNNaker population_vertex (32 KB of DTCM)
DEFAULT_INCOMING_SPIKE_BUFFER = 256

SynapseParamsHeader = Struct(
    "n_neurons" / Int32ul,                   # 0 max atoms per core
    "n_synapse_types" / Int32ul,             # 4
    "log_n_neurons" / Int32ul,               # 8 get_n_bits(n_neurons)
    "log_n_synapse_types" / Int32ul,         # 12 get_n_bits(n_synapse_types)
    "log_max_delay" / Int32ul,               # 16 get_n_bits(max delay slots)
    "drop_late_packets" / Int32ul,           # 20
    "incoming_spike_buffer_size" / Int32ul,  # 24
    # then ring_buffer_shifts[n_synapse_types]
)


@dataclass(frozen=True)
class SynapseParams:
    n_neurons: int
    n_synapse_types: int
    log_n_neurons: int
    log_n_synapse_types: int
    log_max_delay: int
    drop_late_packets: bool
    incoming_spike_buffer_size: int
    ring_buffer_shifts: tuple

    @property
    def ring_buffer_bits(self) -> int:
        return self.log_n_neurons + self.log_n_synapse_types + self.log_max_delay

    @property
    def n_delay_slots(self) -> int:
        return 1 << self.log_max_delay


def build_synapse_params(ring_buffer_shifts: Sequence[int], max_delay_slots: int = 16,
                         max_atoms_per_core: int = MAX_NEURONS_PER_CORE,
                         drop_late_packets: bool = False,
                         incoming_spike_buffer_size: int = DEFAULT_INCOMING_SPIKE_BUFFER) -> bytes:
    """SYNAPSE_PARAMS. ``max_delay_slots`` is the splitter's ``max_support_delay()``
    (ticks); the ring buffer gets ``2**get_n_bits(max_delay_slots)`` slots."""
    nst = len(ring_buffer_shifts)
    hdr = SynapseParamsHeader.build(dict(
        n_neurons=max_atoms_per_core, n_synapse_types=nst,
        log_n_neurons=get_n_bits(max_atoms_per_core), log_n_synapse_types=get_n_bits(nst),
        log_max_delay=get_n_bits(max_delay_slots), drop_late_packets=int(drop_late_packets),
        incoming_spike_buffer_size=incoming_spike_buffer_size))
    return hdr + _pack(ring_buffer_shifts)


def parse_synapse_params(raw) -> SynapseParams:
    w = _words(raw, "synapse params")
    _need(w, 7, "synapse params")
    n, nst, ln, lst, ld, drop, isb = (int(x) for x in w[:7])
    if nst != N_EXP_SYNAPSE_TYPES:
        raise ProtocolError(f"synapse params: {nst} synapse types, exponential synapses have 2")
    _need(w, 7 + nst, "synapse params with its ring-buffer shifts")
    if ln != get_n_bits(n):
        raise ProtocolError(f"synapse params: log_n_neurons {ln} != get_n_bits({n}) = "
                            f"{get_n_bits(n)}")
    if lst != get_n_bits(nst):
        raise ProtocolError(f"synapse params: log_n_synapse_types {lst} != get_n_bits({nst})")
    if ln + lst + ld > MAX_RING_BUFFER_BITS:
        raise ProtocolError(f"synapse params: ring buffer of {ln}+{lst}+{ld} = {ln + lst + ld} "
                            f"bits exceeds MAX_RING_BUFFER_BITS {MAX_RING_BUFFER_BITS}")
    if drop not in (0, 1):
        raise ProtocolError(f"synapse params: drop_late_packets {drop} is neither 0 nor 1")
    if isb == 0:
        raise ProtocolError("synapse params: incoming spike buffer size 0")
    shifts = tuple(int(x) for x in w[7:7 + nst])
    return SynapseParams(n, nst, ln, lst, ld, bool(drop), isb, shifts)


def ring_buffer_shift(max_weight: float) -> int:
    """§3.5 step 5: shift = ceil(log2(max_w)) (0 if max_w <= 0, never negative), +1 if
    2**shift <= max_w. ``max_weight`` is the summed weight bound (nA) of one type."""
    if max_weight <= 0:
        return 0
    shift = max(0, int(math.ceil(math.log2(max_weight))))
    if 2 ** shift <= max_weight:
        shift += 1
    return shift


def weight_to_int(weight: float, shift: int) -> int:
    """``rint(|w| * 2**(15 - shift)) & 0xFFFF`` (synapse_dynamics_static, numpy half-even)."""
    return int(np.rint(abs(weight) * 2.0 ** (15 - shift))) & 0xFFFF


# ---------------------------------------------------------------------------
# POPULATION_TABLE and SYNAPTIC_MATRIX (master_pop_table.py, population_table.h,
# synapse_io.py, synapse_dynamics_static.py, synapse_row.h)
# ---------------------------------------------------------------------------

SYNAPSE_ROW_HEADER_WORDS = 3            #: plastic size, num_fixed, num_plastic_controls
POP_TABLE_MAX_ROW_LENGTH = 256
INVALID_ADDRESS = (1 << 24) - 1         #: address-list placeholder
ADDRESS_SCALE = 16                      #: address-list addresses are in units of 16 bytes
POP_TABLE_ENTRY_WORDS = 5

MasterPopEntryStruct = Struct(
    "key" / Int32ul,                                       # word 0
    "mask" / Int32ul,                                      # word 1
    "w2" / ByteSwapped(BitStruct(
        "count" / BitsInteger(16),                         # 31:16 address-list entries
        "n_colour_bits" / BitsInteger(3),                  # 15:13
        "start" / BitsInteger(13))),                       # 12:0  first address-list index
    "w3" / ByteSwapped(BitStruct(
        "mask_shift" / BitsInteger(16),                    # 31:16
        "core_mask" / BitsInteger(16))),                   # 15:0
    "w4" / ByteSwapped(BitStruct(
        "n_words" / BitsInteger(16),                       # 31:16 ceil(n_neurons / 32)
        "n_neurons" / BitsInteger(16))),                   # 15:0  neurons per source core
)
AddressListEntryStruct = ByteSwapped(BitStruct(
    "address" / BitsInteger(24),                           # 31:8 offset / 16 (0xFFFFFF invalid)
    "row_length" / BitsInteger(8),                         # 7:0  row length - 1
))


@dataclass(frozen=True)
class PopTableEntry:
    key: int
    mask: int
    start: int
    count: int
    n_colour_bits: int = DEFAULT_N_COLOUR_BITS
    core_mask: int = 0
    mask_shift: int = 0
    n_neurons: int = 0
    n_words: int = 0


@dataclass(frozen=True)
class AddressListEntry:
    """``address`` is the byte offset in the synaptic matrix (a multiple of 16) or None
    for the invalid placeholder; ``row_length`` is 1..256 synapse words."""
    address: int | None
    row_length: int = 1


def _entry_dict(e: PopTableEntry) -> dict:
    return dict(key=e.key, mask=e.mask,
                w2=dict(count=e.count, n_colour_bits=e.n_colour_bits, start=e.start),
                w3=dict(mask_shift=e.mask_shift, core_mask=e.core_mask),
                w4=dict(n_words=e.n_words, n_neurons=e.n_neurons))


def _address_word(a: AddressListEntry) -> int:
    if not 1 <= a.row_length <= POP_TABLE_MAX_ROW_LENGTH:
        raise ProtocolError(f"row length {a.row_length} outside 1..{POP_TABLE_MAX_ROW_LENGTH}")
    if a.address is None:
        addr = INVALID_ADDRESS
    else:
        if a.address % ADDRESS_SCALE:
            raise ProtocolError(f"block offset {a.address} is not a multiple of 16 bytes")
        addr = a.address // ADDRESS_SCALE
        if addr >= INVALID_ADDRESS:
            raise ProtocolError(f"block offset {a.address} does not fit 24 bits of 16 bytes")
    return int.from_bytes(AddressListEntryStruct.build(dict(address=addr,
                                                            row_length=a.row_length - 1)),
                          "little")


def build_pop_table(entries: Sequence[PopTableEntry],
                    address_list: Sequence[AddressListEntry]) -> bytes:
    """POPULATION_TABLE: ``[table_length, addr_list_length, entries (5 words each),
    address list (1 word each)]`` (``pop_table_config_t``). Entries must be sorted by key."""
    keys = [e.key for e in entries]
    if keys != sorted(keys):
        raise ProtocolError("population table entries must be sorted by key (binary search)")
    for e in entries:
        if e.start >= 1 << 13 or e.count >= 1 << 16 or e.n_colour_bits >= 8:
            raise ProtocolError(f"population table entry 0x{e.key:08x}: start/count/colour "
                                "bits do not fit their fields")
    out = _pack([len(entries), len(address_list)])
    out += b"".join(MasterPopEntryStruct.build(_entry_dict(e)) for e in entries)
    out += _pack([_address_word(a) for a in address_list])
    return out


@dataclass
class PopTable:
    """Parsed POPULATION_TABLE as arrays (one element per entry / address-list item)."""
    key: np.ndarray
    mask: np.ndarray
    start: np.ndarray
    count: np.ndarray
    n_colour_bits: np.ndarray
    core_mask: np.ndarray
    mask_shift: np.ndarray
    n_neurons: np.ndarray
    n_words: np.ndarray
    addr_valid: np.ndarray        # bool per address-list item
    addr_offset: np.ndarray       # byte offset in the synaptic matrix
    addr_row_length: np.ndarray   # 1..256

    def __len__(self):
        return int(self.key.size)

    def entries(self) -> list:
        return [PopTableEntry(int(self.key[i]), int(self.mask[i]), int(self.start[i]),
                              int(self.count[i]), int(self.n_colour_bits[i]),
                              int(self.core_mask[i]), int(self.mask_shift[i]),
                              int(self.n_neurons[i]), int(self.n_words[i]))
                for i in range(len(self))]

    def address_list(self) -> list:
        return [AddressListEntry(int(self.addr_offset[j]) if self.addr_valid[j] else None,
                                 int(self.addr_row_length[j]))
                for j in range(self.addr_valid.size)]


def parse_pop_table(raw) -> PopTable:
    """Chip side (``population_table_setup``), vectorised; checks lengths, order and fields."""
    w = _words(raw, "population table")
    _need(w, 2, "population table")
    n, a = int(w[0]), int(w[1])
    need = 2 + POP_TABLE_ENTRY_WORDS * n + a
    if w.size != need:
        raise ProtocolError(f"population table: {w.size} words, but {n} entries and {a} "
                            f"address-list items need {need}")
    e = w[2:2 + POP_TABLE_ENTRY_WORDS * n].reshape(n, POP_TABLE_ENTRY_WORDS)
    al = w[2 + POP_TABLE_ENTRY_WORDS * n:]
    t = PopTable(
        key=e[:, 0].copy(), mask=e[:, 1].copy(),
        start=(e[:, 2] & 0x1FFF).astype(np.int64),
        n_colour_bits=((e[:, 2] >> 13) & 0x7).astype(np.int64),
        count=(e[:, 2] >> 16).astype(np.int64),
        core_mask=(e[:, 3] & 0xFFFF).astype(np.uint32),
        mask_shift=(e[:, 3] >> 16).astype(np.int64),
        n_neurons=(e[:, 4] & 0xFFFF).astype(np.int64),
        n_words=(e[:, 4] >> 16).astype(np.int64),
        addr_valid=(al >> 8) != INVALID_ADDRESS,
        addr_offset=((al >> 8).astype(np.int64) * ADDRESS_SCALE),
        addr_row_length=((al & 0xFF) + 1).astype(np.int64))
    if n > 1 and np.any(t.key[1:] < t.key[:-1]):
        i = int(np.nonzero(t.key[1:] < t.key[:-1])[0][0]) + 1
        raise ProtocolError(f"population table entry {i} (key 0x{int(t.key[i]):08x}) is out of "
                            "key order; the binary search needs entries sorted by key")
    bad = (t.key & ~t.mask) != 0
    if np.any(bad):
        i = int(np.nonzero(bad)[0][0])
        raise ProtocolError(f"population table entry {i}: key 0x{int(t.key[i]):08x} has bits "
                            f"outside its mask 0x{int(t.mask[i]):08x} (it can never match)")
    over = t.start + t.count > a
    if np.any(over):
        i = int(np.nonzero(over)[0][0])
        raise ProtocolError(f"population table entry {i}: address items {int(t.start[i])}.."
                            f"{int(t.start[i] + t.count[i]) - 1} beyond the {a}-item list")
    badsh = t.mask_shift > 31
    if np.any(badsh):
        i = int(np.nonzero(badsh)[0][0])
        raise ProtocolError(f"population table entry {i}: mask_shift {int(t.mask_shift[i])} > 31")
    zero_n = (t.n_neurons == 0) & (t.count > 0)
    if np.any(zero_n):
        i = int(np.nonzero(zero_n)[0][0])
        raise ProtocolError(f"population table entry {i}: n_neurons per source core is 0")
    return t


def fixed_synapse_word(weight: int, delay: int, synapse_type: int, index: int,
                       log_n_neurons: int = 8, log_n_synapse_types: int = 1,
                       log_max_delay: int = 4) -> int:
    """weight(31:16) | delay | type | index, as ``get_static_synaptic_data`` packs it.

    ``delay`` is 1..2**log_max_delay ticks; the top value (D) sets the bit just above the
    delay field, which the ring-buffer mask drops, so it acts as 0 (≡ D mod D).
    """
    if not 0 <= weight <= 0xFFFF:
        raise ProtocolError(f"weight {weight} is not a 16-bit integer")
    if not 1 <= delay <= 1 << log_max_delay:
        raise ProtocolError(f"delay {delay} outside 1..{1 << log_max_delay} ticks")
    if not 0 <= index < 1 << log_n_neurons:
        raise ProtocolError(f"target index {index} does not fit {log_n_neurons} bits")
    if not 0 <= synapse_type < 1 << log_n_synapse_types:
        raise ProtocolError(f"synapse type {synapse_type} does not fit")
    return ((weight << 16) | (delay << (log_n_neurons + log_n_synapse_types))
            | (synapse_type << log_n_neurons) | index)


def fixed_synapse_words(weight, delay, synapse_type, index, log_n_neurons: int = 8,
                        log_n_synapse_types: int = 1) -> np.ndarray:
    """:func:`fixed_synapse_word` for arrays (uint32); the caller keeps the fields in
    range (the delay may be 2**log_max_delay, see there)."""
    return ((np.asarray(weight, np.uint32) << 16)
            | (np.asarray(delay, np.uint32) << (log_n_neurons + log_n_synapse_types))
            | (np.asarray(synapse_type, np.uint32) << log_n_neurons)
            | np.asarray(index, np.uint32)).astype(np.uint32)


def split_fixed_synapse_words(words, log_n_neurons: int = 8, log_n_synapse_types: int = 1,
                              log_max_delay: int = 4) -> tuple:
    """-> (weight, delay, synapse type, index) arrays of fixed synapse words; the delay
    keeps the bit above its field (a delay of 2**log_max_delay)."""
    w = np.asarray(words, np.uint32)
    sh = log_n_neurons + log_n_synapse_types
    return (w >> 16, (w >> sh) & ((1 << (log_max_delay + 1)) - 1),
            (w >> log_n_neurons) & ((1 << log_n_synapse_types) - 1),
            w & ((1 << log_n_neurons) - 1))


@dataclass(frozen=True)
class Synapse:
    target: int          # post neuron index on this core
    weight: int          # 16-bit ring-buffer weight (see weight_to_int)
    delay: int = 1       # ticks, 1..n_delay_slots
    synapse_type: int = 0  # 0 exc, 1 inh


@dataclass
class SynapticSource:
    """The synapses from one source vertex into this core: one master population table
    entry. ``rows[k]`` lists the synapses of source neuron k (k = core_index * n_neurons +
    local index). Sources with equal key and mask share one entry (several address items).
    """
    key: int
    mask: int
    rows: Sequence[Sequence]
    n_neurons: int | None = None       # neurons per source core; default len(rows)
    core_mask: int = 0
    mask_shift: int = 0
    n_colour_bits: int = DEFAULT_N_COLOUR_BITS
    row_length: int | None = None      # default: the longest row (at least 1)


def build_synaptic_row(synapses: Iterable, row_length: int, log_n_neurons: int = 8,
                       log_n_synapse_types: int = 1, log_max_delay: int = 4) -> list:
    """One static row padded to ``row_length``: ``[0, n_fixed, 0, fixed words..., 0...]``."""
    words = []
    for s in synapses:
        if not isinstance(s, Synapse):
            s = Synapse(*s)
        words.append(fixed_synapse_word(s.weight, s.delay, s.synapse_type, s.target,
                                        log_n_neurons, log_n_synapse_types, log_max_delay))
    if len(words) > row_length:
        raise ProtocolError(f"row of {len(words)} synapses is longer than row_length "
                            f"{row_length}")
    return [0, len(words), 0] + words + [0] * (row_length - len(words))


def build_synaptic_data(sources: Sequence[SynapticSource],
                        max_atoms_per_core: int = MAX_NEURONS_PER_CORE,
                        max_delay_slots: int = 16,
                        n_synapse_types: int = N_EXP_SYNAPSE_TYPES) -> tuple:
    """-> ``(population_table_bytes, synaptic_matrix_bytes)``.

    Each source becomes one block of ``len(rows)`` rows of ``row_length + 3`` words, at a
    16-byte aligned offset in the matrix; the table entries are sorted by key.
    """
    ln, lst, ld = (get_n_bits(max_atoms_per_core), get_n_bits(n_synapse_types),
                   get_n_bits(max_delay_slots))
    groups: dict = {}
    for src in sources:
        groups.setdefault((src.key, src.mask), []).append(src)
    matrix: list = []
    entries, address_list = [], []
    for (key, mask) in sorted(groups):
        grp = groups[(key, mask)]
        first = grp[0]
        n_per_core = first.n_neurons if first.n_neurons is not None else len(first.rows)
        for src in grp[1:]:
            n2 = src.n_neurons if src.n_neurons is not None else len(src.rows)
            if (n2, src.core_mask, src.mask_shift, src.n_colour_bits) != (
                    n_per_core, first.core_mask, first.mask_shift, first.n_colour_bits):
                raise ProtocolError(f"sources with key 0x{key:08x} disagree on n_neurons, "
                                    "core mask, shift or colour bits")
        start = len(address_list)
        for src in grp:
            rl = src.row_length or max([len(r) for r in src.rows] + [1])
            if rl > POP_TABLE_MAX_ROW_LENGTH:
                raise ProtocolError(f"source 0x{key:08x}: a row of {rl} synapses exceeds "
                                    f"POP_TABLE_MAX_ROW_LENGTH {POP_TABLE_MAX_ROW_LENGTH}")
            while len(matrix) % (ADDRESS_SCALE // 4):
                matrix.append(0)
            offset = 4 * len(matrix)
            for r in src.rows:
                matrix += build_synaptic_row(r, rl, ln, lst, ld)
            address_list.append(AddressListEntry(offset, rl))
        entries.append(PopTableEntry(
            key=key, mask=mask, start=start, count=len(grp), n_colour_bits=first.n_colour_bits,
            core_mask=first.core_mask, mask_shift=first.mask_shift, n_neurons=n_per_core,
            n_words=bit_field_words(n_per_core)))
    return build_pop_table(entries, address_list), _pack(matrix)


# ---------------------------------------------------------------------------
# NEURON_RECORDING (neuron_recorder.write_neuron_recording_region; neuron_recording.h)
# ---------------------------------------------------------------------------

#: matrix variables of the standard neuron impl, in recording-channel order
LIF_RECORDABLES = ("v", "gsyn_exc", "gsyn_inh")
#: IZK: sPyNNaker 7.4.1 records the same three; a 4th, "u", is our extension
IZK_RECORDABLES = ("v", "gsyn_exc", "gsyn_inh", "u")
BITFIELD_RECORDABLES = ("spikes",)
S1615_SIZE = 4


@dataclass(frozen=True)
class RecordedVariable:
    """One variable's recording info. ``indices[i]`` is neuron i's slot in the record;
    ``n_recording`` (one past the last slot) means "not recorded". ``rate`` is the
    sampling interval in ticks (0 = off). ``element_size`` is None for bitfields."""
    rate: int
    n_recording: int
    indices: np.ndarray
    element_size: int | None = S1615_SIZE


def recording_indices(n_neurons: int, neurons=None) -> tuple:
    """-> (n_recording, uint16 indices) for recording ``neurons`` (None = all)."""
    if neurons is None:
        return n_neurons, np.arange(n_neurons, dtype=np.uint16)
    chosen = sorted(set(int(i) for i in neurons))
    if chosen and not 0 <= chosen[0] <= chosen[-1] < n_neurons:
        raise ProtocolError(f"recorded neuron ids must be in 0..{n_neurons - 1}")
    idx = np.full(n_neurons, len(chosen), dtype=np.uint16)
    idx[chosen] = np.arange(len(chosen), dtype=np.uint16)
    return len(chosen), idx


def _ceil2(n):
    return (n + 1) & ~1


def build_neuron_recording(n_neurons: int, rates: Mapping[str, int] | None = None,
                           neurons: Mapping[str, Sequence[int]] | None = None,
                           model: str = "lif") -> bytes:
    """NEURON_RECORDING for ``model`` ("lif" or "izk").

    ``rates``: sampling interval in ticks per variable ("v", "gsyn_exc", "gsyn_inh",
    "spikes", and for izk optionally "u"; absent = 0 = not recorded). ``neurons``: the
    neuron ids recorded per variable (default all). Layout::

        [n_vars, n_bitfield_vars]
        n_vars x [rate, n_recording, element_size, uint16 indices[ceil2(n)]]
        n_bitfield_vars x [rate, n_recording, uint16 indices[ceil2(n)]]
    """
    if model not in ("lif", "izk"):
        raise ProtocolError(f"unknown model {model!r}")
    rates = dict(rates or {})
    neurons = dict(neurons or {})
    names = LIF_RECORDABLES if model == "lif" else IZK_RECORDABLES
    unknown = set(rates) - set(names) - set(BITFIELD_RECORDABLES)
    if unknown:
        raise ProtocolError(f"{model} cannot record {sorted(unknown)}")
    if model == "izk" and "u" not in rates:
        names = LIF_RECORDABLES          # sPyNNaker's 3 variables unless u is asked for
    out = _pack([len(names), len(BITFIELD_RECORDABLES)])

    def indices(var, rate):
        if rate == 0:
            n_rec, idx = 0, np.zeros(n_neurons, dtype=np.uint16)
        else:
            n_rec, idx = recording_indices(n_neurons, neurons.get(var))
        full = np.zeros(_ceil2(n_neurons), dtype=np.uint16)
        full[:n_neurons] = idx
        if n_neurons % 2:
            full[n_neurons:] = n_rec
        return n_rec, full.astype("<u2").tobytes()

    for var in names:
        rate = int(rates.get(var, 0))
        n_rec, ib = indices(var, rate)
        out += _pack([rate, n_rec, S1615_SIZE]) + ib
    for var in BITFIELD_RECORDABLES:
        rate = int(rates.get(var, 0))
        n_rec, ib = indices(var, rate)
        out += _pack([rate, n_rec]) + ib
    return out


def parse_neuron_recording(raw, n_neurons: int, max_vars: int = 3) -> tuple:
    """-> (matrix_vars, bitfield_vars) lists of :class:`RecordedVariable`."""
    w = _words(raw, "neuron recording")
    _need(w, 2, "neuron recording")
    n_vars, n_bf = int(w[0]), int(w[1])
    if not 1 <= n_vars <= max_vars:
        raise ProtocolError(f"neuron recording: {n_vars} variables, this model records "
                            f"{max_vars} at most")
    if n_bf != 1:
        raise ProtocolError(f"neuron recording: {n_bf} bitfield variables, expected 1 (spikes)")
    iw = _ceil2(n_neurons) // 2
    need = 2 + n_vars * (3 + iw) + n_bf * (2 + iw)
    if w.size != need:
        raise ProtocolError(f"neuron recording: {w.size} words, {need} expected for {n_vars}+"
                            f"{n_bf} variables of {n_neurons} neurons")
    pos = 2
    out = ([], [])
    for k in range(n_vars + n_bf):
        is_bf = k >= n_vars
        rate, n_rec = int(w[pos]), int(w[pos + 1])
        esize = None if is_bf else int(w[pos + 2])
        pos += 2 if is_bf else 3
        idx = w[pos:pos + iw].astype("<u4").view("<u2")[:n_neurons].astype(np.uint16)
        pos += iw
        what = f"neuron recording variable {k}"
        if not is_bf and esize != S1615_SIZE:
            raise ProtocolError(f"{what}: element size {esize}, only 4-byte s16.15 is supported")
        if n_rec > n_neurons:
            raise ProtocolError(f"{what}: records {n_rec} of {n_neurons} neurons")
        if rate and np.any(idx > n_rec):
            raise ProtocolError(f"{what}: an index exceeds n_recording {n_rec}")
        out[int(is_bf)].append(RecordedVariable(rate, n_rec, idx, esize))
    return out


# ---------------------------------------------------------------------------
# RECORDING (FEC recording_utilities.get_recording_header_array; recording.c)
# ---------------------------------------------------------------------------

RECORDING_CHANNEL_WORDS = 3


@dataclass(frozen=True)
class RecordingChannel:
    """``recording_region_t``: ``space`` bytes reserved; ``size`` bytes written so far at
    ``data`` (0 until the core allocates it); ``missing`` = data was lost (buffer full)."""
    space: int
    size: int = 0
    missing: bool = False
    data: int = 0


def build_recording_header(spaces: Sequence[int]) -> bytes:
    """``[n_regions, n x (space, 0, 0)]``; the core allocates each buffer at start-up."""
    return _pack([len(spaces)] + [x for s in spaces for x in (int(s), 0, 0)])


def parse_recording_header(raw) -> list:
    w = _words(raw, "recording header")
    _need(w, 1, "recording header")
    n = int(w[0])
    _need(w, 1 + RECORDING_CHANNEL_WORDS * n, f"recording header with {n} channels")
    out = []
    for i in range(n):
        space, sm, data = (int(x) for x in w[1 + 3 * i:4 + 3 * i])
        out.append(RecordingChannel(space, sm & 0x7FFFFFFF, bool(sm >> 31), data))
    return out


def recording_channel_words(ch: RecordingChannel) -> tuple:
    return (ch.space, (ch.size & 0x7FFFFFFF) | (int(ch.missing) << 31), ch.data)


# --- host-side decoders of recorded data ---

def parse_spike_records(data, n_recording: int) -> list:
    """Neuron spike channel: records ``{time, bits[ceil(n_recording/32)]}`` written only on
    ticks with at least one spike. -> list of (time, array of recorded-neuron slots)."""
    nw = bit_field_words(n_recording)
    w = _words(data, "spike records")
    if w.size % (1 + nw):
        raise ProtocolError(f"spike records: {w.size} words are not whole {1 + nw}-word records")
    recs = w.reshape(-1, 1 + nw)
    out = []
    for r in recs:
        bits = np.unpackbits(r[1:].astype("<u4").view(np.uint8), bitorder="little")
        out.append((int(r[0]), np.nonzero(bits[:n_recording])[0]))
    return out


def parse_matrix_records(data, n_recording: int) -> tuple:
    """V / gsyn (/ u) channel: records ``{time, int32 s16.15[n_recording]}``.
    -> (times int64[k], values int32[k, n_recording])."""
    w = _words(data, "matrix records")
    if w.size % (1 + n_recording):
        raise ProtocolError(f"matrix records: {w.size} words are not whole "
                            f"{1 + n_recording}-word records")
    recs = w.reshape(-1, 1 + n_recording)
    return recs[:, 0].astype(np.int64), recs[:, 1:].view(np.int32).copy()


def parse_packets_per_timestep(data) -> np.ndarray:
    """sPyNNaker's per-timestep channel: ``{time, packets}`` -> int64[k, 2]."""
    w = _words(data, "packets-per-timestep records")
    if w.size % 2:
        raise ProtocolError("packets-per-timestep records: odd number of words")
    return w.reshape(-1, 2).astype(np.int64)


def parse_poisson_spike_records(data, n_sources: int) -> list:
    """Poisson channel: ``{time, n_buffers, n_buffers x bits[ceil(n/32)]}``; source i spiked
    ``k`` times when its bit is set in the first k buffers. -> list of (time, counts)."""
    nw = bit_field_words(n_sources)
    w = _words(data, "Poisson spike records")
    out, pos = [], 0
    while pos < w.size:
        if pos + 2 > w.size:
            raise ProtocolError("Poisson spike records: truncated record header")
        t, nb = int(w[pos]), int(w[pos + 1])
        pos += 2
        if pos + nb * nw > w.size:
            raise ProtocolError(f"Poisson spike records: record at tick {t} truncated")
        counts = np.zeros(n_sources, dtype=np.int64)
        for b in range(nb):
            bits = np.unpackbits(w[pos:pos + nw].astype("<u4").view(np.uint8), bitorder="little")
            counts += bits[:n_sources]
            pos += nw
        out.append((t, counts))
    return out


# ---------------------------------------------------------------------------
# PROVENANCE (FEC simulation_provenance + sPyNNaker c_main.c combined_provenance)
# ---------------------------------------------------------------------------

#: FEC ``struct simulation_provenance`` (ProvidesProvenanceDataFromMachineImpl)
FEC_PROVENANCE_FIELDS = ("transmission_event_overflow", "callback_queue_overloads",
                         "dma_queue_overloads", "user_queue_overloads",
                         "timer_tic_has_overrun", "max_num_timer_tic_overrun")
#: sPyNNaker NeuronProvenance + SynapseProvenance + SpikeProcessingProvenance + MainProvenance
SPYNNAKER_NEURON_PROVENANCE_FIELDS = (
    "current_timer_tick", "n_tdma_misses", "earliest_send", "latest_send",
    "n_pre_synaptic_events", "n_saturations", "n_plastic_saturations", "n_ghost_searches",
    "n_failed_bitfield_reads", "n_invalid_pop_table_hits", "n_filtered_by_bitfield",
    "n_skipped_synapses", "n_late_spikes", "max_late_spike",
    "n_buffer_overflows", "n_dmas_complete", "n_spikes_processed", "n_rewires",
    "n_late_packets", "max_size_input_buffer",
    "max_background_queued", "n_background_overloads")
#: ours, after sPyNNaker's 28 words
EMU_NEURON_PROVENANCE_FIELDS = ("ticks_run", "packets_received", "spikes_received",
                                "spikes_late", "rows_out_of_range", "spikes_sent")
NEURON_PROVENANCE_FIELDS = (FEC_PROVENANCE_FIELDS + SPYNNAKER_NEURON_PROVENANCE_FIELDS
                            + EMU_NEURON_PROVENANCE_FIELDS)
NEURON_PROVENANCE_SIZE = 4 * len(NEURON_PROVENANCE_FIELDS)   #: bytes to reserve (136)

POISSON_PROVENANCE_FIELDS = (FEC_PROVENANCE_FIELDS + ("times_tdma_fell_behind",)
                             + ("ticks_run", "spikes_generated", "packets_sent",
                                "rate_changes_applied", "rate_changes_dropped"))
POISSON_PROVENANCE_SIZE = 4 * len(POISSON_PROVENANCE_FIELDS)  #: bytes to reserve (48)


def build_provenance(values: Mapping[str, int], fields: Sequence[str]) -> bytes:
    return _pack([int(values.get(f, 0)) for f in fields])


def parse_provenance(raw, fields: Sequence[str] = NEURON_PROVENANCE_FIELDS) -> dict:
    w = _words(raw, "provenance")
    _need(w, len(fields), "provenance")
    return {f: int(w[i]) for i, f in enumerate(fields)}


# ---------------------------------------------------------------------------
# Poisson: POISSON_PARAMS, RATES, EXPANDER, SDRAM_EDGE_PARAMS
# (spike_source_poisson_machine_vertex.py; spike_source_poisson.c global_parameters)
# ---------------------------------------------------------------------------

POISSON_GLOBAL_WORDS = 14
SLOW_RATE_PER_TICK_CUTOFF = 0.01
FAST_RATE_PER_TICK_CUTOFF = 10.0
DURATION_FOREVER_U3232 = 0xFFFFFFFF << 32

PoissonGlobalsStruct = Struct(
    "has_key" / Int32ul,                    # 0
    "set_rate_neuron_id_mask" / Int32ul,    # 4
    "seconds_per_tick" / Int32ul,           # 8  U032
    "ticks_per_ms" / Int32ul,               # 12 U1616
    "slow_rate_per_tick_cutoff" / Int32ul,  # 16 read as REAL (s16.15)
    "fast_rate_per_tick_cutoff" / Int32ul,  # 20 read as REAL (s16.15)
    "first_source_id" / Int32ul,            # 24
    "n_spike_sources" / Int32ul,            # 28
    "max_spikes_per_tick" / Int32ul,        # 32
    "n_colour_bits" / Int32ul,              # 36
    "seed" / Array(4, Int32ul),             # 40 x, y, z, c
    # then keys[n_spike_sources]
)

#: sPyNNaker-py utility_calls constants for the seed
_MARS_C_MAX = 698769068
_ARBITRARY_Y = 13031301


def mars_kiss_seed(numpy_seed) -> list[int]:
    """sPyNNaker-py ``create_mars_kiss_seeds(numpy.random.RandomState(numpy_seed))``
    -> [x, y, z, c] (also ``spinn_emu.core.kernels.poisson.create_mars_kiss_seed``).

    Host side: four ``randint(-2**31, 2**31 - 1) + 2**31`` words (x, y, z, c);
    y = 0 becomes 13031301; c becomes ``c % 698769068 + 1``.
    """
    rng = np.random.RandomState(numpy_seed)
    seed = [int(rng.randint(-0x80000000, 0x7FFFFFFF)) + 0x80000000 for _ in range(4)]
    if seed[1] == 0:
        seed[1] = _ARBITRARY_Y
    seed[3] = seed[3] % _MARS_C_MAX + 1
    return seed


def poisson_max_spikes_per_tick(max_rate_hz: float, dt_ms: float = 1.0) -> int:
    """``ceil(poisson.ppf(1 - 1/1000, max_rate*dt)) + 1``, 1 if the expected count < 0.01."""
    lam = max_rate_hz * dt_ms / 1000.0
    if lam < SLOW_RATE_PER_TICK_CUTOFF:
        return 1
    k, logp = 0, -lam
    cdf = math.exp(logp)
    while cdf < 0.999:
        k += 1
        logp += math.log(lam) - math.log(k)
        cdf += math.exp(logp)
    return k + 1


@dataclass(frozen=True)
class PoissonGlobals:
    has_key: bool
    set_rate_neuron_id_mask: int
    seconds_per_tick: int
    ticks_per_ms: int
    slow_rate_per_tick_cutoff: int
    fast_rate_per_tick_cutoff: int
    first_source_id: int
    n_spike_sources: int
    max_spikes_per_tick: int
    n_colour_bits: int
    seed: tuple
    keys: np.ndarray = field(repr=False, default=None)

    def words(self) -> list:
        """The 14 ``global_parameters`` words, as ``poisson_initialise`` takes them."""
        return [int(self.has_key), self.set_rate_neuron_id_mask, self.seconds_per_tick,
                self.ticks_per_ms, self.slow_rate_per_tick_cutoff,
                self.fast_rate_per_tick_cutoff, self.first_source_id, self.n_spike_sources,
                self.max_spikes_per_tick, self.n_colour_bits, *self.seed]


def build_poisson_params(n_sources: int, seed: Sequence[int], keys=None, dt_ms: float = 1.0,
                         set_rate_neuron_id_mask: int = 0, first_source_id: int = 0,
                         max_spikes_per_tick: int = 1,
                         n_colour_bits: int = DEFAULT_N_COLOUR_BITS,
                         cutoff_encoding: str = "s1615") -> bytes:
    """POISSON_PARAMS: the 14 global words then ``keys[n_sources]``.

    ``seed``: x, y, z, c (:func:`mars_kiss_seed`). ``set_rate_neuron_id_mask`` is
    ``~mask`` of the live rate-control partition (0 = none). ``cutoff_encoding``:
    "s1615" writes S1615(0.01) = 328 and S1615(10) = 327680, as golden/README §5 and the C
    (REAL fields) expect; "spynnaker741" writes what the 7.4.1 host actually writes,
    ``DataType.U1616`` (655 and 655360), which the C then reads as 0.02 and 20 per tick.
    """
    if len(seed) != 4:
        raise ProtocolError("the KISS64 seed is 4 words (x, y, z, c)")
    if keys is not None and len(keys) != n_sources:
        raise ProtocolError(f"Poisson params: {len(keys)} keys for {n_sources} sources")
    if cutoff_encoding == "s1615":
        enc = encode_s1615
    elif cutoff_encoding == "spynnaker741":
        enc = encode_u1616
    else:
        raise ProtocolError(f"unknown cutoff encoding {cutoff_encoding!r}")
    slow, fast = enc(SLOW_RATE_PER_TICK_CUTOFF), enc(FAST_RATE_PER_TICK_CUTOFF)
    g = PoissonGlobalsStruct.build(dict(
        has_key=int(keys is not None), set_rate_neuron_id_mask=set_rate_neuron_id_mask,
        seconds_per_tick=encode_u032(dt_ms / 1000.0), ticks_per_ms=encode_u1616(1.0 / dt_ms),
        slow_rate_per_tick_cutoff=slow, fast_rate_per_tick_cutoff=fast,
        first_source_id=first_source_id, n_spike_sources=n_sources,
        max_spikes_per_tick=max_spikes_per_tick, n_colour_bits=n_colour_bits,
        seed=[int(s) & 0xFFFFFFFF for s in seed]))
    return g + _pack(keys if keys is not None else [0] * n_sources)


def parse_poisson_params(raw) -> PoissonGlobals:
    w = _words(raw, "Poisson params")
    _need(w, POISSON_GLOBAL_WORDS, "Poisson params")
    g = PoissonGlobalsStruct.parse(bytes(w[:POISSON_GLOBAL_WORDS].astype("<u4").tobytes()))
    n = g.n_spike_sources
    if g.has_key not in (0, 1):
        raise ProtocolError(f"Poisson params: has_key {g.has_key} is neither 0 nor 1")
    _need(w, POISSON_GLOBAL_WORDS + n, f"Poisson params with {n} keys")
    if g.seconds_per_tick == 0 or g.ticks_per_ms == 0:
        raise ProtocolError("Poisson params: seconds_per_tick or ticks_per_ms is 0")
    if g.n_colour_bits > 16:
        raise ProtocolError(f"Poisson params: {g.n_colour_bits} colour bits (at most 16)")
    if g.seed[1] == 0:
        raise ProtocolError("Poisson params: seed y is 0 (the xorshift part of KISS64 sticks)")
    sgn = lambda v: v - (1 << 32) if v & 0x80000000 else v       # noqa: E731
    if sgn(g.slow_rate_per_tick_cutoff) > sgn(g.fast_rate_per_tick_cutoff):
        raise ProtocolError("Poisson params: slow cutoff above fast cutoff")
    keys = w[POISSON_GLOBAL_WORDS:POISSON_GLOBAL_WORDS + n].copy()
    if g.has_key and g.n_colour_bits and np.any(keys & np.uint32((1 << g.n_colour_bits) - 1)):
        i = int(np.nonzero(keys & np.uint32((1 << g.n_colour_bits) - 1))[0][0])
        raise ProtocolError(f"Poisson params: key 0x{int(keys[i]):08x} of source {i} has its "
                            "colour bits set")
    return PoissonGlobals(bool(g.has_key), g.set_rate_neuron_id_mask, g.seconds_per_tick,
                          g.ticks_per_ms, g.slow_rate_per_tick_cutoff,
                          g.fast_rate_per_tick_cutoff, g.first_source_id, n,
                          g.max_spikes_per_tick, g.n_colour_bits, tuple(g.seed), keys)


def poisson_rate_entry(rate_hz: float, start_ms: float = 0.0,
                       duration_ms: float | None = None) -> tuple:
    """-> (rate, start, duration) as u32.32 ints; duration None = forever."""
    dur = DURATION_FOREVER_U3232 if duration_ms is None else encode_u3232(duration_ms)
    return encode_u3232(rate_hz), encode_u3232(start_ms), dur


def _u64_words(v: int) -> list:
    return [v & 0xFFFFFFFF, (v >> 32) & 0xFFFFFFFF]


def _source_info_words(entries) -> list:
    out = [len(entries), 0]
    for rate, start, dur in entries:
        out += _u64_words(int(rate)) + _u64_words(int(start)) + _u64_words(int(dur))
    return out


def _as_u3232_entries(src) -> list:
    out = []
    for e in src:
        if all(isinstance(x, (int, np.integer)) for x in e) and len(e) == 3:
            out.append(tuple(int(x) for x in e))
        else:
            out.append(poisson_rate_entry(*e))
    if not out:
        raise ProtocolError("a Poisson source needs at least one rate entry")
    return out


def build_poisson_rates(sources: Sequence[Sequence]) -> bytes:
    """RATES (``source_info`` per source, as the expander leaves it): per source
    ``[n_rates, index 0, n_rates x (rate, start, duration) as u32.32 lo, hi words]``.
    Entries are float tuples ``(rate_hz, start_ms, duration_ms | None)`` or raw u32.32
    int triples."""
    words = []
    for src in sources:
        words += _source_info_words(_as_u3232_entries(src))
    return _pack(words)


def build_poisson_expander(sources: Sequence[Sequence], rate_changed: bool = True) -> bytes:
    """EXPANDER (what the 7.4.1 host writes): ``[rate_changed, n_items, items]`` with each
    item ``[count, n_rates, index 0, details...]`` for ``count`` consecutive sources that
    share one rate list."""
    items: list = []
    for src in sources:
        ent = _as_u3232_entries(src)
        if items and items[-1][1] == ent:
            items[-1][0] += 1
        else:
            items.append([1, ent])
    words = [int(rate_changed), len(items)]
    for count, ent in items:
        words += [count] + _source_info_words(ent)
    return _pack(words)


def _read_source_info(w, pos, what):
    if pos + 2 > w.size:
        raise ProtocolError(f"{what}: truncated at word {pos}")
    n_rates = int(w[pos])
    if n_rates == 0:
        raise ProtocolError(f"{what}: a source with 0 rates")
    end = pos + 2 + 6 * n_rates
    if end > w.size:
        raise ProtocolError(f"{what}: {n_rates} rates run past the region end")
    d = w[pos + 2:end].astype(np.uint64).reshape(n_rates, 3, 2)
    vals = d[:, :, 0] | (d[:, :, 1] << np.uint64(32))
    return [tuple(int(x) for x in row) for row in vals], end


def parse_poisson_rates(raw, n_sources: int) -> list:
    w = _words(raw, "Poisson rates")
    pos, out = 0, []
    for i in range(n_sources):
        ent, pos = _read_source_info(w, pos, f"Poisson rates (source {i})")
        out.append(ent)
    return out


def parse_poisson_expander(raw, n_sources: int) -> tuple:
    """-> (rate_changed, per-source rate lists); checks the counts add up to n_sources."""
    w = _words(raw, "Poisson expander")
    _need(w, 2, "Poisson expander")
    changed, n_items = bool(w[0]), int(w[1])
    pos, out = 2, []
    for k in range(n_items):
        if pos >= w.size:
            raise ProtocolError(f"Poisson expander: item {k} of {n_items} missing")
        count = int(w[pos])
        ent, pos = _read_source_info(w, pos + 1, f"Poisson expander item {k}")
        out += [ent] * count
    if changed and len(out) != n_sources:
        raise ProtocolError(f"Poisson expander: items describe {len(out)} sources, the "
                            f"parameters say {n_sources}")
    return changed, out


def build_poisson_sdram_edge() -> bytes:
    """SDRAM_EDGE_PARAMS with no SDRAM edge: ``[address 0, size 0, offset 0]``."""
    return _pack([0, 0, 0])


def parse_poisson_sdram_edge(raw) -> tuple:
    w = _words(raw, "Poisson SDRAM edge params")
    _need(w, 3, "Poisson SDRAM edge params")
    return int(w[0]), int(w[1]), int(w[2])



# ---------------------------------------------------------------------------
# SPIKE_ARRAY_PARAMS (our "array" kernel: SpikeSourceArray, docs/regions.md)
# ---------------------------------------------------------------------------

@dataclass
class SpikeArrayParams:
    """``[has_key, n_sources, n_colour_bits, n_spikes, keys[n_sources],
    n_spikes x (tick, source)]``, the spikes sorted by (tick, source)."""
    has_key: bool
    n_colour_bits: int
    keys: np.ndarray              # uint32, one per source
    ticks: np.ndarray             # uint32, sorted
    sources: np.ndarray           # uint32, < n_sources

    @property
    def n_sources(self):
        return int(self.keys.size)


def build_spike_array_params(keys, spikes, n_colour_bits: int = DEFAULT_N_COLOUR_BITS,
                             has_key: bool = True) -> bytes:
    """``spikes``: (tick, source) pairs, any order (sorted here)."""
    keys = np.asarray(keys, dtype=np.uint32)
    sp = np.asarray(spikes, dtype=np.int64).reshape(-1, 2)
    if sp.size and (sp.min() < 0 or sp[:, 1].max() >= keys.size or sp[:, 0].max() > 0xFFFFFFFF):
        raise ProtocolError("spike array: a tick is negative or a source is out of range")
    sp = sp[np.lexsort((sp[:, 1], sp[:, 0]))]
    head = np.array([int(bool(has_key)), keys.size, n_colour_bits, len(sp)], "<u4")
    return head.tobytes() + keys.astype("<u4").tobytes() + sp.astype("<u4").tobytes()


def parse_spike_array_params(raw) -> SpikeArrayParams:
    w = _words(raw, "spike array parameters")
    _need(w, 4, "spike array parameters")
    has_key, n, ncb, m = (int(v) for v in w[:4])
    _need(w, 4 + n + 2 * m, "spike array parameters")
    if ncb > 8:
        raise ProtocolError(f"spike array: {ncb} colour bits (at most 8)")
    keys = w[4:4 + n].copy()
    sp = w[4 + n:4 + n + 2 * m].reshape(m, 2)
    ticks, src = sp[:, 0].copy(), sp[:, 1].copy()
    if m and (src.max() >= n or np.any(np.diff(ticks.astype(np.int64)) < 0)):
        raise ProtocolError("spike array: sources out of range or ticks not sorted")
    return SpikeArrayParams(bool(has_key), ncb, keys, ticks, src)


SPIKE_ARRAY_PROVENANCE_FIELDS = FEC_PROVENANCE_FIELDS + ("ticks_run", "spikes_sent")
SPIKE_ARRAY_PROVENANCE_SIZE = 4 * len(SPIKE_ARRAY_PROVENANCE_FIELDS)
