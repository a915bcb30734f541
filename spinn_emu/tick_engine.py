"""The lockstep tick engine: every chip of the board runs tick T together.

One engine per worker process runs tick T for every chip the worker hosts.
Each core sees its own time, counted from 0 at its application's first tick
(``tick - core.time_base``), as a chip's cores do; the engine's tick is the
board's. Per tick T (chip-and-kernels §3.4, §6):

1. each running tick kernel's timer callback, chip by chip (index order), core
   by core; the packets each chip's cores send are collected in sending order.
   The neuron cores, Poisson sources, live injectors and gatherers are one
   compiled batch (:mod:`spinn_emu.core.batch`: one call for all of them); the
   others (an FEC injector's send buffer, a gatherer's other formats) are called
   in Python;
2. each local chip's packets are routed over the *whole board* in one compiled
   call: every worker holds every chip's MC table (below), so it follows each
   packet hop by hop with the rule each router applies
   (:func:`spinn_emu.router.mc.mc_route_chips`: the table of the chip the
   packet is on, default routing of unmatched link arrivals, dropping of
   unmatched local packets), over any number of routers and any topology (a
   packet still travelling after ``MAX_BOARD_HOPS`` hops, i.e. in a routing
   loop, is lost). The counters of each router count the hops through it
   (LOC_MC, EXT_MC, DUMP_MC), wherever the router is hosted;
3. one exchange: the worker sends each other live worker one message holding
   the blocks of deliveries (source chip, destination chip, rows) to that
   worker's chips, and the EXT_MC hops its packets made through that worker's
   routers; and waits for one message from each. A worker alone
   (``--workers 1``) sends nothing;
4. each local core that packets reached processes them (the batch's in one
   compiled call, the others' ``receive``), then every running core ends the
   tick (``end_tick``; the batch records as it goes, and its gatherers' packets
   are sent after each compiled call). A chip's deliveries are
   taken in the order hop-by-hop routing hands them over
   (:func:`spinn_emu.router.mc.mc_chip_order`): its own chip's packets first,
   then the others' sorted (stably) by hops, then by the arrival links of the
   path, then by sending order, ties by source chip index. That order does not
   depend on which worker hosts which chip, so spikes are the same for every
   ``--workers``.

A worker alone on the board whose running cores are all in the batch runs its
fast-paced ticks up to ``ALONE_TICKS`` at a time in one compiled call (as many as
take about ``FAST_BURST_S``, by the last calls' time per tick)
(:func:`spinn_emu.core.batch.batch_run`: the same four steps, no Python between
ticks), and each of its paced ticks as one such call of one tick (but the tick in
which a core's run ends); in fast pacing, ticks that can complete at once run back to back for
up to ``FAST_BURST_S`` before the worker's loop serves its sockets again.

The message header (:data:`_HDR`) carries the sender's "a core of mine runs
tick T + 1" flag: the session ends after the first tick in which no worker has
such a core; a SYNC signal starts the next one, the tick count carrying on.

Tables: the MC tables are static during a session. The first tick of each
session starts with a *hello* exchange in which every worker sends every other
its chips' compacted tables (and waits for theirs) before routing. A worker
whose table changes sends it again (it looks every ``TABLE_POLL_S`` between
ticks, and at the start of each tick, before its tick message).

Workers: one that is silent for ``STALL_TIMEOUT`` while waited for is probed,
and waited for while it lives (lockstep: a slow worker holds the board back,
as a stalled chip would; the supervisor kills one that is stuck); one whose
process is gone is dead, and its chips with it: packets routed into them are
lost.

Pacing: a worker with running cores starts tick T at ``t0 + n * period`` (real
time, ``period`` = the system region's timer period = dt x time_scale_factor,
the slowest of its cores; a tick finishing late is an overrun, counted in the
cores' provenance; the loop waits in whole milliseconds, so the engine wakes a
millisecond early and sleeps the rest, ending the sleep up to ``EARLY_MAX_S``
early by its usual lateness) or at once (fast). A worker that gets a message
for the tick it is about to run starts it then (one without running cores is
driven that way). Both pacings run the same ticks in the same order, so spikes
are bit-identical.
"""
import gc
import logging
import os
import struct
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from spinn_emu.consts import NUM_CPUS, CpuState
from spinn_emu.core.batch import CoreBatch, batch_kind, chip_orders
from spinn_emu.core.tick_kernel import PacketSink
from spinn_emu.fabric import TO_WORKER, FrameKind, pack_frame
from spinn_emu.router.diagnostics import COUNTER_WORDS, EXT_MC
from spinn_emu.router.mc import (FLAG_SHIFT, MAX_BOARD_HOPS, compact_table,
                                 mc_gather_blocks, mc_route_chips)

log = logging.getLogger("spinn_emu.tick")
_clock = time.thread_time

# Message header: kind, sender worker, flag (TICK: sender active after this tick;
# TABLE: this is the session's hello), tick, n_a (TICK: EXT_MC pairs; TABLE: tables),
# n_b (TICK: delivery blocks; a hello: the flood id of the signal that started the
# session, 0 if none).
_HDR = struct.Struct("<BBBxIII")
HDR = _HDR.size                 # 16: what follows stays 8-byte aligned
KIND_TICK = 1                   # then n_a (chip, count) u32 pairs, n_b int64 blocks
                                # (source chip, destination chip, a, b), the int64 rows
