"""Memory (aliases, sparse SDRAM, faults) and SarkHeap (SARK sark_alloc.c).

Expectations come from protocols §7 / §9 item 8 (memory map and aliases) and
from sark_alloc.c (sark_heap_init, sark_xalloc, sark_xfree, sark_xfree_id,
sark_heap_max, sark_tag_ptr) in spinnaker_tools 813bfef.
"""
import os
import struct

import numpy as np
import pytest

from spinn_emu.memory import PAGE, Memory, MemoryFault, SarkHeap

SDRAM, SDRAM_U = 0x60000000, 0x70000000
SDRAM_END = 0x68000000
SYSRAM, SYSRAM_U = 0xE5000000, 0xF5000000
RTR, RTR_U = 0xE1000000, 0xF1000000
HEAP_BASE, HEAP_TOP = 0x60240000, 0x67800000
FULL = 123_469_792


def u32(mem, addr):
    return struct.unpack("<I", mem.read(addr, 4))[0]


# --- aliases ---------------------------------------------------------------------------

@pytest.mark.parametrize("buf, unbuf", [
    (SDRAM, SDRAM_U), (SDRAM + 0x0123456, SDRAM_U + 0x0123456), (0x67FFFFF0, 0x77FFFFF0),
    (SYSRAM + 0x7F00, SYSRAM_U + 0x7F00), (SYSRAM, SYSRAM_U),
])
def test_unbuffered_aliases_fold_onto_buffered(buf, unbuf):
    mem = Memory()
    mem.write(unbuf, b"\x01\x02\x03\x04\x05\x06\x07\x08")
    assert mem.read(buf, 8) == b"\x01\x02\x03\x04\x05\x06\x07\x08"
    mem.write(buf + 4, b"\xAA\xBB\xCC\xDD")
    assert mem.read(unbuf, 8) == b"\x01\x02\x03\x04\xAA\xBB\xCC\xDD"


