"""On-chip packet codec (protocols §6): control byte, parity, P2P keys."""
import random

import pytest

from spinn_emu.protocol.errors import ProtocolError
from spinn_emu.protocol.mc import (
    SCAMP_MC_ROUTING_KEY, SCAMP_MC_ROUTING_MASK, SCAMP_MC_SIGNAL_KEY, SCAMP_MC_TIME_SYNC_KEY,
    ControlByte, P2pType, Packet, PktType, compute_parity, control_byte, decode_packet,
    encode_packet, fr_packet, mc_packet, nn_packet, p2p_key, p2p_packet, packet_from_tcr,
    parity_ok, split_p2p_key)

# ST include/spinnaker.h TCR values (control byte = bits 23:16)
PKT_MC, PKT_P2P, PKT_NN, PKT_NND, PKT_FR = (0x00000000, 0x00400000, 0x00800000, 0x00A00000,
                                            0x00C00000)
PKT_PL = 0x00020000


def popcount_odd(raw):
    return sum(bin(b).count("1") for b in raw) % 2 == 1


# --- goldens ---------------------------------------------------------------------

def test_golden_mc_no_payload():
    # control 0x00: type MC, no payload; key 0x12345678 has 13 ones -> parity 0
    # bytes: control | key LE
    assert encode_packet(mc_packet(0x12345678)) == bytes.fromhex("00" "78563412")


def test_golden_mc_zero_key_sets_parity():
    # zero ones -> parity bit 1 so the packet has odd parity
    assert encode_packet(mc_packet(0)) == bytes.fromhex("01" "00000000")


def test_golden_mc_with_payload():
    # control 0x02 (payload) + key 13 ones + payload 1 one = 15 -> parity 0
    assert encode_packet(mc_packet(0x12345678, 1)) == bytes.fromhex("02" "78563412" "01000000")


def test_golden_scamp_signal_packet():
    # SCAMP's signal MC packet: key 0xFFFF5555 (24 ones), payload = signal word for
    # SYNC0 (4 << 16 | 0xFF << 8 | app 17 = 0x0004FF11, 11 ones), control 0x02 (1 one)
    # -> 36 ones, even -> parity 1 -> control 0x03
    raw = encode_packet(mc_packet(SCAMP_MC_SIGNAL_KEY, 0x0004FF11))
    assert raw == bytes.fromhex("03" "5555ffff" "11ff0400")


def test_golden_nn_from_scamp_tcr():
    # scamp-nn.c ff_nn_send: pkt_tx(PKT_NN + PKT_PL + (link << 18), data, key)
    for link in range(6):
        tcr = PKT_NN + PKT_PL + (link << 18)
        pkt = packet_from_tcr(tcr, 0x063F1800, 0)
        assert pkt == nn_packet(0x063F1800, 0, route=link)
        assert pkt.nn_route == link and not pkt.nn_direct
        assert control_byte(pkt) & 0xFE == (tcr >> 16) & 0xFE
    assert control_byte(nn_packet(0, 0, route=5)) & 0xFE == 0x96   # 10 0 101 1 -


def test_golden_type_codes_from_tcr():
    for tcr, t in ((PKT_MC, PktType.PKT_MC), (PKT_P2P, PktType.PKT_P2P),
                   (PKT_NN, PktType.PKT_NN), (PKT_FR, PktType.PKT_FR)):
        assert packet_from_tcr(tcr, 1).type == t
        assert packet_from_tcr(tcr, 1).payload is None
        assert packet_from_tcr(tcr | PKT_PL, 1, 9).payload == 9
    nnd = packet_from_tcr(PKT_NND, 0x1)
    assert nnd.type == PktType.PKT_NN and nnd.nn_direct


def test_control_bitstruct_fields():
    # 0xA6 = 10 10 01 1 0: NN, bits 5:4 = 2 (T), bits 3:2 = 1, payload, parity 0
    c = ControlByte.parse(b"\xa6")
    assert (c.type, c.bits_5_4, c.bits_3_2, c.payload, c.parity) == (2, 2, 1, True, False)
    assert ControlByte.build(dict(type=3, bits_5_4=1, bits_3_2=2, payload=False,
                                  parity=True)) == bytes([0b11_01_10_0_1])


