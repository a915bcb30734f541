"""EIEIO codec (protocols §5): goldens, spinnman as an independent oracle, rejections."""
import itertools
import random
import struct

import numpy as np
import pytest
from spinnman.messages.eieio import EIEIOPrefix, EIEIOType
from spinnman.messages.eieio.command_messages import (
    EIEIOCommandHeader, EventStopRequest, HostDataRead, HostDataReadAck, HostSendSequencedData,
    NotificationProtocolDatabaseLocation, NotificationProtocolPauseStop,
    NotificationProtocolStartResume, PaddingRequest, SpinnakerRequestBuffers,
    SpinnakerRequestReadData, StartRequests, StopRequests)
from spinnman.messages.eieio.create_eieio_command import read_eieio_command_message
from spinnman.messages.eieio.create_eieio_data import read_eieio_data_message
from spinnman.messages.eieio.data_messages import EIEIODataHeader, EIEIODataMessage

from spinn_emu.protocol.eieio import (
    LPG_MAX_KEYS, DataReadAck, EieioCommand, EieioCommandId, EieioData, EieioType, ReadRequest,
    decode_eieio, decode_eieio_command, decode_eieio_data, encode_eieio, encode_eieio_command,
    encode_eieio_data, encode_key32_timestamp, encode_key32_timestamp_packets, events,
    injector_mc_packets, is_command, max_events)
from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.protocol.sdp import SdpMessage, decode_udp, encode_udp

K16, KP16, K32, KP32 = (EieioType.KEY_16_BIT, EieioType.KEY_PAYLOAD_16_BIT,
                        EieioType.KEY_32_BIT, EieioType.KEY_PAYLOAD_32_BIT)


def spinnman_data(msg):
    """Build the same packet with spinnman's classes (an independent encoder)."""
    hdr = EIEIODataHeader(
        EIEIOType(int(msg.type)), tag=msg.tag, prefix=msg.prefix,
        prefix_type=(EIEIOPrefix.UPPER_HALF_WORD if msg.prefix_upper
                     else EIEIOPrefix.LOWER_HALF_WORD),
        payload_base=msg.payload_prefix, is_time=msg.timestamp)
    m = EIEIODataMessage(hdr)
    if msg.payloads is None:
        for k in msg.keys:
            m.add_key(k)
    else:
        for k, p in zip(msg.keys, msg.payloads):
            m.add_key_and_payload(k, p)
    return m.bytestring


def spinnman_events(raw):
    """Decode with spinnman: [(key, payload or None)]."""
    m = read_eieio_data_message(raw, 0)
    out = []
    while m.is_next_element:
        e = m.next_element
        out.append((e.key, getattr(e, "payload", None)))
    return out


# --- goldens (protocols §5.3, §5.5, §5.6) -------------------------------------

def test_golden_key16():
    # count 3 | flags 0x00 (P=0 F=0 D=0 T=0 type 0 tag 0) | keys 0, 5, 300 LE
    golden = bytes.fromhex("03 00" "0000 0500 2c01")
    msg = EieioData(K16, (0, 5, 300))
    assert encode_eieio_data(msg) == golden
    assert spinnman_data(msg) == golden
    assert decode_eieio(golden) == msg
    assert events(msg) == [(0, None), (5, None), (300, None)]


def test_golden_lpg_default_0x38():
    # count 2 | flags 0x38 (D=1, T=1, type 2 KEY_32_BIT) | timestamp 1234 u32 | keys u32
    golden = bytes.fromhex("02 38" "d2040000" "00000100" "05000100")
    msg = EieioData(K32, (0x10000, 0x10005), payload_prefix=1234, timestamp=True)
    assert encode_eieio_data(msg) == golden
    # spinnman's create(timestamp=...) is how the LPG format is built host-side
    sm = EIEIODataMessage.create(EIEIOType.KEY_32_BIT, timestamp=1234)
    sm.add_key(0x10000)
    sm.add_key(0x10005)
    assert sm.bytestring == golden
    assert decode_eieio(golden) == msg
    # the header word is 0x38nn
    assert struct.unpack_from("<H", golden)[0] == 0x3800 | 2
    # key-only with a payload prefix: each event's payload is the timestamp
    assert events(msg) == [(0x10000, 1234), (0x10005, 1234)] == spinnman_events(golden)
    assert encode_key32_timestamp([0x10000, 0x10005], 1234) == golden