def test_router_alias_reaches_the_device_array():
    mem = Memory()
    regs = np.zeros(256, np.uint32)
    mem.map_device(RTR, regs)
    mem.write_word(RTR_U + 0x2C, 0x12345678)
    assert regs[0x2C // 4] == 0x12345678
    assert mem.read_word(RTR + 0x2C) == 0x12345678
    regs[3] = 0xCAFEF00D
    assert mem.read_word(RTR_U + 12) == 0xCAFEF00D


def test_device_write_hook_sees_the_offset():
    mem = Memory()
    seen = []
    mem.map_device(RTR, np.zeros(16, np.uint32), lambda off, ln: seen.append((off, ln)))
    mem.write(RTR_U + 8, bytes(8))
    mem.fill(RTR + 0, 7, 4)
    assert seen == [(8, 8), (0, 4)]


# --- sparse SDRAM ------------------------------------------------------------------------

def test_fresh_sdram_reads_zero_without_pages():
    mem = Memory()
    assert mem.read(SDRAM + 0x123400, 4096) == bytes(4096)
    assert mem.read(SDRAM_END - 4, 4) == bytes(4)
    assert mem.resident_pages == 0


def test_one_mebibyte_round_trip():
    mem = Memory()
    data = os.urandom(1 << 20)
    mem.write(SDRAM + 0x100000, data)
    assert mem.read(SDRAM + 0x100000, 1 << 20) == data
    assert mem.read(SDRAM_U + 0x100000 + 12345, 1000) == data[12345:13345]
    assert mem.resident_pages == (1 << 20) // PAGE
    assert mem.read(SDRAM + 0x100000 - 16, 16) == bytes(16)
    assert mem.read(SDRAM + 0x200000, 16) == bytes(16)


def test_fill_of_a_large_range_stays_sparse():
    mem = Memory()
    n = 100 << 20
    mem.fill(SDRAM + 0x10000, 0xDEADBEEF, n)
    assert mem.resident_pages == 0
    pat = struct.pack("<I", 0xDEADBEEF)
    for off in (0, 4092, 4096, n // 3 & ~3, n - 8):
        assert mem.read(SDRAM + 0x10000 + off, 8) == (pat * 2)[:8]
    assert mem.read(SDRAM + 0x10000 - 4, 4) == bytes(4)
    assert mem.read(SDRAM + 0x10000 + n, 4) == bytes(4)
    # one write into the filled range brings in that page only
    mem.write(SDRAM + 0x20002, b"xy")
    assert mem.resident_pages == 1
    assert mem.read(SDRAM + 0x20000, 8) == pat[:2] + b"xy" + pat


def test_fill_over_written_pages_releases_them():
    mem = Memory()
    mem.write(SDRAM, os.urandom(64 * PAGE))
    assert mem.resident_pages == 64
    mem.fill(SDRAM, 0x01010101, 64 * PAGE)
    assert mem.resident_pages == 0
    assert mem.read(SDRAM + 5 * PAGE + 3, 2) == b"\x01\x01"
    mem.fill(SDRAM, 0, 64 * PAGE)
    assert mem.read(SDRAM, 64 * PAGE) == bytes(64 * PAGE)


def test_fill_with_partial_pages_at_both_ends():
    mem = Memory()
    start, n = SDRAM + 0x10, 3 * PAGE
    mem.fill(start, 0xA5A5A5A5, n)
    assert mem.resident_pages <= 2                    # only the two edge pages
    whole = mem.read(SDRAM, 5 * PAGE)
    assert whole[:0x10] == bytes(0x10)
    assert whole[0x10:0x10 + n] == b"\xA5" * n
    assert whole[0x10 + n:] == bytes(5 * PAGE - 0x10 - n)


def test_page_crossing_write_and_read():
    mem = Memory()
    mem.fill(SDRAM + PAGE, 0x11111111, PAGE)          # page 1 a fill page, page 0 empty
    mem.write(SDRAM + PAGE - 3, b"abcdef")            # crosses 0 -> 1
    assert mem.read(SDRAM + PAGE - 4, 8) == b"\0abcdef\x11"
    assert mem.read(SDRAM + 2 * PAGE - 2, 4) == b"\x11\x11\0\0"    # crosses 1 -> 2


def test_sdram_to_sysram_gap_is_not_contiguous():
    mem = Memory()
    with pytest.raises(MemoryFault):
        mem.read(SDRAM_END - 4, 8)


# --- faults and zero length ------------------------------------------------------------------

@pytest.mark.parametrize("addr", [
    0x00000000, 0x00400000, 0x5FFFFFFC, SDRAM_END, SDRAM_U + 0x08000000,
    0x80000000, SYSRAM + 0x8000, SYSRAM_U + 0x8000, RTR, RTR_U, 0xFFFFFFFC,
])
def test_unmapped_access_faults(addr):
    mem = Memory()
    with pytest.raises(MemoryFault):
        mem.read(addr, 4)
    with pytest.raises(MemoryFault):
        mem.write(addr, b"\0\0\0\0")
    with pytest.raises(MemoryFault):
        mem.fill(addr, 1, 4)


def test_a_faulting_write_writes_nothing():
    mem = Memory()
    mem.write(SDRAM_END - 4, b"keep")
    with pytest.raises(MemoryFault):
        mem.write(SDRAM_END - 4, b"overwrite")
    assert mem.read(SDRAM_END - 4, 4) == b"keep"
    with pytest.raises(MemoryFault):
        mem.fill(SDRAM_END - 8, 0xFFFFFFFF, 16)
    assert mem.read(SDRAM_END - 8, 8) == bytes(4) + b"keep"


def test_access_past_4_gib_faults():
    mem = Memory()
    with pytest.raises(MemoryFault):
        mem.read(0xFFFFFFFE, 4)


def test_zero_length_access():
    mem = Memory()
    assert mem.read(SDRAM, 0) == b""
    assert mem.read(SYSRAM_U + 0x100, 0) == b""
    mem.write(SDRAM + 8, b"")
    mem.fill(SDRAM + 8, 0xFFFFFFFF, 0)
    assert mem.read(SDRAM, 16) == bytes(16)
    assert mem.resident_pages == 0


# --- SarkHeap ----------------------------------------------------------------------------------

def heap_t(mem, base=HEAP_BASE):
    """heap_t {free, first, last, free_bytes}."""
    return struct.unpack("<4I", mem.read(base, 16))


def block_t(mem, blk):
    """block_t {next, free}."""
    return struct.unpack("<2I", mem.read(blk, 8))


@pytest.fixture
def mem():
    return Memory()


@pytest.fixture
def heap(mem):
    return SarkHeap(mem, HEAP_BASE, HEAP_TOP)


def test_fresh_sdram_heap(mem, heap):
    assert heap.max_free() == FULL
    assert heap.free_bytes == FULL
    first, last = HEAP_BASE + 16, HEAP_TOP - 8
    assert heap_t(mem) == (first, first, last, FULL)
    assert block_t(mem, first) == (last, 0)           # next = last, no next free block
    assert block_t(mem, last) == (0, 0)


def test_first_alloc_and_header_words(mem, heap):
    p = heap.alloc(100, 5, 0)
    assert p == 0x60240018                            # 16-byte heap_t + 8-byte block_t
    assert block_t(mem, p - 8) == (p + 100, 0xFFFF0000 + (5 << 8) + 0)
    rest = p + 100
    assert block_t(mem, rest) == (HEAP_TOP - 8, 0)
    assert heap_t(mem) == (rest, HEAP_BASE + 16, HEAP_TOP - 8, FULL - 108)
    q = heap.alloc(8, 7, 42)
    assert q == p + 100 + 8
    assert block_t(mem, q - 8)[1] == 0xFFFF0000 + (7 << 8) + 42


@pytest.mark.parametrize("size, used", [(1, 4), (3, 4), (4, 4), (5, 8), (99, 100), (100, 100)])
def test_sizes_round_to_words_plus_header(heap, size, used):
    p = heap.alloc(size, 1)
    q = heap.alloc(4, 1)
    assert q - p == used + 8
    assert heap.free_bytes == FULL - (used + 8) - 12


def test_bad_requests_return_zero(heap):
    assert heap.alloc(0, 1) == 0
    assert heap.alloc(4, 1, 256) == 0
    assert heap.alloc(FULL + 1, 1) == 0
    assert heap.alloc(0xFFFFFFFF, 1) == 0
    assert heap.max_free() == FULL


def test_alloc_of_the_whole_heap(mem, heap):
    p = heap.alloc(FULL, 1)
    assert p == HEAP_BASE + 24
    assert heap.max_free() == 0
    assert heap_t(mem)[0] == 0                        # free list empty
    assert heap.alloc(4, 1) == 0
    assert heap.free(p)
    assert heap.max_free() == FULL


def test_first_fit_not_best_fit(heap):
    a = heap.alloc(200, 1)
    heap.alloc(16, 1)                                 # keeps the holes apart
    c = heap.alloc(48, 1)
    heap.alloc(16, 1)
    heap.free(a)                                      # 200-byte hole, lower
    heap.free(c)                                      # 48-byte hole, higher
    assert heap.alloc(40, 2) == a                     # best fit would take c


def _hole(heap, usable):
    """A free block with ``usable`` bytes between two allocated blocks."""
    heap.alloc(16, 1)
    h = heap.alloc(usable, 1)
    nb = heap.alloc(16, 1)
    heap.free(h)
    return h, nb


def test_split_never_leaves_a_zero_size_fragment(mem, heap):
    h, nb = _hole(heap, 100)
    # 92 + 8 = 100: what is left (8 bytes) is a bare block_t -> no split
    assert heap.alloc(92, 3) == h
    assert block_t(mem, h - 8)[0] == nb - 8           # the block keeps all 100 bytes
    assert heap.block_size(h) == 100
    assert heap_t(mem)[0] == nb + 16                  # free list: the tail block only


def test_split_leaves_a_fragment_with_room(mem, heap):
    h, nb = _hole(heap, 100)
    # 88 + 8 = 96 < 100: split, leaving a 4-byte block
    assert heap.alloc(88, 3) == h
    frag = h + 88
    assert block_t(mem, h - 8)[0] == frag
    assert block_t(mem, frag)[0] == nb - 8
    assert heap.alloc(4, 3) == frag + 8               # first fit finds it


def test_free_list_is_linked_through_block_free_in_address_order(mem, heap):
    a = heap.alloc(64, 1)
    heap.alloc(16, 1)
    c = heap.alloc(64, 1)
    tail = heap.alloc(16, 1) + 16
    heap.free(c)
    heap.free(a)
    assert heap_t(mem)[0] == a - 8
    assert block_t(mem, a - 8) == (a + 64, c - 8)
    assert block_t(mem, c - 8) == (c + 64, tail)
    assert block_t(mem, tail) == (HEAP_TOP - 8, 0)


def test_free_merges_with_both_neighbours(mem, heap):
    a, b, c = heap.alloc(100, 1), heap.alloc(200, 1), heap.alloc(300, 1)
    heap.free(a)
    heap.free(c)                                      # merges with the tail
    assert block_t(mem, c - 8) == (HEAP_TOP - 8, 0)
    assert heap.max_free() == FULL - (100 + 8) - (200 + 8)
    heap.free(b)                                      # a + b + (c + tail)
    assert heap.max_free() == FULL
    assert heap.free_bytes == FULL
    assert heap_t(mem) == (HEAP_BASE + 16, HEAP_BASE + 16, HEAP_TOP - 8, FULL)
    assert block_t(mem, HEAP_BASE + 16) == (HEAP_TOP - 8, 0)


def test_free_of_something_not_allocated(heap):
    p = heap.alloc(16, 1)
    assert heap.free(p)
    assert not heap.free(p)
    assert not heap.free(p + 4)
    assert heap.max_free() == FULL


def test_free_bytes_follows_sark_accounting(heap):
    # sark_xalloc subtracts the rounded request + 8, sark_xfree adds the whole
    # block (next - block); when a block is not split the two differ.
    h, _ = _hole(heap, 100)
    before = heap.free_bytes
    p = heap.alloc(92, 3)
    assert p == h
    assert heap.free_bytes == before - 100
    heap.free(p)
    assert heap.free_bytes == before + 8


def test_free_id_counts_blocks(heap):
    mine = [heap.alloc(32, 7) for _ in range(3)]
    other = heap.alloc(32, 8)
    heap.alloc(32, 7, 9)
    assert heap.free_id(7) == 4
    assert heap.free_id(7) == 0
    assert heap.block_size(other) == 32
    assert all(heap.block_size(p) is None for p in mine)
    assert heap.free_id(8) == 1
    assert heap.max_free() == FULL


def test_tags(mem):
    tag_table = 0x67844000
    heap = SarkHeap(mem, HEAP_BASE, HEAP_TOP, alloc_tag_base=tag_table)
    p = heap.alloc(64, 17, 3)
    assert p
    assert heap.alloc(64, 17, 3) == 0                 # (app, tag) already allocated
    assert heap.alloc(8, 17, 3) == 0
    q = heap.alloc(64, 18, 3)                         # same tag, other app
    assert q not in (0, p)
    assert heap.tag_ptr(17, 3) == p
    assert heap.tag_ptr(18, 3) == q
    assert heap.tag_ptr(17, 4) == 0
    assert u32(mem, tag_table + 4 * ((17 << 8) + 3)) == p       # sv->alloc_tag[entry]
    assert u32(mem, tag_table + 4 * ((18 << 8) + 3)) == q
    heap.free(p)
    assert heap.tag_ptr(17, 3) == 0
    assert u32(mem, tag_table + 4 * ((17 << 8) + 3)) == 0
    assert heap.alloc(64, 17, 3) == p
    # untagged blocks never occupy the tag table
    heap.alloc(64, 17, 0)
    heap.alloc(64, 17, 0)
    assert heap.tag_ptr(17, 0) == 0


def test_sysram_heap_max_free(mem):
    base, top = 0xE5000100 + 4096, 0xE5007000
    h = SarkHeap(mem, base, top)
    assert h.max_free() == top - base - 32
    assert mem.read(0xF5000100 + 4096, 4) == struct.pack("<I", base + 16)


def test_holds_only_inside_one_allocated_block(heap):
    a = heap.alloc(100, 1)
    b = heap.alloc(64, 2)
    assert heap.holds(a, 100) and heap.holds(a + 96, 4) and heap.holds(b, 64)
    assert not heap.holds(a - 8, 8)                 # the block header
    assert not heap.holds(a, 101)                   # runs into b's header
    assert not heap.holds(a + 50, 100)
    assert not heap.holds(b + 64, 4)                # the free space after b
    heap.free(a)
    assert not heap.holds(a, 4)
    assert not heap.holds(0xE5007880, 4)


def test_pinned_sdram_is_what_every_access_sees_and_goes_back_on_unpin():
    """Memory.pin: a range held as one array (a compiled kernel writes it directly);
    reads, writes and fills through the address map see it, pages wholly under it are
    not kept twice, another pin over it is refused, unpin puts the bytes back."""
    mem = Memory()
    base = 0x61000000
    mem.write(base + 0xFF0, b"before")                      # a page only partly pinned
    mem.fill(base + 0x2000, 0x11223344, 0x1000)            # a FILL page wholly under it
    arr = mem.pin(base + 0xFF8, 0x3000)
    assert bytes(arr[:0]) == b"" and mem.read(base + 0xFF0, 6) == b"before"
    assert arr[0x2000 - 0xFF8:0x2000 - 0xFF8 + 4].tobytes() == bytes.fromhex("44332211")
    assert 2 not in mem._pages                               # held by the pin now
    arr[8:12] = np.frombuffer(b"abcd", np.uint8)            # the kernel writes
    assert mem.read(base + 0x1000, 4) == b"abcd"
    assert mem.read(0x71001000, 4) == b"abcd"                # through the alias too
    mem.write(base + 0x1004, b"host")                        # the host writes
    assert arr[12:16].tobytes() == b"host"
    with pytest.raises(MemoryFault):
        mem.pin(base + 0x1000, 16)                           # overlapping
    other = np.zeros(0x3000, np.uint8)
    other[:] = arr
    mem.repin(base + 0xFF8, other)                           # moved into another array
    other[16:20] = np.frombuffer(b"move", np.uint8)
    assert mem.read(base + 0x1008, 4) == b"move"
    mem.unpin(base + 0xFF8)
    assert mem.read(base + 0xFF0, 28) == b"before" + bytes(10) + b"abcdhostmove"
    assert mem.read(base + 0x2000, 4) == bytes.fromhex("44332211")
    assert mem.pin(base + 0x1000, 16) is not None            # free to pin again
