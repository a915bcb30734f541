"""EIEIO data and command packets (protocols §5).

An EIEIO packet starts with a u16 little-endian header, so byte 0 is the
count (data) or the low byte of the command id (command) and byte 1 holds the
flags. Layout of the data header (FEC ``eieio.h`` ``eieio_bit_offsets``; SM
``eieio_data_header.py``)::

    15    P  APPLY_PREFIX          a u16 key prefix follows the header
    14    F  PREFIX_UPPER          prefix applies to the upper half-word
    13    D  APPLY_PAYLOAD_PREFIX  a payload prefix follows (u16 for types 0/1, u32 for 2/3)
    12    T  PAYLOAD_IS_TIMESTAMP  payloads (or the payload prefix) are timestamps
    11:10    PACKET_TYPE           0 KEY_16_BIT, 1 KEY_PAYLOAD_16_BIT,
                                   2 KEY_32_BIT, 3 KEY_PAYLOAD_32_BIT
    9:8      tag                   2-bit tag (normally 0)
    7:0      COUNT                 number of events

Then ``[key prefix u16 if P] [payload prefix if D]`` and ``count`` events of
``key [payload]``, each 2 or 4 bytes.

``P = 0, F = 1`` (bits 15:14 = ``01``, ``PACKET_CLASS_COMMAND``) marks a
command packet instead: the header is ``0x4000 | command_id`` (14 bits) and a
command-specific body follows (SM ``command_messages/*.py``,
``constants.EIEIO_COMMAND_IDS``).

Three ways of reading keys exist and they disagree for 16-bit keys:

* :func:`events` applies the prefixes as spinnman's host-side decoder does
  (``EIEIODataMessage.next_element``): ``key |= prefix << 16`` if F else
  ``key |= prefix``; ``payload |= payload_prefix``.
* :func:`injector_mc_packets` follows the on-chip injector (FEC
  ``reverse_iptag_multicast_source.c`` ``eieio_data_parse_packet`` /
  ``process_16_bit_packets``), where a *lower* prefix moves the 16-bit key to
  the upper half-word first.
* :func:`encode_key32_timestamp` is a numpy fast path for the Live Packet
  Gatherer's default packets (header ``0x38nn``), tested against the codec.

All decoders raise :class:`ProtocolError` for truncated, oversized (more than
256 bytes, spinnman's ``UDP_MESSAGE_MAX_SIZE``) or inconsistent packets.
"""
import struct
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np
from construct import (Array, BitsInteger, BitStruct, ByteSwapped, ConstructError, Flag,
                       GreedyBytes, If, IfThenElse, Int8ul, Int16ul, Int32ul, Padding,
                       Struct, Terminated, this)

from spinn_emu.protocol.errors import ProtocolError

EIEIO_MAX_BYTES = 256          # SM constants.UDP_MESSAGE_MAX_SIZE
EIEIO_HDR = 2


class EieioType(IntEnum):
    """FEC ``eieio.h`` ``eieio_data_message_types`` (header bits 11:10)."""
    KEY_16_BIT = 0
    KEY_PAYLOAD_16_BIT = 1
    KEY_32_BIT = 2
    KEY_PAYLOAD_32_BIT = 3


def key_bytes(eieio_type):
    """Bytes per key (and per payload, and per payload prefix): 2 or 4."""
    return 4 if eieio_type & 2 else 2


def has_payload(eieio_type):
    """Whether each event of this type carries a payload (type bit 0)."""
    return bool(eieio_type & 1)


class EieioCommandId(IntEnum):
    """SM ``constants.EIEIO_COMMAND_IDS`` (command header bits 13:0)."""
    DATABASE = 1                     # optional UTF-8 path; bare = ack (host <-> host)
    EVENT_PADDING = 2
    EVENT_STOP = 3
    STOP_SENDING_REQUESTS = 4
    START_SENDING_REQUESTS = 5
    SPINNAKER_REQUEST_BUFFERS = 6    # core -> host
    HOST_SEND_SEQUENCED_DATA = 7     # host -> core, wraps a data packet
    SPINNAKER_REQUEST_READ_DATA = 8  # core -> host
    HOST_DATA_READ = 9               # host -> core
    STOP_PAUSE_NOTIFICATION = 10
    START_RESUME_NOTIFICATION = 11
    HOST_DATA_READ_ACK = 12


