"""Reliability (issue 12): what a hostile or unlucky client did to the board, and
the guards a board left running in CI needs. Every test talks to the board over
UDP only, and looks at its processes from outside (/proc, signals).

1. stopping a running application at any moment leaves every core IDLE (no RTE),
   its SDRAM and router entries freed, and the next load working;
2. host-written memory cannot make a chip loop (the router-copy write); a chip
   that stops turning its loop is reported by name within 5 s and killed; no
   chip outlives a SIGKILLed supervisor, however stuck, and nothing is left in
   the file system;
3. re-setting a reverse IP tag closes the socket it had;
4. recording and provenance pointers outside the SDRAM heap's blocks are refused;
5. SCP to the monitor is answered during an EIEIO flood of 17893.
"""
import glob
import os
import random
import signal
import socket
import struct
import subprocess
import sys
import time

import numpy as np
import pytest

from spinn_emu.consts import SV_BASE, AllocOp, CpuState, ScpCmd, Signal
from spinn_emu.protocol import regions as L
from spinn_emu.protocol.aplx import build_image
from spinn_emu.protocol.eieio import EieioData, EieioType, encode_eieio_data
from spinn_emu.protocol.scp import alloc_arg1
from spinn_emu.protocol.sdp import SdpMessage, encode_udp
from host_tools import controller as ctl
from host_tools import application as app
from host_tools.mapping import map_network
from host_tools.loader import load_regions, population_regions
from host_tools.machine import chip_info, discover, discover_machine
from host_tools.transport import ScpConnection, ScpError
from tests.conftest import Board, new_host
from tests.conftest import pid_alive as _alive

pytestmark = pytest.mark.board

APP = 33


# --- helpers -------------------------------------------------------------------------------

def _chip_pids(board):
    """{(x, y): pid of the worker process hosting it}."""
    return board.chip_pids()


def _wait_for(cond, timeout, step=0.05):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(step)
    return cond()


def _states(conn, chips):
    return {c: bytes(chip_info(conn, *c).core_states) for c in chips}


# --- 1. stop at any moment -------------------------------------------------------------------

def _network(machine, pacing, run_ticks):
    from lsm_app.reservoir import lsm_network
    return map_network(lsm_network(n=1000, rate_hz=50.0, seed=3), machine, pacing=pacing,
                       run_ticks=run_ticks)


def _run_to_end(conn, m):
    n = app.load(conn, m, APP)
    ctl.send_signal(conn, Signal.SIG_SYNC0, APP)
    ctl.wait_for_state(conn, APP, CpuState.CPU_STATE_PAUSE, n, timeout=60)
    spikes = {lab: app.spikes(conn, m, lab).tolist() for lab in ("exc", "inh")}
    ctl.stop_application(conn, APP)
    return spikes


def _check_clean(conn, chips, free0, why):
    """Every application core IDLE (none in RTE), SDRAM and router entries back."""
    def idle():
        st = _states(conn, chips)
        return all(s == CpuState.CPU_STATE_IDLE for v in st.values() for s in v[1:])
    ok = _wait_for(idle, 5.0)
    st = _states(conn, chips)
    bad = {c: [(p, CpuState(s).name) for p, s in enumerate(v) if p and s != CpuState.CPU_STATE_IDLE]
           for c, v in st.items()}
    assert ok, f"{why}: cores not IDLE after stop: {bad}"
    free = {c: (i.largest_sdram_block, i.largest_rtr_block) for c, i in discover(conn).items()}
    assert free == free0, f"{why}: SDRAM / router entries not freed: {free} vs {free0}"


@pytest.mark.slow
def test_stop_at_random_moments_leaves_clean_cores(fresh_board):
    """Defect 1: 20 stops at random moments of running networks in both pacings
    (6 cores over the 4 chips): every core IDLE, nothing in RTE, SDRAM and router
    entries freed; the network loaded afterwards gives the spikes it gave before."""
    rng = random.Random(12)
    with ScpConnection(fresh_board.host) as conn:
        chips = sorted(discover(conn))
        free0 = {c: (i.largest_sdram_block, i.largest_rtr_block) for c, i in discover(conn).items()}
        machine = discover_machine(conn)
        ref = _network(machine, L.PACING_FAST, 300)
        assert len({ref.where(s)[0] for s in ref.slices}) == 4
        before = _run_to_end(conn, ref)
        _check_clean(conn, chips, free0, "after the reference run")
        forever = {p: _network(machine, p, 0) for p in (L.PACING_FAST, L.PACING_REAL_TIME)}
        for i in range(20):
            pacing = (L.PACING_FAST, L.PACING_REAL_TIME)[i % 2]
            m = forever[pacing]
            n = app.load(conn, m, APP)
            ctl.send_signal(conn, Signal.SIG_SYNC0, APP)
            ctl.wait_for_state(conn, APP, CpuState.CPU_STATE_RUN, n, timeout=10)
            time.sleep(rng.uniform(0.0, 0.6))
            ctl.stop_application(conn, APP)
            _check_clean(conn, chips, free0, f"stop {i} ({'fast' if i % 2 == 0 else 'real time'})")
        after = _run_to_end(conn, ref)
        assert after == before
        _check_clean(conn, chips, free0, "after the last run")
    assert "RTE" not in fresh_board.output() and "failed" not in fresh_board.output(), \
        fresh_board.output()


