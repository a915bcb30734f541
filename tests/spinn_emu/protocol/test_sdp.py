"""SDP over UDP (protocols §2): goldens, rig/spinnman as oracles, rejections."""
import collections
import collections.abc
import inspect
import random
import struct

import pytest
from spinnman.messages.sdp import SDPFlag, SDPHeader, SDPMessage

from spinn_emu.consts import PORT_ETH
from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.protocol.sdp import (
    MAX_UDP_SDP, SdpMessage, decode_sdp, decode_udp, encode_sdp, encode_sdp_header, encode_udp,
    port_cpu)


def _rig_packets():
    if not hasattr(inspect, "getargspec"):
        inspect.getargspec = lambda f: tuple(inspect.getfullargspec(f))[:4]
    if not hasattr(collections, "Iterable"):
        collections.Iterable = collections.abc.Iterable
    from rig.machine_control import packets
    return packets


def msg(**kw):
    base = dict(flags=0x87, tag=0xFF, dest_port_cpu=0, srce_port_cpu=PORT_ETH, dest_x=0,
                dest_y=0, srce_x=0, srce_y=0, data=b"")
    base.update(kw)
    return SdpMessage(**base)


# --- goldens -----------------------------------------------------------------------

def test_golden_iptag_set_reply_18_bytes():
    # protocols §5.6 / §8.3: the reprogram_tag_to_listener reply
    # pad 0000 | flags 07 | tag 08 (transient) | dest ff | srce 00 |
    # dest y 00 x 00 | srce y 00 x 00 | then SCP data: rc 0080 | seq 0000 | arg1 01000000
    golden = bytes.fromhex("0000" "07" "08" "ff" "00" "0000" "0000" "8000" "0000" "01000000")
    assert len(golden) == 18
    m = decode_udp(golden)
    assert (m.flags, m.tag, m.dest_port_cpu, m.srce_port_cpu) == (0x07, 8, 0xFF, 0)
    assert (m.dest_x, m.dest_y, m.srce_x, m.srce_y) == (0, 0, 0, 0)
    assert m.data == bytes.fromhex("8000 0000 01000000")
    assert encode_udp(m) == golden
    # FEC's test for the handshake reply
    assert len(golden) == 18 and golden[2] == 0x07 and golden[4] == 0xFF


def test_golden_injection_header_core_1_0_3():
    # protocols §5.5: flags 07, tag 0, dest port 1 cpu 3, srce 0, dest (x=1, y=0)
    golden = bytes.fromhex("0000 07 00 23 00 00 01 00 00")
    m = msg(flags=0x07, tag=0, dest_port_cpu=port_cpu(1, 3), srce_port_cpu=0, dest_x=1)
    assert encode_udp(m) == golden
    d = decode_udp(golden)
    assert (d.dest_port, d.dest_cpu, d.srce_port, d.srce_cpu) == (1, 3, 0, 0)
    assert d.dest_addr == 0x0100 and d.srce_addr == 0


def test_address_bytes_are_y_then_x():
    # dest_addr u16 LE = x << 8 | y: byte 6 = dest y, byte 7 = dest x (UDP offsets)
    raw = encode_udp(msg(dest_x=0x12, dest_y=0x34, srce_x=0x56, srce_y=0x78))
    assert raw[6:10] == bytes([0x34, 0x12, 0x78, 0x56])
    assert struct.unpack_from("<HH", raw, 6) == (0x1234, 0x5678)


def test_port_cpu_byte():
    assert port_cpu(7, 31) == PORT_ETH == 0xFF
    assert port_cpu(1, 3) == 0x23
    m = msg(dest_port_cpu=0xFF, srce_port_cpu=port_cpu(3, 17))
    assert (m.dest_port, m.dest_cpu, m.srce_port, m.srce_cpu) == (7, 31, 3, 17)


def test_pad_is_kept_and_ignored():
    raw = bytes.fromhex("4000 07 00 ff 00 0000 0000 8000 0100")   # garbage pad (SM virtual5)
    m = decode_udp(raw)
    assert m.pad == b"\x40\x00" and m.flags == 0x07
    assert encode_udp(m) == raw
    assert encode_udp(m.replace(pad=b"\0\0"))[2:] == raw[2:]


# --- rig and spinnman as oracles ------------------------------------------------