# --- construct definitions ---------------------------------------------------

# The u16 header read as a little-endian word, bit 15 first.
EieioDataHeader = ByteSwapped(BitStruct(
    "apply_prefix" / Flag,              # 15 P
    "prefix_upper" / Flag,              # 14 F
    "apply_payload_prefix" / Flag,      # 13 D
    "payload_is_timestamp" / Flag,      # 12 T
    "type" / BitsInteger(2),            # 11:10
    "tag" / BitsInteger(2),             # 9:8
    "count" / BitsInteger(8),           # 7:0
))

EieioCommandHeader = ByteSwapped(BitStruct(
    "packet_class" / BitsInteger(2),    # 15:14, 1 = command
    "command" / BitsInteger(14),        # 13:0
))

_Word = IfThenElse(this.header.type >= 2, Int32ul, Int16ul)   # key/payload width

EieioDataFormat = Struct(
    "header" / EieioDataHeader,
    "prefix" / If(this.header.apply_prefix, Int16ul),
    "payload_prefix" / If(this.header.apply_payload_prefix,
                          IfThenElse(this.header.type >= 2, Int32ul, Int16ul)),
    # keys, or key/payload pairs interleaved
    "words" / Array(this.header.count * ((this.header.type & 1) + 1), _Word),
    Terminated,
)

_DATA = EieioDataFormat.compile()      # same definition, about 5x faster

# "processor" byte of commands 6 and 8: p << 3 | n_requests.
ProcessorByte = BitStruct(
    "p" / BitsInteger(5),               # 7:3
    "n_requests" / BitsInteger(3),      # 2:0
)

SpinnakerRequestBuffersBody = Struct(   # SM '<BBBxBBI'; FEC req_packet_sdp_t
    "y" / Int8ul,
    "x" / Int8ul,
    "processor" / ProcessorByte,
    Padding(1),
    "region_id" / Int8ul,               # spinnman reads the low 4 bits
    "sequence_no" / Int8ul,
    "space_available" / Int32ul,
    Terminated,
)

HostSendSequencedDataBody = Struct(     # SM '<BB' + data message
    "region_id" / Int8ul,
    "sequence_no" / Int8ul,
    "data" / GreedyBytes,
)

_ReadRequest = Struct(
    "channel" / Int8ul,
    "region_id" / Int8ul,
    "start_address" / Int32ul,
    "size" / Int32ul,
)

SpinnakerRequestReadDataBody = Struct(  # SM spinnaker_request_read_data.from_bytestring
    "y" / Int8ul,
    "x" / Int8ul,
    "processor" / ProcessorByte,
    "sequence_no" / Int8ul,
    "first" / If(this.processor.n_requests > 0, _ReadRequest),       # 10 bytes
    "rest" / Array(lambda c: max(c.processor.n_requests - 1, 0),    # 12 bytes each
                   Struct(Padding(2), "request" / _ReadRequest)),
    Terminated,
)

HostDataReadBody = Struct(              # SM '<BB' + n x '<xxBBI'
    "n_requests" / Int8ul,
    "sequence_no" / Int8ul,
    "acks" / Array(this.n_requests, Struct(
        Padding(2),
        "channel" / Int8ul,
        "region_id" / Int8ul,
        "space_read" / Int32ul,
    )),
    Terminated,
)

HostDataReadAckBody = Struct("sequence_no" / Int8ul, Terminated)

_BARE_COMMANDS = frozenset({
    EieioCommandId.EVENT_PADDING, EieioCommandId.EVENT_STOP,
    EieioCommandId.STOP_SENDING_REQUESTS, EieioCommandId.START_SENDING_REQUESTS,
    EieioCommandId.STOP_PAUSE_NOTIFICATION, EieioCommandId.START_RESUME_NOTIFICATION,
})


# --- messages ------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class EieioData:
    """One EIEIO data packet, fields as they are on the wire.

    ``keys`` are the raw 16/32-bit keys (no prefix applied); ``payloads`` is a
    tuple of the same length for the KEY_PAYLOAD types and ``None`` otherwise.
    ``prefix`` (0-0xFFFF) sets P, ``prefix_upper`` sets F (only with a prefix;
    P = 0, F = 1 would be a command header). ``payload_prefix`` sets D (16 or
    32 bits by type) and ``timestamp`` sets T. ``tag`` is the 2-bit tag.
    """
    type: int
    keys: tuple
    payloads: tuple | None = None
    prefix: int | None = None
    prefix_upper: bool = False
    payload_prefix: int | None = None
    timestamp: bool = False
    tag: int = 0

    @property
    def count(self):
        return len(self.keys)


