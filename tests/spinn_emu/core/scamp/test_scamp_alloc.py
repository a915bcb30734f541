"""CMD_ALLOC ops 0-7 (protocols §3.4.5; SARK sark_alloc.c semantics)."""
import struct

import pytest

CMD_READ, CMD_ALLOC = 2, 28
RC_OK, RC_ARG = 0x80, 0x84
(ALLOC_SDRAM, FREE_SDRAM, FREE_SDRAM_ID, ALLOC_RTR, FREE_RTR, FREE_RTR_ID, SDRAM_SPACE,
 HEAP_TAG_PTR) = range(8)
TAG_RETRY = 4

USER_SDRAM = 0x60240000
FIRST_PTR = USER_SDRAM + 16 + 8               # heap_t + block_t
FULL = 123_469_792
SV = 0xF5007F00


def a1(op, app_id=0, flags=0):
    return (flags << 16) | (app_id << 8) | op


def alloc(scp, size, app_id=1, tag=0, flags=0):
    r = scp.call(CMD_ALLOC, a1(ALLOC_SDRAM, app_id, flags), size, tag, n_args=1)
    assert r.rc == RC_OK and r.payload_len == 4
    return r.arg1


def space(scp):
    r = scp.call(CMD_ALLOC, a1(SDRAM_SPACE), n_args=2)
    assert r.rc == RC_OK and r.payload_len == 8
    return r.args


def word(scp, addr):
    return struct.unpack("<I", scp.call(CMD_READ, addr, 4, 2).data)[0]


def test_sdram_alloc_and_headers(scp):
    assert space(scp) == (FULL, FULL)
    p = alloc(scp, 100, app_id=5)
    assert p == FIRST_PTR
    q = alloc(scp, 10, app_id=5, tag=3)
    assert q == p + 100 + 8                           # 100 + block_t
    r = alloc(scp, 1, app_id=6)
    assert r == q + 12 + 8                            # 10 rounds up to 12
    # block_t {next, free} before each pointer; free = 0xFFFF0000 + app << 8 + tag
    assert (word(scp, p - 8), word(scp, p - 4)) == (q - 8, 0xFFFF0500)
    assert (word(scp, q - 8), word(scp, q - 4)) == (r - 8, 0xFFFF0503)
    assert word(scp, r - 4) == 0xFFFF0600
    used = (100 + 8) + (12 + 8) + (4 + 8)
    assert space(scp) == (FULL - used, FULL - used)
    # the heap root the clients find through sv->sdram_heap (sv + 0x4c)
    assert word(scp, SV + 0x4C) == USER_SDRAM
    assert word(scp, USER_SDRAM + 12) == FULL - used


def test_alloc_failures_return_zero(scp):
    assert alloc(scp, 0) == 0
    assert alloc(scp, FULL + 1) == 0
    assert alloc(scp, 0xFFFFFFF0) == 0
    assert alloc(scp, 64, tag=256) == 0
    assert space(scp) == (FULL, FULL)


def test_alloc_of_exactly_the_largest_block(scp):
    assert alloc(scp, FULL) == FIRST_PTR              # the size INFO / SDRAM_SPACE report
    assert space(scp)[1] == 0
    assert alloc(scp, 4) == 0
    assert scp.call(CMD_ALLOC, a1(FREE_SDRAM), FIRST_PTR).rc == RC_OK
    assert space(scp)[1] == FULL
    assert alloc(scp, 100) == FIRST_PTR


def test_free_and_free_id(scp):
    ps = [alloc(scp, 64, app_id=9) for _ in range(3)] + [alloc(scp, 64, app_id=10)]
    r = scp.call(CMD_ALLOC, a1(FREE_SDRAM), ps[1], n_args=0)
    assert (r.rc, r.payload_len) == (RC_OK, 0)        # no payload
    assert alloc(scp, 64, app_id=11) == ps[1]         # first fit reuses the hole
    r = scp.call(CMD_ALLOC, a1(FREE_SDRAM_ID, 9), n_args=1)
    assert (r.rc, r.payload_len, r.arg1) == (RC_OK, 4, 2)
    assert scp.call(CMD_ALLOC, a1(FREE_SDRAM_ID, 9), n_args=1).arg1 == 0
    assert scp.call(CMD_ALLOC, a1(FREE_SDRAM_ID, 11), n_args=1).arg1 == 1
    assert scp.call(CMD_ALLOC, a1(FREE_SDRAM_ID, 10), n_args=1).arg1 == 1
    assert space(scp) == (FULL, FULL)                 # everything merged back


