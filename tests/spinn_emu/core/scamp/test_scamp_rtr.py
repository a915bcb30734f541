"""CMD_RTR ops 0-3 (protocols §3.4.6, §8.1 load_multicast_routes; SARK
sark_hw.c rtr_mc_init / rtr_mc_clear / rtr_mc_load / rtr_fr_set)."""
import struct

import pytest

CMD_READ, CMD_WRITE, CMD_ALLOC, CMD_RTR = 2, 3, 28, 29
RC_OK, RC_ARG = 0x80, 0x84
ALLOC_RTR = 3
SDRAM_SYS = 0x67800000
SV = 0xF5007F00
RTR = 0xE1000000
ROUTE_RAM, KEY_CAM, MASK_CAM = RTR + 0x4000, RTR + 0x8000, RTR + 0xC000


def rtr_a1(op, app_id=0, count=0):
    return (count << 16) | (app_id << 8) | op


def words(scp, addr, n):
    out = []
    for off in range(0, 4 * n, 256):
        k = min(256, 4 * n - off)
        r = scp.call(CMD_READ, addr + off, k, 2)
        assert r.rc == RC_OK
        out += struct.unpack(f"<{k // 4}I", r.data)
    return out


def copy_entries(scp, first, n):
    """``n`` 16-byte entries of sv->rtr_copy from ``first``, as the clients read it."""
    base = words(scp, SV + 0xD4, 1)[0]
    raw = b"".join(struct.pack("<I", w) for w in words(scp, base + 16 * first, 4 * n))
    return [raw[16 * i:16 * i + 16] for i in range(n)]


ENTRIES = [  # (key, mask, route): links 0-5, cores at bit 6 + p
    (0x00010000, 0xFFFF0000, 1 << 0),
    (0x00020000, 0xFFFF0000, (1 << 6 + 1) | (1 << 6 + 17)),
    (0x00030000, 0xFFFFFF00, (1 << 2) | (1 << 5) | (1 << 6 + 3)),
]


def write_table(scp, entries, addr=SDRAM_SYS):
    """The table spinnman / rig write: {next = i, free = 0, route, key, mask}, then
    a terminating all-0xFF entry (protocols §3.4.6)."""
    raw = b"".join(struct.pack("<2H3I", i, 0, r, k, m) for i, (k, m, r) in enumerate(entries))
    raw += b"\xFF" * 16
    for off in range(0, len(raw), 256):
        chunk = raw[off:off + 256]
        assert scp.call(CMD_WRITE, addr + off, len(chunk), 2, data=chunk).rc == RC_OK


def load(scp, app_id=21, entries=ENTRIES):
    write_table(scp, entries)
    base = scp.call(CMD_ALLOC, (app_id << 8) | ALLOC_RTR, len(entries), n_args=1).arg1
    assert base >= 1
    r = scp.call(CMD_RTR, rtr_a1(2, app_id, len(entries)), SDRAM_SYS, base)
    assert (r.rc, r.payload_len) == (RC_OK, 0)
    return base


def test_fresh_copy_table_shows_no_routes(scp):
    # spinnman get_multicast_routes: 1024 x 16 bytes at sv->rtr_copy, skip route >= 0xFF000000
    for raw in copy_entries(scp, 0, 1024):
        _app, route, key, mask = struct.unpack("<2xBxIII", raw)
        assert (route, key, mask) == (0xFF000000, 0xFFFFFFFF, 0)


def test_load_puts_entries_at_next_plus_offset(scp):
    scp.call(CMD_ALLOC, (9 << 8) | ALLOC_RTR, 7, n_args=1)        # push the base up
    base = load(scp)
    assert base == 8
    n = len(ENTRIES)
    assert words(scp, KEY_CAM + 4 * base, n) == [k for k, _, _ in ENTRIES]
    assert words(scp, MASK_CAM + 4 * base, n) == [m for _, m, _ in ENTRIES]
    assert words(scp, ROUTE_RAM + 4 * base, n) == [r for _, _, r in ENTRIES]
    # neighbours untouched
    assert words(scp, KEY_CAM + 4 * (base - 1), 1) == [0xFFFFFFFF]
    assert words(scp, KEY_CAM + 4 * (base + n), 1) == [0xFFFFFFFF]