class ReadRequest(NamedTuple):
    """One request of SPINNAKER_REQUEST_READ_DATA (8)."""
    channel: int
    region_id: int
    start_address: int
    size: int


class DataReadAck(NamedTuple):
    """One acknowledgement of HOST_DATA_READ (9)."""
    channel: int
    region_id: int
    space_read: int


@dataclass(frozen=True, slots=True)
class EieioCommand:
    """One EIEIO command packet; which fields are used depends on ``command``.

    * 1 DATABASE: ``database_path`` (``None`` = the bare acknowledgement)
    * 2-5, 10, 11: no body
    * 6 SPINNAKER_REQUEST_BUFFERS: ``x, y, p, region_id, sequence_no, space_available``
    * 7 HOST_SEND_SEQUENCED_DATA: ``region_id, sequence_no, data`` (an :class:`EieioData`)
    * 8 SPINNAKER_REQUEST_READ_DATA: ``x, y, p, sequence_no, requests``
      (up to 7 :class:`ReadRequest`)
    * 9 HOST_DATA_READ: ``sequence_no, requests`` (:class:`DataReadAck`)
    * 12 HOST_DATA_READ_ACK: ``sequence_no``
    * any other id (0, 13-16383): ``raw``, the body bytes uninterpreted
    """
    command: int
    database_path: str | None = None
    x: int = 0
    y: int = 0
    p: int = 0
    region_id: int = 0
    sequence_no: int = 0
    space_available: int = 0
    data: EieioData | None = None
    requests: tuple = ()
    raw: bytes = b""


# --- data packets ----------------------------------------------------------------

def _check_width(values, bits, what):
    top = 1 << bits
    for v in values:
        if not 0 <= v < top:
            raise ProtocolError(f"EIEIO {what} {v!r} does not fit in {bits} bits")


def data_header_size(eieio_type, apply_prefix=False, apply_payload_prefix=False):
    """Bytes before the first event (SM ``EIEIODataHeader.get_header_size``)."""
    return EIEIO_HDR + 2 * bool(apply_prefix) + key_bytes(eieio_type) * bool(apply_payload_prefix)


