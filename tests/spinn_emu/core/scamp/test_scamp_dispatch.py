"""CMD_VER, CMD_INFO, LED/SYNC/REMAP and the dispatcher's error codes on a lone
Chip(1,1) (protocols §2.4, §3.3, §3.4.1, §3.4.11, §3.4.12, §7.1)."""
import struct

from spinn_emu.chip import ChipConfig, lone_chip
from spinn_emu.core.scamp.dispatch import scp_dispatch
from spinn_emu.protocol.sdp import SdpMessage

CMD_VER, CMD_RUN, CMD_APLX, CMD_REMAP = 0, 1, 4, 16
CMD_LED, CMD_ALLOC, CMD_INFO, CMD_SYNC = 25, 28, 31, 32
RC_OK, RC_LEN, RC_CMD, RC_ARG, RC_PORT, RC_CPU = 0x80, 0x81, 0x83, 0x84, 0x85, 0x88

STATE_RUN, STATE_IDLE = 7, 15

SCAMP_DATA = b"SC&MP/SpiNNaker\0" b"4.0.0\0"
SARK_DATA = b"SARK/SpiNNaker\0" b"4.0.0\0"

# The SpiNN-3 links of (1,1) (chip-and-kernels §1.3): N, W, SW, S; SW reaches (0,0).
LINKS_11 = (2, 3, 4, 5)
SDRAM_MAX_FREE = 123_469_792                            # protocols §7.1
SYSRAM_HEAP_BASE = 0xE5000100 + 1024 * 4                # sysram_base + sysram_heap words
SYSRAM_MAX_FREE = 0xE5007000 - SYSRAM_HEAP_BASE - 16 - 8 - 8   # heap_t, last block, header


# --- CMD_VER -------------------------------------------------------------------------

def test_ver_names_scamp_and_reports_coordinates(scp):
    r = scp.call(CMD_VER, n_args=3)
    assert r.rc == RC_OK
    virt, phys, y, x, bufsize, version_no, _date = struct.unpack_from("<BBBBHHI", r.raw, 4)
    assert (virt, phys, y, x) == (0, 0, 1, 1)                    # arg1 = p2p << 16 | 0 | 0
    assert r.arg1 == 0x01010000
    assert (bufsize, version_no) == (256, 0xFFFF)                # 0xFFFF0000 | SDP_BUF_SIZE
    assert r.data == SCAMP_DATA
    assert r.payload_len == 34                                   # 12 + 16 + 6


def test_ver_reports_255_255_until_ready(tmp_path):
    c = lone_chip(ChipConfig(1, 1, str(tmp_path), booted=False))
    try:
        out = []
        c.route_sdp = out.append
        scp_dispatch(c, SdpMessage(0x87, 0xFF, 0, 0xFF, 1, 1, 0, 0,
                                   struct.pack("<HHIII", CMD_VER, 9, 0, 0, 0)))
        (rep,) = out
        rc, seq, arg1 = struct.unpack_from("<HHI", rep.data)
        assert (rc, seq) == (RC_OK, 9)
        assert arg1 >> 16 == 0xFFFF                              # "still booting"
    finally:
        c.close()


def test_ver_on_an_application_core_is_sark(scp):
    r = scp.call(CMD_VER, n_args=3, cpu=3, via_route=True)
    assert r.rc == RC_OK
    assert r.arg1 == (0x0101 << 16) | (3 << 8) | 3
    assert r.data == SARK_DATA
    assert r.msg.srce_port_cpu == 3


def test_sark_core_refuses_monitor_only_commands(scp):
    r = scp.call(CMD_ALLOC, 0x0500, 64, 0, cpu=3, via_route=True)
    assert r.rc == RC_CMD
    assert r.payload_len == 0


# --- dispatcher errors ---------------------------------------------------------------

def test_unknown_and_removed_commands_are_rc_cmd(scp):
    for cmd in (99, CMD_RUN, CMD_APLX, 0xFFFF):
        r = scp.call(cmd, 1, 2, 3)
        assert r.rc == RC_CMD, cmd
        assert r.payload_len == 0


