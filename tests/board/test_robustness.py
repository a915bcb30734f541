"""Robustness: fuzz the board over UDP, and kill a chip.

``test_fuzz_booted_board`` sends FUZZ_COUNT (>= 100 000) datagrams to a booted
board with a fixed seed: valid SCP requests of every command SC&MP answers,
mutations of them (bit flips, boundary bytes and argument words, header and
command rewrites, truncation, extension to 600 bytes), random datagrams of
0..600 bytes, and 3 % mutated boot packets to 54321 (ignored once booted).
The loop is bounded in count and in time (FUZZ_DEADLINE). Sends are paced: a
short sleep every PACE_EVERY datagrams, and every BARRIER_EVERY datagrams a
VER that must be answered before more are sent, so the board works through
the load; the kernel's drop counter for the board's socket (/proc/net/udp)
must stay below MAX_KERNEL_DROPS of what was sent. Half way and at the end:
VER answers with the real coordinates on all four chips, the worker
processes hosting them (children of the board in /proc with comm
"spinn_emu wN") are the same live processes, and each one's VmRSS stays below RSS_LIMIT_MB and
grows by at most RSS_GROWTH_MB between the two checks. The board's output
must never mention "died".

``test_fuzz_unbooted_boot_port`` fuzzes an UNBOOTED board's boot parser
(54321) with BOOT_FUZZ_COUNT mutated and random boot packets (and a little
SCP, which an unbooted board ignores), checks that it is still unbooted (VER
unanswered), then boots it with a valid 3-block image through
host_tools.transport.send_boot_image and expects VER with real coordinates.

``test_killed_chip`` SIGKILLs the worker process hosting chip (1,1): SCP to
each chip it hosted then times out or returns an RC_P2P_* code, the other
chips keep answering VER, and the supervisor's output names each dead chip
("chip (1,1) died") and no other.

The board's output goes to a file (tests/conftest.py's Board), never to a
pipe that nobody reads while the test runs.

What the fuzzer will not do, so that a failure means a defect and not a board
legitimately reconfigured by what it was sent:
* CMD_IPTAG requests keep their IPv4 argument on 127/8 (the board must never
  send to a real network); NEW/SET get a timeout nibble of 1-4 (<= 80 ms) and
  every TTO sets FUZZ_TTO (10 ms), which is also set at the start: reply
  tags come from a pool of 8 and a reply-expecting request finding it full is
  silently dropped (protocols §2.3), so with the default 2.56 s most of the
  fuzz would never be executed. Before each check all 16 tags are cleared with
  no-reply CLRs and tto is set back to 9;
* WRITE/FILL/LINK_WRITE never target the router's registers and P2P table
  (0xE1/0xF1......) or the sv block (0x?5007F00-0x?5007FFF), where a real SC&MP
  would be reconfigured (e.g. its P2P routes) rather than misbehave;
* FILL and APP_COPY_RUN lengths are capped at 1 MB;
* the boot fuzz never lets a START's blocks all arrive before an END
  (BootGuard), so the board cannot boot from fuzz; the emulator's acceptance
  of images without an sv is a transcript of its own (09_boot.txt, defect D2).
Everything else -- truncated, oversized, bit-flipped and random datagrams --
goes out unchanged.
"""
from __future__ import annotations

import os
import random
import signal
import socket
import struct
import time

import pytest

from host_tools.transport import ScpConnection, ScpError, send_boot_image
from spinn_emu.consts import ScpCmd, ScpRc
from spinn_emu.protocol.boot import decode_boot
from spinn_emu.protocol.errors import ProtocolError
from tests.conftest import FAULT_WORKERS, Board, new_host

pytestmark = [pytest.mark.board, pytest.mark.slow]