# --- 2. stuck chips, orphans -----------------------------------------------------------------

def test_router_copy_write_cannot_hang_a_chip(fresh_board):
    """Defect 2: a half-word written into SARK's router copy (entry 1's free link made
    to point at itself) must not send the chip's allocator walks into a loop."""
    host = fresh_board.host
    with ScpConnection(host) as conn:
        copy = int.from_bytes(conn.read(1, 1, SV_BASE + 0xD4, 4), "little")   # sv->rtr_copy
        assert copy == 0x67840018
        conn.call(1, 1, 0, ScpCmd.CMD_WRITE, copy + 18, 2, 1, data=b"\x01\x00")
        t0 = time.monotonic()
        info = conn.call(1, 1, 0, ScpCmd.CMD_INFO, n_args=3)          # rtr_alloc_max walks
        assert time.monotonic() - t0 < 1.0
        assert info.args
        # the allocator still answers (its walk ends at the overwritten link)
        conn.call(1, 1, 0, ScpCmd.CMD_ALLOC, alloc_arg1(AllocOp.ALLOC_RTR, APP), 4, n_args=1)
        conn.call(1, 1, 0, ScpCmd.CMD_VER)
    assert _wait_for(lambda: "rtr_copy[1].free = 1" in fresh_board.output(), 2.0), \
        fresh_board.output()


def test_a_stuck_chip_is_reported_and_killed(fresh_board):
    """A chip whose loop stops turning (its worker SIGSTOPped: it cannot run a line)
    is reported by name within 5 s, with every chip of that worker, which is killed
    and its chips marked dead; SCP to them fails, the others answer."""
    pids = _chip_pids(fresh_board)
    assert len(pids) == 4, pids
    stuck = sorted(c for c, p in pids.items() if p == pids[(1, 1)])
    os.kill(pids[(1, 1)], signal.SIGSTOP)
    t0 = time.monotonic()
    assert _wait_for(lambda: "chip (1,1) stopped answering" in fresh_board.output(), 5.0), \
        fresh_board.output()
    assert time.monotonic() - t0 <= 5.0
    for x, y in stuck:
        assert f"chip ({x},{y}) stopped answering" in fresh_board.output()
    assert _wait_for(lambda: not _alive(pids[(1, 1)]), 5.0)
    with ScpConnection(fresh_board.host) as conn:
        conn.timeout, conn.retries = 0.5, 2
        for c in pids:
            if c not in stuck:
                conn.call(*c, 0, ScpCmd.CMD_VER)
        for c in stuck:
            with pytest.raises(ScpError):
                conn.call(*c, 0, ScpCmd.CMD_VER)


def test_no_process_or_file_outlives_a_killed_supervisor():
    """SIGKILL of the supervisor while a chip is stuck: every chip process is gone
    (the kernel's parent-death signal, not a check in a loop that cannot run), and
    the board left nothing in the file system (its links are abstract sockets)."""
    before = set(glob.glob("/tmp/spinn_emu-*"))
    b = Board(new_host(), booted=True)
    try:
        pids = _chip_pids(b)
        assert len(pids) == 4, pids
        os.kill(pids[(1, 0)], signal.SIGSTOP)          # its worker: stuck
        time.sleep(0.2)
        b.proc.kill()
        b.proc.wait(5)
        assert _wait_for(lambda: not any(_alive(p) for p in set(pids.values())), 3.0), \
            [p for p in set(pids.values()) if _alive(p)]
        assert set(glob.glob("/tmp/spinn_emu-*")) <= before
    finally:
        for p in set(_chip_pids(b).values()):
            if _alive(p):
                os.kill(p, signal.SIGKILL)
        b.stop()
        b.cleanup()


# --- 3. reverse IP tag sockets ----------------------------------------------------------------

def _open_files(pid):
    return len(os.listdir(f"/proc/{pid}/fd"))


def _port_free(host, port):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind((host, port))
        return True
    except OSError:
        return False
    finally:
        s.close()


def test_reset_reverse_tag_closes_its_socket(fresh_board):
    """Defect 3: re-SET reverse tag 6 on 1,200 ports: open files stay flat, only the
    last port is bound, CLR frees it."""
    host = fresh_board.host
    eth = _chip_pids(fresh_board)[(0, 0)]
    arg1 = (3 << 28) | (1 << 16) | (33 << 8) | 6        # reverse|strip, SET, port 1 cpu 1, tag 6
    # below Linux's ephemeral range (32768-60999): a wildcard-bound client socket
    # elsewhere on the machine can hold any port there, and binding it then fails
    base = 20000 + random.Random(host).randrange(0, 32768 - 20000 - 1200)
    with ScpConnection(host) as conn:
        fds0 = _open_files(eth)
        for i in range(1200):
            conn.call(0, 0, 0, ScpCmd.CMD_IPTAG, arg1, base + i, 0, n_args=1)
        assert _open_files(eth) <= fds0 + 1
        assert _port_free(host, base) and _port_free(host, base + 600)
        assert not _port_free(host, base + 1199)
        conn.call(0, 0, 0, ScpCmd.CMD_IPTAG, (3 << 16) | 6, 0, 0)          # CLR
        assert _port_free(host, base + 1199)
        assert _open_files(eth) <= fds0


