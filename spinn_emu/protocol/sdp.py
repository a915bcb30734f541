"""SDP over UDP (protocols §2).

UDP payload = 2 pad bytes + 8-byte SDP header (``sark.h sdp_msg_t``) + data.
Addresses are ``(x << 8) | y`` little-endian, so byte 6 is dest y, byte 7 dest x.
The port/cpu bytes are ``(port << 5) | cpu``.
"""
import struct
from dataclasses import dataclass, replace

from construct import Bytes, GreedyBytes, Int8ul, Struct

from spinn_emu.consts import MAX_SDP_DATA, PORT_SHIFT, SDP_HDR, UDP_PAD
from spinn_emu.protocol.errors import ProtocolError

SdpHeader = Struct(
    "flags" / Int8ul,
    "tag" / Int8ul,
    "dest_port_cpu" / Int8ul,
    "srce_port_cpu" / Int8ul,
    "dest_y" / Int8ul,
    "dest_x" / Int8ul,
    "srce_y" / Int8ul,
    "srce_x" / Int8ul,
)

SdpOverUdp = Struct(
    "pad" / Bytes(UDP_PAD),
    "header" / SdpHeader,
    "data" / GreedyBytes,
)

MAX_UDP_SDP = UDP_PAD + SDP_HDR + MAX_SDP_DATA   # 282
# the same formats compiled by construct (generated Python, ~3.5x faster): every
# datagram and every live-output packet goes through them
_SdpHeaderC = SdpHeader.compile()
_SdpOverUdpC = SdpOverUdp.compile()
# ... and SdpHeader as a precompiled struct for the per-message paths (every SCP
# request and reply, every live-output packet, each P2P hop: 1 us against construct's
# ~4 us to build and ~9 us to parse; tests/spinn_emu/protocol/test_sdp.py checks that
# it is SdpHeader's layout)
_SDP_HDR = struct.Struct("<8B")
assert _SDP_HDR.size == SDP_HDR


def port_cpu(port, cpu):
    """Pack an SDP port (0-7) and virtual cpu (0-31) into one byte."""
    return ((port & 7) << PORT_SHIFT) | (cpu & 0x1F)


@dataclass(frozen=True, slots=True)
class SdpMessage:
    """One SDP message. ``data`` starts at what SCP calls ``cmd_rc``."""
    flags: int
    tag: int
    dest_port_cpu: int
    srce_port_cpu: int
    dest_x: int
    dest_y: int
    srce_x: int
    srce_y: int
    data: bytes = b""
    pad: bytes = b"\0\0"

    @property
    def dest_port(self):
        return self.dest_port_cpu >> PORT_SHIFT

    @property
    def dest_cpu(self):
        return self.dest_port_cpu & 0x1F

    @property
    def srce_port(self):
        return self.srce_port_cpu >> PORT_SHIFT

    @property
    def srce_cpu(self):
        return self.srce_port_cpu & 0x1F

    @property
    def dest_addr(self):
        return (self.dest_x << 8) | self.dest_y

    @property
    def srce_addr(self):
        return (self.srce_x << 8) | self.srce_y

    def replace(self, **kw):
        return replace(self, **kw)


def _pack_header(msg):
    return _SDP_HDR.pack(msg.flags, msg.tag, msg.dest_port_cpu, msg.srce_port_cpu,
                         msg.dest_y, msg.dest_x, msg.srce_y, msg.srce_x)


def _message(raw, offset, pad):
    f, t, dpc, spc, dy, dx, sy, sx = _SDP_HDR.unpack_from(raw, offset)
    return SdpMessage(f, t, dpc, spc, dx, dy, sx, sy, bytes(raw[offset + SDP_HDR:]), pad)


def _header(msg):
    return dict(flags=msg.flags, tag=msg.tag, dest_port_cpu=msg.dest_port_cpu,
                srce_port_cpu=msg.srce_port_cpu, dest_y=msg.dest_y, dest_x=msg.dest_x,
                srce_y=msg.srce_y, srce_x=msg.srce_x)


def encode_sdp_header(msg):
    """The 8 header bytes alone (used where SDP travels without the UDP pad)."""
    return _pack_header(msg)


def encode_udp(msg):
    """SDP message -> UDP payload (with the 2 pad bytes)."""
    if len(msg.pad) != UDP_PAD:                 # (construct says what is wrong)
        return _SdpOverUdpC.build(dict(pad=msg.pad, header=_header(msg), data=msg.data))
    return msg.pad + _pack_header(msg) + msg.data


def decode_udp(payload):
    """UDP payload -> :class:`SdpMessage`.

    Raises ProtocolError when the datagram is shorter than pad + header or
    longer than SC&MP accepts (2 + 8 + 16 + 256 bytes).
    """
    if len(payload) < UDP_PAD + SDP_HDR:
        raise ProtocolError(f"SDP datagram of {len(payload)} bytes is shorter than "
                            f"the {UDP_PAD + SDP_HDR}-byte pad + header")
    if len(payload) > MAX_UDP_SDP:
        raise ProtocolError(f"SDP datagram of {len(payload)} bytes exceeds "
                            f"{MAX_UDP_SDP} bytes")
    return _message(payload, UDP_PAD, bytes(payload[:UDP_PAD]))


def encode_sdp(msg):
    """SDP message -> header + data without the pad (on-chip / fabric form)."""
    return encode_sdp_header(msg) + msg.data


def decode_sdp(raw):
    """Header + data (no pad) -> :class:`SdpMessage`."""
    if len(raw) < SDP_HDR:
        raise ProtocolError(f"SDP message of {len(raw)} bytes is shorter than its header")
    if len(raw) > SDP_HDR + MAX_SDP_DATA:
        raise ProtocolError(f"SDP message of {len(raw)} bytes exceeds {SDP_HDR + MAX_SDP_DATA}")
    return _message(raw, 0, b"\0\0")
