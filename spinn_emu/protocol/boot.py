"""Boot protocol on UDP 54321 (protocols §4): all big-endian.

Header: u16 version (1), u32 opcode, u32 operand1-3; then up to 1024 bytes of
data whose 32-bit words the host byte-swapped from the little-endian image.
"""
from dataclasses import dataclass
from enum import IntEnum

from construct import Const, GreedyBytes, Int16ub, Int32ub, Struct

from spinn_emu.protocol.errors import ProtocolError

BOOT_BLOCK_BYTES = 1024
BOOT_MAX_BLOCKS = 32
BOOT_SV_OFFSET = 384      # bytes 384..511 of the image carry the first 128 bytes of sv
BOOT_SV_LENGTH = 128


class BootOp(IntEnum):
    FLOOD_FILL_START = 0x01
    FLOOD_FILL_BLOCK = 0x03
    FLOOD_FILL_CONTROL = 0x05
    HELLO = 0x41


BootPacketFormat = Struct(
    "version" / Const(1, Int16ub),
    "opcode" / Int32ub,
    "operand1" / Int32ub,
    "operand2" / Int32ub,
    "operand3" / Int32ub,
    "data" / GreedyBytes,
)

BOOT_HDR = 18


@dataclass(frozen=True, slots=True)
class BootPacket:
    opcode: int
    operand1: int = 0
    operand2: int = 0
    operand3: int = 0
    data: bytes = b""          # image bytes, little-endian words (already swapped back)


def swap_words(data):
    """Byte-swap each 32-bit word (the host sends image words big-endian)."""
    if len(data) % 4:
        raise ProtocolError(f"boot data of {len(data)} bytes is not a whole number of words")
    b = bytearray(data)
    b[0::4], b[1::4], b[2::4], b[3::4] = data[3::4], data[2::4], data[1::4], data[0::4]
    return bytes(b)


def encode_boot(pkt):
    return BootPacketFormat.build(dict(opcode=pkt.opcode, operand1=pkt.operand1,
                                       operand2=pkt.operand2, operand3=pkt.operand3,
                                       data=swap_words(pkt.data)))


def decode_boot(payload):
    if len(payload) < BOOT_HDR:
        raise ProtocolError(f"boot packet of {len(payload)} bytes is shorter than its "
                            f"{BOOT_HDR}-byte header")
    if len(payload) > BOOT_HDR + BOOT_BLOCK_BYTES:
        raise ProtocolError(f"boot packet of {len(payload)} bytes exceeds "
                            f"{BOOT_HDR + BOOT_BLOCK_BYTES}")
    if payload[0:2] != b"\x00\x01":
        raise ProtocolError(f"boot protocol version {int.from_bytes(payload[0:2], 'big')} is not 1")
    c = BootPacketFormat.parse(payload)
    return BootPacket(c.opcode, c.operand1, c.operand2, c.operand3, swap_words(bytes(c.data)))


def block_operand(block_no, n_words=256):
    """FLOOD_FILL_BLOCK operand1: ``(words - 1) << 8 | block_no``."""
    return ((n_words - 1) << 8) | (block_no & 0xFF)


def boot_packets(image):
    """The packet sequence a host sends for ``image`` (START, DATA..., END)."""
    n_blocks = (len(image) + BOOT_BLOCK_BYTES - 1) // BOOT_BLOCK_BYTES
    if n_blocks > BOOT_MAX_BLOCKS:
        raise ProtocolError(f"boot image of {len(image)} bytes needs {n_blocks} blocks; "
                            f"at most {BOOT_MAX_BLOCKS}")
    pkts = [BootPacket(BootOp.FLOOD_FILL_START, 0, 0, n_blocks - 1)]
    for i in range(n_blocks):
        chunk = image[i * BOOT_BLOCK_BYTES:(i + 1) * BOOT_BLOCK_BYTES]
        chunk += b"\0" * (-len(chunk) % 4)
        pkts.append(BootPacket(BootOp.FLOOD_FILL_BLOCK, block_operand(i), 0, 0, chunk))
    pkts.append(BootPacket(BootOp.FLOOD_FILL_CONTROL, 1, 0, 0))
    return pkts