# --- 4. recording pointers ---------------------------------------------------------------

def _lif_core_with_channels_at(conn, x, y, p, addr):
    regions = population_regions("lif", [{}] * 4, base_key=0x10000, run_ticks=50,
                                 pacing=L.PACING_FAST, record=("spikes", "v"))
    n_ch = len(L.parse_recording_header(regions[L.PopulationRegion.RECORDING]))
    words = [n_ch] + [w for _ in range(n_ch) for w in (256, 0, addr)]
    regions[L.PopulationRegion.RECORDING] = struct.pack(f"<{len(words)}I", *words)
    load_regions(conn, x, y, p, APP, regions)
    ctl.load_application(conn, {(x, y): [p]}, build_image("lif"), APP)
    ctl.wait_for_state(conn, APP, CpuState.CPU_STATE_WAIT, 1)
    ctl.send_signal(conn, Signal.SIG_START, APP)


@pytest.mark.parametrize("addr, what", [(0xE5007880, "core 17's vcpu block"),
                                        (0xE1004000, "router entries 0-15")])
def test_recording_pointer_outside_sdram_blocks_is_refused(fresh_board, addr, what):
    """Defect 4: a recording channel pointed at SysRAM or the router is refused at
    start-up (RTE, the reason in IOBUF); that memory is left as it was."""
    with ScpConnection(fresh_board.host) as conn:
        before = conn.read(1, 1, addr, 256)
        _lif_core_with_channels_at(conn, 1, 1, 3, addr)
        assert _wait_for(lambda: ctl.core_state(conn, 1, 1, 3) == CpuState.CPU_STATE_RTE, 5.0)
        text = ctl.read_iobuf(conn, 1, 1, 3)
        assert f"recording channel 0 at 0x{addr:08x} (256 bytes) is not in an allocated SDRAM " \
               "block" in text, text
        assert conn.read(1, 1, addr, 256) == before, what
        assert ctl.core_state(conn, 1, 1, 17) == CpuState.CPU_STATE_IDLE
        ctl.stop_application(conn, APP)


# --- 5. SCP during an EIEIO flood ---------------------------------------------------------

_FLOOD = r"""
import socket, sys, time
host, data, secs = sys.argv[1], bytes.fromhex(sys.argv[2]), float(sys.argv[3])
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
end, n = time.monotonic() + secs, 0
while time.monotonic() < end:
    for _ in range(256):
        try:
            s.sendto(data, (host, 17893))
        except OSError:
            pass
    n += 256
print(n)
"""


@pytest.mark.slow
def test_ver_answers_during_an_eieio_flood(fresh_board):
    """SDP-wrapped EIEIO for core 1 (what spinnman's live event connection sends)
    flooded at 17893 for 5 s: CMD_VER to the monitor answers >= 95 % with p99 <= 50 ms."""
    host = fresh_board.host
    eieio = encode_eieio_data(EieioData(EieioType.KEY_32_BIT, tuple(range(60))))
    pkt = encode_udp(SdpMessage(0x07, 0, (1 << 5) | 1, 0, 0, 0, 0, 0, eieio))
    flood = subprocess.Popen([sys.executable, "-c", _FLOOD, host, pkt.hex(), "5"],
                             stdout=subprocess.PIPE, text=True)
    lat = []
    try:
        time.sleep(0.5)
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.settimeout(0.25)
        for seq in range(1, 101):
            req = bytes([0, 0, 0x87, 0xFF, 0, 0xFF, 0, 0, 0, 0]) + struct.pack("<HHIII", 8, seq, 0, 0, 0)
            t0 = time.monotonic()
            s.sendto(req, (host, 17893))
            try:
                while True:
                    raw = s.recv(512)
                    if struct.unpack_from("<H", raw, 12)[0] == seq:
                        lat.append(time.monotonic() - t0)
                        break
            except socket.timeout:
                pass
            time.sleep(0.03)
        s.close()
    finally:
        sent = int(flood.communicate(timeout=30)[0] or 0)
    assert sent > 100_000, sent
    rate = len(lat) / 100
    p99 = float(np.percentile(lat, 99)) if lat else float("inf")
    print(f"\nEIEIO flood: {sent} datagrams in 5 s; VER answered {len(lat)}/100, "
          f"p50 {1e3 * np.median(lat):.1f} ms, p99 {1e3 * p99:.1f} ms")
    assert rate >= 0.95, (rate, lat)
    assert p99 <= 0.050, p99