def test_tags_and_tag_ptr(scp):
    p = alloc(scp, 256, app_id=17, tag=200)
    assert p
    assert alloc(scp, 256, app_id=17, tag=200) == 0   # (app, tag) in use
    assert alloc(scp, 256, app_id=18, tag=200) not in (0, p)
    r = scp.call(CMD_ALLOC, a1(HEAP_TAG_PTR, 17), 200, n_args=1)
    assert (r.rc, r.payload_len, r.arg1) == (RC_OK, 4, p)
    assert scp.call(CMD_ALLOC, a1(HEAP_TAG_PTR, 17), 201, n_args=1).arg1 == 0
    scp.call(CMD_ALLOC, a1(FREE_SDRAM), p)
    assert scp.call(CMD_ALLOC, a1(HEAP_TAG_PTR, 17), 200, n_args=1).arg1 == 0
    assert alloc(scp, 256, app_id=17, tag=200) == p   # the tag is free again


def test_alloc_tag_retry_returns_the_old_block_for_the_same_size(scp):
    p = alloc(scp, 1024, app_id=30, tag=5, flags=TAG_RETRY)
    assert p
    assert alloc(scp, 1024, app_id=30, tag=5, flags=TAG_RETRY) == p
    assert alloc(scp, 1024, app_id=30, tag=5) == 0            # no retry flag
    assert alloc(scp, 2048, app_id=30, tag=5, flags=TAG_RETRY) == 0   # other size
    assert alloc(scp, 512, app_id=30, tag=5, flags=TAG_RETRY) == 0
    assert space(scp)[0] == FULL - 1024 - 8                   # nothing new taken


def test_router_alloc_free_and_free_id(scp, chip):
    r = scp.call(CMD_ALLOC, a1(ALLOC_RTR, 3), 10, n_args=1)
    assert (r.rc, r.payload_len, r.arg1) == (RC_OK, 4, 1)     # entries from 1
    assert scp.call(CMD_ALLOC, a1(ALLOC_RTR, 3), 5, n_args=1).arg1 == 11
    assert scp.call(CMD_ALLOC, a1(ALLOC_RTR, 4), 2, n_args=1).arg1 == 16
    assert scp.call(CMD_ALLOC, a1(ALLOC_RTR, 4), 0, n_args=1).arg1 == 0
    assert scp.call(CMD_ALLOC, a1(ALLOC_RTR, 4), 1024, n_args=1).arg1 == 0
    assert chip.mc.max_free() == 1023 - 17
    r = scp.call(CMD_ALLOC, a1(FREE_RTR), 11, 0)
    assert (r.rc, r.payload_len) == (RC_OK, 0)
    assert scp.call(CMD_ALLOC, a1(ALLOC_RTR, 5), 4, n_args=1).arg1 == 11   # first fit
    r = scp.call(CMD_ALLOC, a1(FREE_RTR_ID, 3), 1, n_args=1)
    assert (r.rc, r.payload_len, r.arg1) == (RC_OK, 4, 1)
    assert scp.call(CMD_ALLOC, a1(FREE_RTR_ID, 3), 1, n_args=1).arg1 == 0
    assert scp.call(CMD_ALLOC, a1(FREE_RTR_ID, 4), 1, n_args=1).arg1 == 1
    assert scp.call(CMD_ALLOC, a1(FREE_RTR_ID, 5), 1, n_args=1).arg1 == 1
    assert chip.mc.max_free() == 1023


def test_free_rtr_with_clear_resets_the_entries(scp, chip):
    base = scp.call(CMD_ALLOC, a1(ALLOC_RTR, 3), 4, n_args=1).arg1
    for i in range(4):
        chip.mc.set(base + i, 0x100 + i, 0xFFFFFFFF, 1 << 6, 3)
    scp.call(CMD_ALLOC, a1(FREE_RTR), base, 1)
    assert list(chip.mc.key[base:base + 4]) == [0xFFFFFFFF] * 4
    assert list(chip.mc.mask[base:base + 4]) == [0] * 4
    assert list(chip.mc.copy["route"][base:base + 4]) == [0xFF000000] * 4


@pytest.mark.parametrize("op", [8, 9, 255])
def test_unknown_alloc_op_is_rc_arg(scp, op):
    r = scp.call(CMD_ALLOC, a1(op, 1), 16, 0)
    assert (r.rc, r.payload_len) == (RC_ARG, 0)
