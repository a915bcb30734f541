"""The board supervisor: worker processes hosting the chips, wired by the fabric.

Builds the :class:`~spinn_emu.machine.Machine`, places its chips on
``workers`` processes (contiguous runs in chip order, the Ethernet chip's
worker first), starts them, waits until each has bound its sockets, prints one
line per worker (``worker W (pid P): chips (x,y), ...``) and one "listening"
line, then watches them. A worker that dies is reported once, with each of its
chips by coordinates (``chip (x,y) died``); the others keep running (the dead
chips' links are down).

Each worker's loop writes a heartbeat (shared memory) every turn. A worker
whose loop has not turned for ``HEARTBEAT_TIMEOUT`` is stuck: its chips are
reported by name (``chip (x,y) stopped answering``), it is killed and its chips
are marked dead like those of a worker that died (not restarted: the state the
host loaded is gone either way; a real board would need a reboot). Workers die
with the supervisor, however it ends (PR_SET_PDEATHSIG), and their links are
abstract sockets, so nothing is left behind in the file system. SIGINT/SIGTERM
stop every worker.
"""
import multiprocessing
import multiprocessing.connection
import os
import secrets
import select
import signal
import time

from spinn_emu import consts as C
from spinn_emu.machine import Machine
from spinn_emu.worker import WorkerConfig, run_worker

START_TIMEOUT = 60.0
HEARTBEAT_TIMEOUT = 4.0     # s without a turn of its loop: the worker is stuck


class BoardError(Exception):
    pass


def default_workers():
    """One worker per two cores, 1..4: workers tick in lockstep, so each needs a core
    of its own, and the host program (the client, an arm simulation) needs one too.
    Measured on 2 cores (docs/performance.md): one worker runs the thesis reservoir
    3-4x faster than two. The board stays multi-process either way (the supervisor,
    its workers)."""
    return max(1, min(4, (os.cpu_count() or 2) // 2))


def default_threads(workers):
    """Threads per worker: the CPU cores shared among the workers. A worker's threads
    share its cores' compiled work in each tick (spinn_emu/core/batch.py); they spin
    only briefly when idle, so the host program still gets the CPU between ticks."""
    return max(1, (os.cpu_count() or 1) // max(1, workers))


def place(machine, workers):
    """{chip: worker}: contiguous runs of the chips in index order."""
    n = machine.n_chips
    workers = max(1, min(workers, n))
    return {c: i * workers // n for i, c in enumerate(machine.chips)}


def _say(text):
    print(f"spinn_emu: {text}", flush=True)


def _chip_names(chips):
    return ", ".join(f"({x},{y})" for x, y in chips)


def _read_status(fd, n, timeout):
    buf, lines, end = b"", [], time.monotonic() + timeout
    while len(lines) < n:
        left = end - time.monotonic()
        if left <= 0 or not select.select([fd], [], [], left)[0]:
            raise BoardError("workers did not start within %.0f s" % timeout)
        chunk = os.read(fd, 4096)
        if not chunk:
            raise BoardError("a worker process exited during start-up")
        buf += chunk
        *done, buf = buf.split(b"\n")
        lines += [d.decode() for d in done]
        for ln in lines:
            if ln.startswith("error"):
                _, w, reason = ln.split(" ", 2)
                raise BoardError(f"worker {w} could not start: {reason}")
    return lines


def run_board(host=C.DEFAULT_HOST, booted=False, pcap=None, seed=0, machine=None, workers=None,
              threads=None):
    machine = machine or Machine.spinn3()
    placement = place(machine, workers or default_workers())
    n_workers = max(placement.values()) + 1
    threads = threads or default_threads(n_workers)
    hosted = {w: [c for c in machine.chips if placement[c] == w] for w in range(n_workers)}
    board_ns = f"spinn_emu-{os.getpid()}-{secrets.token_hex(4)}"
    ctx = multiprocessing.get_context("fork")
    heartbeat = ctx.RawArray("d", n_workers)
    rfd, wfd = os.pipe()
    procs = {}
    stopping = []

    def stop(_sig, _frm):
        stopping.append(True)
    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    code = 0
    try:
        me = os.getpid()
        for w in range(n_workers):
            cfg = WorkerConfig(machine, board_ns, w, placement, host, booted,
                               pcap if machine.eth_chip in hosted[w] else None, seed, wfd,
                               heartbeat, threads)
            heartbeat[w] = time.monotonic() + START_TIMEOUT
            p = ctx.Process(target=run_worker, args=(cfg, me), name=f"worker{w}")
            p.start()
            procs[w] = p
        os.close(wfd)
        wfd = -1
        _read_status(rfd, n_workers, START_TIMEOUT)
        _say(f"{machine.name} board listening on {host} (boot UDP {C.BOOT_PORT}, SCP UDP "
             f"{C.SCP_PORT}), {machine.n_chips} chips on {n_workers} workers ({threads} "
             f"thread{'s' if threads > 1 else ''} each), "
             f"{'booted' if booted else 'waiting for a boot image'}")
        for w, p in procs.items():
            _say(f"worker {w} (pid {p.pid}): chips {_chip_names(hosted[w])}")
        reported = set()
        while not stopping:
            live = {p.sentinel: w for w, p in procs.items() if w not in reported}
            gone = [live[s] for s in multiprocessing.connection.wait(list(live), timeout=0.25)]
            now = time.monotonic()
            stuck = [w for w in live.values() if w not in gone
                     and now - heartbeat[w] > HEARTBEAT_TIMEOUT]
            for w in stuck:
                for x, y in hosted[w]:
                    _say(f"chip ({x},{y}) stopped answering ({now - heartbeat[w]:.1f} s without "
                         f"a turn of worker {w}'s loop): killed, marked dead; its links are down")
                procs[w].kill()
                procs[w].join(5)
            for w in gone:
                if stopping:
                    break
                p = procs[w]
                p.join(0)
                how = (f"killed by signal {-p.exitcode}" if p.exitcode and p.exitcode < 0
                       else f"exit code {p.exitcode}")
                for x, y in hosted[w]:
                    _say(f"chip ({x},{y}) died (worker {w}, {how}); its links are down")
            for w in gone + stuck:
                reported.add(w)
                if machine.eth_chip in hosted[w] and not stopping:
                    _say(f"the Ethernet chip {_chip_names([machine.eth_chip])} is gone: "
                         f"stopping the board")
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