def test_golden_sdp_wrapped_injection_core_1_0_3():
    # protocols §5.5: pad 0000 | flags 07 | tag 00 | dest port 1 cpu 3 = 0x23 | srce 00 |
    # dest y 00, x 01 | srce y 00, x 00 | EIEIO KEY_16 keys 0, 5, 300
    golden = bytes.fromhex("0000 07 00 23 00 00 01 00 00" "0300 0000 0500 2c01")
    eieio = encode_eieio(EieioData(K16, (0, 5, 300)))
    sdp = SdpMessage(flags=0x07, tag=0, dest_port_cpu=(1 << 5) | 3, srce_port_cpu=0,
                     dest_x=1, dest_y=0, srce_x=0, srce_y=0, data=eieio)
    assert encode_udp(sdp) == golden
    back = decode_udp(golden)
    assert (back.dest_port, back.dest_cpu, back.dest_x, back.dest_y) == (1, 3, 1, 0)
    assert decode_eieio(back.data) == EieioData(K16, (0, 5, 300))


def test_golden_lpg_header_fields_from_c_expression():
    # live_packet_gather.c: apply_prefix << 15 | prefix_type << 14 |
    # payload_apply_prefix << 13 | payload_timestamp << 12 | packet_type << 10 | count
    for count in (0, 1, 62):
        hdr = 0 << 15 | 0 << 14 | 1 << 13 | 1 << 12 | 2 << 10 | count
        raw = struct.pack("<HI", hdr, 77) + struct.pack(f"<{count}I", *range(count))
        assert decode_eieio(raw) == EieioData(K32, tuple(range(count)), payload_prefix=77,
                                              timestamp=True)


# --- spinnman as oracle over every header combination --------------------------

def _combos():
    for t, prefix, upper, pp, ts, tag in itertools.product(
            (K16, KP16, K32, KP32), (None, 0x1234), (False, True), (None, 0xBEEF),
            (False, True), (0, 3)):
        if prefix is None and upper:
            continue
        yield t, prefix, upper, pp, ts, tag


@pytest.mark.parametrize("t,prefix,upper,pp,ts,tag", list(_combos()))
def test_matches_spinnman(t, prefix, upper, pp, ts, tag):
    rng = random.Random(hash((t, prefix, upper, pp, ts, tag)))
    bits = 32 if t & 2 else 16
    n = rng.randint(0, 12)
    keys = tuple(rng.getrandbits(bits) for _ in range(n))
    payloads = tuple(rng.getrandbits(bits) for _ in range(n)) if t & 1 else None
    msg = EieioData(t, keys, payloads, prefix, upper, pp, ts, tag)
    raw = encode_eieio_data(msg)
    assert raw == spinnman_data(msg)
    assert decode_eieio(raw) == msg
    assert events(msg) == spinnman_events(raw)
    h = EIEIODataHeader.from_bytestring(raw, 0)
    assert (h.count, h.tag, h.prefix, h.payload_base, h.is_time) == (n, tag, prefix, pp, ts)


def test_events_prefix_rules_by_hand():
    # lower prefix ORs into the low half, upper prefix is shifted << 16
    lower = EieioData(K16, (0x0005,), prefix=0x0040)
    upper = EieioData(K16, (0x0005,), prefix=0x0012, prefix_upper=True)
    assert events(lower) == [(0x0045, None)]
    assert events(upper) == [(0x00120005, None)]
    kp = EieioData(KP16, (1, 2), (0x10, 0x20), payload_prefix=0x3)
    assert events(kp) == [(1, 0x13), (2, 0x23)]


def test_max_events():
    assert max_events(K16) == 127            # FEC/sPyNNaker: <= 127 per packet
    assert max_events(K32) == 63
    assert max_events(KP32) == 31
    assert max_events(K32, apply_payload_prefix=True) == LPG_MAX_KEYS == 62
    for t in (K16, KP16, K32, KP32):
        n = max_events(t)
        keys = tuple(range(n))
        msg = EieioData(t, keys, keys if t & 1 else None)
        assert len(encode_eieio_data(msg)) <= 256
        with pytest.raises(ProtocolError):
            encode_eieio_data(EieioData(t, keys + (0,), keys + (0,) if t & 1 else None))


