"""The data-spec pointer table (FEC ``data_specification.h``): vcpu ``user0`` points at
``{magic 0xAD130AD6, version 0x00010000, 32 x {pointer, checksum, n_words}}``; checksum =
32-bit wrapping sum of the region's ``n_words`` words; a region with pointer 0 or n_words 0
is not checked. Deviation: FEC zeroes checksum and n_words after checking; we leave the
table as the host wrote it (the parsers use n_words as the region size) and check again at
every initialisation. Also :func:`layout_regions`, where each region goes."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
from construct import Array, Const, Int32ul, Struct

from spinn_emu.protocol.errors import ProtocolError
from .common import _words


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