def test_short_request_is_rc_len(scp):
    # 24 bytes after the pad are the minimum (8 SDP + 16 SCP): 8 + 12 is too short
    scp.send(struct.pack("<HHII", CMD_VER, 0x4321, 0, 0))
    (rep,) = scp.out
    rc, seq = struct.unpack_from("<HH", rep.data)
    assert (rc, seq) == (RC_LEN, 0x4321)
    assert len(rep.data) == 4


def test_no_reply_when_none_is_asked_for(scp):
    scp.send(struct.pack("<HHIII", CMD_VER, 1, 0, 0, 0), flags=0x07)
    assert scp.out == []


def test_bad_cpu_and_bad_monitor_port(scp):
    r = scp.call(CMD_VER, cpu=18, via_route=True)
    assert r.rc == RC_CPU
    r = scp.call(CMD_VER, cpu=0, port=1, via_route=True)
    assert r.rc == RC_PORT


# --- CMD_INFO ------------------------------------------------------------------------

def _info(scp):
    r = scp.call(CMD_INFO, 0x5F, n_args=3)
    assert r.rc == RC_OK
    assert r.payload_len == 38
    states = r.data[:18]
    eth_addr, = struct.unpack_from("<H", r.data, 18)
    ip = r.data[20:24]
    parent, = struct.unpack_from("<H", r.data, 24)
    return r, states, eth_addr, ip, parent


def test_info_layout_on_a_fresh_chip(scp):
    r, states, eth_addr, ip, parent = _info(scp)
    a1 = r.args[0]
    assert a1 & 0x1F == 18                                      # working cores
    assert (a1 >> 8) & 0x3F == sum(1 << l for l in LINKS_11)    # working links
    assert (a1 >> 14) & 0x7FF == 1023                           # largest router block
    assert (a1 >> 25) & 1 == 0                                  # no Ethernet on (1,1)
    assert r.args[1] == SDRAM_MAX_FREE
    assert r.args[2] == SYSRAM_MAX_FREE
    assert states == bytes([STATE_RUN] + [STATE_IDLE] * 17)
    assert eth_addr == 0x0000                                   # nearest Ethernet (0,0)
    assert ip == b"\0\0\0\0"
    assert parent == 4                                          # SW -> (0,0)


def test_info_follows_allocations(scp):
    assert scp.call(CMD_ALLOC, (7 << 8) | 3, 10, n_args=1).arg1 == 1        # ALLOC_RTR 10
    assert scp.call(CMD_ALLOC, (7 << 8) | 0, 1000, n_args=1).arg1 != 0      # ALLOC_SDRAM
    r, *_ = _info(scp)
    assert (r.args[0] >> 14) & 0x7FF == 1023 - 10
    assert r.args[1] == SDRAM_MAX_FREE - 1000 - 8


# --- LED / SYNC / REMAP ----------------------------------------------------------------

def test_led_is_a_bare_ok(scp, chip):
    r = scp.call(CMD_LED, 0b11_10)            # LED1 on, LED0 off
    assert r.rc == RC_OK
    assert r.payload_len == 0


def test_sync_enables_and_disables_the_beacon(scp, chip):
    r = scp.call(CMD_SYNC, 1)
    assert (r.rc, r.payload_len) == (RC_OK, 0)
    assert chip.sync_beacon
    scp.call(CMD_SYNC, 0)
    assert not chip.sync_beacon


def test_remap_takes_a_core_out_of_service(scp, chip):
    r = scp.call(CMD_REMAP, 5, 0)
    assert (r.rc, r.payload_len) == (RC_OK, 0)
    _, states, *_ = _info(scp)
    assert states[5] != STATE_IDLE                  # spinnman will not place it
    assert states[4] == states[6] == STATE_IDLE
    r = scp.call(CMD_REMAP, 6, 1)                   # physical 6 (identity map)
    assert r.rc == RC_OK
    _, states, *_ = _info(scp)
    assert states[6] != STATE_IDLE


def test_remap_refuses_the_monitor_and_bad_cores(scp):
    for core in (0, 18, 31, 1000):
        assert scp.call(CMD_REMAP, core, 0).rc == RC_ARG, core
    _, states, *_ = _info(scp)
    assert states == bytes([STATE_RUN] + [STATE_IDLE] * 17)
