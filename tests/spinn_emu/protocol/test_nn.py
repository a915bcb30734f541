"""NN keys, SARK checksums and flood-fill region words (protocols §3.4.9, §6)."""
import collections
import collections.abc
import inspect
import random

import pytest

from spinn_emu.consts import NnCmd
from spinn_emu.protocol.nn import (
    NnKey, chip_in_region, chksum_32, chksum_64, level_addrs, next_id, nn_add_checksum,
    nn_checksum_ok, nn_key, region_for_chip, sig0_payload, split_fwd_rty, split_nn_key,
    split_region, split_sig0_payload)
from spinn_emu.protocol.scp import signal_word, split_signal_word


def _rig():
    """rig 2.4.1 on Python 3.11 needs two shims before import."""
    if not hasattr(inspect, "getargspec"):
        inspect.getargspec = lambda f: tuple(inspect.getfullargspec(f))[:4]
    if not hasattr(collections, "Iterable"):
        collections.Iterable = collections.abc.Iterable
    from rig.machine_control import regions
    return regions


def nibble_model(value, n_nibbles):
    """Independent model of SARK's checksum: ones'-complement sum of the nibbles,
    complemented, in bits 31:28 (sark.h: "4-bit ones-complement checksum")."""
    s = sum((value >> (4 * i)) & 0xF for i in range(n_nibbles))
    while s > 0xF:
        s = (s & 0xF) + (s >> 4)
    return ((~s) & 0xF) << 28


# --- checksums -------------------------------------------------------------------

EDGES = [0, 0xFFFFFFFF, 0x80000000, 0x0000000F, 0xF0000000, 0x11111111, 0x0F0F0F0F]


def test_chksum_64_matches_nibble_model():
    rng = random.Random(11)
    pairs = [(a, b) for a in EDGES for b in EDGES]
    pairs += [(rng.getrandbits(32), rng.getrandbits(32)) for _ in range(3000)]
    for a, b in pairs:
        assert chksum_64(a, b) == nibble_model((b << 32) | a, 16), (hex(a), hex(b))


def test_chksum_32_matches_nibble_model():
    rng = random.Random(12)
    for a in EDGES + [rng.getrandbits(32) for _ in range(3000)]:
        assert chksum_32(a) == nibble_model(a, 8), hex(a)


def test_golden_checksums_by_hand():
    # key 0x06000000 (FFS opcode only), data 0: nibble sum 6 -> ~6 = 9
    assert chksum_64(0x06000000, 0) == 0x90000000
    assert nn_add_checksum(0x06000000, 0) == 0x96000000
    # all zero: sum 0 -> ~0 = 0xF
    assert chksum_64(0, 0) == 0xF0000000
    # a valid packet sums to "negative zero" (0xF) and checks to 0
    assert chksum_64(0x96000000, 0) == 0
    # spinnman AppStop: arg1 0x003F0000 (SIG0, forward 0x3F), arg2 0x5002FF11, SCAMP
    # adds id 1 (next_id from last_id 0 -> key bits 7:1 = 1 -> 0x02):
    # nibbles 3+F+2 = 20, 5+2+F+F+1+1 = 39; 59 = 0x3B -> 3+B = 0xE -> ~0xE = 0x1
    assert nn_add_checksum(0x003F0002, 0x5002FF11) == 0x103F0002
    assert nn_checksum_ok(0x103F0002, 0x5002FF11)


def test_checksum_round_trip_and_detection():
    rng = random.Random(13)
    for _ in range(2000):
        key = rng.getrandbits(28) & ~1
        data = rng.getrandbits(32)
        k = nn_add_checksum(key | (rng.getrandbits(4) << 28), data)   # old sum overwritten
        assert k & 0x0FFFFFFF == key
        assert nn_checksum_ok(k, data)
        # a single-bit error in the key body or data is always detected
        bit = rng.randrange(28)
        assert not nn_checksum_ok(k ^ (1 << bit), data)
        assert not nn_checksum_ok(k, data ^ (1 << rng.randrange(32)))


# --- NN keys ---------------------------------------------------------------------

def test_nn_key_layout():
    # 27:24 opcode | 23:16 forward | 15:8 retry | 7:1 id | 0 reply
    assert nn_key(NnCmd.NN_CMD_FFS, 0x3F, 0x18, 5) == 0x063F180A
    assert split_nn_key(0x103F0002) == NnKey(0x1, 0, 0x3F, 0, 1, 0)
    assert split_nn_key(0x00000001).reply == 1        # peek/poke reply (pkt_nn_int: key & 1)
    rng = random.Random(14)
    for _ in range(200):
        op, fwd, rty, ident = rng.randrange(16), rng.randrange(256), rng.randrange(256), \
            rng.randrange(128)
        k = nn_key(op, fwd, rty, ident)
        assert k == (op << 24) | (fwd << 16) | (rty << 8) | (ident << 1)
        assert split_nn_key(k) == NnKey(0, op, fwd, rty, ident, 0)


