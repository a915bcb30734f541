"""``spinn_emu boot --pcap FILE`` records every UDP datagram into and out of the board.

A booted board is started with --pcap; the test sends a mix of datagrams from
one socket -- answered SCP (VER, READ, an error), an unanswered WRITE (flags
0x07), a datagram the board must drop (oversized), a boot packet to 54321
(ignored once booted) and one that goes out through an IP tag -- and then
checks, with ``spinn_emu.pcap.read_pcap``, that the capture holds exactly
those datagrams in both directions, byte for byte, with the right addresses,
in order. If ``tshark`` is on PATH it must read the same capture as UDP;
otherwise that part is skipped. Only UDP talks to the board.
"""
from __future__ import annotations

import shutil
import socket
import struct
import subprocess
import time

import pytest

from spinn_emu.pcap import read_pcap
from tests.conftest import Board, new_host

pytestmark = pytest.mark.board

HOST_IP = "127.0.0.1"


def _scp(cmd, seq, a1=0, a2=0, a3=0, data=b"", x=0, y=0, flags=0x87, tag=0xFF):
    """pad | SDP header (dest port 0 cpu 0, srce = host) | cmd_rc seq arg1-3 | data"""
    return bytes([0, 0, flags, tag, 0x00, 0xFF, y, x, 0, 0]) + struct.pack("<HHIII", cmd, seq, a1, a2, a3) + data


def _exchange(host):
    """Talk to the board; -> (sock port, [(direction, remote port, payload)] in order)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((HOST_IP, 0))
    s.settimeout(2.0)
    log = []

    def send(payload, port=17893):
        s.sendto(payload, (host, port))
        log.append(("in", port, payload))

    def recv():
        data, src = s.recvfrom(4096)
        assert src == (host, 17893)
        log.append(("out", 17893, data))
        return data

    try:
        send(_scp(0, 1))                                       # VER (0,0)
        assert recv()[10:12] == b"\x80\x00"
        send(_scp(0, 2, x=1, y=1))                             # VER over P2P to (1,1)
        assert recv()[8:10] == b"\x01\x01"
        send(_scp(2, 3, 0xF5007F00, 4, 2))                     # READ sv
        assert len(recv()) == 18
        send(_scp(99, 4))                                      # unknown -> RC_CMD
        assert recv()[10] == 0x83
        send(_scp(3, 5, 0x60300000, 4, 2, b"pcap", flags=0x07))   # no reply expected
        send(_scp(3, 6, 0x60300000, 257, 2, bytes(257)))       # oversized: dropped
        send(struct.pack(">HIIII", 1, 1, 0, 0, 0), port=54321)  # boot START: ignored
        send(_scp(26, 7, 0x50010003, 0, 0))                    # IPTAG SET tag 3 -> this socket, strip
        assert recv()[10] == 0x80
        send(bytes([0, 0, 0x07, 3, 0xFF, 0x01, 0, 0, 0, 0]) + b"through tag 3")   # -> out via tag 3
        assert recv() == b"through tag 3"
        send(_scp(26, 8, 0x00030003))                          # CLR tag 3
        assert recv()[10] == 0x80
        s.settimeout(0.5)
        with pytest.raises(socket.timeout):                    # nothing else came back
            s.recvfrom(4096)
        return s.getsockname()[1], log
    finally:
        s.close()


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    path = tmp_path_factory.mktemp("pcap") / "board.pcap"
    for attempt in range(5):       # another run on this machine may hold an address
        try:
            b = Board(new_host(), booted=True, pcap=path)
            break
        except RuntimeError as e:
            if "Address already in use" not in str(e) or attempt == 4:
                raise
    try:
        port, log = _exchange(b.host)
        time.sleep(0.2)
    finally:
        rc = b.stop()
    assert rc == 0, b.output()
    return b.host, port, log, path


def test_pcap_has_every_datagram_both_ways(capture):
    host, port, log, path = capture
    records = read_pcap(path)
    ours = [(s, sp, d, dp, p) for s, sp, d, dp, p in records
            if (s, sp) == (HOST_IP, port) or (d, dp) == (HOST_IP, port)]
    got = []
    for s, sp, d, dp, payload in ours:
        if (s, sp) == (HOST_IP, port):
            assert d == host, (s, sp, d, dp)
            got.append(("in", dp, payload))
        else:
            assert s == host, (s, sp, d, dp)
            got.append(("out", sp, payload))
    # Each board socket is its own stream: order within a port is the board's order
    # (a reply after its request), across ports it is not defined.
    for board_port in (17893, 54321):
        g = [e for e in got if e[1] == board_port]
        w = [e for e in log if e[1] == board_port]
        assert g == w, f"port {board_port}:\n" + "\n".join(
            f"{a[0]} {a[2].hex()}  |  {b[0]} {b[2].hex()}" for a, b in zip(g, w))
    assert len(got) == len(log)
    # nothing else to or from the host socket, and every record is UDP on the board's address
    assert all(host in (s, d) for s, _, d, _, _ in records)


def test_pcap_is_standard(capture):
    """The file is a classic pcap (magic a1b2c3d4, v2.4, LINKTYPE_RAW = 101) whose IPv4
    headers carry correct checksums and total lengths."""
    _, _, log, path = capture
    raw = path.read_bytes()
    magic, vmaj, vmin, _, _, snap, linktype = struct.unpack("<IHHiIII", raw[:24])
    assert (magic, vmaj, vmin, linktype) == (0xA1B2C3D4, 2, 4, 101)
    pos, n = 24, 0
    while pos < len(raw):
        _, _, incl, orig = struct.unpack("<IIII", raw[pos:pos + 16])
        pkt = raw[pos + 16:pos + 16 + incl]
        assert incl == orig == len(pkt) <= snap
        assert pkt[0] == 0x45 and pkt[9] == 17                    # IPv4, no options, UDP
        assert struct.unpack(">H", pkt[2:4])[0] == len(pkt)
        words = struct.unpack(">10H", pkt[:20])
        total = sum(words)
        while total >> 16:
            total = (total & 0xFFFF) + (total >> 16)
        assert total == 0xFFFF, "bad IPv4 header checksum"
        assert struct.unpack(">H", pkt[24:26])[0] == len(pkt) - 20   # UDP length
        pos += 16 + incl
        n += 1
    assert n >= len(log)


def test_tshark_reads_the_capture(capture):
    host, port, log, path = capture
    tshark = shutil.which("tshark")
    if tshark is None:
        pytest.skip("tshark is not on PATH")
    r = subprocess.run([tshark, "-r", str(path), "-T", "fields", "-E", "separator=,",
                        "-e", "ip.src", "-e", "udp.srcport", "-e", "ip.dst", "-e", "udp.dstport",
                        "-e", "udp.length"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    rows = [line.split(",") for line in r.stdout.splitlines() if line.strip()]
    ours = [row for row in rows if str(port) in (row[1], row[3])]
    assert len(ours) == len(log), r.stdout
    for board_port in (17893, 54321):                # per board port, as above
        rows_p = [row for row in ours if str(board_port) in (row[1], row[3])]
        log_p = [e for e in log if e[1] == board_port]
        assert len(rows_p) == len(log_p), r.stdout
        for row, (direction, _, payload) in zip(rows_p, log_p):
            if direction == "in":
                assert row[:4] == [HOST_IP, str(port), host, str(board_port)], row
            else:
                assert row[:4] == [host, str(board_port), HOST_IP, str(port)], row
            assert int(row[4]) == 8 + len(payload), row
