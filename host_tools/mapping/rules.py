"""Host-side rules of sPyNNaker's mapping that are not wire formats: neuron keys, the
ring-buffer shift and weight scaling (chip-and-kernels §3.5), Poisson seeds and spikes per
tick, and the synaptic data of a core from per-synapse lists (tests build small matrices
with it; host_tools.mapping.synapses makes large ones in numpy)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.protocol.regions.common import _pack, bit_field_words, get_n_bits
from spinn_emu.protocol.regions.neuron import DEFAULT_N_COLOUR_BITS, MAX_NEURONS_PER_CORE, N_EXP_SYNAPSE_TYPES
from spinn_emu.protocol.regions.synapses import ADDRESS_SCALE, AddressListEntry, POP_TABLE_MAX_ROW_LENGTH, PopTableEntry, build_pop_table, fixed_synapse_word
from spinn_emu.protocol.regions.poisson import SLOW_RATE_PER_TICK_CUTOFF


def neuron_keys(base_key: int, n_neurons: int, n_colour_bits: int = DEFAULT_N_COLOUR_BITS) -> list:
    """PACMAN ``get_keys``: ``base_key + (i << n_colour_bits)`` for each neuron."""
    return [(base_key + (i << n_colour_bits)) & 0xFFFFFFFF for i in range(n_neurons)]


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

#: sPyNNaker-py utility_calls constants for the seed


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
