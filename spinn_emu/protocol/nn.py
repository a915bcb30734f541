"""SCAMP's nearest-neighbour protocol words: NN keys, checksums, flood-fill regions.

NN key (ST ``scamp.h``, "Nearest neighbour packet format", and
``scamp-nn.c nn_rcv_pkt``)::

    31:28  checksum   4-bit ones'-complement checksum of key and payload (chksum_64)
    27:24  opcode     NN_CMD_* (spinn_emu.consts.NnCmd)
    23:16  forward    link set to forward to (opcodes with bit 2 clear; others
                      use the chip's stored forward/retry)
    15:8   retry      bits 2:0 extra sends, bits 7:3 delay
    7:1    id         7-bit id to drop echoes (opcodes < 7 with id != 0)
    0      0          SCAMP's ``pkt_nn_int`` takes a set bit 0 to mean a peek/poke
                      reply (the ``scamp.h`` comment says key[1]; the code tests
                      ``key & 1``)

A packet is valid when ``chksum_64(key, data) == 0``: the sender stores the
complemented nibble sum in bits 31:28, so the receiver's sum is "negative
zero" and complements to 0.

The flood-fill region word (rig ``machine_control/regions.py``; legacy SCAMP
``compute_level`` / ``nn_cmd_ffcs``, removed in spinnaker_tools 836d4816)::

    31:24  x_base     x with its low 2*(4-level) bits cleared
    23:16  y_base | level   (y_base's two low bits are always 0, level sits there)
    15:0   bitmap     one bit per 4x4 sub-block: bit (x>>shift & 3) + 4*(y>>shift & 3)

with ``shift = 6 - 2*level``. Level 3 selects single chips, level 0 64x64
blocks.
"""
from typing import NamedTuple

from construct import BitsInteger, BitStruct, ByteSwapped

_M32 = 0xFFFFFFFF

# The key as a little-endian u32, bit 31 first.
NnKeyFormat = ByteSwapped(BitStruct(
    "checksum" / BitsInteger(4),    # 31:28
    "opcode" / BitsInteger(4),      # 27:24
    "forward" / BitsInteger(8),     # 23:16
    "retry" / BitsInteger(8),       # 15:8
    "id" / BitsInteger(7),          # 7:1
    "reply" / BitsInteger(1),       # 0  (peek/poke reply when 1)
))

RegionFormat = ByteSwapped(BitStruct(
    "x_base" / BitsInteger(8),      # 31:24
    "y_base_hi" / BitsInteger(6),   # 23:18 (y_base >> 2)
    "level" / BitsInteger(2),       # 17:16
    "bitmap" / BitsInteger(16),     # 15:0
))


# --- checksums (ST sark/sark_alib.s chksum_64, chksum_32) ------------------------

def chksum_32(a):
    """4-bit ones'-complement checksum of a 32-bit word, in bits 31:28 (others 0).

    Folds the word's eight nibbles into the top nibble with end-around carries
    (halves, then bytes, then nibbles) and complements it, as SARK's
    ``chksum_32`` does. Used on P2P control payloads.
    """
    s = a & _M32
    s, c = _add32(s, s << 16)
    if c:
        s = (s + 0x00010000) & _M32
    s &= ~0x0000FF00 & _M32
    s, c = _add32(s, s << 8)
    if c:
        s = (s + 0x01000000) & _M32
    s &= ~0x00FF0000 & _M32
    s, c = _add32(s, s << 4)
    if c:
        s = (s + 0x10000000) & _M32
    return (s & 0xF0000000) ^ 0xF0000000


def chksum_64(a, b):
    """4-bit ones'-complement checksum of 64 bits (``a`` + ``b`` with end-around carry).

    SARK's ``chksum_64`` adds the two words, adds the carry back, then falls
    through into :func:`chksum_32`. NN packets use ``chksum_64(key, data)``.
    """
    s, c = _add32(a & _M32, b & _M32)
    if c:
        s = (s + 1) & _M32
    return chksum_32(s)


def _add32(a, b):
    """32-bit add -> (sum mod 2^32, carry out), as ARM ``adds``."""
    t = (a & _M32) + (b & _M32)
    return t & _M32, t >> 32


# --- NN keys ---------------------------------------------------------------------

class NnKey(NamedTuple):
    checksum: int
    opcode: int
    forward: int
    retry: int
    id: int
    reply: int


def nn_key(opcode, forward=0, retry=0, id=0):
    """Key bits 27:1 (checksum 0): ``opcode << 24 | forward << 16 | retry << 8 | id << 1``."""
    raw = NnKeyFormat.build(dict(checksum=0, opcode=opcode & 0xF, forward=forward & 0xFF,
                                 retry=retry & 0xFF, id=id & 0x7F, reply=0))
    return int.from_bytes(raw, "little")


def split_nn_key(key):
    """-> :class:`NnKey` (checksum, opcode, forward, retry, id, reply)."""
    c = NnKeyFormat.parse((key & _M32).to_bytes(4, "little"))
    return NnKey(c.checksum, c.opcode, c.forward, c.retry, c.id, c.reply)


def nn_add_checksum(key, data):
    """``key`` with bits 31:28 replaced by ``chksum_64`` (SCAMP: ``key &= 0x0fffffff;
    key |= chksum_64(key, data)``)."""
    key &= 0x0FFFFFFF
    return key | chksum_64(key, data)