KIND_TABLE = 2                  # then n_a tables: (chip, n) u32, n keys, n masks, n routes u32
_TABLE = struct.Struct("<II")
EARLY_MAX_S = 0.0001            # a paced tick starts at most this much before its time
FAST_BURST_S = 0.002            # fast pacing: back-to-back ticks between loop turns
ALONE_TICKS = 64                # ticks per compiled call of a worker alone on the board,
                                # at most (fewer if they would take over FAST_BURST_S)
TABLE_POLL_S = 0.002            # look for a changed MC table this often between ticks
PREPARE_DELAY_S = 0.005         # a load's cores reach SYNC0 together: prepare once after
_WILL_RUN = (CpuState.CPU_STATE_SYNC0, CpuState.CPU_STATE_SYNC1, CpuState.CPU_STATE_RUN,
             CpuState.CPU_STATE_PAUSE)
MAX_OVERRUN_RUNS = 20000        # runs of overrun ticks kept for the debug report
MAX_TICKLOG = 1 << 18           # paced ticks a session's tick log keeps (SPINN_EMU_TICKLOG)
STALL_TIMEOUT = 2.0             # a worker silent this long is probed: dead, or waited for
_EMPTY_REC = np.zeros((0, 4), np.int64)
_NO_PAIRS = np.zeros((0, 2), "<u4")
_CAPTURE = os.environ.get("SPINN_EMU_CAPTURE")   # developer aid: see TickEngine._capture
_TICKLOG = os.environ.get("SPINN_EMU_TICKLOG")   # developer aid: see TickEngine._log_tick


def _fine_timer_slack():
    """Let this process's sleeps end within a microsecond of their time (Linux's
    default timer slack, 50 us, is a twentieth of a tick)."""
    try:
        import ctypes
        ctypes.CDLL(None).prctl(29, 1000, 0, 0, 0)          # PR_SET_TIMERSLACK, ns
    except (OSError, AttributeError):
        pass


@dataclass
class _Plan:
    cores: list            # the running cores, in engine order
    kernels: list          # the kernel each ran when the plan was made
    batch: CoreBatch       # the compiled ones
    py: list               # (core, kernel): the others, served in Python
    bounds: list           # chip slot s's batch rows are bounds[s]:bounds[s + 1]
    bounds_arr: np.ndarray  # the same, as an array
    slot_of: dict          # chip index -> slot
    period: float          # see TickEngine._pacing
    first_end: int         # the earliest end_tick of a core, None if none
    last_end: int          # the latest, None if a core runs until stopped
    seen: int              # the worker's cores_changed when made


