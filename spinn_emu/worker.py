"""A worker process: hosts some chips of the board in one small loop.

The loop waits on the worker's inbox (frames from other workers' chips and
their tick engines) and, on the worker of the Ethernet chip, the UDP sockets,
with a timeout set by the next timer; it hands each arrival to its chip, then
delivers the frames its own chips sent one another (in memory, in order), then
runs the timers that are due. All the worker's chips share one tick engine
(``spinn_emu/tick_engine.py``), which runs every core of every local chip for
a tick and exchanges one message per tick with each other worker.

A chip (``spinn_emu/chip.py``) never sees sockets or the loop: it asks its
worker to call later, to deliver a frame to a neighbour chip, to register a
socket.
"""
import heapq
import itertools
import logging
import os
import selectors
import signal
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from spinn_emu.fabric import TO_WORKER, FrameKind, RawFrame, Transport
from spinn_emu.machine import Machine
from spinn_emu.router.diagnostics import REG_WORDS

log = logging.getLogger("spinn_emu.worker")
LOCAL_BATCH = 4096          # in-memory frames handed over per turn of the loop


@dataclass
class WorkerConfig:
    machine: Machine
    board_ns: str               # the board's link namespace (fabric.inbox_path)
    index: int = 0              # this worker's number
    placement: dict = field(default_factory=dict)   # {chip: worker}; default: all here
    host: str = "127.0.0.2"
    booted: bool = False
    pcap: str = None
    seed: int = 0
    ready_fd: int = -1          # pipe end the status line goes to
    heartbeat: object = None    # shared doubles, one per worker: this loop's last turn
    threads: int = 1            # threads sharing the compiled cores' work (core/batch.py)


class Worker:
    def __init__(self, cfg: WorkerConfig):
        from spinn_emu.chip import Chip
        from spinn_emu.tick_engine import TickEngine
        self.cfg = cfg
        self.machine = m = cfg.machine
        self.me = cfg.index
        self.placement = cfg.placement or {c: cfg.index for c in m.chips}
        self.n_workers = max(self.placement.values()) + 1
        self._timers = []
        self._tseq = itertools.count()
        self.running = True
        self.sel = selectors.DefaultSelector()
        self.transport = Transport(cfg.board_ns, self.me, self.n_workers)
        self.sel.register(self.transport.sock, selectors.EVENT_READ, self._on_inbox)
        self._local = deque()                       # (chip, frame) sent between our chips
        self.cores_changed = 0                      # bumped by any core state or kernel change
        self.chips = {}                             # chip index -> Chip
        mine = [c for c in m.chips if self.placement[c] == self.me]
        self.chip_slot = {m.index(c): s for s, c in enumerate(mine)}
        # every local router's register file, one row per chip slot
        self.router_regs = np.zeros((len(mine), REG_WORDS), np.uint32)
        for c in mine:
            self.chips[m.index(c)] = Chip(c, self)
        self.engine = TickEngine(self)

    # --- what chips ask of their host -------------------------------------------------
    def call_later(self, delay, fn, *args):
        h = [time.monotonic() + delay, next(self._tseq), fn, args, True]
        heapq.heappush(self._timers, h)
        return h

    @staticmethod
    def cancel(handle):
        if handle is not None:
            handle[4] = False

    def deliver(self, chip, frame):
        """Hand ``frame`` to ``chip`` (coordinates); False if it is unreachable."""
        w = self.placement.get(chip)
        if w is None:
            return False
        if w == self.me:
            self._local.append((self.machine.index(chip), frame))
            return True
        return self.transport.send(w, frame)

    def hosted(self, chip):
        """The Chip at coordinates ``chip`` if this worker hosts it, else None."""
        if chip is None or self.placement.get(chip) != self.me:
            return None
        return self.chips.get(self.machine.index(chip))

    def beat(self, grace=0.0):
        """Tell the supervisor this loop is alive (every turn), or that the work
        about to start may legitimately hold it for up to ``grace`` seconds
        (loading a kernel: numba may compile)."""
        hb = self.cfg.heartbeat
        if hb is not None:
            hb[self.me] = time.monotonic() + grace

    # --- the loop ----------------------------------------------------------------------
    def _on_inbox(self, _sock):
        for _ in range(256):
            fr = self.transport.recv()
            if fr is None:
                return
            self._hand_over(fr)

    def _hand_over(self, fr):
        try:
            if fr.to == TO_WORKER:
                if fr.kind == FrameKind.MC:
                    self.engine.on_message(fr.payload)
                return
            chip = self.chips.get(fr.to)
            if chip is not None:
                chip.on_frame(fr)
        except Exception:
            log.exception("worker %d: bad frame kind %s", self.me, fr.kind)

    def _deliver_local(self):
        q = self._local
        for _ in range(LOCAL_BATCH):
            if not q:
                return
            to, frame = q.popleft()
            fr = RawFrame(frame)
            fr.to = to
            self._hand_over(fr)

    def run_timers(self):
        now = time.monotonic()
        while self._timers and self._timers[0][0] <= now:
            _, _, fn, args, live = heapq.heappop(self._timers)
            if live:
                try:
                    fn(*args)
                except Exception:                       # never lose the board to one bug
                    log.exception("worker %d: timer %r failed", self.me, fn)

    def run_due(self):
        """One turn of the loop without waiting (unit tests drive a lone chip with it)."""
        self._deliver_local()
        self.run_timers()
        self._deliver_local()

    def run(self):
        parent = os.getppid()
        last_parent_check = 0.0
        while self.running:
            self.beat()
            timeout = 0.05
            if self.transport.pending:
                self.transport.flush()
                if self.transport.pending:
                    timeout = 0.0005            # a neighbour's inbox is full: retry soon
            if self._local:
                timeout = 0.0
            elif self._timers:
                timeout = max(0.0, min(timeout, self._timers[0][0] - time.monotonic()))
            for key, _ in self.sel.select(timeout):
                try:
                    key.data(key.fileobj)
                except Exception:
                    log.exception("worker %d: handler failed", self.me)
            self._deliver_local()
            self.run_timers()
            now = time.monotonic()
            if now - last_parent_check > 0.5:
                last_parent_check = now
                if os.getppid() != parent:           # supervisor gone: no orphans
                    break
        self.close()

    def close(self):
        from spinn_emu.chip import Chip
        if getattr(self, "_closed", False):
            return
        self._closed = True
        for chip in self.chips.values():
            Chip.close(chip)
        self.transport.close()