def max_events(eieio_type, apply_prefix=False, apply_payload_prefix=False):
    """How many events fit in 256 bytes (SM ``EIEIODataMessage.max_n_elements``)."""
    per = key_bytes(eieio_type) * (1 + has_payload(eieio_type))
    room = EIEIO_MAX_BYTES - data_header_size(eieio_type, apply_prefix, apply_payload_prefix)
    return min(255, room // per)


def encode_eieio_data(msg):
    """:class:`EieioData` -> bytes; raises ProtocolError if it cannot be sent."""
    t = msg.type
    if t not in (0, 1, 2, 3):
        raise ProtocolError(f"EIEIO type {t!r} is not 0-3")
    bits = 8 * key_bytes(t)
    n = len(msg.keys)
    if n > 255:
        raise ProtocolError(f"EIEIO count {n} exceeds 255")
    _check_width(msg.keys, bits, "key")
    if has_payload(t):
        if msg.payloads is None or len(msg.payloads) != n:
            raise ProtocolError(f"EIEIO type {EieioType(t).name} needs one payload per key "
                                f"({n} keys, payloads {msg.payloads!r})")
        _check_width(msg.payloads, bits, "payload")
        words = [w for kp in zip(msg.keys, msg.payloads) for w in kp]
    else:
        if msg.payloads is not None:
            raise ProtocolError(f"EIEIO type {EieioType(t).name} carries no payloads")
        words = list(msg.keys)
    if msg.prefix is not None:
        _check_width((msg.prefix,), 16, "key prefix")
    elif msg.prefix_upper:
        raise ProtocolError("EIEIO prefix_upper without a prefix would make a command header")
    if msg.payload_prefix is not None:
        _check_width((msg.payload_prefix,), bits, "payload prefix")
    if not 0 <= msg.tag <= 3:
        raise ProtocolError(f"EIEIO tag {msg.tag!r} is not 0-3")
    size = (data_header_size(t, msg.prefix is not None, msg.payload_prefix is not None)
            + len(words) * (bits // 8))
    if size > EIEIO_MAX_BYTES:
        raise ProtocolError(f"EIEIO packet of {size} bytes exceeds {EIEIO_MAX_BYTES}")
    return _DATA.build(dict(
        header=dict(apply_prefix=msg.prefix is not None, prefix_upper=bool(msg.prefix_upper),
                    apply_payload_prefix=msg.payload_prefix is not None,
                    payload_is_timestamp=bool(msg.timestamp), type=t, tag=msg.tag, count=n),
        prefix=msg.prefix, payload_prefix=msg.payload_prefix, words=words))


def _data_length_error(raw):
    if len(raw) < EIEIO_HDR:
        return ProtocolError(f"EIEIO packet of {len(raw)} bytes is shorter than its header")
    h = EieioDataHeader.parse(raw)
    hdr = data_header_size(h.type, h.apply_prefix, h.apply_payload_prefix)
    if len(raw) < hdr:
        return ProtocolError(f"EIEIO packet of {len(raw)} bytes is truncated inside its "
                             f"{hdr}-byte header/prefix")
    need = hdr + h.count * key_bytes(h.type) * (1 + has_payload(h.type))
    if len(raw) == need:
        return None
    return ProtocolError(f"EIEIO count {h.count} of type {EieioType(h.type).name} needs "
                         f"{need} bytes, packet has {len(raw)}")


def _decode_data(raw):
    try:
        c = _DATA.parse(raw)
    except (ConstructError, struct.error) as e:   # the compiled parser raises struct.error
        err = _data_length_error(raw)
        if err is None:
            raise
        raise err from e
    h = c.header
    words = tuple(c.words)
    if has_payload(h.type):
        keys, payloads = words[0::2], words[1::2]
    else:
        keys, payloads = words, None
    return EieioData(h.type, keys, payloads, c.prefix, bool(h.prefix_upper), c.payload_prefix,
                     bool(h.payload_is_timestamp), h.tag)


def decode_eieio_data(raw):
    """bytes -> :class:`EieioData`; a command header is a ProtocolError here."""
    if len(raw) > EIEIO_MAX_BYTES:
        raise ProtocolError(f"EIEIO packet of {len(raw)} bytes exceeds {EIEIO_MAX_BYTES}")
    if len(raw) >= EIEIO_HDR and is_command(raw):
        raise ProtocolError("EIEIO header has P=0, F=1: a command, not a data packet")
    return _decode_data(raw)


def is_command(raw):
    """True if the header's bits 15:14 are ``01`` (``(hdr & 0xC000) == 0x4000``)."""
    return (raw[1] & 0xC0) == 0x40


def events(msg):
    """``[(key, payload), ...]`` with the prefixes applied as spinnman decodes them.

    ``key |= prefix << 16`` if ``prefix_upper`` else ``key |= prefix``;
    ``payload |= payload_prefix``; for key-only types the payload is the
    payload prefix, or ``None`` without one (SM ``EIEIODataMessage.next_element``).
    """
    kp = 0 if msg.prefix is None else (msg.prefix << 16 if msg.prefix_upper else msg.prefix)
    pp = msg.payload_prefix
    if msg.payloads is None:
        return [(k | kp, pp) for k in msg.keys]
    pp = pp or 0
    return [(k | kp, p | pp) for k, p in zip(msg.keys, msg.payloads)]


def injector_mc_packets(msg, *, apply_prefix=False, prefix=0, prefix_upper=True,
                        check_keys=False, key_space=0, mask=0):
    """The MC packets the reverse-IP-tag injector sends for a data packet.

    Emulates FEC ``reverse_iptag_multicast_source.c`` ``eieio_data_parse_packet``
    with ``process_16_bit_packets``/``process_32_bit_packets`` (protocols §5.1,
    §5.5). The configuration arguments are the vertex's ``struct config``:
    ``apply_prefix``/``prefix`` (a full 32-bit word, e.g. the vertex's
    ``virtual_key``) and ``prefix_upper`` (``prefix_type ==
    PREFIX_TYPE_UPPER_HALF_WORD``, which sPyNNaker's injector uses).

    Key rules, as in the C:

    * P set in the packet: the packet prefix wins; with F it is shifted
      ``<< 16``.
    * P clear but ``apply_prefix`` configured: the configured ``prefix`` is
      used unshifted and ``prefix_upper`` replaces the packet's F.
    * 16-bit keys: if the (effective) prefix is *not* upper, the key is shifted
      ``<< 16`` first, then OR-ed with the prefix. So a KEY_16 packet with no
      prefix anywhere puts its key in the upper half-word.
    * 32-bit keys: ``key | prefix``.
    * ``payload |= payload_prefix``. A payload travels with the MC packet only
      for KEY_PAYLOAD types whose payloads are not timestamps.
    * With ``check_keys`` only keys with ``(key & mask) == key_space`` are sent.

    Not modelled here: buffering of timestamped KEY_PAYLOAD packets whose
    payload prefix is not the current tick (the C buffers future ones and drops
    late ones; that is the kernel's job) and ``has_key = 0`` (nothing is sent).

    Returns ``[(key, payload or None), ...]``, keys and payloads as u32.
    """
    upper = bool(msg.prefix_upper)
    if msg.prefix is not None:
        kp = msg.prefix << 16 if upper else msg.prefix
    elif apply_prefix:
        kp = prefix & 0xFFFFFFFF
        upper = bool(prefix_upper)
    else:
        kp = 0
    pp = msg.payload_prefix or 0
    with_payload = has_payload(msg.type) and not msg.timestamp
    is32 = bool(msg.type & 2)
    payloads = msg.payloads if msg.payloads is not None else (0,) * len(msg.keys)
    out = []
    for k, p in zip(msg.keys, payloads):
        if not is32 and not upper:
            k <<= 16
        k = (k | kp) & 0xFFFFFFFF
        if check_keys and (k & mask) != key_space:
            continue
        out.append((k, ((p | pp) & 0xFFFFFFFF) if with_payload else None))
    return out


# --- command packets -------------------------------------------------------------

def encode_eieio_command(cmd):
    """:class:`EieioCommand` -> bytes."""
    c = cmd.command
    if not 0 <= c < (1 << 14):
        raise ProtocolError(f"EIEIO command id {c!r} is not 0-16383")
    head = EieioCommandHeader.build(dict(packet_class=1, command=c))
    try:
        if c == EieioCommandId.DATABASE:
            body = b"" if cmd.database_path is None else cmd.database_path.encode("utf-8")
        elif c in _BARE_COMMANDS:
            body = b""
        elif c == EieioCommandId.SPINNAKER_REQUEST_BUFFERS:
            body = SpinnakerRequestBuffersBody.build(dict(
                y=cmd.y, x=cmd.x, processor=dict(p=cmd.p, n_requests=0),
                region_id=cmd.region_id, sequence_no=cmd.sequence_no,
                space_available=cmd.space_available))
        elif c == EieioCommandId.HOST_SEND_SEQUENCED_DATA:
            if cmd.data is None:
                raise ProtocolError("HOST_SEND_SEQUENCED_DATA needs an EieioData in .data")
            body = HostSendSequencedDataBody.build(dict(
                region_id=cmd.region_id, sequence_no=cmd.sequence_no,
                data=encode_eieio_data(cmd.data)))
        elif c == EieioCommandId.SPINNAKER_REQUEST_READ_DATA:
            reqs = [ReadRequest(*r)._asdict() for r in cmd.requests]
            if len(reqs) > 7:
                raise ProtocolError(f"SPINNAKER_REQUEST_READ_DATA carries at most 7 requests, "
                                    f"not {len(reqs)}")
            body = SpinnakerRequestReadDataBody.build(dict(
                y=cmd.y, x=cmd.x, processor=dict(p=cmd.p, n_requests=len(reqs)),
                sequence_no=cmd.sequence_no, first=reqs[0] if reqs else None,
                rest=[dict(request=r) for r in reqs[1:]]))
        elif c == EieioCommandId.HOST_DATA_READ:
            acks = [DataReadAck(*a)._asdict() for a in cmd.requests]
            body = HostDataReadBody.build(dict(n_requests=len(acks),
                                               sequence_no=cmd.sequence_no, acks=acks))
        elif c == EieioCommandId.HOST_DATA_READ_ACK:
            body = HostDataReadAckBody.build(dict(sequence_no=cmd.sequence_no))
        else:
            body = bytes(cmd.raw)
    except ConstructError as e:
        raise ProtocolError(f"cannot encode EIEIO command {c}: {e}") from None
    out = head + body
    if len(out) > EIEIO_MAX_BYTES:
        raise ProtocolError(f"EIEIO command of {len(out)} bytes exceeds {EIEIO_MAX_BYTES}")
    return out


def _parse_body(fmt, body, name):
    try:
        return fmt.parse(body)
    except ConstructError:
        raise ProtocolError(f"EIEIO {name} body of {len(body)} bytes does not match its "
                            f"layout (truncated or trailing bytes)") from None


def decode_eieio_command(raw):
    """bytes -> :class:`EieioCommand`."""
    if len(raw) < EIEIO_HDR:
        raise ProtocolError(f"EIEIO packet of {len(raw)} bytes is shorter than its header")
    if len(raw) > EIEIO_MAX_BYTES:
        raise ProtocolError(f"EIEIO packet of {len(raw)} bytes exceeds {EIEIO_MAX_BYTES}")
    h = EieioCommandHeader.parse(raw)
    if h.packet_class != 1:
        raise ProtocolError(f"EIEIO header 0x{int.from_bytes(raw[:2], 'little'):04x} is "
                            f"not a command (bits 15:14 must be 01)")
    c, body = h.command, bytes(raw[EIEIO_HDR:])
    if c == EieioCommandId.DATABASE:
        if not body:
            return EieioCommand(c)
        try:
            return EieioCommand(c, database_path=body.decode("utf-8"))
        except UnicodeDecodeError:
            raise ProtocolError("EIEIO DATABASE path is not UTF-8") from None
    if c in _BARE_COMMANDS:
        if body:
            raise ProtocolError(f"EIEIO command {EieioCommandId(c).name} takes no body, "
                                f"got {len(body)} bytes")
        return EieioCommand(c)
    if c == EieioCommandId.SPINNAKER_REQUEST_BUFFERS:
        b = _parse_body(SpinnakerRequestBuffersBody, body, "SPINNAKER_REQUEST_BUFFERS")
        return EieioCommand(c, x=b.x, y=b.y, p=b.processor.p, region_id=b.region_id,
                            sequence_no=b.sequence_no, space_available=b.space_available)
    if c == EieioCommandId.HOST_SEND_SEQUENCED_DATA:
        b = _parse_body(HostSendSequencedDataBody, body, "HOST_SEND_SEQUENCED_DATA")
        return EieioCommand(c, region_id=b.region_id, sequence_no=b.sequence_no,
                            data=decode_eieio_data(bytes(b.data)))
    if c == EieioCommandId.SPINNAKER_REQUEST_READ_DATA:
        b = _parse_body(SpinnakerRequestReadDataBody, body, "SPINNAKER_REQUEST_READ_DATA")
        reqs = ([b.first] if b.first is not None else []) + [r.request for r in b.rest]
        return EieioCommand(c, x=b.x, y=b.y, p=b.processor.p, sequence_no=b.sequence_no,
                            requests=tuple(ReadRequest(r.channel, r.region_id, r.start_address,
                                                       r.size) for r in reqs))
    if c == EieioCommandId.HOST_DATA_READ:
        b = _parse_body(HostDataReadBody, body, "HOST_DATA_READ")
        return EieioCommand(c, sequence_no=b.sequence_no,
                            requests=tuple(DataReadAck(a.channel, a.region_id, a.space_read)
                                           for a in b.acks))
    if c == EieioCommandId.HOST_DATA_READ_ACK:
        b = _parse_body(HostDataReadAckBody, body, "HOST_DATA_READ_ACK")
        return EieioCommand(c, sequence_no=b.sequence_no)
    return EieioCommand(c, raw=body)


# --- either ----------------------------------------------------------------------

def decode_eieio(raw):
    """bytes -> :class:`EieioData` or :class:`EieioCommand`, by header bits 15:14."""
    raw = bytes(raw)
    if len(raw) < EIEIO_HDR:
        raise ProtocolError(f"EIEIO packet of {len(raw)} bytes is shorter than its header")
    if is_command(raw):
        return decode_eieio_command(raw)
    return decode_eieio_data(raw)


def encode_eieio(msg):
    """:class:`EieioData` or :class:`EieioCommand` -> bytes."""
    if isinstance(msg, EieioCommand):
        return encode_eieio_command(msg)
    return encode_eieio_data(msg)


# --- fast path: Live Packet Gatherer default packets -------------------------------

LPG_FLAGS = 0x38               # D=1, T=1, type KEY_32_BIT: header 0x38nn
LPG_MAX_KEYS = (EIEIO_MAX_BYTES - 6) // 4    # 62 keys after the 6-byte header


def encode_key32_timestamp(keys, timestamp):
    """KEY_32_BIT packet with a timestamp payload prefix, from an array of keys.

    Same bytes as ``encode_eieio_data(EieioData(KEY_32_BIT, keys,
    payload_prefix=timestamp, timestamp=True))``: ``count, 0x38, u32
    timestamp, u32 keys...`` (what ``live_packet_gather.c`` sends with
    sPyNNaker's defaults). At most :data:`LPG_MAX_KEYS` keys.
    """
    k = np.asarray(keys)
    n = k.shape[0]
    if k.ndim != 1 or n > LPG_MAX_KEYS:
        raise ProtocolError(f"a 0x38nn packet carries 0-{LPG_MAX_KEYS} keys, not {k.shape}")
    if n and (k.min() < 0 or int(k.max()) > 0xFFFFFFFF):
        raise ProtocolError("EIEIO 32-bit key out of range")
    if not 0 <= timestamp <= 0xFFFFFFFF:
        raise ProtocolError(f"EIEIO timestamp {timestamp!r} does not fit in 32 bits")
    out = np.empty(6 + 4 * n, np.uint8)
    out[0] = n
    out[1] = LPG_FLAGS
    out[2:6] = np.frombuffer(np.uint32(timestamp).astype("<u4").tobytes(), np.uint8)
    out[6:] = k.astype("<u4").view(np.uint8)
    return out.tobytes()


def encode_key32_timestamp_packets(keys, timestamp):
    """Split any number of keys into 0x38nn packets of at most 62 keys each."""
    k = np.asarray(keys)
    return [encode_key32_timestamp(k[i:i + LPG_MAX_KEYS], timestamp)
            for i in range(0, k.shape[0], LPG_MAX_KEYS)]


# --- a buffer of EIEIO messages (FEC's buffered sending region) ------------------------
#: bytes of each command, header included (FEC reverse_iptag_multicast_source.c
#: ``calculate_eieio_packet_command_size``; HOST_SEND_SEQUENCED_DATA without its packet)
_STREAM_COMMAND_BYTES = {
    EieioCommandId.DATABASE: 2, EieioCommandId.EVENT_PADDING: 2,
    EieioCommandId.EVENT_STOP: 2, EieioCommandId.STOP_SENDING_REQUESTS: 2,
    EieioCommandId.START_SENDING_REQUESTS: 2, EieioCommandId.SPINNAKER_REQUEST_BUFFERS: 12,
    EieioCommandId.HOST_SEND_SEQUENCED_DATA: 4, EieioCommandId.SPINNAKER_REQUEST_READ_DATA: 16,
    EieioCommandId.HOST_DATA_READ: 8,
}


def split_eieio_stream(raw, ended=None):
    """The data packets of a buffer of back-to-back EIEIO messages, as FEC's reverse-IP-tag
    source reads its SEND_BUFFER region: up to an EVENT_STOP command, the end of the
    bytes, or anything it cannot size (stale memory). Padding and other commands are
    skipped. -> list of :class:`EieioData`. ``ended`` (a list), if given, gets True
    appended if the stream ended inside ``raw`` (a stop or an unsizable message), False
    if it ran off the end of the bytes (more may follow)."""
    raw = bytes(raw)
    out = []
    pos = 0
    stop = False
    while pos + EIEIO_HDR <= len(raw):
        if is_command(raw[pos:pos + EIEIO_HDR]):
            cmd = int.from_bytes(raw[pos:pos + 2], "little") & 0x3FFF
            if cmd == EieioCommandId.EVENT_STOP or cmd not in _STREAM_COMMAND_BYTES:
                stop = True
                break
            pos += _STREAM_COMMAND_BYTES[cmd]
            continue
        h = EieioDataHeader.parse(raw[pos:pos + EIEIO_HDR])
        if h.count == 0:
            stop = True
            break
        n = (data_header_size(h.type, h.apply_prefix, h.apply_payload_prefix)
             + h.count * key_bytes(h.type) * (1 + has_payload(h.type)))
        if pos + n > len(raw):
            break
        out.append(_decode_data(raw[pos:pos + n]))
        pos += n
    if ended is not None:
        ended.append(stop)
    return out
