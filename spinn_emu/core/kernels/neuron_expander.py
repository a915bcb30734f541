"""sPyNNaker 7.4.1's ``neuron_expander.aplx``: on-chip generation of neuron parameters.

A system application (high-level emulation, docs/spynnaker.md): sPyNNaker runs it on
each population core before the neuron binary, with vcpu ``user0`` at the core's
data-spec pointer table and ``user1`` the id of the NEURON_BUILDER region. It writes
the NEURON_PARAMS and NEURON_RECORDING regions the neuron binary then reads, and
finishes (cpu_state FINISHED, rt_code 0).

NEURON_BUILDER (host side: ``neuron_data.py``, ``utilities/struct.py``,
``neuron_recorder.get_generator_data``), u32 words::

    params_region, recording_region, population_seed[4], core_seed[4], n_structs, n_neurons
    n_structs x struct:
        bytes_per_repeat, n_repeats (0xFFFFFFFF: n_neurons), header_bytes, n_fields,
        n_fields x {writer_type, n_items, n_items x {count (0xFFFFFFFF: all), generator}}
        -- header_bytes from the struct's start --
        the generators' parameters (s16.15), in item order
    recording: n_vars, n_bitfield_vars,
        n_vars x {rate, element_size, indices}, n_bitfield_vars x {rate, indices}
        indices = n_recorded (0xFFFFFFFF: all), n_items, n_items x {count | 0x8000_0000 if
        recorded} (count 0x7FFFFFFF: all neurons)

Writer types: 0 s16.15, 1 uint32, 2 int32, 3 u0.32 (``param_generator_data._GENERATOR_TYPES``);
a generator produces an s16.15 ``accum`` that the writer converts as C does (truncation).

The structs are written one after another into NEURON_PARAMS, each repeat
``bytes_per_repeat`` long with its 32-bit fields in order; NEURON_RECORDING gets the
layout of ``neuron_recorder.write_neuron_recording_region`` (docs/regions.md).

Values come from sPyNNaker's parameter generators (constant, uniform, normal,
normal_clipped, normal_clipped_to_boundary, exponential, exponential_clipped; the
bit-exact ones of :mod:`.synapse_expander`), every random one drawing from the
*core* RNG (the header's second seed), in the C's order: struct by struct, field by
field, item by item, neuron by neuron (sPyNNaker ``neuron_expander.c``
``read_struct_builder_region``). A clipped distribution that needs 1000 draws is the
C's rt_error: the core goes to RTE.
"""
from __future__ import annotations

import numpy as np

from spinn_emu.core.app_core import KernelError
from spinn_emu.core.tick_kernel import TickKernel
from spinn_emu.memory import MemoryFault

REPEAT_PER_NEURON = 0xFFFFFFFF
ALL_NEURONS_RECORDED = 0x7FFFFFFF
RECORDED_FLAG = 0x80000000
WRITER_S1615, WRITER_UINT32, WRITER_INT32, WRITER_U032 = 0, 1, 2, 3
GEN_CONSTANT = 0
#: parameters (words) of each generator (``param_generator_data.PARAM_TYPE_BY_NAME``;
#: pyNN ``available_distributions``)
GENERATOR_PARAMS = {0: 1, 1: 2, 2: 2, 3: 4, 4: 4, 5: 1, 6: 3}
GENERATOR_NAMES = {0: "constant", 1: "uniform", 2: "normal", 3: "normal_clipped",
                   4: "normal_clipped_to_boundary", 5: "exponential", 6: "exponential_clipped"}
HEADER_WORDS = 12


class _Words:
    """A cursor over the builder region's words; running off the end is a clear error."""

    def __init__(self, words):
        self.w = words
        self.i = 0

    def take(self, n=1):
        if self.i + n > self.w.size:
            raise KernelError(f"neuron builder region ends after {self.w.size} words "
                              f"(word {self.i + n - 1} needed)")
        v = self.w[self.i:self.i + n]
        self.i += n
        return v

    def one(self):
        return int(self.take(1)[0])


def convert_accum(raw: int, writer: int) -> int:
    """The u32 word a writer stores for an s16.15 ``accum`` value (C conversion)."""
    raw = ((raw + (1 << 31)) & 0xFFFFFFFF) - (1 << 31)
    if writer == WRITER_S1615:
        return raw & 0xFFFFFFFF
    if writer in (WRITER_UINT32, WRITER_INT32):
        q = abs(raw) >> 15                        # fixed -> int rounds toward zero
        return (q if raw >= 0 else -q) & 0xFFFFFFFF
    if writer == WRITER_U032:
        return (raw << 17) & 0xFFFFFFFF           # fixed -> fixed truncates
    raise KernelError(f"neuron builder: unknown writer type {writer}")


