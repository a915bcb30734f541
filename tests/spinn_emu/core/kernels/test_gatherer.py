"""The live packet gatherer's compiled packing of sPyNNaker's default packets (0x38nn:
count, 0x38, u32 timestamp, u32 keys) gives the bytes of the protocol's own encoder,
for any number of keys (split at 62 per packet), with the key mask and shift; its
compiled buffer sends several ticks' keys as each tick's packets."""
from types import SimpleNamespace

import numpy as np
import pytest

from spinn_emu.core.kernels import gatherer as lg
from spinn_emu.core.kernels.deliveries import as_rows
from spinn_emu.core.kernels.gatherer import LivePacketGatherer
from spinn_emu.core.scamp.udp_out import packed_datas
from spinn_emu.protocol.eieio import EieioType, encode_key32_timestamp_packets


def gatherer(mask=0, shift=0, per_tick=0, capacity=lg.GATHER_CAPACITY):
    sent = []
    chip = SimpleNamespace(x=0, y=0, route_sdp_many=lambda msg, datas: sent.extend(
        msg.replace(data=d) for d in datas))
    chip.route_sdp_packed = lambda msg, raw, ends, n: chip.route_sdp_many(
        msg, packed_datas(raw, ends, n))
    g = LivePacketGatherer.__new__(LivePacketGatherer)
    g.core = SimpleNamespace(chip=chip, p=3)
    g.cfg = SimpleNamespace(received_key_mask=mask, key_right_shift=shift,
                            payload_right_shift=0, packets_per_tick=per_tick, sdp_dest=0,
                            sdp_tag=1, packet_type=EieioType.KEY_32_BIT, payload_timestamp=1,
                            payload_apply_prefix=1, apply_prefix=0)
    g.keys, g.pls = [], []
    g.n_events = g.n_packets = g.dropped = 0
    g.default = True
    g.gsc = np.zeros(lg.N_GSC, np.int64)
    g.gkeys = np.zeros(capacity, np.uint32)
    g.gticks = np.zeros(capacity, np.uint32)
    return g, sent


@pytest.mark.parametrize("n", [1, 61, 62, 63, 125, 300])
def test_default_packets_are_the_encoders_bytes(n):
    g, sent = gatherer()
    keys = (np.arange(n, dtype=np.uint32) * 2654435761) & 0xFFFFFFFF
    half = n // 2
    z = np.zeros(n, np.uint32)
    g.receive(0x12345678, keys[:half].astype(np.uint32), z[:half], z[:half].astype(np.uint8))
    g.receive(0x12345678, keys[half:].astype(np.uint32), z[half:], z[half:].astype(np.uint8))
    g.end_tick(0x12345678)
    assert [m.data for m in sent] == encode_key32_timestamp_packets(keys, 0x12345678)
    assert g.n_events == n and g.n_packets == len(sent)
    assert all(m.tag == 1 and m.srce_port_cpu == (3 << 5) | 3 for m in sent)


def test_mask_shift_and_packets_per_tick():
    g, sent = gatherer(mask=0xFFFF0000, shift=16, per_tick=1)
    keys = np.arange(100, dtype=np.uint32) * 0x10001
    g.receive(5, keys, np.zeros(100, np.uint32), np.zeros(100, np.uint8))
    g.end_tick(5)
    want = encode_key32_timestamp_packets((keys & 0xFFFF0000) >> 16, 5)
    assert [m.data for m in sent] == want[:1] and g.dropped == len(want) - 1


def test_buffer_of_several_ticks_sends_each_ticks_packets():
    """A compiled call of several fast ticks leaves their keys in the buffer; flush
    sends tick by tick what end_tick would have sent after each."""
    g, sent = gatherer()
    want = []
    for t, n in ((3, 70), (4, 0), (5, 1), (9, 130)):
        keys = np.arange(n, dtype=np.uint32) + 1000 * t
        lg.gatherer_receive(t, *as_rows(keys), g.gsc, g.gkeys, g.gticks)
        want += encode_key32_timestamp_packets(keys, t) if n else []
    g.flush()
    assert [m.data for m in sent] == want and g.gsc[lg.G_N] == 0
    g.flush()
    assert len(sent) == len(want)


def test_a_full_buffer_loses_keys_counted_as_dropped_packets():
    g, sent = gatherer(capacity=100)
    lg.gatherer_receive(1, *as_rows(np.arange(250)), g.gsc, g.gkeys, g.gticks)
    g.flush()
    assert [m.data for m in sent] == encode_key32_timestamp_packets(np.arange(100), 1)
    assert g.dropped == 3 and g.gsc[lg.G_LOST] == 0         # 150 keys: 3 packets of 62


