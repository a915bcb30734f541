"""POPULATION_TABLE and SYNAPTIC_MATRIX: the master population table, its address list
and the fixed synapse words of the rows (master_pop_table.py, population_table.h,
synapse_io.py, synapse_dynamics_static.py, synapse_row.h)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from construct import BitsInteger, BitStruct, ByteSwapped, Int32ul, Struct

from spinn_emu.protocol.errors import ProtocolError
from .common import _need, _pack, _words
from .neuron import DEFAULT_N_COLOUR_BITS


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