def _prctl(option, arg):
    try:
        import ctypes
        ctypes.CDLL(None).prctl(option, arg, 0, 0, 0)
    except (OSError, AttributeError):
        pass


def run_worker(cfg: WorkerConfig, parent=None):
    """Entry point of a worker process."""
    # SIGKILL when the supervisor dies (PR_SET_PDEATHSIG), done by the kernel: it
    # works however stuck the worker is
    _prctl(1, signal.SIGKILL)
    if os.getppid() != (parent if parent is not None else os.getppid()):
        os._exit(0)                 # it died before the prctl
    os.setpgid(0, 0)            # group signals (Ctrl-C, timeout) reach the supervisor only
    _prctl(15, f"spinn_emu w{cfg.index}".encode()[:15])                  # PR_SET_NAME
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    worker = None

    def stop(_sig, _frm):
        if worker is not None:
            worker.running = False
        else:
            os._exit(0)     # still starting (maybe inside numba): nothing to clean up yet
    signal.signal(signal.SIGTERM, stop)
    logging.basicConfig(level=logging.DEBUG if os.environ.get("SPINN_EMU_DEBUG") else logging.INFO,
                        format="spinn_emu: %(message)s")
    from spinn_emu.core.batch import set_threads
    set_threads(cfg.threads)
    try:
        worker = Worker(cfg)
    except OSError as e:
        if cfg.ready_fd >= 0:
            os.write(cfg.ready_fd, f"error {cfg.index} {e}\n".encode())
        raise SystemExit(3)
    if cfg.ready_fd >= 0:
        os.write(cfg.ready_fd, f"ok {cfg.index}\n".encode())
        os.close(cfg.ready_fd)
    prof_dir = os.environ.get("SPINN_EMU_PROFILE")     # developer aid: cProfile per worker
    if prof_dir:
        import cProfile
        prof = cProfile.Profile()
        prof.runcall(worker.run)
        prof.dump_stats(os.path.join(prof_dir, f"worker_{cfg.index}.prof"))
    else:
        worker.run()