# --- rejections ----------------------------------------------------------------

@pytest.mark.parametrize("raw,why", [
    (b"", "shorter than its header"),
    (b"\x01", "shorter than its header"),
    (bytes.fromhex("0300 0000 0500"), "count 3"),                  # one key missing
    (bytes.fromhex("0100 0000 0000"), "count 1"),                  # trailing bytes
    (bytes.fromhex("0080 12"), "truncated inside its 4-byte"),     # prefix cut
    (bytes.fromhex("00a8 0100 0200 00"), "truncated inside its 8-byte"),  # u32 payload prefix cut
    (bytes.fromhex("010c 0100 0000 0200"), "count 1"),             # KP32: 8 bytes per event
    (bytes([255, 0x00]) + b"\0" * 510, "exceeds 256"),
])
def test_data_rejections(raw, why):
    with pytest.raises(ProtocolError, match=why):
        decode_eieio(raw)


def test_data_decoder_refuses_command_header():
    with pytest.raises(ProtocolError, match="command"):
        decode_eieio_data(bytes.fromhex("0140"))
    assert is_command(bytes.fromhex("0140"))
    assert not is_command(bytes.fromhex("00c0"))  # P=1, F=1: data with upper prefix


@pytest.mark.parametrize("msg", [
    EieioData(K16, (0x10000,)),                              # key too wide
    EieioData(K32, (-1,)),
    EieioData(KP16, (1, 2), (3,)),                           # payload count
    EieioData(KP16, (1,), None),
    EieioData(K16, (1,), (2,)),                              # payloads on a key-only type
    EieioData(K16, (1,), prefix_upper=True),                 # would be a command header
    EieioData(K16, (1,), prefix=0x10000),
    EieioData(K16, (1,), payload_prefix=0x10000),
    EieioData(K16, (1,), tag=4),
    EieioData(4, (1,)),
    EieioData(K16, tuple(range(256))),                       # count > 255
    EieioData(K32, tuple(range(64))),                        # > 256 bytes
])
def test_encode_rejections(msg):
    with pytest.raises(ProtocolError):
        encode_eieio_data(msg)


# --- commands ----------------------------------------------------------------

def test_command_header_bytes():
    # 0 << 15 | 1 << 14 | id, little-endian: command 1 is 01 40
    assert encode_eieio_command(EieioCommand(EieioCommandId.DATABASE)) == bytes.fromhex("0140")
    assert encode_eieio_command(EieioCommand(0x3FFF, raw=b"\x07")) == bytes.fromhex("ff7f07")
    assert EIEIOCommandHeader(0x3FFF).bytestring == bytes.fromhex("ff7f")


@pytest.mark.parametrize("ours,theirs", [
    (EieioCommand(EieioCommandId.EVENT_PADDING), PaddingRequest()),
    (EieioCommand(EieioCommandId.EVENT_STOP), EventStopRequest()),
    (EieioCommand(EieioCommandId.STOP_SENDING_REQUESTS), StopRequests()),
    (EieioCommand(EieioCommandId.START_SENDING_REQUESTS), StartRequests()),
    (EieioCommand(EieioCommandId.STOP_PAUSE_NOTIFICATION), NotificationProtocolPauseStop()),
    (EieioCommand(EieioCommandId.START_RESUME_NOTIFICATION), NotificationProtocolStartResume()),
    (EieioCommand(EieioCommandId.DATABASE), NotificationProtocolDatabaseLocation()),
    (EieioCommand(EieioCommandId.DATABASE, database_path="/tmp/run 1/io_database.sqlite3"),
     NotificationProtocolDatabaseLocation("/tmp/run 1/io_database.sqlite3")),
    (EieioCommand(EieioCommandId.SPINNAKER_REQUEST_BUFFERS, x=1, y=0, p=3, region_id=3,
                  sequence_no=9, space_available=0x12345),
     SpinnakerRequestBuffers(1, 0, 3, 3, 9, 0x12345)),
    (EieioCommand(EieioCommandId.HOST_DATA_READ, sequence_no=4,
                  requests=(DataReadAck(0, 2, 100), DataReadAck(1, 3, 0xFFFFFFFF))),
     HostDataRead(2, 4, [0, 1], [2, 3], [100, 0xFFFFFFFF])),
    (EieioCommand(EieioCommandId.HOST_DATA_READ_ACK, sequence_no=200), HostDataReadAck(200)),
], ids=lambda v: getattr(v, "command", type(v).__name__))
def test_commands_match_spinnman(ours, theirs):
    raw = encode_eieio_command(ours)
    assert raw == theirs.bytestring
    assert decode_eieio(raw) == ours


