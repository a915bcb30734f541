"""The live output's compiled send (spinn_emu.core.scamp.udp_out) and the Ethernet's
use of it: the packets arrive as datagrams, in order, byte for byte, through a real
socket; a tag it cannot serve (transient, not stripping) or a capture being written
sends them one by one as send_out would."""
import socket
import time

import numpy as np
import pytest

from spinn_emu.consts import IPFLAG_STRIP, IPFLAG_TRANS, IPFLAG_VALID
from spinn_emu.core.scamp import udp_out
from spinn_emu.core.scamp.eth import Ethernet
from spinn_emu.core.scamp.iptags import IpTagEntry, IpTagTable
from spinn_emu.protocol.sdp import SdpMessage, encode_udp


@pytest.fixture
def pair():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind(("127.0.0.1", 0))
    tx.setblocking(False)
    yield tx, rx
    tx.close()
    rx.close()


def _received(rx, n):
    rx.settimeout(2.0)
    return [rx.recv(4096) for _ in range(n)]


def _packed(datas):
    raw = np.frombuffer(b"".join(datas), np.uint8).copy()
    return raw, np.cumsum([len(d) for d in datas]).astype(np.int64)


def test_send_packets_sends_each_packet(pair):
    tx, rx = pair
    datas = [bytes([i]) * (i + 1) for i in range(40)] + [bytes(range(256))]
    raw, ends = _packed(datas)
    addr = udp_out.sockaddr_in(*rx.getsockname())
    assert udp_out.send_packets(tx.fileno(), raw, ends, len(datas) - 1, addr) == 0
    assert _received(rx, len(datas) - 1) == datas[:-1]          # only the first n
    assert udp_out.send_packets(-1, raw, ends, 3, addr) == 3       # a bad socket: counted
    assert udp_out.packed_datas(raw, ends, 3) == datas[:3] and udp_out.packed_datas(
        raw, ends, 0) == []


def _ethernet(tx):
    eth = Ethernet.__new__(Ethernet)
    eth.tags, eth.reverse, eth.scp, eth.dedupe = IpTagTable(), {}, tx, {}
    eth.pcap, eth._sockaddrs = None, {}
    return eth


def test_send_out_packed_through_a_stripping_tag(pair):
    tx, rx = pair
    eth = _ethernet(tx)
    ip, port = rx.getsockname()
    eth.tags.tags[1] = IpTagEntry(ip=socket.inet_aton(ip), tx_port=port,
                                  flags=IPFLAG_VALID | IPFLAG_STRIP)
    msg = SdpMessage(0x07, 1, 0xFF, 3 << 5, 0, 0, 0, 0)
    datas = [b"one", b"two!", b"three"]
    eth.send_out_packed(msg, *_packed(datas), 3)
    assert _received(rx, 3) == datas and eth.tags.tags[1].count == 3
    # not stripping: each with its SDP header, as send_out sends it
    eth.tags.tags[1] = IpTagEntry(ip=socket.inet_aton(ip), tx_port=port, flags=IPFLAG_VALID)
    eth.send_out_packed(msg, *_packed(datas), 2)
    assert _received(rx, 2) == [encode_udp(msg.replace(data=d)) for d in datas[:2]]
    # transient: used once, then gone
    eth.tags.tags[1] = IpTagEntry(ip=socket.inet_aton(ip), tx_port=port,
                                  flags=IPFLAG_VALID | IPFLAG_STRIP | IPFLAG_TRANS)
    eth.send_out_packed(msg, *_packed(datas), 3)
    assert _received(rx, 1) == datas[:1] and not eth.tags.tags[1].valid
    # an invalid tag: nothing
    eth.send_out_packed(msg, *_packed(datas), 3)
    rx.settimeout(0.05)
    with pytest.raises(TimeoutError):
        rx.recv(4096)


def test_a_capture_being_written_takes_the_python_path(pair):
    tx, rx = pair
    eth = _ethernet(tx)
    ip, port = rx.getsockname()
    eth.tags.tags[2] = IpTagEntry(ip=socket.inet_aton(ip), tx_port=port,
                                  flags=IPFLAG_VALID | IPFLAG_STRIP)
    captured = []
    eth.pcap = True
    eth._capture = lambda *a: captured.append(a[-1])
    eth.host = "127.0.0.1"
    eth.send_out_packed(SdpMessage(0x07, 2, 0xFF, 3 << 5, 0, 0, 0, 0), *_packed([b"ab", b"c"]), 2)
    assert _received(rx, 2) == [b"ab", b"c"] and captured == [b"ab", b"c"]