SEED = 20240611
FUZZ_COUNT = 100_000
FUZZ_DEADLINE = 150.0          # seconds for the booted-board loop
BOOT_FUZZ_COUNT = 6_000
PACE_EVERY = 200
PACE_SLEEP = 0.005
BARRIER_EVERY = 1_000
RSS_LIMIT_MB = 400
RSS_GROWTH_MB = 48             # midpoint -> end
MAX_KERNEL_DROPS = 0.02        # fraction of the datagrams the board's socket may overflow
FUZZ_TTO = 1                   # transient tag timeout while fuzzing: 1 << 0 x 10 ms = 10 ms
CHIPS = ((0, 0), (0, 1), (1, 0), (1, 1))
HOST_IP = "127.0.0.1"
P2P_CODES = {ScpRc.RC_P2P_NOREPLY, ScpRc.RC_P2P_REJECT, ScpRc.RC_P2P_BUSY, ScpRc.RC_P2P_TIMEOUT}


def start_board(booted=True, tries=5, workers=None):
    """A Board on a fresh loopback address; another test run on this machine may
    hold an address already (EADDRINUSE), so move on to the next one."""
    for i in range(tries):
        try:
            return Board(new_host(), booted=booted, **({"workers": workers} if workers else {}))
        except RuntimeError as e:
            if "Address already in use" not in str(e) or i == tries - 1:
                raise


# --------------------------------------------------------------------------
# /proc
# --------------------------------------------------------------------------
def _stat(pid):
    """-> (comm, state, ppid, starttime) from /proc/PID/stat (comm may contain spaces)."""
    with open(f"/proc/{pid}/stat") as f:
        raw = f.read()
    comm = raw[raw.index("(") + 1:raw.rindex(")")]
    rest = raw[raw.rindex(")") + 2:].split()
    return comm, rest[0], int(rest[1]), int(rest[19])


def chip_processes(board):
    """{(x, y): (pid, starttime)} of the worker processes hosting the board's chips."""
    out = {}
    for c, pid in board.chip_pids().items():
        try:
            out[c] = (pid, _stat(pid)[3])
        except OSError:
            pass
    return out


def alive(pid, start):
    try:
        _, state, _, st = _stat(pid)
    except OSError:
        return False
    return st == start and state not in ("Z", "X")


def udp_drops(host, port):
    """The kernel's drop counters of the UDP sockets bound to host:port (/proc/net/udp),
    summed (17893 is two sockets of one SO_REUSEPORT group, docs/board.md)."""
    want = "%08X:%04X" % (struct.unpack("<I", socket.inet_aton(host))[0], port)
    with open("/proc/net/udp") as f:
        drops = [int(line.split()[-1]) for line in f.readlines()[1:]
                 if line.split()[1] == want]
    assert drops, f"no UDP socket on {host}:{port} in /proc/net/udp"
    return sum(drops)