def test_matches_rig_sdp_packet():
    packets = _rig_packets()
    rng = random.Random(1)
    for _ in range(100):
        f = dict(reply_expected=rng.random() < .5, tag=rng.randrange(256),
                 dest_port=rng.randrange(8), dest_cpu=rng.randrange(32),
                 src_port=rng.randrange(8), src_cpu=rng.randrange(32),
                 dest_x=rng.randrange(256), dest_y=rng.randrange(256),
                 src_x=rng.randrange(256), src_y=rng.randrange(256),
                 data=bytes(rng.randrange(256) for _ in range(rng.randrange(273))))
        theirs = packets.SDPPacket(**f).bytestring
        ours = SdpMessage(0x87 if f["reply_expected"] else 0x07, f["tag"],
                          port_cpu(f["dest_port"], f["dest_cpu"]),
                          port_cpu(f["src_port"], f["src_cpu"]),
                          f["dest_x"], f["dest_y"], f["src_x"], f["src_y"], f["data"])
        assert encode_udp(ours) == theirs
        back = packets.SDPPacket.from_bytestring(encode_udp(ours))
        assert (back.dest_x, back.dest_y, back.dest_cpu, back.src_port) == \
            (f["dest_x"], f["dest_y"], f["dest_cpu"], f["src_port"])


def test_matches_spinnman_header():
    # spinnman's bytestring has no pad: it is our encode_sdp form
    hdr = SDPHeader(flags=SDPFlag.REPLY_NOT_EXPECTED, tag=0, destination_port=1,
                    destination_cpu=3, destination_chip_x=1, destination_chip_y=0,
                    source_port=0, source_cpu=0, source_chip_x=0, source_chip_y=0)
    sm = SDPMessage(hdr, b"\x03\x00\x00\x00\x05\x00\x2c\x01")
    ours = msg(flags=0x07, tag=0, dest_port_cpu=0x23, srce_port_cpu=0, dest_x=1,
               data=b"\x03\x00\x00\x00\x05\x00\x2c\x01")
    assert encode_sdp(ours) == sm.bytestring
    assert encode_sdp_header(ours) == hdr.bytestring
    assert decode_sdp(sm.bytestring) == ours


def test_spinnman_accepts_our_reply_flags():
    # spinnman parses flags with SDPFlag(flags): 0x07, 0x87, 0x27, 0xA7 only
    for flags in (0x07, 0x87, 0x27, 0xA7):
        raw = encode_sdp(msg(flags=flags))
        assert SDPHeader.from_bytestring(raw, 0).flags == SDPFlag(flags)


# --- round trip and rejections ---------------------------------------------------

def test_round_trip_random():
    rng = random.Random(2)
    for _ in range(200):
        m = SdpMessage(*(rng.randrange(256) for _ in range(8)),
                       data=bytes(rng.randrange(256) for _ in range(rng.randrange(273))),
                       pad=bytes((rng.randrange(256), rng.randrange(256))))
        assert decode_udp(encode_udp(m)) == m
        assert decode_sdp(encode_sdp(m)) == m.replace(pad=b"\0\0")


@pytest.mark.parametrize("n", [0, 1, 9])
def test_udp_truncated(n):
    with pytest.raises(ProtocolError, match="shorter"):
        decode_udp(bytes(n))


def test_udp_oversized():
    assert MAX_UDP_SDP == 2 + 8 + 16 + 256
    decode_udp(bytes(MAX_UDP_SDP))
    with pytest.raises(ProtocolError, match="exceeds"):
        decode_udp(bytes(MAX_UDP_SDP + 1))


def test_sdp_truncated_and_oversized():
    with pytest.raises(ProtocolError, match="shorter"):
        decode_sdp(bytes(7))
    decode_sdp(bytes(8 + 272))
    with pytest.raises(ProtocolError, match="exceeds"):
        decode_sdp(bytes(8 + 273))


def test_precompiled_header_is_the_construct_definition():
    """encode/decode go through a precompiled struct (every SCP message, live-output
    packet and P2P hop); it must be SdpHeader / SdpOverUdp to the byte, both ways."""
    from spinn_emu.protocol.sdp import SdpHeader, SdpOverUdp
    rnd = random.Random(7)
    names = ["flags", "tag", "dest_port_cpu", "srce_port_cpu", "dest_x", "dest_y", "srce_x",
             "srce_y"]
    for _ in range(300):
        f = {k: rnd.randrange(256) for k in names}
        data = bytes(rnd.randrange(256) for _ in range(rnd.randrange(20)))
        pad = bytes(rnd.randrange(256) for _ in range(2))
        m = SdpMessage(**f, data=data, pad=pad)
        assert encode_sdp_header(m) == SdpHeader.build(f)
        assert encode_udp(m) == SdpOverUdp.build(dict(pad=pad, header=f, data=data))
        assert encode_sdp(m) == SdpHeader.build(f) + data
        assert decode_udp(encode_udp(m)) == m
        assert decode_sdp(encode_sdp(m)) == SdpMessage(**f, data=data)