def test_next_id_wraps_1_to_127():
    assert next_id(0) == 1
    assert next_id(126) == 127
    assert next_id(127) == 1
    assert next_id(1) << 1 == 4


def test_split_fwd_rty():
    # rig FFS/FFCS/FFE arg3: 0x80000000 (add id) | 0x3F << 8 (all links) | 0x18 (delay 24 us)
    assert split_fwd_rty(0x80003F18) == (0x3F, 0x18, 0)
    # spinnman AppStop arg3 0x80003F00
    assert split_fwd_rty(0x80003F00) == (0x3F, 0, 0)
    assert split_fwd_rty(0x0000_3E_1B) == (0x3E, 0x18, 3)


def test_sig0_payload_of_app_stop():
    # spinnman AppStop arg2 = 5 << 28 | STOP(2) << 16 | 0xFF << 8 | app_id
    data = sig0_payload(5, signal_word(2, 0xFF, 17))
    assert data == 0x5002FF11
    op, word = split_sig0_payload(data)
    assert op == 5 and split_signal_word(word) == (2, 0xFF, 17)


# --- regions ---------------------------------------------------------------------

def spec_in_region(x, y, region):
    """protocols §3.4.9, written out independently of nn.py."""
    bitmap = region & 0xFFFF
    if bitmap == 0:
        return True
    level = (region >> 16) & 3
    x_base, y_base = region >> 24, (region >> 16) & 0xFC
    shift = 6 - 2 * level
    low = (4 << shift) - 1
    return ((x & ~low) == x_base and (y & ~low) == y_base
            and bool(bitmap >> (((x >> shift) & 3) + 4 * ((y >> shift) & 3)) & 1))


def test_region_for_chip_matches_rig():
    regions = _rig()
    coords = [(x, y) for x in range(0, 256, 7) for y in range(0, 256, 11)] + \
        [(x, y) for x in range(4) for y in range(4)]
    for x, y in coords:
        for level in range(4):
            assert region_for_chip(x, y, level) == regions.get_region_for_chip(x, y, level)


def test_region_golden_words():
    # level 3, chip (1,1): x_base 0, y_base 0, level 3, bit 1 + 4*1 = 5
    assert region_for_chip(1, 1) == 0x00030020
    # level 3, chip (5,9): x_base 4, y_base 8, bit 1 + 4*1 = 5
    assert region_for_chip(5, 9) == 0x040B0020
    assert split_region(0x040B0020) == (4, 8, 3, 0x20)
    # SCAMP compute_level: level_addr = nx << 24 + (ny + lvl) << 16 + 1 << bit
    assert level_addrs(0, 0) == (0x00000001, 0x00010001, 0x00020001, 0x00030001)


def test_chip_in_region_matches_spec_formula():
    rng = random.Random(15)
    words = [region_for_chip(rng.randrange(256), rng.randrange(256), rng.randrange(4))
             | (rng.getrandbits(16) if rng.random() < .5 else 0) for _ in range(300)]
    words += [0, 0x00030000, 0xFFFF0000]
    for w in words:
        for x, y in [(rng.randrange(256), rng.randrange(256)) for _ in range(20)] + \
                [(w >> 24, (w >> 16) & 0xFC)]:
            assert chip_in_region(x, y, w) == spec_in_region(x, y, w), (hex(w), x, y)


def test_mask_zero_selects_every_chip():
    for x, y in ((0, 0), (1, 1), (200, 3)):
        assert chip_in_region(x, y, 0x12340000)


def test_rig_flood_fill_regions_select_exactly_the_targets():
    regions = _rig()
    board = [(x, y) for x in range(2) for y in range(2)]
    for targets in ({(0, 0): {1, 2}, (1, 1): {3}},
                    {c: {1} for c in board},
                    {(0, 1): set(range(1, 18)), (1, 0): {17}},
                    {(x, y): {2} for x in range(4) for y in range(4)}):
        chips = set(targets) | set(board) | {(4, 0), (0, 4), (5, 5)}
        got = {c: set() for c in chips}
        for region, cores in regions.compress_flood_fill_regions(targets):
            for c in chips:
                if chip_in_region(*c, region):
                    got[c] |= {p for p in range(18) if cores >> p & 1}
        assert {c: s for c, s in got.items() if s} == targets


@pytest.mark.parametrize("level", range(4))
def test_region_of_chip_contains_chip(level):
    for x, y in ((0, 0), (3, 2), (17, 200), (255, 255)):
        w = region_for_chip(x, y, level)
        assert chip_in_region(x, y, w)
        assert w in level_addrs(x, y)
