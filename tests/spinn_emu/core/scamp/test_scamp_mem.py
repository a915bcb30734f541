"""CMD_READ / CMD_WRITE / CMD_FILL (protocols §3.4.2, §3.4.3, §7, §9 item 8)."""
import os
import struct

import pytest

CMD_READ, CMD_WRITE, CMD_FILL = 2, 3, 5
RC_OK, RC_ARG = 0x80, 0x84
BYTE, HALF, WORD = 0, 1, 2

SV = 0xF5007F00
P2P = 0xE1010000


def test_read_sv_p2p_addr_and_dims(scp):
    r = scp.call(CMD_READ, SV, 4, WORD)
    assert r.rc == RC_OK
    assert r.payload_len == 4                       # data starts right after seq
    p2p_addr, p2p_dims = struct.unpack("<HH", r.data)
    assert p2p_addr == (1 << 8) | 1
    r = scp.call(CMD_READ, SV + 2, 2, HALF)         # what spinnman / rig read
    assert r.data == bytes([2, 2])                  # height, width


def test_read_sv_through_both_aliases(scp):
    a = scp.call(CMD_READ, 0xF5007F00, 256, WORD).data
    b = scp.call(CMD_READ, 0xE5007F00, 256, WORD).data
    assert len(a) == 256 and a[:0xC0] == b[:0xC0]   # clock fields may tick later on
    assert struct.unpack_from("<I", a, 0xC8)[0] == 0x67800000      # sdram_sys
    assert struct.unpack_from("<I", a, 0xCC)[0] == 0xE5007000      # vcpu_base
    assert a[0xBC] == 18                                           # num_cpus
    assert a[0x94:0x94 + 18] == bytes(range(18))                   # p2v map


def test_write_then_read_back_across_sdram_aliases(scp):
    data = os.urandom(256)
    r = scp.call(CMD_WRITE, 0x70100000, 256, WORD, data=data)
    assert (r.rc, r.payload_len) == (RC_OK, 0)
    assert scp.call(CMD_READ, 0x60100000, 256, WORD).data == data
    assert scp.call(CMD_READ, 0x60100001, 7, BYTE).data == data[1:8]
    assert scp.call(CMD_READ, 0x70100002, 6, HALF).data == data[2:8]


def test_p2p_table_readable_at_e1010000(scp):
    # the P2P column the clients read (protocols §7.3), seen from (1,1)
    col0 = struct.unpack("<I", scp.call(CMD_READ, P2P, 4, WORD).data)[0]
    assert col0 & 7 == 4                            # (0,0): SW
    assert (col0 >> 3) & 7 == 3                     # (0,1): W
    assert col0 >> 6 == 0x00DB6DB6 >> 6             # y >= 2: none
    col1 = struct.unpack("<I", scp.call(CMD_READ, P2P + 128, 4, WORD).data)[0]
    assert col1 & 7 in (2, 5)                       # (1,0): N or S (both reach it)
    assert (col1 >> 3) & 7 == 7                     # (1,1): this chip


@pytest.mark.parametrize("addr, length, typ", [
    (0x60000000, 257, BYTE),         # longer than SDP_BUF_SIZE (256 bytes sent)
    (0x60000000, 4, 3),              # type > 2
    (0x60000002, 4, WORD),           # word access, unaligned address
    (0x60000000, 6, WORD),           # word access, length not whole words
    (0x60000001, 2, HALF),           # half access, odd address
    (0x60000000, 3, HALF),           # half access, odd length
    (0x00000000, 4, WORD),           # nothing mapped at ITCM in the emulator
    (0x68000000, 4, WORD),           # past SDRAM
    (0x67FFFFFC, 8, WORD),           # runs off the end of SDRAM
    (0xE5008000, 4, WORD),           # past SysRAM
])
def test_read_and_write_argument_checks(scp, addr, length, typ):
    r = scp.call(CMD_READ, addr, length, typ)
    assert (r.rc, r.payload_len) == (RC_ARG, 0)
    r = scp.call(CMD_WRITE, addr, length, typ, data=bytes(range(min(length, 256))))
    assert (r.rc, r.payload_len) == (RC_ARG, 0)


def test_failed_write_changes_nothing(scp, chip):
    chip.mem.write(0x67FFFFFC, b"\x11\x22\x33\x44")
    r = scp.call(CMD_WRITE, 0x67FFFFFC, 8, WORD, data=b"\xAA" * 8)
    assert r.rc == RC_ARG
    assert chip.mem.read(0x67FFFFFC, 4) == b"\x11\x22\x33\x44"


def test_write_with_missing_data_is_refused(scp, chip):
    r = scp.call(CMD_WRITE, 0x60200000, 16, WORD, data=b"\x55" * 8)
    assert r.rc != RC_OK
    assert chip.mem.read(0x60200000, 16) == bytes(16)


def test_zero_length_read_write_fill(scp, chip):
    r = scp.call(CMD_READ, 0x60000000, 0, WORD)
    assert (r.rc, r.payload_len) == (RC_OK, 0)
    assert scp.call(CMD_WRITE, 0x60000000, 0, BYTE).rc == RC_OK
    assert scp.call(CMD_FILL, 0x60000000, 0xFFFFFFFF, 0).rc == RC_OK
    assert chip.mem.read(0x60000000, 8) == bytes(8)


def test_byte_reads_at_any_alignment(scp, chip):
    chip.mem.write(0x60000FFD, b"abcdef")           # crosses a 4 KiB page
    assert scp.call(CMD_READ, 0x60000FFD, 6, BYTE).data == b"abcdef"


def test_fill_word_over_a_large_range(scp, chip):
    before = chip.mem.resident_pages
    n = 8 << 20
    r = scp.call(CMD_FILL, 0x60400000, 0xDEADBEEF, n)
    assert (r.rc, r.payload_len) == (RC_OK, 0)
    assert chip.mem.resident_pages == before        # no page per 4 KiB
    pat = struct.pack("<I", 0xDEADBEEF)
    for off in (0, 4096, n // 2 + 12, n - 256):
        assert scp.call(CMD_READ, 0x60400000 + off, 256, WORD).data == pat * 64
    assert scp.call(CMD_READ, 0x60400000 + n, 4, WORD).data == bytes(4)
    assert scp.call(CMD_READ, 0x60400000 - 4, 4, WORD).data == bytes(4)


def test_fill_through_the_unbuffered_alias(scp, chip):
    assert scp.call(CMD_FILL, 0x70000010, 0x01020304, 8).rc == RC_OK
    assert chip.mem.read(0x6000000C, 16) == bytes(4) + b"\x04\x03\x02\x01" * 2 + bytes(4)


@pytest.mark.parametrize("addr, n", [(0x60000002, 8), (0x60000000, 6)])
def test_fill_must_be_word_aligned(scp, chip, addr, n):
    assert scp.call(CMD_FILL, addr, 0xFFFFFFFF, n).rc == RC_ARG
    assert chip.mem.read(0x60000000, 16) == bytes(16)


def test_fill_into_unmapped_memory(scp, chip):
    assert scp.call(CMD_FILL, 0x67FFFFF0, 0x12345678, 32).rc == RC_ARG
    assert chip.mem.read(0x67FFFFF0, 16) == bytes(16)