def nn_checksum_ok(key, data):
    """True if ``chksum_64(key, data) == 0`` (``nn_rcv_pkt``'s test; else ``nn_desc.errors++``)."""
    return chksum_64(key, data) == 0


def next_id(last_id):
    """SCAMP ``next_id``: the new ``sv->last_id`` (1-127, wrapping); key id bits = it << 1."""
    t = last_id + 1
    return 1 if t > 127 else t


def split_fwd_rty(fwd_rty):
    """CMD_NNP arg3 / ``ff_nn_send`` fwd_rty -> (forward links, delay in us, extra sends).

    ``forward = fwd_rty >> 8`` (bits 15:8 here; bit 31 = "add an id" is not
    part of it), ``delay = fwd_rty & 0xF8``, ``count = fwd_rty & 7`` (the
    packet goes out ``count + 1`` times).
    """
    return (fwd_rty >> 8) & 0xFF, fwd_rty & 0xF8, fwd_rty & 7


def sig0_payload(op, value):
    """NN SIG0 payload: ``op << 28 | value`` (op 5 = signal app with ``scp.signal_word``)."""
    return ((op & 0xF) << 28) | (value & 0x0FFFFFFF)


def split_sig0_payload(data):
    """-> (op 31:28, value 27:0)."""
    return (data >> 28) & 0xF, data & 0x0FFFFFFF


# --- flood-fill regions ----------------------------------------------------------

def region_for_chip(x, y, level=3):
    """Region word selecting chip (x, y) at ``level`` 0-3 (rig ``get_region_for_chip``).

    Words with the same bits 31:16 may be OR-ed to select more sub-blocks.
    """
    shift = 6 - 2 * level
    bit = ((x >> shift) & 3) + 4 * ((y >> shift) & 3)
    mask = 0xFFFF ^ ((4 << shift) - 1)
    return ((x & mask) << 24) | ((y & mask) << 16) | (level << 16) | (1 << bit)


def level_addrs(x, y):
    """The four region words of chip (x, y), levels 0-3 (SCAMP ``compute_level``)."""
    return tuple(region_for_chip(x, y, level) for level in range(4))


def split_region(region):
    """-> (x_base, y_base, level, bitmap)."""
    c = RegionFormat.parse((region & _M32).to_bytes(4, "little"))
    return c.x_base, c.y_base_hi << 2, c.level, c.bitmap


def chip_in_region(x, y, region):
    """The legacy FFCS region filter (SCAMP 3.x ``nn_cmd_ffcs``; rig relies on it).

    True if the bitmap is 0 (every chip), or if the region's bits 31:16 equal
    chip (x, y)'s own region word at that level and the chip's sub-block bit
    is selected. SCAMP 4.0.0 ignores regions (protocols §3.4.9).
    """
    bitmap = region & 0xFFFF
    if bitmap == 0:
        return True
    mine = region_for_chip(x, y, (region >> 16) & 3)
    return (mine >> 16) == ((region >> 16) & 0xFFFF) and bool(mine & bitmap)


# --- flood-fill load, as rig sends it (protocols §3.4.9) ------------------------------

FF_FWD_RTY = (0x3F << 8) | 0x18     # every link, retry code 0x18


def ffs_args(pid, n_blocks):
    """CMD_NNP (arg1, arg2, arg3) of FFS: start flood fill ``pid`` of ``n_blocks``."""
    return (6 << 24) | ((pid & 0xFF) << 16) | ((n_blocks & 0xFF) << 8), 0, 0x80000000 | FF_FWD_RTY


def ffcs_args(core_mask, region):
    """CMD_NNP args of FFCS: the cores on the chips of ``region`` (region_for_chip)."""
    return (7 << 24) | (core_mask & 0x3FFFF), region & _M32, FF_FWD_RTY


def ffe_args(pid, app_id, wait):
    """CMD_NNP args of FFE: end ``pid``; start ``app_id`` (flag bit 0: wait)."""
    return (15 << 24) | (pid & 0xFF), ((app_id & 0xFF) << 24) | ((1 if wait else 0) << 18), \
        FF_FWD_RTY


def split_ffe_data(data):
    """FFE arg2 -> (app_id, app_flags)."""
    return (data >> 24) & 0xFF, (data >> 18) & 0x3F


def ffd_args(pid, block, n_words, address):
    """CMD_FFD (arg1, arg2, arg3): block ``block`` of ``n_words`` words for ``address``."""
    return ((0x3F << 24) | (0x18 << 16) | (pid & 0xFF),
            ((block & 0xFF) << 16) | (((n_words - 1) & 0xFF) << 8), address & _M32)


def split_ffd_arg2(arg2):
    """CMD_FFD arg2 -> (block, n_words)."""
    return (arg2 >> 16) & 0xFF, ((arg2 >> 8) & 0xFF) + 1


def app_stop_args(app_id):
    """CMD_NNP args of spinnman's AppStop: SIG0 op 5 (signal app) STOP to every chip."""
    from spinn_emu.consts import Signal
    from spinn_emu.protocol.scp import signal_word
    return 0x003F0000, sig0_payload(5, signal_word(Signal.SIG_STOP, 0xFF, app_id)), 0x80003F00
