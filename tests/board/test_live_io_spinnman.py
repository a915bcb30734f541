"""Live I/O with spinnman's own EIEIO classes (issue 3): events encoded by
spinnman's EIEIODataMessage, sent as FEC's LiveEventConnection does (SDP to
board:17893, dest port 1); live output received on a spinnman
EIEIOConnection after spinnman's reprogram_tag_to_listener handshake
(protocols §5.5, §5.6)."""
import pytest

spinnman = pytest.importorskip("spinnman")

from spinnman.connections.udp_packet_connections import EIEIOConnection  # noqa: E402
from spinnman.messages.eieio import EIEIOType  # noqa: E402
from spinnman.messages.eieio.data_messages import EIEIODataMessage  # noqa: E402
from spinnman.utilities.utility_functions import reprogram_tag_to_listener  # noqa: E402

from spinn_emu.consts import CpuState, Signal  # noqa: E402
from spinn_emu.protocol.aplx import build_image  # noqa: E402
from spinn_emu.protocol.live_io import GathererConfig, InjectorConfig  # noqa: E402
from spinn_emu.protocol.regions import build_system_region  # noqa: E402
from host_tools import controller as ctl  # noqa: E402
from host_tools.loader import load_regions  # noqa: E402
from host_tools.transport import ScpConnection  # noqa: E402

pytestmark = [pytest.mark.board, pytest.mark.interop]
APP = 43
PREFIX = 0x00020000
TAG = 3


@pytest.fixture(scope="module")
def board(booted_board):
    host = booted_board.host
    conn = ScpConnection(host)
    # the tag starts pointing nowhere useful; the handshake re-points it
    ctl.iptag_set(conn, TAG, "127.0.0.1", 9, strip=True)
    load_regions(conn, 0, 0, 3, APP, {0: build_system_region("injector"),
                                      1: InjectorConfig(prefix=PREFIX).build(), 4: 64})
    load_regions(conn, 0, 1, 4, APP, {0: build_system_region("gatherer"),
                                      1: GathererConfig(sdp_tag=TAG).build(), 2: 64})
    ctl.load_routes(conn, 0, 0, [(PREFIX, 0xFFFF0000, 1 << 2)], APP)        # N to (0,1)
    ctl.load_routes(conn, 0, 1, [(PREFIX, 0xFFFF0000, 1 << (6 + 4))], APP)  # core 4
    ctl.load_application(conn, {(0, 0): [3]}, build_image("injector"), APP)
    ctl.load_application(conn, {(0, 1): [4]}, build_image("gatherer"), APP)
    ctl.wait_for_state(conn, APP, CpuState.CPU_STATE_WAIT, 2)
    ctl.send_signal(conn, Signal.SIG_START, APP)
    ctl.wait_for_state(conn, APP, CpuState.CPU_STATE_SYNC0, 2)
    ctl.send_signal(conn, Signal.SIG_SYNC0, APP)
    ctl.wait_for_state(conn, APP, CpuState.CPU_STATE_RUN, 2)
    yield host
    ctl.stop_application(conn, APP)
    conn.close()


def test_spinnman_handshake_and_eieio_classes(board):
    host = board
    listener = EIEIOConnection(local_host="127.0.0.1")
    try:
        # FEC __send_tag_messages_now -> reprogram_tag_to_listener (use-sender, strip)
        reprogram_tag_to_listener(listener, 0, 0, host, TAG)
        # FEC LiveEventConnection._send: KEY_16_BIT ids, SDP-wrapped to port 1
        msg = EIEIODataMessage.create(EIEIOType.KEY_16_BIT)
        for nid in (4, 5, 6):
            msg.add_key(nid)
        sdp = bytes([0, 0, 0x07, 0, (1 << 5) | 3, 0, 0, 0, 0, 0])   # dest (0,0,3) port 1
        injector = EIEIOConnection(local_host="127.0.0.1")
        injector.send_to(sdp + msg.bytestring, (host, 17893))
        injector.close()
        got = set()
        for _ in range(5):
            out = listener.receive_eieio_message(timeout=3)
            assert isinstance(out, EIEIODataMessage)
            assert out.eieio_header.eieio_type == EIEIOType.KEY_32_BIT
            assert out.eieio_header.is_time                        # payload prefix = tick
            while out.is_next_element:
                got.add(out.next_element.key)
            if got >= {PREFIX | 4, PREFIX | 5, PREFIX | 6}:
                break
        assert got == {PREFIX | 4, PREFIX | 5, PREFIX | 6}
    finally:
        listener.close()