def expand_structs(cur: _Words, n_structs: int, n_neurons: int, core_rng=None) -> np.ndarray:
    """The NEURON_PARAMS words of ``n_structs`` builder structs (``core_rng``: the
    uint32[4] KISS64 state random generators draw from, updated in place)."""
    from .synapse_expander import ST_OK, param_generate
    if core_rng is None:
        core_rng = np.array([123456789, 234567891, 345678912, 456789123], np.uint32)
    out = []
    for s in range(n_structs):
        start = cur.i
        bytes_per_repeat, n_repeats, header_bytes, n_fields = (int(v) for v in cur.take(4))
        if n_repeats == REPEAT_PER_NEURON:
            n_repeats = n_neurons
        if bytes_per_repeat != 4 * n_fields or header_bytes % 4:
            raise KernelError(f"neuron builder struct {s}: {bytes_per_repeat} bytes per "
                              f"repeat for {n_fields} 32-bit fields")
        fields = []
        for f in range(n_fields):
            writer, n_items = cur.one(), cur.one()
            items = []
            for _ in range(n_items):
                count, gen = cur.one(), cur.one()
                items.append((n_repeats if count == REPEAT_PER_NEURON else count, gen))
            fields.append((writer, items))
        if cur.i - start != header_bytes // 4:
            raise KernelError(f"neuron builder struct {s}: header of {cur.i - start} words, "
                              f"{header_bytes // 4} announced")
        block = np.zeros((n_repeats, n_fields), dtype=np.uint32)
        for f, (writer, items) in enumerate(fields):
            row = 0
            for count, gen in items:
                n_params = GENERATOR_PARAMS.get(gen)
                if n_params is None:
                    raise KernelError(f"neuron builder struct {s} field {f}: unknown "
                                      f"parameter generator {gen}")
                params = cur.take(n_params).astype(np.int64)
                params = np.where(params >= 1 << 31, params - (1 << 32), params)  # s16.15
                if row + count > n_repeats:
                    raise KernelError(f"neuron builder struct {s} field {f}: items cover "
                                      f"{row + count} of {n_repeats} repeats")
                if gen == GEN_CONSTANT:
                    block[row:row + count, f] = convert_accum(int(params[0]), writer)
                else:
                    for r in range(row, row + count):
                        value, status = param_generate(gen, params, core_rng)
                        if status != ST_OK:
                            raise KernelError(f"neuron builder struct {s} field {f}: the "
                                              f"{GENERATOR_NAMES[gen]} distribution gave no "
                                              "value in range in 1000 draws")
                        block[r, f] = convert_accum(int(value), writer)
                row += count
        out.append(block.reshape(-1))
    return np.concatenate(out) if out else np.zeros(0, np.uint32)


def _indices(cur: _Words, n_neurons: int, n_indices: int, what: str):
    """-> (n_recording, uint16 indices) from the run-length form."""
    n_recorded, n_items = cur.one(), cur.one()
    idx = np.zeros(n_indices, dtype=np.uint16)
    if n_items == 0:
        return 0, idx
    runs = [int(v) for v in cur.take(n_items)]
    if n_recorded == REPEAT_PER_NEURON:
        n_recorded = n_neurons
    if n_recorded > 0xFFFF:
        raise KernelError(f"neuron builder recording {what}: {n_recorded} recorded")
    idx[:] = n_recorded
    pos = local = 0
    for run in runs:
        count = run & ~RECORDED_FLAG
        if count == ALL_NEURONS_RECORDED:
            count = n_neurons
        if pos + count > n_neurons:
            raise KernelError(f"neuron builder recording {what}: runs cover "
                              f"{pos + count} of {n_neurons} neurons")
        if run & RECORDED_FLAG:
            idx[pos:pos + count] = np.arange(local, local + count)
            local += count
        pos += count
    if n_recorded == n_neurons and local == n_neurons:
        idx[:] = np.arange(n_indices)     # as the host writes "record all"
    return n_recorded, idx


def expand_recording(cur: _Words, n_neurons: int) -> np.ndarray:
    """The NEURON_RECORDING words from the builder's recording part."""
    n_vars, n_bitfield = cur.one(), cur.one()
    n_indices = (n_neurons + 1) // 2 * 2           # uint16s, a whole number of words
    out = [np.array([n_vars, n_bitfield], np.uint32)]
    for v in range(n_vars + n_bitfield):
        bitfield = v >= n_vars
        rate = cur.one()
        size = None if bitfield else cur.one()
        n_rec, idx = _indices(cur, n_neurons, n_indices, f"variable {v}")
        if rate == 0:
            n_rec = 0
        head = [rate, n_rec] + ([] if bitfield else [size])
        out.append(np.array(head, np.uint32))
        out.append(idx.view(np.uint32))
    return np.concatenate(out)


class NeuronExpander(TickKernel):
    """``neuron_expander``: runs once at START, then FINISHED (see the module docstring)."""

    name = "neuron_expander"
    completes = True

    def initialise(self):
        core = self.core
        mem = core.chip.mem
        _, words = self.user1_region()
        table = self.region_table()
        cur = _Words(words)
        head = cur.take(HEADER_WORDS)
        params_rid, rec_rid = int(head[0]), int(head[1])
        n_structs, n_neurons = int(head[10]), int(head[11])
        for r in (params_rid, rec_rid):
            if r >= len(table) or not table[r].used:
                raise KernelError(f"neuron builder names region {r}, which has no pointer")
        core_rng = np.array(head[6:10], dtype=np.uint32)      # population seed is 2..5
        params = expand_structs(cur, n_structs, n_neurons, core_rng)
        rec = expand_recording(cur, n_neurons)
        try:
            mem.write(table[params_rid].pointer, params.astype("<u4").tobytes())
            mem.write(table[rec_rid].pointer, rec.astype("<u4").tobytes())
        except MemoryFault as e:
            raise KernelError(f"writing the expanded regions: {e}") from None
        core.log(f"neuron_expander: {n_neurons} neurons, {n_structs} structs, "
                 f"{params.size} parameter words, {rec.size} recording words\n")