def vm_rss_mb(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise AssertionError(f"no VmRSS for pid {pid}")


def wait_for_chips(board, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        procs = chip_processes(board)
        if len(procs) == 4:
            return procs
        time.sleep(0.1)
    raise AssertionError(f"expected the 4 chips' processes under pid {board.proc.pid}, "
                         f"found {chip_processes(board)}")


# --------------------------------------------------------------------------
# datagrams
# --------------------------------------------------------------------------
def scp(cmd, seq, a1=0, a2=0, a3=0, data=b"", x=0, y=0, p=0, port=0, flags=0x87, tag=0xFF):
    """pad | flags tag dest_pc srce_pc dest_y dest_x srce_y srce_x | cmd seq arg1-3 | data"""
    return (bytes([0, 0, flags, tag, (port << 5) | p, 0xFF, y, x, 0, 0])
            + struct.pack("<HHIII", cmd & 0xFFFF, seq & 0xFFFF, a1 & 0xFFFFFFFF,
                          a2 & 0xFFFFFFFF, a3 & 0xFFFFFFFF) + data)


IMG = bytes.fromhex("53504e454d554158010000002000000069646c65000000000000000000000000")
INTERESTING32 = (0, 1, 2, 3, 4, 7, 8, 15, 16, 17, 18, 31, 32, 255, 256, 257, 1023, 1024, 0xFFFF,
                 0x10000, 0x7FFFFFFF, 0x80000000, 0xFFFFFFFE, 0xFFFFFFFF, 0x60240000, 0x67800000,
                 0xE5007000, 0xF5007F00, 0x70000000)
INTERESTING8 = (0, 1, 0x07, 0x0F, 0x1F, 0x20, 0x7F, 0x80, 0x87, 0xA7, 0xFE, 0xFF)


def _iom(r, app):
    return (app << 24) | (r.randrange(2) << 18) | (r.randrange(1 << 17) << 1)


def valid_request(r, seq):
    """A well-formed request of a random command SC&MP answers (protocols §3.4)."""
    app = r.randrange(1, 256)
    scratch = 0x60300000 + 4 * r.randrange(0x4000)
    choices = [
        lambda: (0, 0, 0, 0, b""),                                                     # VER
        lambda: (2, r.choice([0xF5007F00, 0xE5007000, 0xE1010000, scratch, 0x70300000]),
                 r.choice([1, 2, 4, 16, 128, 256]), r.randrange(3), b""),            # READ
        lambda: (3, scratch, 16, 2, bytes(r.randrange(256) for _ in range(16))),     # WRITE
        lambda: (5, scratch, r.getrandbits(32), 4 * r.randrange(1, 64), b""),        # FILL
        lambda: (15, app, r.randrange(16), 0, b""),                                  # COUNT
        lambda: (16, r.randrange(1, 18), r.randrange(2), 0, b""),                    # REMAP
        lambda: (17, 0xF5007F00, 4 * r.randrange(1, 8), r.randrange(6), b""),        # LINK_READ
        lambda: (18, scratch, 8, r.randrange(6), bytes(8)),                          # LINK_WRITE
        lambda: (19, _iom(r, app), 0, 0, b""),                                       # AR
        lambda: (20, 0x003F0000, (5 << 28) | (2 << 16) | 0xFF00 | app, 0x80003F00, b""),  # app stop
        lambda: (20, (6 << 24) | (2 << 16) | (1 << 8), 0, 0x80003F18, b""),          # FFS
        lambda: (20, (7 << 24) | r.randrange(1 << 18), 0x00030033, 0x3F18, b""),     # FFCS
        lambda: (20, (15 << 24) | 2, (app << 24) | (1 << 18), 0x3F18, b""),          # FFE
        lambda: (21, (0x02FC0A2A << 3) | r.randrange(6), 32, _iom(r, app), b""),     # APP_COPY_RUN
        lambda: (22, r.randrange(3), (r.randrange(14) << 16) | 0xFF00 | app, 0xFFFF, b""),  # SIG
        lambda: (22, 1, (1 << 22) | (2 << 20) | (5 << 16) | 0xFF00 | app, 0xFFFF, b""),     # count
        lambda: (23, 0x3F180002, 0x00000700, 0x67800000, IMG),                      # FFD
        lambda: (24, 0x67800000, _iom(r, app), 0, b""),                              # AS
        lambda: (25, r.randrange(256), 0, 0, b""),                                   # LED
        lambda: (26, (r.randrange(8) << 28) | (r.randrange(5) << 16) | r.randrange(16),
                 r.randrange(1 << 16), 0x0100007F, b""),                             # IPTAG
        lambda: (26, 0x00040000, r.choice([9, 255]), 0, b""),                        # TTO
        lambda: (28, (r.choice([0, 4]) << 16) | (app << 8) | r.randrange(8),
                 r.choice([4, 64, 1024, 0x100000]), r.randrange(256), b""),          # ALLOC
        lambda: (29, (r.randrange(4) << 16) | (app << 8) | r.randrange(4),
                 r.choice([0x67800000, 1, 1000, 0x80000000]), r.randrange(4), b""),  # RTR
        lambda: (31, 0x5F, 0, 0, b""),                                               # INFO
        lambda: (32, r.randrange(2), 0, 0, b""),                                     # SYNC
    ]
    cmd, a1, a2, a3, data = r.choice(choices)()
    x, y = r.choice([(0, 0), (255, 255), (0, 1), (1, 0), (1, 1)])
    p = 0 if r.random() < 0.85 else r.randrange(1, 18)
    return scp(cmd, seq, a1, a2, a3, data, x=x, y=y, p=p,
               flags=0x87 if r.random() < 0.5 else 0x07)


def mutate(r, pkt):
    b = bytearray(pkt)
    for _ in range(r.randrange(1, 4)):
        op = r.randrange(8)
        if op == 0 and b:                                     # bit flips
            for _ in range(r.randrange(1, 9)):
                i = r.randrange(len(b))
                b[i] ^= 1 << r.randrange(8)
        elif op == 1 and b:                                   # interesting bytes
            for _ in range(r.randrange(1, 4)):
                b[r.randrange(len(b))] = r.choice(INTERESTING8)
        elif op == 2:                                         # truncate
            del b[r.randrange(len(b) + 1):]
        elif op == 3:                                         # extend up to 600 bytes
            b += bytes(r.getrandbits(8) for _ in range(r.randrange(0, max(1, 601 - len(b)))))
        elif op == 4 and len(b) >= 26:                        # an argument word
            off = r.choice([14, 18, 22])
            b[off:off + 4] = struct.pack("<I", r.choice(INTERESTING32 + (r.getrandbits(32),)))
        elif op == 5 and len(b) >= 10:                        # header fields
            i = r.randrange(2, 10)
            b[i] = r.choice(INTERESTING8 + (r.getrandbits(8),))
        elif op == 6 and len(b) >= 12:                        # command code
            b[10:12] = struct.pack("<H", r.choice([r.randrange(65), r.getrandbits(16)]))
        elif op == 7 and len(b) >= 14:                        # seq
            b[12:14] = struct.pack("<H", r.getrandbits(16))
    return bytes(b[:600])


def random_datagram(r):
    n = r.randrange(601)
    if r.random() < 0.3 and n >= 4:                           # looks like SDP, then noise
        return bytes([0, 0, 0x87, 0xFF]) + bytes(r.getrandbits(8) for _ in range(n - 4))
    return bytes(r.getrandbits(8) for _ in range(n))


FORBIDDEN = ((0xE1000000, 0xE2000000), (0xF1000000, 0xF2000000),   # router registers, P2P table
             (0xE5007F00, 0xE5008000), (0xF5007F00, 0xF5008000))   # sv, both aliases


def _forbidden(addr, n):
    return any(addr < hi and addr + max(n, 1) > lo for lo, hi in FORBIDDEN)


def sanitize(pkt):
    """Apply the documented limits (module docstring) to an SCP-shaped datagram."""
    if len(pkt) < 26:
        return pkt
    b = bytearray(pkt)
    cmd = struct.unpack_from("<H", b, 10)[0]
    a1, a2, a3 = struct.unpack_from("<III", b, 14)
    if cmd == ScpCmd.CMD_IPTAG:
        op = (a1 >> 16) & 0xFF
        if a3 != 0 and (a3 & 0xFF) != 127:
            a3 = (a3 & 0xFFFFFF00) | 127
        if op in (0, 1):
            t = (a1 >> 24) & 0xF
            if t == 0 or t > 4:
                a1 = (a1 & 0xF0FFFFFF) | ((1 + t % 4) << 24)
        if op == 4 and a2 < 16:
            a2 = FUZZ_TTO
    elif cmd in (ScpCmd.CMD_WRITE, ScpCmd.CMD_FILL, ScpCmd.CMD_LINK_WRITE):
        n = a3 if cmd == ScpCmd.CMD_FILL else a2
        if cmd == ScpCmd.CMD_FILL and n > 1 << 20:
            a3 = n = n & 0xFFFFF
        if _forbidden(a1, min(n, 1 << 20)):
            a1 = 0x60300000 | (a1 & 0xFFFC)
    elif cmd == ScpCmd.CMD_APP_COPY_RUN and a2 > 1 << 20:
        a2 &= 0xFFFFF
    struct.pack_into("<III", b, 14, a1, a2, a3)
    return bytes(b)


def boot_fuzz_datagram(r):
    """Mutated and random boot packets (protocols §4.1: big-endian header, opcodes
    START 1 / DATA 3 / END 5, block number in operand1's low byte, <= 1024 data bytes)."""
    if r.random() < 0.15:
        return bytes(r.getrandbits(8) for _ in range(r.randrange(1100)))
    op = r.choice([1, 3, 3, 3, 5, 0x41, r.getrandbits(32)])
    if op == 1:
        ops = (0, 0, r.choice([0, 1, 2, 29, 31, 32, 255, r.getrandbits(32)]))
    elif op == 3:
        ops = ((r.choice([255, 0, 42, r.getrandbits(8)]) << 8) | r.choice([0, 1, 2, 31, 32, 200]), 0, 0)
    elif op == 5:
        ops = (r.choice([1, 1, 0, r.getrandbits(32)]), 0, 0)
    else:
        ops = (r.getrandbits(32), r.getrandbits(32), r.getrandbits(32))
    n = r.choice([0, 4, 172, 1024, 1025, 1028, r.randrange(1100)])
    pkt = struct.pack(">HIIII", 1, op, *ops) + bytes(r.getrandbits(8) for _ in range(n))
    if r.random() < 0.5:
        pkt = mutate(r, pkt)
    return pkt


class BootGuard:
    """Keeps boot fuzzing from completing a boot, for any receiver that boots only
    once every block announced by the last START has arrived.

    It follows the last well-formed START (n <= 32 blocks) and the DATA block
    numbers seen since; an END that could find them complete is preceded by a
    fresh START of 32 blocks, so the END always meets an incomplete image.
    """

    def __init__(self):
        self.n = None
        self.blocks = set()

    def filter(self, pkt):
        try:
            decode_boot(pkt)          # what the board drops cannot change its boot state
        except ProtocolError:
            return [pkt]
        op, o1, _, o3 = struct.unpack_from(">IIII", pkt, 2)
        if op == 1:
            self.n, self.blocks = (o3 + 1 if o3 < 32 else None), set()
        elif op == 3 and self.n is not None and (o1 & 0xFF) < self.n:
            self.blocks.add(o1 & 0xFF)
        elif op == 5 and self.n is not None and len(self.blocks) >= self.n:
            self.n, self.blocks = None, set()
            return [struct.pack(">HIIII", 1, 1, 0, 0, 31), pkt]
        return [pkt]


# --------------------------------------------------------------------------
# checks
# --------------------------------------------------------------------------
def clear_tags(sock, host, tto=9):
    """No-reply CLR of tags 0-15 and tto set (flags 0x07 needs no transient tag)."""
    for tag in range(16):
        sock.sendto(scp(ScpCmd.CMD_IPTAG, 0xFE00 + tag, 0x00030000 | tag, flags=0x07), (host, 17893))
    sock.sendto(scp(ScpCmd.CMD_IPTAG, 0xFE10, 0x00040000, tto, flags=0x07), (host, 17893))


def ver_everywhere(host):
    """VER to all four chips; -> {(x, y): reported (x, y)}."""
    out = {}
    with ScpConnection(host, timeout=1.0, retries=5) as c:
        for (x, y) in CHIPS:
            rep = c.call(x, y, 0, ScpCmd.CMD_VER, n_args=3)
            out[(x, y)] = ((rep.args[0] >> 24) & 0xFF, (rep.args[0] >> 16) & 0xFF)
    return out


def barrier(sock, host, seq, timeout=8.0):
    """A VER that must be answered, so the board has worked through the datagrams before it.

    The same datagram is resent every 0.2 s (a retry: answered once, or from the
    retry cache); after 3 s the tags are cleared in case the pool is full.
    -> seconds taken."""
    t0 = time.monotonic()
    req = scp(ScpCmd.CMD_VER, seq)
    cleared = False
    while time.monotonic() - t0 < timeout:
        if not cleared and time.monotonic() - t0 > 3.0:
            clear_tags(sock, host, FUZZ_TTO)
            cleared = True
        sock.sendto(req, (host, 17893))
        end = time.monotonic() + 0.2
        while time.monotonic() < end:
            sock.settimeout(max(0.01, end - time.monotonic()))
            try:
                data, src = sock.recvfrom(4096)
            except (socket.timeout, BlockingIOError):
                break
            if src == (host, 17893) and len(data) == 48 and data[10] == 0x80 \
                    and struct.unpack_from("<H", data, 12)[0] == seq & 0xFFFF:
                return time.monotonic() - t0
    raise AssertionError(f"VER barrier (seq {seq}) not answered within {timeout} s")


def drain(sock, rcs=None):
    """Read whatever has arrived; count replies by return code into `rcs`. -> count."""
    n = 0
    sock.setblocking(False)
    while True:
        try:
            data = sock.recv(4096)
        except (BlockingIOError, InterruptedError):
            return n
        n += 1
        if rcs is not None:
            key = f"0x{data[10]:02x}" if len(data) >= 14 and data[11] == 0 else "other"
            rcs[key] = rcs.get(key, 0) + 1


def check_board(board, procs, label):
    """VER with real coordinates on every chip; the same worker processes alive.
    -> {(x, y): VmRSS in MB}."""
    assert board.proc.poll() is None, f"{label}: the board exited: {board.output()}"
    seen = ver_everywhere(board.host)
    assert seen == {c: c for c in CHIPS}, f"{label}: VER coordinates {seen}"
    for c, (pid, start) in procs.items():
        assert alive(pid, start), f"{label}: chip {c} process {pid} is gone"
    rss = {c: vm_rss_mb(pid) for c, (pid, _) in procs.items()}
    for c, mb in rss.items():
        assert mb < RSS_LIMIT_MB, f"{label}: chip {c} VmRSS {mb:.0f} MB >= {RSS_LIMIT_MB} MB"
    return rss


# --------------------------------------------------------------------------
# tests
# --------------------------------------------------------------------------
def test_fuzz_booted_board():
    r = random.Random(SEED)
    b = start_board(booted=True)
    stats = dict(sent=0, valid=0, mutated=0, random=0, boot=0, replies=0, barriers=0,
                 barrier_s=0.0, barrier_max=0.0)
    try:
        procs = wait_for_chips(b)
        check_board(b, procs, "before fuzzing")
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind((HOST_IP, 0))
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        rss_mid = None
        rcs = {}
        drops0 = udp_drops(b.host, 17893)
        clear_tags(sock, b.host, FUZZ_TTO)
        t0 = time.monotonic()
        try:
            seq = 0
            while stats["sent"] < FUZZ_COUNT:
                assert time.monotonic() - t0 < FUZZ_DEADLINE, \
                    f"fuzzing took longer than {FUZZ_DEADLINE} s: {stats}"
                seq += 1
                k = r.random()
                port = 17893
                if k < 0.03:
                    pkt, port, kind = boot_fuzz_datagram(r), 54321, "boot"
                elif k < 0.13:
                    pkt, kind = valid_request(r, seq), "valid"
                elif k < 0.85:
                    pkt, kind = mutate(r, valid_request(r, seq)), "mutated"
                else:
                    pkt, kind = random_datagram(r), "random"
                if port == 17893:
                    pkt = sanitize(pkt)
                sock.sendto(pkt, (b.host, port))
                stats["sent"] += 1
                stats[kind] += 1
                n = stats["sent"]
                if n % PACE_EVERY == 0:
                    time.sleep(PACE_SLEEP)
                    stats["replies"] += drain(sock, rcs)
                if n % BARRIER_EVERY == 0:
                    stats["replies"] += drain(sock, rcs)
                    dt = barrier(sock, b.host, 0xF000 + (n // BARRIER_EVERY) % 0x1000)
                    stats["barriers"] += 1
                    stats["barrier_s"] += dt
                    stats["barrier_max"] = max(stats["barrier_max"], dt)
                if n == FUZZ_COUNT // 2:
                    clear_tags(sock, b.host)
                    time.sleep(0.2)
                    drain(sock)
                    rss_mid = check_board(b, procs, f"midpoint ({n} datagrams)")
                    clear_tags(sock, b.host, FUZZ_TTO)
            clear_tags(sock, b.host)
            time.sleep(0.5)
            stats["replies"] += drain(sock, rcs)
        finally:
            sock.close()
        stats["seconds"] = round(time.monotonic() - t0, 1)
        stats["kernel_drops"] = udp_drops(b.host, 17893) - drops0
        rss_end = check_board(b, procs, f"end ({stats['sent']} datagrams)")
        print(f"\nfuzz: {stats}\nreplies by cmd_rc: {dict(sorted(rcs.items()))}\nVmRSS MB midpoint {rss_mid}\nVmRSS MB end      {rss_end}")
        assert stats["sent"] >= 100_000
        # The pacing must let the board, not the kernel's socket buffer, take the load.
        assert stats["kernel_drops"] <= MAX_KERNEL_DROPS * stats["sent"], stats
        for c in CHIPS:
            grew = rss_end[c] - rss_mid[c]
            assert grew <= RSS_GROWTH_MB, \
                f"chip {c} VmRSS grew {grew:.0f} MB between midpoint and end (> {RSS_GROWTH_MB} MB)"
    finally:
        rc = b.stop()
    out = b.output()
    assert "died" not in out, out[-5000:]
    assert rc == 0, out[-5000:]
    b.cleanup()


def _sv_block():
    """The first 128 bytes of spinnman's version-3 sv (protocols §4.2)."""
    sv = bytearray(128)
    now = int(time.time())
    sv[0x0A], sv[0x0C], sv[0x0D], sv[0x0E] = 3, 4, 4, 0x33
    struct.pack_into("<I", sv, 0x1C, now)
    struct.pack_into("<HH", sv, 0x24, 200, 130)
    sv[0x28], sv[0x2A], sv[0x2B], sv[0x2C] = 0x3F, 200, 1, 50
    struct.pack_into("<I", sv, 0x30, 0x502)
    sv[0x40:0x44] = bytes([1, 7, 20, 0])
    struct.pack_into("<IIIIII", sv, 0x48, 1024, 0, 16384, 8388608, 32768, now)
    sv[0x65] = 0x3F
    return bytes(sv)


def test_fuzz_unbooted_boot_port():
    r = random.Random(SEED + 1)
    guard = BootGuard()
    b = start_board(booted=False)
    try:
        procs = wait_for_chips(b)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind((HOST_IP, 0))
        t0 = time.monotonic()
        try:
            for i in range(BOOT_FUZZ_COUNT):
                assert time.monotonic() - t0 < 60, f"boot fuzzing too slow: {i} datagrams"
                if r.random() < 0.05:          # SCP while unbooted: ignored (§4.3)
                    sock.sendto(sanitize(mutate(r, valid_request(r, i))), (b.host, 17893))
                else:
                    for pkt in guard.filter(boot_fuzz_datagram(r)):
                        sock.sendto(pkt, (b.host, 54321))
                if i % PACE_EVERY == 0:
                    time.sleep(0.02)
            time.sleep(0.5)
        finally:
            sock.close()
        for c, (pid, start) in procs.items():
            assert alive(pid, start), f"chip {c} process {pid} is gone after boot fuzzing"
        # Still unbooted: SCP is ignored entirely (§4.3), so VER gets no answer.
        with ScpConnection(b.host, timeout=0.3, retries=2) as c:
            with pytest.raises(ScpError):
                c.call(255, 255, 0, ScpCmd.CMD_VER, n_args=3)
        # A valid image of 3 blocks (2600 bytes, the last block short) with the sv at 384.
        image = bytearray(bytes((i * 7) & 0xFF for i in range(2600)))
        image[384:512] = _sv_block()
        send_boot_image(b.host, bytes(image), delay=0.02)
        end = time.monotonic() + 15
        with ScpConnection(b.host, timeout=0.5, retries=1) as c:
            while True:
                assert time.monotonic() < end, "the board did not boot after a valid image"
                try:
                    rep = c.call(255, 255, 0, ScpCmd.CMD_VER, n_args=3)
                except ScpError:
                    continue
                if (rep.args[0] >> 16) != 0xFFFF:
                    break
                time.sleep(0.1)
        assert ver_everywhere(b.host) == {c: c for c in CHIPS}
        for c, (pid, start) in procs.items():
            assert alive(pid, start), f"chip {c} process {pid} is gone"
    finally:
        rc = b.stop()
    out = b.output()
    assert "died" not in out, out[-5000:]
    assert rc == 0, out[-5000:]
    b.cleanup()


def test_killed_chip():
    b = start_board(booted=True, workers=FAULT_WORKERS)
    try:
        procs = wait_for_chips(b)
        pid, start = procs[(1, 1)]
        dead = sorted(c for c, (p, _) in procs.items() if p == pid)
        assert _stat(pid)[0].startswith("spinn_emu w")
        os.kill(pid, signal.SIGKILL)
        end = time.monotonic() + 5
        while alive(pid, start) and time.monotonic() < end:
            time.sleep(0.05)
        assert not alive(pid, start), "the worker of chip (1,1) survived SIGKILL"
        time.sleep(0.5)
        # SCP to each dead chip: a timeout or an RC_P2P_* code, never an answer.
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind((HOST_IP, 0))
        try:
            seq = 0
            for (x, y) in dead:
                for req in (lambda q: scp(ScpCmd.CMD_VER, q, x=x, y=y),
                            lambda q: scp(ScpCmd.CMD_READ, q, 0xF5007F00, 4, 2, x=x, y=y)):
                    seq += 1
                    s.sendto(req(seq), (b.host, 17893))
                    s.settimeout(3.0)
                    try:
                        data, src = s.recvfrom(4096)
                    except socket.timeout:
                        continue
                    assert src == (b.host, 17893)
                    assert struct.unpack_from("<H", data, 12)[0] == seq
                    assert data[10] in P2P_CODES, \
                        f"SCP to the dead chip ({x},{y}) answered: {data.hex(' ')}"
        finally:
            s.close()
        # The others still answer, with their own coordinates.
        live = [c for c in CHIPS if c not in dead]
        with ScpConnection(b.host, timeout=1.0, retries=3) as c:
            for (x, y) in live:
                rep = c.call(x, y, 0, ScpCmd.CMD_VER, n_args=3)
                assert ((rep.args[0] >> 24) & 0xFF, (rep.args[0] >> 16) & 0xFF) == (x, y)
            rep = c.call(255, 255, 0, ScpCmd.CMD_VER, n_args=3)
        for c in live:
            assert alive(*procs[c]), f"chip {c} died too"
        assert b.proc.poll() is None, "the supervisor exited"
    finally:
        rc = b.stop()
    out = b.output()
    b.cleanup()
    for c in CHIPS:
        said = f"chip ({c[0]},{c[1]}) died" in out
        assert said == (c in dead), out
    assert rc == 0, out
