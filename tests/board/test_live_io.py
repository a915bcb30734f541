"""Live spikes in and out over UDP (issue 3): EIEIO injected by SDP port 1 and
by a reverse IP tag becomes MC packets, crosses the board's routers and
comes back out of a live packet gatherer through a stripping IP tag."""
import socket
import time

import pytest

from spinn_emu.consts import CpuState, ScpCmd, Signal
from spinn_emu.protocol.aplx import build_image
from spinn_emu.protocol.eieio import EieioData, EieioType, decode_eieio, encode_eieio_data
from spinn_emu.protocol.live_io import GathererConfig, InjectorConfig
from spinn_emu.protocol.sdp import SdpMessage, encode_udp
from spinn_emu.protocol.regions import build_system_region
from host_tools import controller as ctl
from host_tools.loader import load_regions
from host_tools.transport import ScpConnection

pytestmark = pytest.mark.board
APP = 41
PREFIX = 0x00010000
LINK_NE, CORE = 1, lambda p: 1 << (6 + p)


def _listener():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(3.0)
    return s


def _receive_keys(sock, want, timeout=3.0):
    got, stamps = set(), []
    end = time.monotonic() + timeout
    while time.monotonic() < end and not want <= got:
        try:
            raw = sock.recv(1024)
        except socket.timeout:
            break
        assert raw[1] == 0x38, raw.hex()            # KEY_32, payload prefix, timestamp
        msg = decode_eieio(raw)
        stamps.append(msg.payload_prefix)
        got |= set(msg.keys)
    return got, stamps


@pytest.fixture(scope="module")
def live(booted_board):
    host = booted_board.host
    conn = ScpConnection(host)
    out = _listener()
    ctl.iptag_set(conn, 1, "127.0.0.1", out.getsockname()[1], strip=True)
    # injector on (0,0,1); gatherer on (1,1,2); (0,0) routes NE, (1,1) to core 2
    load_regions(conn, 0, 0, 1, APP, {0: build_system_region("injector"),
                                      1: InjectorConfig(prefix=PREFIX).build(), 4: 64})
    load_regions(conn, 1, 1, 2, APP, {0: build_system_region("gatherer"),
                                      1: GathererConfig(sdp_tag=1).build(), 2: 64})
    ctl.load_routes(conn, 0, 0, [(PREFIX, 0xFFFF0000, 1 << LINK_NE)], APP)
    ctl.load_routes(conn, 1, 1, [(PREFIX, 0xFFFF0000, CORE(2))], APP)
    ctl.load_application(conn, {(0, 0): [1]}, build_image("injector"), APP)
    ctl.load_application(conn, {(1, 1): [2]}, build_image("gatherer"), APP)
    ctl.wait_for_state(conn, APP, CpuState.CPU_STATE_WAIT, 2)
    ctl.send_signal(conn, Signal.SIG_START, APP)
    ctl.wait_for_state(conn, APP, CpuState.CPU_STATE_SYNC0, 2)
    ctl.send_signal(conn, Signal.SIG_SYNC0, APP)
    ctl.wait_for_state(conn, APP, CpuState.CPU_STATE_RUN, 2)
    yield host, conn, out
    ctl.stop_application(conn, APP)
    out.close()
    conn.close()


def test_injection_by_sdp_port_1_comes_back_through_the_gatherer(live):
    host, conn, out = live
    eieio = encode_eieio_data(EieioData(EieioType.KEY_16_BIT, (1, 2, 300)))
    # protocols §5.5: SDP to board:17893, flags 0x07, tag 0, dest port 1 cpu 1, chip (0,0)
    inj = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    inj.sendto(encode_udp(SdpMessage(0x07, 0, (1 << 5) | 1, 0, 0, 0, 0, 0, eieio)), (host, 17893))
    inj.close()
    got, stamps = _receive_keys(out, {PREFIX | 1, PREFIX | 2, PREFIX | 300})
    assert got == {PREFIX | 1, PREFIX | 2, PREFIX | 300}
    assert all(isinstance(t, int) and t >= 0 for t in stamps)


def test_injection_by_reverse_ip_tag(live):
    host, conn, out = live
    rx_port = 12345 + (hash(host) % 1000)
    # spinnman ReverseIPTagSet: arg1 = 1<<29 | 1<<28 | 1<<16 | sdp_port<<13 | cpu<<8 | tag
    conn.call(0, 0, 0, ScpCmd.CMD_IPTAG, (1 << 29) | (1 << 28) | (1 << 16) | (1 << 13) | (1 << 8) | 2,
              (0 << 24) | (0 << 16) | rx_port, 0, n_args=1)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.sendto(encode_eieio_data(EieioData(EieioType.KEY_32_BIT, (PREFIX | 7, PREFIX | 8))),
             (host, rx_port))
    s.close()
    got, _ = _receive_keys(out, {PREFIX | 7, PREFIX | 8})
    assert got == {PREFIX | 7, PREFIX | 8}


def test_router_counters_show_the_hops(live):
    host, conn, out = live
    before00 = conn.read(0, 0, 0xE1000300, 64)
    inj = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    eieio = encode_eieio_data(EieioData(EieioType.KEY_16_BIT, (9,)))
    inj.sendto(encode_udp(SdpMessage(0x07, 0, (1 << 5) | 1, 0, 0, 0, 0, 0, eieio)), (host, 17893))
    inj.close()
    _receive_keys(out, {PREFIX | 9})
    loc_mc = lambda raw: int.from_bytes(raw[0:4], "little")
    ext_mc = lambda raw: int.from_bytes(raw[4:8], "little")
    after00 = conn.read(0, 0, 0xE1000300, 64)
    assert loc_mc(after00) > loc_mc(before00)           # routed from a local core on (0,0)
    assert ext_mc(conn.read(1, 1, 0xE1000300, 64)) > 0  # arrived over a link at (1,1)