def test_spinnaker_request_buffers_golden():
    # 06 40 | y 00 | x 01 | p 3 << 3 = 18 | pad 00 | region 03 | seq 09 | space u32
    golden = bytes.fromhex("0640" "00 01 18 00 03 09" "45230100")
    cmd = EieioCommand(EieioCommandId.SPINNAKER_REQUEST_BUFFERS, x=1, y=0, p=3, region_id=3,
                       sequence_no=9, space_available=0x12345)
    assert encode_eieio(cmd) == golden
    sm = read_eieio_command_message(golden, 0)
    assert (sm.x, sm.y, sm.p, sm.region_id, sm.sequence_no, sm.space_available) == \
        (1, 0, 3, 3, 9, 0x12345)


def test_host_send_sequenced_data():
    inner = EieioData(K32, (0x800, 0x801), payload_prefix=17, timestamp=True)
    cmd = EieioCommand(EieioCommandId.HOST_SEND_SEQUENCED_DATA, region_id=3, sequence_no=6,
                       data=inner)
    # 07 40 | region 03 | seq 06 | embedded data packet
    golden = bytes.fromhex("0740 03 06") + encode_eieio_data(inner)
    assert encode_eieio(cmd) == golden
    theirs = HostSendSequencedData(3, 6, EIEIODataMessage.create(EIEIOType.KEY_32_BIT,
                                                                 timestamp=17))
    theirs.eieio_data_message.add_key(0x800)
    theirs.eieio_data_message.add_key(0x801)
    assert theirs.bytestring == golden
    assert decode_eieio(golden) == cmd
    # FEC eieio_command_parse_sequenced_data reads eieio_msg_ptr[1] as a u16:
    # region = low byte, sequence = high byte
    word = struct.unpack_from("<H", golden, 2)[0]
    assert (word & 0xFF, word >> 8) == (3, 6)


def test_spinnaker_request_read_data():
    # 08 40 | y 00 | x 01 | p 2 << 3 | n 2 = 0x12 | seq 05 |
    #   first:  channel 0, region 4, start u32, size u32        (10 bytes)
    #   second: pad 2, channel 1, region 5, start u32, size u32 (12 bytes)
    golden = bytes.fromhex("0840" "00 01 12 05"
                           "00 04 00004060 00010000"
                           "0000 01 05 00804060 00020000")
    cmd = EieioCommand(EieioCommandId.SPINNAKER_REQUEST_READ_DATA, x=1, y=0, p=2, sequence_no=5,
                       requests=(ReadRequest(0, 4, 0x60400000, 0x100),
                                 ReadRequest(1, 5, 0x60408000, 0x200)))
    assert encode_eieio(cmd) == golden
    assert decode_eieio(golden) == cmd
    # spinnman's decoder agrees (its encoder swaps x/y and repeats start_address(0))
    sm = SpinnakerRequestReadData.from_bytestring(EIEIOCommandHeader(8), golden, 2)
    assert (sm.x, sm.y, sm.p, sm.sequence_no, sm.n_requests) == (1, 0, 2, 5, 2)
    assert [(sm.channel(i), sm.region_id(i), sm.start_address(i), sm.space_to_be_read(i))
            for i in range(2)] == [tuple(r) for r in cmd.requests]


def test_host_data_read_decoded_by_spinnman():
    cmd = EieioCommand(EieioCommandId.HOST_DATA_READ, sequence_no=1,
                       requests=(DataReadAck(2, 7, 4096),))
    raw = encode_eieio(cmd)
    # 09 40 | n 01 | seq 01 | pad 0000 | channel 02 | region 07 | space u32
    assert raw == bytes.fromhex("0940 01 01 0000 02 07 00100000")
    sm = read_eieio_command_message(raw, 0)
    assert (sm.n_requests, sm.sequence_no, sm.channel(0), sm.region_id(0), sm.space_read(0)) \
        == (1, 1, 2, 7, 4096)