class TickEngine:
    def __init__(self, worker):
        self.w = worker
        m = worker.machine
        self.n_chips = m.n_chips
        self.chips = dict(sorted(worker.chips.items()))        # local chip index -> Chip
        self.local = list(self.chips)
        self._local_arr = np.array(self.local, np.int64)
        self._counters = worker.router_regs[:, COUNTER_WORDS]   # every local router's
        self.owner = np.array([worker.placement[c] for c in m.chips], np.int64)
        self.peers = sorted(set(self.owner.tolist()) - {worker.me})
        self._live = list(self.peers)
        self._nb_all = np.array(m.neighbour_table(), np.int64).reshape(self.n_chips, 6)
        self._nb = None
        self.tick = 0                 # the next tick to run
        self.in_session = False
        self.in_tick = False
        self.t0 = 0.0
        self.tick0 = 0
        self.need_hello = True        # the next tick is a session's first
        self.phase = None             # None, "hello" or "tick": what the tick waits for
        self.msgs = {}                # tick -> {worker: (active, ext pairs, blocks)}
        self.hellos = {}              # tick -> {worker}
        self.tables = {}              # remote chip index -> (key, mask, route) compacted
        self._own = {}                # local chip index -> (version, compacted table)
        self._sent_versions = None
        self._board = None
        self._timer = None
        self._stall = None
        self._frozen = False
        self._early = 0.0
        self._burst_until = 0.0       # fast pacing: run the next tick at once until then
        self._alone_tick_s = FAST_BURST_S / 8   # wall per tick of the last batch_run calls
        self._burst_next = False
        _fine_timer_slack()
        self.overruns = 0
        self._overrun_runs = []       # [monotonic s of the first, ticks]: for the debug report
        self._ticklog = [] if _TICKLOG else None     # see _log_tick
        self._last_call = (-1.0, -1.0, -1)           # the last one-call tick: see _run_batch
        self._tick_end = None                        # when _count_overrun last looked
        self.ticks_run = 0
        # s of CPU per phase, and of it in the batch's two compiled calls
        self.busy = {"tick": 0.0, "route": 0.0, "finish": 0.0, "compiled": 0.0}
        self.session_start = None
        self._rc, self._rc_seen = [], -1
        self._plan = self.plan = None
        self._prepared = None          # ([(core, kernel)], CoreBatch) made ahead of a session
        self._prepare_timer = None
        # the signal floods this worker has seen: a session another worker started
        # with a signal begins here only once the same signal has arrived here too,
        # so every chip's cores are released before the session's first tick
        self._syncs = deque(maxlen=64)
        self.sync = 0
        self._warm_up()
        worker.call_later(TABLE_POLL_S, self._poll_table)

    def _report(self):
        """Log the session's timing (debug level): ticks, wall time, CPU per phase."""
        if self.session_start is None:
            return
        t0, n0 = self.session_start
        n, wall = self.ticks_run - n0, time.monotonic() - t0
        self.session_start = None
        if n:
            per = {k: f"{1e6 * v / n:.0f}" for k, v in self.busy.items()}
            log.debug("worker %d: %d ticks in %.2f s (%.0f us/tick); us/tick tick %s route %s "
                      "finish %s (compiled %s); %d overruns", self.w.me, n, wall,
                      1e6 * wall / n, per["tick"], per["route"], per["finish"],
                      per["compiled"], self.overruns)
            if self._overrun_runs:
                # when the overruns were (CLOCK_MONOTONIC, shared by the machine's
                # processes): make bench matches them to its stall probe's gaps
                # (and each run's first tick, counted from the session's first)
                log.debug("worker %d: overrun runs (monotonic s:ticks:first tick) %s",
                          self.w.me, " ".join(f"{a:.4f}:{n}:{t - n + 1 - self.tick0}"
                                              for a, n, t in self._overrun_runs))
        self._overrun_runs = []
        self.busy = dict.fromkeys(self.busy, 0.0)
        if self._ticklog:
            self._save_ticklog()

    def _warm_up(self):
        """Load the compiled router now, not in the first tick (a real-time run
        must not start with a half-second overrun)."""
        z = np.zeros(1, np.uint32)
        tk, tm, tr = (np.zeros(1, np.uint32) for _ in range(3))
        off = np.array([0] + [1] * self.n_chips, np.int64)
        rows, blocks, _ = mc_route_chips(z, z, np.zeros(1, np.uint8), np.array([0, 1]),
                                         np.array([0]), self._nb_all, off, tk, tm, tr,
                                         MAX_BOARD_HOPS)
        mc_gather_blocks(rows, blocks, np.zeros(0, np.int64))

    @property
    def next_tick(self):
        """The first tick a core released now would run."""
        return self.tick + 1 if self.in_tick else self.tick

    # --- session control -------------------------------------------------------
    def running_cores(self):
        """The cores running a tick kernel, chip by chip, core by core (recomputed
        only after a core's state or kernel changed)."""
        if self._rc_seen == self.w.cores_changed:
            return self._rc
        out = []
        for chip in self.chips.values():
            cores = chip.cores
            for p in range(1, NUM_CPUS):
                c = cores[p]
                k = c.kernel
                if (k is not None and getattr(k, "lockstep", False)
                        and c.state == CpuState.CPU_STATE_RUN):
                    out.append(c)
        self._rc, self._rc_seen = out, self.w.cores_changed
        self._plan = None
        return out

    def _tick_plan(self):
        """What a tick runs, rebuilt after any change to the running cores: the batch
        of compiled cores, the Python ones, the pacing and the run ends."""
        cores = self.running_cores()
        if self._plan is not None:
            return self._plan
        in_batch = [c for c in cores if batch_kind(c.kernel)]
        py = [(c, c.kernel) for c in cores if not batch_kind(c.kernel)]
        key = [(c, c.kernel) for c in in_batch]
        if self._prepared is not None and self._prepared[0] == key:
            batch = self._prepared[1]
            batch.set_time_bases()
            self._prepared = None
        else:
            batch = CoreBatch(in_batch, self.local)
        # per chip slot: the batch's rows of its cores (they are in chip order)
        slot_of = {c: i for i, c in enumerate(self.local)}
        bounds = np.zeros(len(self.local) + 1, np.int64)
        for c in in_batch:
            bounds[slot_of[c.chip.index] + 1] += 1
        bounds = np.cumsum(bounds)
        ends = [c.end_tick for c in cores]
        self._plan = plan = _Plan(
            cores=cores, kernels=[c.kernel for c in cores], batch=batch, py=py,
            bounds=bounds.tolist(), bounds_arr=bounds, slot_of=slot_of, period=self._pacing(cores),
            first_end=min((e for e in ends if e is not None), default=None),
            last_end=(None if any(e is None for e in ends) else max(ends, default=0)),
            seen=self.w.cores_changed)
        return plan

    def prepare_soon(self):
        """A core is waiting in SYNC0/SYNC1: make the batch of the cores that will
        run once the signal comes now (in PREPARE_DELAY_S, once for a whole load), so
        that a real-time run's first tick does not begin tens of ms late."""
        if self._prepare_timer is None:
            self._prepare_timer = self.w.call_later(PREPARE_DELAY_S, self._prepare)

    def forget(self, kernel):
        """``kernel`` is no longer loaded: drop a prepared batch holding it."""
        if self._prepared is not None and any(k is kernel for _, k in self._prepared[0]):
            self._prepared = None

    def _prepare(self):
        self._prepare_timer = None
        if self.in_session:
            return
        key = []
        for chip in self.chips.values():
            for p in range(1, NUM_CPUS):
                c = chip.cores[p]
                k = c.kernel
                if (k is not None and batch_kind(k) and getattr(k, "lockstep", False)
                        and c.state in _WILL_RUN):
                    key.append((c, k))
        if key and (self._prepared is None or self._prepared[0] != key):
            self._prepared = (key, CoreBatch([c for c, _ in key], self.local))

    def kick(self, t0, sync=0):
        """A SYNC (or CONT) signal, carried by flood ``sync``: cores may have started
        running; join/continue the session."""
        if sync:
            self._syncs.append(sync)
        if not self.in_session:
            self._enter_session()
            self.t0 = t0
            self.tick0 = self.tick
            self.sync = sync
            log.debug("worker %d: session from tick %d", self.w.me, self.tick)
        self._schedule()
        if not self.in_tick and self.tick in self.hellos:
            self.begin_tick()               # another worker's hello was waiting for this signal

    def _enter_session(self):
        self.in_session = True
        if not self._frozen:
            # keep the collector's passes short mid-session: what exists now (the
            # loaded network, numba, ...) is moved out of its view
            gc.freeze()
            self._frozen = True

    def _leave_session(self):
        self.in_session = False
        self.need_hello = True
        # keep the finished run's batch for the next run of the same cores (a
        # host running a closed loop pauses and resumes them every few ticks); it
        # goes as soon as one of its kernels is replaced (forget), so that a new
        # load never holds both
        plan, self._plan = self._plan, None
        if plan is not None and plan.batch.cores:
            self._prepared = (list(zip(plan.batch.cores, plan.batch.kernels)), plan.batch)
        self._rc, self._rc_seen = [], -1
        if self._frozen:
            gc.unfreeze()
            self._frozen = False

    @staticmethod
    def _pacing(cores):
        """None (no running core), 0.0 (fast) or the tick period in s; a core whose
        kernel failed in this tick no longer counts."""
        kernels = [c.kernel for c in cores if c.kernel is not None]
        if not kernels:
            return None
        if any(k.fast for k in kernels):
            return 0.0
        return max(k.timer_period_us for k in kernels) / 1e6

    def _schedule(self, cores=None):
        if not self.in_session or self.in_tick or self._timer is not None:
            return
        # (the pacing only: the plan is made when the tick begins, once every local
        # chip has seen the signal, not for the first chip's cores alone)
        period = self._pacing(self.running_cores())
        if period is None:
            return                     # driven by the other workers' messages
        if period == 0:
            if self._burst_until:
                self._burst_next = True         # _timer_fired runs it without a loop turn
            else:
                self._timer = self.w.call_later(0.0, self._timer_fired)
            return
        due = self.t0 + (self.tick - self.tick0) * period
        # the loop waits in whole milliseconds (rounded up): wake a millisecond
        # early and sleep the rest precisely
        self._timer = self.w.call_later(max(0.0, due - time.monotonic() - 0.001),
                                        self._timer_fired, due)

    def _timer_fired(self, due=None):
        self._timer = None
        if not self.in_tick and self.in_session:
            if due is not None:
                # sleep to the tick's start, less the sleep's usual lateness (a running
                # estimate, at most EARLY_MAX_S), so that ticks start on time on average
                rest = due - time.monotonic() - self._early
                if rest > 0:
                    time.sleep(rest)
                    late = time.monotonic() - due
                    self._early = min(EARLY_MAX_S, max(0.0, self._early + 0.1 * late))
                if self._ticklog is None:
                    if not self._run_alone_paced():
                        self.begin_tick()
                else:
                    self._log_tick(due)
                return
            # fast: the ticks that complete at once (no other worker to wait for, or
            # its message already here) run back to back for up to FAST_BURST_S, then
            # the loop serves the sockets (SC&MP answers while a network runs)
            self._burst_until = time.monotonic() + FAST_BURST_S
            try:
                while True:
                    if self._run_alone():
                        if time.monotonic() < self._burst_until:
                            continue
                        self._burst_next = True
                        break
                    self._burst_next = False
                    self.begin_tick()
                    if not (self._burst_next and time.monotonic() < self._burst_until):
                        break
            finally:
                self._burst_until = 0.0
            if self._burst_next:
                self._burst_next = False
                self._schedule()

    def _run_alone(self):
        """Fast pacing, no other worker, every running core in the batch: up to
        ALONE_TICKS whole ticks in one compiled call (:func:`spinn_emu.core.batch.
        batch_run`), stopping before the tick in which a core's run ends (that one
        goes the usual way). False if this cannot be done now."""
        if self._live or self.in_tick or not self.in_session:
            return False
        plan = self._tick_plan()
        if plan.py or not plan.batch.cores or plan.period != 0:
            return False
        t = self.tick
        # as many ticks as take ~FAST_BURST_S (SC&MP answers between calls), by the
        # last calls' time per tick; the Python around a call is then a small share
        k = max(1, min(ALONE_TICKS, int(FAST_BURST_S / max(self._alone_tick_s, 1e-6))))
        if plan.first_end is not None:
            k = min(k, plan.first_end - 1 - t)
        if k <= 0:
            return False
        wall, k = self._run_batch(plan, t, k)
        self._alone_tick_s += 0.25 * (wall / k - self._alone_tick_s)
        return True

    def _run_alone_paced(self):
        """A paced tick of a worker alone on the board, every running core in the
        batch (live I/O included): the whole tick in one compiled call, as :meth:`_run_alone`
        does in fast pacing, not the three calls and the Python between them of
        :meth:`begin_tick`. The tick in which a core's run ends goes the usual way.
        False if this cannot be done now."""
        if self._live or self.in_tick or not self.in_session:
            return False
        plan = self._tick_plan()
        t = self.tick
        if (plan.py or not plan.batch.cores or not plan.period
                or (plan.first_end is not None and t + 1 >= plan.first_end)):
            return False
        self._run_batch(plan, t, 1, paced=True)
        self._count_overrun(t, plan.period, plan.cores)
        self._schedule(self.running_cores())
        return True

    def _run_batch(self, plan, t, k, paced=False):
        """Ticks ``t .. t + k - 1`` of a lone worker's batch in one compiled call
        (:meth:`.CoreBatch.run`; fewer if its gatherers' buffers fill), counted as the
        worker's ticks, then what its gatherers hold sent -> (the call's wall time,
        the ticks run)."""
        if self.session_start is None:
            self.session_start = (time.monotonic(), self.ticks_run)
        if _CAPTURE:
            self._capture(plan)
        off, tk, tm, tr = self._board_table()
        tc, tw = _clock(), time.monotonic()
        try:
            k = plan.batch.run(t, k, plan.bounds_arr, self._local_arr, self._board_links(),
                               off, tk, tm, tr, MAX_BOARD_HOPS, self._counters, paced=paced)
        except Exception as e:                      # never lose the board
            what = f"tick {t}" if k == 1 else f"ticks {t}-{t + k - 1}"
            for c, kern in zip(plan.batch.cores, plan.batch.kernels):
                c.kernel_failed(f"{what}: {e!r}", kern)
        dt = _clock() - tc
        wall = time.monotonic() - tw
        self.busy["compiled"] += dt
        tf = _clock()
        plan.batch.flush()
        self.busy["tick"] += _clock() - tc
        if self._ticklog is not None:
            self._last_call = (dt, _clock() - tf, int(plan.batch.start[-1]))
        self.ticks_run += k
        self.tick = t + k
        return wall, k

    def _count_overrun(self, t, period, cores):
        """Tick ``t`` of a paced session finishing after the next tick's start is an
        overrun, of the worker and of each of ``cores``."""
        if not period:
            return
        deadline = self.t0 + (t + 1 - self.tick0) * period
        now = self._tick_end = time.monotonic()
        if now > deadline:
            self.overruns += 1
            runs = self._overrun_runs
            if runs and runs[-1][2] == t - 1:
                runs[-1][1] += 1
                runs[-1][2] = t
            elif len(runs) < MAX_OVERRUN_RUNS:
                runs.append([now, 1, t])
            for c in cores:
                c.overruns += 1

    # --- routing tables -----------------------------------------------------------
    def _versions(self):
        return tuple(self.chips[c].mc.version for c in self.local)

    def _own_table(self, c):
        mc = self.chips[c].mc
        v = self._own.get(c)
        if v is None or v[0] != mc.version:
            self._own[c] = v = (mc.version, compact_table(mc.key, mc.mask, mc.route))
            self._board = None
        return v[1]

    def _board_table(self):
        """(offsets, keys, masks, routes): every chip's compacted table, in chip order."""
        for c in self.local:
            self._own_table(c)
        if self._board is None:
            off = np.zeros(self.n_chips + 1, np.int64)
            ks, ms, rs = [], [], []
            for c in range(self.n_chips):
                t = self._own[c][1] if c in self.chips else self.tables.get(c)
                n = 0 if t is None else len(t[0])
                off[c + 1] = off[c] + n
                if n:
                    ks.append(t[0])
                    ms.append(t[1])
                    rs.append(t[2])
            cat = (lambda a: np.ascontiguousarray(np.concatenate(a), np.uint32) if a
                   else np.zeros(0, np.uint32))
            self._board = (off, cat(ks), cat(ms), cat(rs))
        return self._board

    def _board_links(self):
        if self._nb is None:
            nb = self._nb_all.copy()
            dead = [c for c in range(self.n_chips) if int(self.owner[c]) in self.w.transport.dead]
            for c in dead:
                nb[nb == c] = -1
            self._nb = nb
        return self._nb

    def _mark_dead(self, w):
        if w in self._live:
            self.w.transport.dead.add(w)
            self._live = [x for x in self.peers if x not in self.w.transport.dead]
            self._nb = None
            chips = [self.w.machine.chips[c] for c in range(self.n_chips) if self.owner[c] == w]
            log.info("worker %d: worker %d is gone (chips %s): their links are down",
                     self.w.me, w, ", ".join(f"({x},{y})" for x, y in chips))

    def _send(self, w, payload):
        if not self.w.transport.send(w, pack_frame(FrameKind.MC, 0xFF, (0, 0), (0, 0), 0,
                                                   TO_WORKER, payload)):
            self._mark_dead(w)

    def _broadcast(self, payload):
        for w in list(self._live):
            self._send(w, payload)

    def _poll_table(self):
        """Every TABLE_POLL_S: a table changed between ticks goes to the other
        workers at once, before the next tick routes with it."""
        self.w.call_later(TABLE_POLL_S, self._poll_table)
        if not self.in_tick and self._live and self._versions() != self._sent_versions:
            self._send_tables(False)

    def _send_tables(self, hello):
        parts = [_HDR.pack(KIND_TABLE, self.w.me, int(hello), self.tick & 0xFFFFFFFF,
                           len(self.local), self.sync if hello else 0)]
        for c in self.local:
            k, m, r = self._own_table(c)
            parts += [_TABLE.pack(c, len(k)), k.astype("<u4").tobytes(),
                      m.astype("<u4").tobytes(), r.astype("<u4").tobytes()]
        self._broadcast(b"".join(parts))
        self._sent_versions = self._versions()

    # --- one tick ----------------------------------------------------------------
    def _sent(self, plan, py_sent):
        """(keys, payloads, has_payload, seg): what the local chips' cores sent, chip
        slot ``s``'s in ``seg[s]:seg[s + 1]``, each chip's in core order."""
        b = plan.batch
        if not py_sent:
            n = int(b.start[-1])
            return (b.out_keys[:n], b.out_payloads[:n], b.out_flags[:n],
                    b.start[plan.bounds])
        start = b.start.tolist()
        chunks = []
        seg = [0]
        for s, chip in enumerate(self.local):
            j0, j1 = plan.bounds[s], plan.bounds[s + 1]
            parts = list(py_sent.get(chip, ()))
            for j in range(j0, j1):
                a, z = start[j], start[j + 1]
                if z > a:
                    parts.append((b.cores[j].p, (b.out_keys[a:z], b.out_payloads[a:z],
                                                 b.out_flags[a:z])))
            parts.sort(key=lambda x: x[0])
            chunks += [x[1] for x in parts]
            seg.append(seg[-1] + sum(len(x[1][0]) for x in parts))
        if not chunks:
            return (b.out_keys[:0], b.out_payloads[:0], b.out_flags[:0],
                    np.zeros(len(self.local) + 1, np.int64))
        return tuple(np.concatenate([c[i] for c in chunks]) for i in range(3)) + (
            np.array(seg, np.int64),)

    def begin_tick(self):
        if self.session_start is None:
            self.session_start = (time.monotonic(), self.ticks_run)
        t_begin = _clock()
        self.in_tick = True
        plan = self.plan = self._tick_plan()
        t = self.tick
        if _CAPTURE and plan.batch.cores:
            self._capture(plan)
        py_sent = {}
        for c, k in plan.py:
            sink = PacketSink()
            try:
                k.tick(t - c.time_base, sink)
            except Exception as e:                         # never lose the board
                c.kernel_failed(f"tick {t}: {e!r}", k)
            if sink.keys:
                py_sent.setdefault(c.chip.index, []).append((c.p, sink.arrays()))
        batch = plan.batch
        if batch.cores:
            tc = _clock()
            try:
                batch.tick(t)
            except Exception as e:
                for c, k in zip(batch.cores, batch.kernels):
                    c.kernel_failed(f"tick {t}: {e!r}", k)
            self.busy["compiled"] += _clock() - tc
        self.sent = self._sent(plan, py_sent)
        self._period = plan.period
        self.my_active = plan.last_end is None or t + 1 < plan.last_end
        t_routed = _clock()
        self.busy["tick"] += t_routed - t_begin
        if self.need_hello or self._versions() != self._sent_versions:
            if self._live:
                self._send_tables(self.need_hello)
        self._wait_from = time.monotonic()
        if self._stall is None and self._live:
            self._stall = self.w.call_later(STALL_TIMEOUT / 4, self._watchdog)
        if self.need_hello and self._live:
            self.phase = "hello"
            self.busy["route"] += _clock() - t_routed
            self._try_hello()
        else:
            self.need_hello = False
            self._route_and_send()
            self.busy["route"] += _clock() - t_routed
            self._try_complete()

    def _try_hello(self):
        got = self.hellos.get(self.tick, ())
        for w in self._live:
            if w not in got:
                return
        self.hellos.pop(self.tick, None)
        self.need_hello = False
        t = _clock()
        self._route_and_send()
        self.busy["route"] += _clock() - t
        self._try_complete()

    def _route_and_send(self):
        """Route every local chip's packets over the board; keep the deliveries
        (``self.rows``, ``self.blocks``: see :func:`mc_route_chips`) and send each
        other worker the blocks to its chips and the EXT_MC hops through its routers."""
        self.phase = "tick"
        keys, pls, flags, seg = self.sent
        if len(keys):
            off, tk, tm, tr = self._board_table()
            rows, blocks, counts = mc_route_chips(keys, pls, flags, seg, self._local_arr,
                                                  self._board_links(), off, tk, tm, tr,
                                                  MAX_BOARD_HOPS)
            self._counters += counts[self._local_arr].astype(np.uint32)
        else:
            rows, blocks, counts = _EMPTY_REC, _EMPTY_REC, None
        self.rows, self.blocks = rows, blocks
        tick = self.tick & 0xFFFFFFFF
        act = int(self.my_active)
        owner = self.owner
        dest_owner = owner[blocks[:, 1]] if len(blocks) else None
        for w in list(self._live):
            if counts is not None:
                ext_chips = np.flatnonzero((owner == w) & (counts[:, EXT_MC] != 0))
                pairs = np.stack([ext_chips, counts[ext_chips, EXT_MC]], 1).astype("<u4")
                r, bl = mc_gather_blocks(rows, blocks, np.flatnonzero(dest_owner == w))
            else:
                pairs, r, bl = _NO_PAIRS, _EMPTY_REC, _EMPTY_REC
            self._send(w, b"".join((_HDR.pack(KIND_TICK, self.w.me, act, tick, len(pairs),
                                              len(bl)), pairs.tobytes(), bl.tobytes(),
                                    r.tobytes())))

    def _watchdog(self):
        """Every STALL_TIMEOUT / 4 while ticking: a worker silent for STALL_TIMEOUT
        while waited for is probed; one whose process is gone is taken as dead."""
        self._stall = None
        if not self.in_tick:
            return
        if time.monotonic() - self._wait_from > STALL_TIMEOUT:
            got = (self.hellos if self.phase == "hello" else self.msgs).get(self.tick, ())
            for w in list(self._live):
                # a slow worker (busy machine) is waited for: lockstep means waiting
                if w not in got and not self.w.transport.alive(w):
                    self._mark_dead(w)
            if self.phase == "hello":
                self._try_hello()
            else:
                self._try_complete()
        if self.in_tick:
            self._stall = self.w.call_later(STALL_TIMEOUT / 4, self._watchdog)

    def on_message(self, raw):
        """A tick-engine message from another worker."""
        kind, sender, flag, tick, n_a, n_b = _HDR.unpack_from(raw)
        if kind == KIND_TABLE:
            pos = HDR
            for _ in range(n_a):
                c, n = _TABLE.unpack_from(raw, pos)
                pos += _TABLE.size
                if pos + 12 * n > len(raw) or not 0 <= c < self.n_chips:
                    raise ValueError(f"MC table message of {len(raw)} bytes is short")
                t = np.frombuffer(raw, "<u4", 3 * n, pos).astype(np.uint32).reshape(3, n)
                pos += 12 * n
                self.tables[c] = (t[0], t[1], t[2])
            self._board = None
            if not flag:
                return
            self.hellos.setdefault(tick, set()).add(sender)
            if not self.in_session and n_b and n_b not in self._syncs:
                return                      # its signal has not reached us yet: kick() starts
            if not self.in_session:
                self.sync = n_b
        elif kind == KIND_TICK:
            pos = HDR
            if pos + 8 * n_a + 32 * n_b > len(raw):
                raise ValueError(f"MC tick message of {len(raw)} bytes is short")
            ext = np.frombuffer(raw, "<u4", 2 * n_a, pos).reshape(n_a, 2)
            pos += 8 * n_a
            table = np.frombuffer(raw, np.int64, 4 * n_b, pos).reshape(n_b, 4)
            pos += 32 * n_b
            n_rows = int(table[-1, 3]) if n_b else 0
            if pos + 32 * n_rows != len(raw) or (n_b and (table[:, 1] < 0).any()):
                raise ValueError(f"MC tick message of {len(raw)} bytes does not hold "
                                 f"its {n_b} blocks")
            rows = np.frombuffer(raw, np.int64, 4 * n_rows, pos).reshape(n_rows, 4)
            self.msgs.setdefault(tick, {})[sender] = (flag, ext, table, rows)
        else:
            raise ValueError(f"MC message of unknown kind {kind}")
        if not self.in_tick:
            if tick == self.tick:
                if not self.in_session:
                    self._enter_session()   # driven by another worker
                if self._timer is not None:
                    self.w.cancel(self._timer)
                    self._timer = None
                self.begin_tick()
            return
        if tick == self.tick:
            if self.phase == "hello":
                self._try_hello()
            elif kind == KIND_TICK:
                self._try_complete()

    def _try_complete(self):
        if not self.in_tick or self.phase != "tick":
            return
        t = self.tick
        got = self.msgs.get(t)
        live = self._live
        if live and (got is None or len(got) < len(live) or any(w not in got for w in live)):
            return
        self.msgs.pop(t, None)
        self.phase = None
        t_fin = _clock()
        active = self.my_active
        rows, blocks = self.rows, self.blocks
        if got:
            all_rows, all_blocks = [rows], [blocks]
            base = len(rows)
            for w in live:
                act, wext, wtable, wrows = got[w]
                if act:
                    active = True
                for d, n in wext.tolist():
                    s = self.w.chip_slot.get(d)
                    if s is not None:
                        ctr = self._counters[s]
                        ctr[EXT_MC] = (int(ctr[EXT_MC]) + n) & 0xFFFFFFFF
                if len(wtable):
                    t2 = wtable.copy()
                    t2[:, 2:] += base
                    base += len(wrows)
                    all_rows.append(wrows)
                    all_blocks.append(t2)
            if len(all_rows) > 1:
                rows = np.concatenate(all_rows)
                blocks = np.concatenate(all_blocks)
        self.rows = self.blocks = None
        self.board_active = active
        self._finish_tick(rows, blocks, t_fin)

    def _log_tick(self, due):
        """Developer aid (``SPINN_EMU_TICKLOG=DIR``): a paced tick run and timed, one row
        of :data:`spinn_emu.ticklog.COLUMNS` (what ``python -m spinn_emu.ticklog DIR``
        reads: why the overruns happened, docs/performance.md §10)."""
        ts, tc = time.monotonic(), _clock()
        self._last_call = (-1.0, -1.0, -1)        # (the three-call path leaves it so)
        self._tick_end = None
        if not self._run_alone_paced():
            self.begin_tick()
        cpu = _clock() - tc
        # the end the overrun count saw, as it saw it (else: now)
        end = time.monotonic() if self._tick_end is None else self._tick_end
        if len(self._ticklog) < MAX_TICKLOG:
            self._ticklog.append((due, ts, end, cpu) + self._last_call)

    def _save_ticklog(self):
        path = os.path.join(_TICKLOG, f"worker_{self.w.me}_ticks_{self.ticks_run}.npy")
        try:
            np.save(path, np.array(self._ticklog, np.float64))
        except OSError as e:
            log.info("worker %d: tick log not written: %s", self.w.me, e)
        self._ticklog.clear()

    def _capture(self, plan):
        """Developer aid (``SPINN_EMU_CAPTURE=DIR``): the batch as it is at the first
        tick of each session (state, tables, links), for replaying its compiled calls
        alone (``python -m spinn_emu.replay DIR``, docs/performance.md)."""
        if getattr(self, "_captured", None) is plan.batch:
            return
        import pickle
        self._captured = plan.batch
        b = plan.batch
        path = os.path.join(_CAPTURE, f"worker_{self.w.me}_tick_{self.tick}.pkl")
        with open(path, "wb") as f:
            pickle.dump({"tick": self.tick, "cfg": b.cfg, "dirs": b.dirs,
                         "arenas": [a.copy() for a in b.arenas], "n_out": b.out_keys.size,
                         "capacity": list(b.capacity),
                         "table": self._board_table(), "nb": self._board_links(),
                         "local": self._local_arr, "bounds": plan.bounds_arr}, f)

    def _finish_tick(self, rows, blocks, t_fin):
        t = self.tick
        plan = self.plan
        self.plan = None
        batch = plan.batch
        if plan.seen != self.w.cores_changed:
            # SCP (STOP, a reload) ran while the tick waited: only the cores still
            # running the kernel they began it with finish it
            for j, (c, k) in enumerate(zip(batch.cores, batch.kernels)):
                batch.alive[j] = c.kernel is k
            live = [(c, k) for c, k in plan.py if c.kernel is k]
            cores = [c for c, k in zip(plan.cores, plan.kernels) if c.kernel is k]
        else:
            live, cores = plan.py, plan.cores
        tc = _clock()
        order = None
        try:
            batch.receive(t, rows, blocks, self._local_arr)
            if live:                # the Python cores' packets: the same routing order
                order, cstart = chip_orders(rows, blocks, self._local_arr)
        except Exception as e:
            for c, k in zip(batch.cores, batch.kernels):
                c.kernel_failed(f"tick {t}: {e!r}", k)
        self.busy["compiled"] += _clock() - tc
        batch.flush()
        batch.alive[:] = 1
        for c, k in live:
            local = t - c.time_base                 # each core counts its own time from 0
            try:
                s = plan.slot_of[c.chip.index]
                mine = np.zeros(0, np.int64) if order is None else \
                    order[cstart[s]:cstart[s + 1]]
                mine = mine[(rows[mine, 3] >> c.p) & 1 != 0]
                if len(mine):
                    k.receive(local, rows[mine, 1].astype(np.uint32),
                              rows[mine, 2].astype(np.uint32),
                              ((rows[mine, 3] >> FLAG_SHIFT) & 1).astype(np.uint8))
                k.end_tick(local)
            except Exception as e:
                c.kernel_failed(f"tick {t}: {e!r}", k)
        self._count_overrun(t, self._period, cores)
        if plan.first_end is not None and t + 1 >= plan.first_end:
            for c in cores:
                if c.kernel is None:
                    continue                        # failed in this tick's end
                if c.end_tick is not None and t + 1 >= c.end_tick:
                    c.run_finished(t - c.time_base)
        self.ticks_run += 1
        self.tick = t + 1
        self.in_tick = False
        for m in (self.msgs, self.hellos):
            if m and min(m) < self.tick:
                for k in [k for k in m if k < self.tick]:
                    del m[k]
        self.busy["finish"] += _clock() - t_fin
        if not self.board_active:
            self._leave_session()
            self._report()
            return
        cores = self.running_cores()
        if cores:
            self._schedule(cores)
        elif self.tick in self.msgs or self.tick in self.hellos:
            self.begin_tick()                       # another worker has already started it