def test_on_the_ethernet_chip_the_packets_go_straight_to_its_ip_tag():
    """Messages that differ only in their data are routed together: on the Ethernet
    chip PORT_ETH ones go to its Ethernet at once (SC&MP would route each there);
    elsewhere each is routed as SDP on its own."""
    from spinn_emu.core.scamp.route_msg import proc_route_msgs, proc_route_packed
    from spinn_emu.protocol.sdp import SdpMessage
    g, _ = gatherer()
    sent, forwarded = [], []
    eth = SimpleNamespace(send_out_packed=lambda m, r, e, n: sent.append(
        (m, packed_datas(r, e, n))))
    chip = SimpleNamespace(me=(0, 0), x=0, y=0, p2p=None, eth=eth,
                           forward_sdp=lambda m: forwarded.append(m) or True)
    chip.route_sdp_many = lambda m, d: proc_route_msgs(chip, m, d)
    chip.route_sdp_packed = lambda m, r, e, n: proc_route_packed(chip, m, r, e, n)
    g.core.chip = chip
    keys = np.arange(70, dtype=np.uint32)
    lg.gatherer_receive(3, *as_rows(keys), g.gsc, g.gkeys, g.gticks)
    g.flush()
    ((msg, datas),) = sent
    assert datas == encode_key32_timestamp_packets(keys, 3) and not forwarded
    assert (msg.tag, msg.dest_port_cpu, msg.srce_port_cpu) == (1, 0xFF, (3 << 5) | 3)
    # another chip's message: routed one by one (here forwarded by P2P)
    import spinn_emu.core.scamp.route_msg as rm
    lookup, rm.p2p_lookup = rm.p2p_lookup, lambda table, x, y: 0
    try:
        proc_route_msgs(chip, SdpMessage(0x07, 1, 0xFF, 3 << 5, 1, 0, 0, 0), [b"a", b"b"])
        proc_route_packed(chip, SdpMessage(0x07, 1, 0xFF, 3 << 5, 1, 0, 0, 0),
                          np.frombuffer(b"cde", np.uint8), np.array([1, 3]), 2)
    finally:
        rm.p2p_lookup = lookup
    assert [m.data for m in forwarded] == [b"a", b"b", b"c", b"de"] and len(sent) == 1


def test_send_out_many_is_send_out_of_each():
    """Ethernet.send_out_many sends each data as send_out would one message: through a
    stripping tag the bare data, else the SDP with its header; a transient tag is used
    once, the rest not sent."""
    from spinn_emu.consts import IPFLAG_REVERSE, IPFLAG_STRIP, IPFLAG_TRANS, IPFLAG_VALID
    from spinn_emu.core.scamp.eth import Ethernet
    from spinn_emu.core.scamp.iptags import IpTagEntry, IpTagTable
    from spinn_emu.protocol.sdp import SdpMessage, encode_udp
    eth = Ethernet.__new__(Ethernet)
    eth.tags, eth.reverse, eth.scp, eth.dedupe = IpTagTable(), {}, "scp", {}
    out = []
    eth._send = lambda sock, payload, ip, port: out.append((payload, ip, port))
    msg = SdpMessage(0x07, 1, 0xFF, 3 << 5, 0, 0, 0, 0)
    for flags, want in ((IPFLAG_VALID | IPFLAG_STRIP, [b"a", b"bc"]),
                        (IPFLAG_VALID, [encode_udp(msg.replace(data=d)) for d in (b"a", b"bc")]),
                        (IPFLAG_VALID | IPFLAG_STRIP | IPFLAG_TRANS, [b"a"])):
        out.clear()
        eth.tags.tags[1] = IpTagEntry(ip=bytes([10, 0, 0, 7]), tx_port=5000, flags=flags)
        eth.send_out_many(msg, [b"a", b"bc"])
        assert out == [(p, "10.0.0.7", 5000) for p in want]
        assert eth.tags.tags[1].count == len(want) or flags & IPFLAG_TRANS
    # a stripping tag not valid, or with no port, sends nothing (as send_out)
    for flags, port in ((IPFLAG_STRIP, 5000), (IPFLAG_VALID | IPFLAG_STRIP, 0)):
        out.clear()
        eth.tags.tags[1] = IpTagEntry(ip=bytes([10, 0, 0, 7]), tx_port=port, flags=flags)
        eth.send_out_many(msg, [b"a"])
        assert out == [] and eth.tags.tags[1].count == 0
    # a reverse IP tag's output leaves from its own socket
    eth.reverse = {6000: "rev"}
    eth._send = lambda sock, payload, ip, port: out.append((sock, payload))
    eth.tags.tags[1] = IpTagEntry(ip=bytes([10, 0, 0, 7]), tx_port=5000, rx_port=6000,
                                  flags=IPFLAG_VALID | IPFLAG_STRIP | IPFLAG_REVERSE)
    eth.send_out_many(msg, [b"a", b"b"])
    assert out == [("rev", b"a"), ("rev", b"b")]