def test_unknown_command_keeps_body():
    raw = bytes.fromhex("0040 aabb")       # id 0 (FEC BUFFER_READ, unused)
    assert decode_eieio(raw) == EieioCommand(0, raw=b"\xaa\xbb")
    assert encode_eieio(decode_eieio(raw)) == raw


@pytest.mark.parametrize("raw,why", [
    (bytes.fromhex("0240 00"), "takes no body"),
    (bytes.fromhex("0640 0001180003"), "SPINNAKER_REQUEST_BUFFERS"),           # truncated
    (bytes.fromhex("0640 000118000309 45230100 ff"), "SPINNAKER_REQUEST_BUFFERS"),  # trailing
    (bytes.fromhex("0740 03"), "HOST_SEND_SEQUENCED_DATA"),
    (bytes.fromhex("0740 0306 0140"), "command, not a data packet"),          # embedded command
    (bytes.fromhex("0740 0306 0200 0100"), "count 2"),                         # embedded short
    (bytes.fromhex("0840 0001 1205 0004 00004060"), "SPINNAKER_REQUEST_READ_DATA"),
    (bytes.fromhex("0940 0201 0000 0207 00100000"), "HOST_DATA_READ"),         # n=2, one ack
    (bytes.fromhex("0c40"), "HOST_DATA_READ_ACK"),
    (bytes.fromhex("0c40 0102"), "HOST_DATA_READ_ACK"),
    (bytes.fromhex("0140 ff fe"), "UTF-8"),
    (bytes.fromhex("0140") + b"x" * 255, "exceeds 256"),
])
def test_command_rejections(raw, why):
    with pytest.raises(ProtocolError, match=why):
        decode_eieio(raw)


def test_command_decoder_refuses_data_header():
    with pytest.raises(ProtocolError, match="not a command"):
        decode_eieio_command(bytes.fromhex("0000"))


def test_command_encode_rejections():
    with pytest.raises(ProtocolError):
        encode_eieio_command(EieioCommand(1 << 14))
    with pytest.raises(ProtocolError):
        encode_eieio_command(EieioCommand(EieioCommandId.HOST_SEND_SEQUENCED_DATA))
    with pytest.raises(ProtocolError):
        encode_eieio_command(EieioCommand(EieioCommandId.HOST_DATA_READ_ACK, sequence_no=256))
    with pytest.raises(ProtocolError):
        encode_eieio_command(EieioCommand(EieioCommandId.DATABASE, database_path="x" * 255))
    with pytest.raises(ProtocolError):
        encode_eieio_command(EieioCommand(EieioCommandId.SPINNAKER_REQUEST_READ_DATA,
                                          requests=(ReadRequest(0, 0, 0, 0),) * 8))


# --- the on-chip injector rule (FEC process_16_bit_packets) ----------------------

VIRTUAL_KEY = 0x00120000     # an injector vertex's routing key (upper half-word prefix)


def test_injector_configured_upper_prefix_for_16bit_ids():
    # sPyNNaker's default: KEY_16 neuron ids, injector configured with
    # prefix = virtual_key, prefix_type = UPPER_HALF_WORD -> key = virtual_key | id
    msg = decode_eieio(bytes.fromhex("0300 0000 0500 2c01"))
    assert injector_mc_packets(msg, apply_prefix=True, prefix=VIRTUAL_KEY, prefix_upper=True) \
        == [(0x00120000, None), (0x00120005, None), (0x0012012C, None)]


def test_injector_configured_lower_prefix_shifts_key_up():
    msg = EieioData(K16, (5,))
    assert injector_mc_packets(msg, apply_prefix=True, prefix=0x0042, prefix_upper=False) \
        == [(0x00050042, None)]


def test_injector_packet_prefix_wins_and_differs_from_spinnman_for_lower():
    lower = EieioData(K16, (5,), prefix=0x0042)                  # P=1, F=0
    upper = EieioData(K16, (5,), prefix=0x0012, prefix_upper=True)
    cfg = dict(apply_prefix=True, prefix=0x7F000000, prefix_upper=True)
    assert injector_mc_packets(lower, **cfg) == [(0x00050042, None)]   # key << 16 | prefix
    assert events(lower) == [(0x00000047, None)]                        # spinnman: key | prefix
    assert injector_mc_packets(upper, **cfg) == [(0x00120005, None)] == events(upper)