def test_field_accessors():
    p = mc_packet(5, timestamp=2, emergency=3)
    assert (p.timestamp, p.emergency, p.bits_3_2, p.bits_5_4) == (2, 3, 2, 3)
    q = p2p_packet(p2p_key(1, 1), 7, seq=1, timestamp=3)
    assert (q.seq, q.timestamp, q.type) == (1, 3, PktType.PKT_P2P)
    f = fr_packet(9, emergency=1)
    assert (f.type, f.emergency) == (PktType.PKT_FR, 1)
    n = nn_packet(0, route=4, direct=True)
    assert (n.nn_route, n.nn_direct, n.bits_5_4, n.bits_3_2) == (4, True, 3, 0)


def test_scamp_keys():
    assert SCAMP_MC_SIGNAL_KEY == 0xFFFF5555
    assert SCAMP_MC_TIME_SYNC_KEY == 0xFFFF5554
    # one table entry catches both
    for k in (SCAMP_MC_SIGNAL_KEY, SCAMP_MC_TIME_SYNC_KEY):
        assert k & SCAMP_MC_ROUTING_MASK == SCAMP_MC_ROUTING_KEY


# --- parity ----------------------------------------------------------------------

def test_parity_is_odd_over_whole_packet():
    rng = random.Random(3)
    for _ in range(500):
        t = rng.randrange(4)
        pl = rng.choice((None, rng.getrandbits(32)))
        pkt = Packet(t, rng.getrandbits(32), pl, rng.randrange(4), rng.randrange(4))
        raw = encode_packet(pkt)
        assert popcount_odd(raw)
        assert parity_ok(raw[0], pkt.key, pl)
        assert decode_packet(raw) == pkt
        assert len(raw) == (9 if pl is not None else 5)


def test_compute_parity_ignores_bit0():
    assert compute_parity(0x00, 0) == 1
    assert compute_parity(0x01, 0) == 1
    assert compute_parity(0x02, 0, 0) == 0
    assert compute_parity(0x00, 1) == 0


# --- rejections ------------------------------------------------------------------

@pytest.mark.parametrize("raw,why", [
    (b"", "expected 5 or 9"),
    (bytes(4), "expected 5 or 9"),
    (bytes(6), "expected 5 or 9"),
    (bytes(10), "expected 5 or 9"),
    (bytes.fromhex("03 00000000"), "payload bit \\(set\\)"),      # 5 bytes, payload bit set
    (bytes.fromhex("01 00000000 00000000"), "payload bit \\(clear\\)"),
    (bytes.fromhex("00 00000000"), "even parity"),
])
def test_decode_rejections(raw, why):
    with pytest.raises(ProtocolError, match=why):
        decode_packet(raw)


def test_decode_bad_parity_allowed_when_asked():
    assert decode_packet(bytes.fromhex("00 00000000"), check_parity=False) == mc_packet(0)
    assert not parity_ok(0x00, 0)


@pytest.mark.parametrize("pkt", [mc_packet(1 << 32), mc_packet(-1), mc_packet(0, 1 << 32)])
def test_encode_rejections(pkt):
    with pytest.raises(ProtocolError):
        encode_packet(pkt)


# --- P2P keys ------------------------------------------------------------------

def test_p2p_key_layout():
    # scamp-p2p.c p2p_send_data: key = addr + (P2P_DATA << 16), addr = x << 8 | y
    assert p2p_key(1, 0) == 0x00000100
    assert p2p_key(1, 1, P2pType.P2P_CTRL) == 0x00010101
    assert p2p_key(0, 1, P2pType.P2P_LEVEL) == 0x00020001
    assert split_p2p_key(0x00010100) == (1, 0, P2pType.P2P_CTRL)
    # pkt_p2p_int: type = (key >> 16) & 3, address = key & 0xffff
    for x in range(4):
        for y in range(4):
            for t in P2pType:
                k = p2p_key(x, y, t)
                assert ((k >> 16) & 3, k & 0xFFFF) == (t, (x << 8) | y)
