"""SCP request and reply (protocols §3).

A request always carries ``cmd_rc, seq, arg1, arg2, arg3`` (16 bytes) and
optional data. A reply carries ``cmd_rc`` (the return code) and ``seq``, then
only the argument words the command returns, then data: a bare OK reply is
4 bytes of SDP data (14 bytes of UDP payload).
"""
import struct
from dataclasses import dataclass

from construct import Array, GreedyBytes, Int16ul, Int32ul, Struct, this

from spinn_emu.consts import SCP_HDR, SDP_BUF_SIZE
from spinn_emu.protocol.errors import ProtocolError

ScpRequestFormat = Struct(
    "cmd_rc" / Int16ul,
    "seq" / Int16ul,
    "arg1" / Int32ul,
    "arg2" / Int32ul,
    "arg3" / Int32ul,
    "data" / GreedyBytes,
)

ScpReplyFormat = Struct(
    "cmd_rc" / Int16ul,
    "seq" / Int16ul,
    "args" / Array(this._.n_args, Int32ul),
    "data" / GreedyBytes,
)


# their fixed words as precompiled structs for the per-message paths (every SCP
# request and reply, on both sides of every host poll: ~1 us against ~15 us of the
# compiled construct; tests/spinn_emu/protocol/test_scp.py checks that they are these
# formats' layouts), the reply's for 0-3 argument words; more words (no command
# returns them) go through the compiled construct
_REQ_HDR = struct.Struct("<HHIII")
_REPLY_HDR = tuple(struct.Struct("<HH" + "I" * n) for n in range(4))
assert _REQ_HDR.size == SCP_HDR
_ScpReplyC = ScpReplyFormat.compile()


@dataclass(frozen=True, slots=True)
class ScpRequest:
    cmd_rc: int
    seq: int
    arg1: int = 0
    arg2: int = 0
    arg3: int = 0
    data: bytes = b""


@dataclass(frozen=True, slots=True)
class ScpReply:
    rc: int
    seq: int
    args: tuple = ()
    data: bytes = b""


def encode_request(req):
    return _REQ_HDR.pack(req.cmd_rc, req.seq, req.arg1 & 0xFFFFFFFF, req.arg2 & 0xFFFFFFFF,
                         req.arg3 & 0xFFFFFFFF) + req.data


def decode_request(sdp_data):
    """SDP data -> :class:`ScpRequest`; fewer than 16 bytes is RC_LEN territory."""
    if len(sdp_data) < SCP_HDR:
        raise ProtocolError(f"SCP request of {len(sdp_data)} bytes is shorter than "
                            f"its {SCP_HDR}-byte header")
    if len(sdp_data) > SCP_HDR + SDP_BUF_SIZE:
        raise ProtocolError(f"SCP request of {len(sdp_data)} bytes exceeds "
                            f"{SCP_HDR + SDP_BUF_SIZE}")
    return ScpRequest(*_REQ_HDR.unpack_from(sdp_data), bytes(sdp_data[SCP_HDR:]))


def encode_reply(rep):
    if len(rep.args) > 3:
        raise ProtocolError(f"an SCP reply carries at most 3 args, not {len(rep.args)}")
    return (_REPLY_HDR[len(rep.args)].pack(rep.rc, rep.seq, *(a & 0xFFFFFFFF for a in rep.args))
            + rep.data)


def decode_reply(sdp_data, n_args=0):
    """SDP data -> :class:`ScpReply`, reading ``n_args`` argument words."""
    need = 4 + 4 * n_args
    if len(sdp_data) < need:
        raise ProtocolError(f"SCP reply of {len(sdp_data)} bytes is shorter than the "
                            f"{need} bytes of cmd_rc, seq and {n_args} args")
    if n_args <= 3:
        rc, seq, *args = _REPLY_HDR[n_args].unpack_from(sdp_data)
        return ScpReply(rc, seq, tuple(args), bytes(sdp_data[need:]))
    c = _ScpReplyC.parse(sdp_data, n_args=n_args)
    return ScpReply(c.cmd_rc, c.seq, tuple(c.args), bytes(c.data))


# --- per-family argument words ---------------------------------------------