def test_injector_16bit_without_any_prefix_goes_to_upper_half():
    assert injector_mc_packets(EieioData(K16, (0x0003,))) == [(0x00030000, None)]


def test_injector_32bit_keys():
    full = EieioData(K32, (0x00120005,))
    assert injector_mc_packets(full, apply_prefix=True, prefix=VIRTUAL_KEY) == \
        [(0x00120005, None)]
    pref = EieioData(K32, (0x5,), prefix=0x0012, prefix_upper=True)
    assert injector_mc_packets(pref) == [(0x00120005, None)]
    low = EieioData(K32, (0x50000,), prefix=0x0012)
    assert injector_mc_packets(low) == [(0x00050012, None)]


def test_injector_payloads():
    kp = EieioData(KP32, (0x10, 0x11), (0x100, 0x200), payload_prefix=0x3)
    assert injector_mc_packets(kp) == [(0x10, 0x103), (0x11, 0x203)]
    kp16 = EieioData(KP16, (0x1,), (0x7,), payload_prefix=0x10)
    assert injector_mc_packets(kp16, apply_prefix=True, prefix=VIRTUAL_KEY) == \
        [(0x00120001, 0x17)]
    timed = EieioData(KP32, (0x10,), (5,), timestamp=True)        # payload is a time: not sent
    assert injector_mc_packets(timed) == [(0x10, None)]
    key_only_ts = EieioData(K32, (0x10,), payload_prefix=9, timestamp=True)
    assert injector_mc_packets(key_only_ts) == [(0x10, None)]


def test_injector_check_keys():
    msg = EieioData(K32, (0x00120001, 0x00130001, 0x001200FF))
    assert injector_mc_packets(msg, check_keys=True, key_space=0x00120000, mask=0xFFFF0000) == \
        [(0x00120001, None), (0x001200FF, None)]


# --- the numpy fast path ---------------------------------------------------------

def test_fast_path_matches_codec():
    rng = np.random.default_rng(1)
    for n in (0, 1, 2, 17, LPG_MAX_KEYS):
        keys = rng.integers(0, 1 << 32, n, dtype=np.uint64)
        ts = int(rng.integers(0, 1 << 32))
        raw = encode_key32_timestamp(keys.astype(np.uint32), ts)
        assert raw == encode_eieio_data(EieioData(K32, tuple(int(k) for k in keys),
                                                  payload_prefix=ts, timestamp=True))
        assert raw[1] == 0x38 and raw[0] == n
        assert decode_eieio(raw).keys == tuple(int(k) for k in keys)


def test_fast_path_limits_and_chunks():
    with pytest.raises(ProtocolError):
        encode_key32_timestamp(np.arange(LPG_MAX_KEYS + 1), 0)
    with pytest.raises(ProtocolError):
        encode_key32_timestamp([1 << 32], 0)
    with pytest.raises(ProtocolError):
        encode_key32_timestamp([1], -1)
    keys = np.arange(130, dtype=np.uint32) + 0x10000
    pkts = encode_key32_timestamp_packets(keys, 42)
    assert [p[0] for p in pkts] == [62, 62, 6]
    assert all(len(p) <= 256 for p in pkts)
    got = [k for p in pkts for k, ts in events(decode_eieio(p)) if ts == 42]
    assert got == keys.tolist()


def test_round_trip_random():
    rng = random.Random(7)
    for _ in range(200):
        t = rng.randrange(4)
        bits = 32 if t & 2 else 16
        pfx = rng.choice((None, rng.getrandbits(16)))
        pp = rng.choice((None, rng.getrandbits(bits)))
        n = rng.randint(0, max_events(t, pfx is not None, pp is not None))
        keys = tuple(rng.getrandbits(bits) for _ in range(n))
        pls = tuple(rng.getrandbits(bits) for _ in range(n)) if t & 1 else None
        msg = EieioData(t, keys, pls, pfx, pfx is not None and rng.random() < .5, pp,
                        rng.random() < .5, rng.randrange(4))
        assert decode_eieio(encode_eieio(msg)) == msg
