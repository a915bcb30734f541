"""The board supervisor: one OS process per chip, wired by the fabric.

Starts chips (0,0), (0,1), (1,0), (1,1), waits until each has bound its
sockets, prints one "listening" line, then watches them. A chip that dies is
reported once, by coordinates; the others keep running (its links are down).

Each chip's loop writes a heartbeat (shared memory) every turn. A chip whose
loop has not turned for ``HEARTBEAT_TIMEOUT`` is stuck: it is reported by
name, killed and marked dead like a chip that died (not restarted: its state,
which the host loaded, is gone either way; a real board would need a reboot).
Chips die with the supervisor, however it ends (PR_SET_PDEATHSIG), and their
links are abstract sockets, so nothing is left behind in the file system.
SIGINT/SIGTERM stop every chip.
"""
import multiprocessing
import multiprocessing.connection
import os
import secrets
import select
import signal
import time

from spinn_emu import consts as C
from spinn_emu.chip import ChipConfig, run_chip

START_TIMEOUT = 60.0
HEARTBEAT_TIMEOUT = 4.0     # s without a turn of its loop: the chip is stuck


class BoardError(Exception):
    pass


def _say(text):
    print(f"spinn_emu: {text}", flush=True)


def _read_status(fd, n, timeout):
    buf, lines, end = b"", [], time.monotonic() + timeout
    while len(lines) < n:
        left = end - time.monotonic()
        if left <= 0 or not select.select([fd], [], [], left)[0]:
            raise BoardError("chips did not start within %.0f s" % timeout)
        chunk = os.read(fd, 4096)
        if not chunk:
            raise BoardError("a chip process exited during start-up")
        buf += chunk
        *done, buf = buf.split(b"\n")
        lines += [d.decode() for d in done]
        for ln in lines:
            if ln.startswith("error"):
                _, x, y, reason = ln.split(" ", 3)
                raise BoardError(f"chip ({x},{y}) could not start: {reason}")
    return lines


def run_board(host=C.DEFAULT_HOST, booted=False, pcap=None, seed=0):
    board_ns = f"spinn_emu-{os.getpid()}-{secrets.token_hex(4)}"
    ctx = multiprocessing.get_context("fork")
    heartbeat = ctx.RawArray("d", len(C.CHIPS))
    rfd, wfd = os.pipe()
    procs = {}
    stopping = []

    def stop(_sig, _frm):
        stopping.append(True)
    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    code = 0
    try:
        me = os.getpid()
        for i, (x, y) in enumerate(C.CHIPS):
            cfg = ChipConfig(x, y, board_ns, host, booted, pcap if (x, y) == C.ETH_CHIP else None,
                             seed, wfd, heartbeat, i)
            heartbeat[i] = time.monotonic() + START_TIMEOUT
            p = ctx.Process(target=run_chip, args=(cfg, me), name=f"chip({x},{y})")
            p.start()
            procs[(x, y)] = p
        os.close(wfd)
        wfd = -1
        _read_status(rfd, len(C.CHIPS), START_TIMEOUT)
        _say(f"SpiNN-3 board listening on {host} (boot UDP {C.BOOT_PORT}, SCP UDP {C.SCP_PORT}), "
             f"{'booted' if booted else 'waiting for a boot image'}")
        reported = set()
        index = {c: i for i, c in enumerate(C.CHIPS)}
        while not stopping:
            live = {p.sentinel: c for c, p in procs.items() if c not in reported}
            gone = [live[s] for s in multiprocessing.connection.wait(list(live), timeout=0.25)]
            now = time.monotonic()
            stuck = [c for c in live.values() if c not in gone
                     and now - heartbeat[index[c]] > HEARTBEAT_TIMEOUT]
            for c in stuck:
                _say(f"chip ({c[0]},{c[1]}) stopped answering ({now - heartbeat[index[c]]:.1f} s "
                     f"without a turn of its loop): killed, marked dead; its links are down")
                procs[c].kill()
                procs[c].join(5)
            for c in gone:
                if stopping:
                    break
                p = procs[c]
                p.join(0)
                how = (f"killed by signal {-p.exitcode}" if p.exitcode and p.exitcode < 0
                       else f"exit code {p.exitcode}")
                _say(f"chip ({c[0]},{c[1]}) died ({how}); its links are down")
            for c in gone + stuck:
                reported.add(c)
                if c == C.ETH_CHIP and not stopping:
                    _say("the Ethernet chip (0,0) is gone: stopping the board")
                    stopping.append(True)
                    code = 1
    except BoardError as e:
        _say(f"error: {e}")
        code = 1
    finally:
        if wfd >= 0:
            os.close(wfd)
        os.close(rfd)
        for p in procs.values():
            if p.is_alive():
                p.terminate()
        deadline = time.monotonic() + 3.0
        for p in procs.values():
            p.join(max(0.0, deadline - time.monotonic()))
            if p.is_alive():
                p.kill()
                p.join()
        for s, h in old.items():
            signal.signal(s, h)
    if code == 0:
        _say("board stopped")
    return code