def id_op_mask(app_id, flags, core_mask):
    """AR/AS/APP_COPY_RUN word: ``app_id << 24 | app_flags << 18 | cores(17:0)``."""
    return ((app_id & 0xFF) << 24) | ((flags & 0x3F) << 18) | (core_mask & 0x3FFFF)


def split_id_op_mask(word):
    return (word >> 24) & 0xFF, (word >> 18) & 0x3F, word & 0x3FFFF


def signal_word(signal, app_mask, app_id):
    """CMD_SIG arg2 / SIG0 op-5 payload: ``signal << 16 | app_mask << 8 | app_id``."""
    return ((signal & 0xFF) << 16) | ((app_mask & 0xFF) << 8) | (app_id & 0xFF)


def split_signal_word(word):
    return (word >> 16) & 0xFF, (word >> 8) & 0xFF, word & 0xFF


def iptag_arg1(op, tag, flags=0, timeout=0, dest_port_cpu=0):
    """CMD_IPTAG arg1: flags 31:28, timeout 27:24, op 23:16, port/cpu 15:8, tag 7:0."""
    return (((flags & 0xF) << 28) | ((timeout & 0xF) << 24) | ((op & 0xFF) << 16)
            | ((dest_port_cpu & 0xFF) << 8) | (tag & 0xFF))


def split_iptag_arg1(word):
    """-> (flags, timeout, op, dest_port_cpu, tag)."""
    return (word >> 28) & 0xF, (word >> 24) & 0xF, (word >> 16) & 0xFF, (word >> 8) & 0xFF, word & 0xFF


def alloc_arg1(op, app_id, extra_flags=0):
    """CMD_ALLOC arg1: ``extra_flags << 16 | app_id << 8 | op``."""
    return ((extra_flags & 0xFFFF) << 16) | ((app_id & 0xFF) << 8) | (op & 0xFF)


def rtr_arg1(op, app_id=0, count=0):
    """CMD_RTR arg1: ``count << 16 | app_id << 8 | op``."""
    return ((count & 0xFFFF) << 16) | ((app_id & 0xFF) << 8) | (op & 0xFF)


def split_reply_header(sdp_data):
    """(return code, seq) of an SCP reply's first 4 bytes (ProtocolError if short)."""
    if len(sdp_data) < 4:
        raise ProtocolError(f"SCP reply of {len(sdp_data)} bytes has no cmd_rc and seq")
    return _REPLY_HDR[0].unpack_from(sdp_data)


# --- CMD_IPTAG (protocols §3.4.4) ---------------------------------------------

IPTAG_FLAG_STRIP, IPTAG_FLAG_REVERSE, IPTAG_FLAG_USE_SENDER = 1, 2, 4   # arg1 bits 28..30


def ip_word(ip):
    """arg3 of IPTAG SET: the IPv4 address with its first octet in the low byte."""
    parts = [int(o) for o in ip.split(".")]
    if len(parts) != 4 or not all(0 <= o <= 255 for o in parts):
        raise ProtocolError(f"{ip!r} is not an IPv4 address")
    return int.from_bytes(bytes(parts), "little")


def reverse_iptag_args(tag, rx_port, x, y, p, sdp_port=1):
    """(arg1, arg2, arg3) of spinnman's ReverseIPTagSet: UDP to board:rx_port goes as
    SDP to core (x, y, p) port ``sdp_port``; the tag strips (raw payload in)."""
    from spinn_emu.consts import IptagOp
    arg1 = iptag_arg1(IptagOp.IPTAG_SET, tag, IPTAG_FLAG_STRIP | IPTAG_FLAG_REVERSE,
                      dest_port_cpu=((sdp_port & 7) << 5) | (p & 0x1F))
    return arg1, iptag_dest(x, y, rx_port), 0


def iptag_dest(x, y, port):
    """IPTAG SET arg2: ``x << 24 | y << 16 | port`` (dest_addr and port)."""
    return ((x & 0xFF) << 24) | ((y & 0xFF) << 16) | (port & 0xFFFF)


def split_iptag_dest(word):
    """-> (dest_addr = x << 8 | y, port)."""
    return (word >> 16) & 0xFFFF, word & 0xFFFF