def test_load_keeps_the_app_id_in_the_copy_table(scp):
    base = load(scp, app_id=21)
    for (key, mask, route), raw in zip(ENTRIES, copy_entries(scp, base, len(ENTRIES))):
        _next, _free, c_route, c_key, c_mask = struct.unpack("<2H3I", raw)
        assert (c_key, c_mask) == (key, mask)
        # sark_hw.c rtr_mc_set: the copy keeps the 24-bit route; the app_id
        # goes in the free field (protocols §3.4.6 said route bits 31:24)
        assert c_route == route
        assert c_route < 0xFF000000                    # spinnman / rig: "in use"


def test_copy_free_field_carries_the_app_id_clients_read(scp):
    # sark_hw.c rtr_mc_set (spinnaker_tools 813bfef): copy->free = 0x8000 +
    # (virt_cpu << 8) + app_id; spinnman GetMultiCastRoutesProcess unpacks
    # '<2xBxIII' (app_id = low byte of free) and rig unpack_routing_table_entry
    # takes app_id = free & 0xff.
    base = load(scp, app_id=21)
    for raw in copy_entries(scp, base, len(ENTRIES)):
        app_id, _route, _key, _mask = struct.unpack("<2xBxIII", raw)
        assert app_id == 21


def test_load_refuses_entries_past_the_table(scp):
    write_table(scp, ENTRIES)
    r = scp.call(CMD_RTR, rtr_a1(2, 21, 3), SDRAM_SYS, 1022)       # 1022 + 2 >= 1024
    assert r.rc == RC_ARG
    r = scp.call(CMD_RTR, rtr_a1(2, 21, 1025), SDRAM_SYS, 0)
    assert r.rc == RC_ARG


def test_clear_and_init(scp, chip):
    base = load(scp)
    r = scp.call(CMD_RTR, rtr_a1(1, 0, 2), base)                    # clear 2 from base
    assert (r.rc, r.payload_len) == (RC_OK, 0)
    assert words(scp, KEY_CAM + 4 * base, 3) == [0xFFFFFFFF, 0xFFFFFFFF, ENTRIES[2][0]]
    assert words(scp, MASK_CAM + 4 * base, 2) == [0, 0]
    c = [struct.unpack("<2H3I", e) for e in copy_entries(scp, base, 2)]
    assert [(e[2], e[3], e[4]) for e in c] == [(0xFF000000, 0xFFFFFFFF, 0)] * 2
    assert scp.call(CMD_RTR, rtr_a1(1, 0, 2), 1023).rc == RC_ARG     # 1023 + 2 > 1024
    r = scp.call(CMD_RTR, rtr_a1(0))                                 # init
    assert (r.rc, r.payload_len) == (RC_OK, 0)
    assert words(scp, KEY_CAM + 4 * base, 3) == [0xFFFFFFFF] * 3
    assert chip.mc.max_free() == 1023                                # allocator reset
    assert scp.call(CMD_ALLOC, (4 << 8) | ALLOC_RTR, 1023, n_args=1).arg1 == 1


def test_fixed_route_set_and_read(scp):
    route = (1 << 3) | (1 << 6 + 2)                  # link W, core 2
    r = scp.call(CMD_RTR, rtr_a1(3), route)
    assert (r.rc, r.payload_len) == (RC_OK, 0)
    r = scp.call(CMD_RTR, rtr_a1(3), 0x80000000, n_args=1)
    assert (r.rc, r.payload_len, r.arg1) == (RC_OK, 4, route)
    assert words(scp, RTR + 0x84, 1) == [route]      # RTR_FR (identity v2p map)
    assert words(scp, SV + 0xF4, 1) == [route]       # sv->fr_copy


@pytest.mark.parametrize("op", [4, 5, 255])
def test_unknown_rtr_op_is_rc_arg(scp, op):
    assert scp.call(CMD_RTR, rtr_a1(op)).rc == RC_ARG
