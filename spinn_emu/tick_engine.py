"""The lockstep tick engine: every chip of the board runs tick T together.

Each core sees its own time, counted from 0 at its application's first tick
(``tick - core.time_base``), as a chip's cores do; the engine's tick is the
board's. Per tick T, on every chip (chip-and-kernels §3.4, §6):

1. each running tick kernel's timer callback, in core order; the packets its
   cores send are collected in that order;
2. the chip routes those packets over the *whole board* itself: every chip
   holds a copy of every other chip's MC table (below), so it follows each
   packet hop by hop with the same routing rule each router applies
   (:func:`spinn_emu.router.mc.mc_board_route`: the table of the chip the
   packet is on, default routing of unmatched link arrivals, dropping of
   unmatched local packets), however many hops it takes (a packet still
   travelling after ``MAX_BOARD_HOPS`` hops, i.e. in a routing loop, is lost);
3. one exchange: on the SpiNN-3 every chip is a direct neighbour of every
   other, so each chip sends each live neighbour *chip* one message (on its
   lowest link to it; (0,0) has two links to (0,1)) holding the deliveries
   to that chip's cores and the EXT_MC count of the hops its packets made
   through that chip's router, and waits for one message from each. The
   chip's own counters count its own hops (LOC_MC, EXT_MC, DUMP_MC) at once;
   a relay chip's counters thus count every hop as the hardware does;
4. each core that packets reached processes them (``receive``), then every
   running core ends the tick (``end_tick``). A core's packets come in the
   order hop-by-hop routing hands them over: its chip's own packets first (in
   sending order), then by the number of hops, then by the arrival links of
   the path (last hop first, lowest link first), then in the order their
   chip sent them. So packets are delivered in the tick they were sent.

The message header (:data:`_HDR`) also carries the sender's "a core of mine
runs tick T + 1" flag: the session ends after the first tick in which no
chip has such a core; a SYNC signal starts the next one, the tick count
carrying on.

Tables: the MC tables are static during a session. The first tick of each
session starts with a *hello* exchange in which every chip sends every
neighbour its compacted table (and waits for theirs) before routing. A chip
whose table changes sends it again at once (it looks every ``TABLE_POLL_S``
between ticks, and at the start of each tick, before its tick message) and
the others route with it from then on.

Links: a datagram inbox holds only a few frames; a message that finds its
neighbour's inbox full waits (in order) and is retried every ``RETRY_S``. A
neighbour is taken as dead only when its process is gone (a send to it is
refused); one that is silent or takes no frames for ``STALL_TIMEOUT`` is
probed, and waited for while it lives (lockstep: a slow chip holds the board
back, as a stalled chip would). Packets routed into a dead chip are lost.

Pacing: a chip with running cores starts tick T at ``t0 + n * period`` (real
time, ``period`` = the system region's timer period = dt x time_scale_factor,
the slowest of the chip's cores; a tick finishing late is an overrun, counted
in the cores' provenance; the chip's loop waits in whole milliseconds, so the
engine wakes a millisecond early and sleeps the rest, ending the sleep up to
``EARLY_MAX_S`` early by its usual lateness) or at once (fast). A
chip that gets a message for the tick it is about to run starts it then (a
chip without running cores is driven that way). Both pacings run the same
ticks in the same order, so spikes are bit-identical.
"""
import gc
import logging
import struct
import time

import numpy as np

from spinn_emu import consts as C
from spinn_emu.consts import NUM_CPUS, CpuState
from spinn_emu.core.tick_kernel import PacketSink
from spinn_emu.fabric import FrameKind
from spinn_emu.router.diagnostics import EXT_MC
from spinn_emu.router.mc import (MAX_BOARD_HOPS, compact_table, mc_board_route,
                                 mc_group_deliveries)

log = logging.getLogger("spinn_emu.tick")
_clock = time.thread_time

# Message header: kind, sender chip index, flag (TICK: sender active after this tick;
# TABLE: this is the session's hello), tick, table version, EXT_MC hops for the
# receiver (TICK), n (TICK: deliveries, TABLE: entries), spare.
_HDR = struct.Struct("<BBBxIIIII")
HDR = _HDR.size                 # 24: the int64 rows after it stay 8-byte aligned
KIND_TICK = 1                   # then n rows (order, key, payload, cores | flag << 24), int64
KIND_TABLE = 2                  # then n keys, n masks, n routes (u32): the compacted table
RETRY_S = 0.0002                # retry a send to a full inbox after this long
EARLY_MAX_S = 0.0001            # a paced tick starts at most this much before its time
TABLE_POLL_S = 0.002            # look for a changed MC table this often between ticks
STALL_TIMEOUT = 2.0             # a neighbour silent this long is probed: dead, or waited for
N_CHIPS = len(C.CHIPS)
CHIP_INDEX = {c: i for i, c in enumerate(C.CHIPS)}
_EMPTY_REC = np.zeros((0, 4), np.int64)


def _board_links():
    """nb[c, l]: the chip index link l of chip c reaches (-1: no such link)."""
    nb = np.full((N_CHIPS, 6), -1, np.int64)
    for c, (x, y) in enumerate(C.CHIPS):
        for l in C.SPINN3_LINKS.get((x, y), ()):
            nb[c, l] = CHIP_INDEX[C.link_dest(x, y, l)]
    return nb


def _fine_timer_slack():
    """Let this process's sleeps end within a microsecond of their time (Linux's
    default timer slack, 50 us, is a twentieth of a tick)."""
    try:
        import ctypes
        ctypes.CDLL(None).prctl(29, 1000, 0, 0, 0)          # PR_SET_TIMERSLACK, ns
    except (OSError, AttributeError):
        pass


class TickEngine:
    def __init__(self, chip):
        self.chip = chip
        self.tick = 0                 # the next tick to run
        self.in_session = False
        self.in_tick = False
        self.t0 = 0.0
        self.tick0 = 0
        self.me = CHIP_INDEX.get(chip.me, 0)
        self._nb_all = _board_links()
        # my links to each neighbour chip (a frame goes on the lowest)
        self.chip_link = {}
        for l in sorted(chip.links):
            c = int(self._nb_all[self.me, l])
            if c >= 0 and c != self.me:
                self.chip_link.setdefault(c, l)
        self.dead = set()             # neighbour chips taken as dead
        self._live = sorted(self.chip_link)
        self._nb = None
        self.need_hello = True        # the next tick is a session's first
        self.phase = None             # None, "hello" or "tick": what the tick waits for
        self.msgs = {}                # tick -> {chip: (active, ext_mc, rec)}
        self.hellos = {}              # tick -> {chip}
        self.tables = {}              # chip -> (key, mask, route) compacted, as last sent
        self._own = None
        self._table_version = None
        self._sent_version = None
        self._board = None
        self._deltas = np.zeros(N_CHIPS, np.int64)
        self._timer = None
        self._stall = None
        self._frozen = False
        self._early = 0.0
        _fine_timer_slack()
        self._backlog = {}            # chip -> payloads waiting for room in its inbox
        self._retry = None
        self._retry_from = 0.0
        self.overruns = 0
        self.ticks_run = 0
        self.busy = {"tick": 0.0, "route": 0.0, "finish": 0.0}   # s of CPU per phase
        self.session_start = None
        self._warm_up()
        chip.call_later(TABLE_POLL_S, self._poll_table)

    def _report(self):
        """Log the session's timing (debug level): ticks, wall time, CPU per phase."""
        if self.session_start is None:
            return
        t0, n0 = self.session_start
        n, wall = self.ticks_run - n0, time.monotonic() - t0
        self.session_start = None
        if n:
            per = {k: f"{1e6 * v / n:.0f}" for k, v in self.busy.items()}
            log.debug("chip %s: %d ticks in %.2f s (%.0f us/tick); us/tick tick %s route %s "
                      "finish %s; %d overruns", self.chip.me, n, wall, 1e6 * wall / n,
                      per["tick"], per["route"], per["finish"], self.overruns)
        self.busy = dict.fromkeys(self.busy, 0.0)

    def _warm_up(self):
        """Load the compiled router now, not in the first tick (a real-time run
        must not start with a half-second overrun)."""
        z = np.zeros(1, np.uint32)
        tk, tm, tr = (np.zeros(1, np.uint32) for _ in range(3))
        rec, _ = mc_board_route(z, z, np.zeros(1, np.uint8), 0, self._nb_all,
                                np.array([0, 1] + [1] * (N_CHIPS - 1), np.int64), tk, tm, tr,
                                np.zeros(16, np.uint32), np.zeros(N_CHIPS, np.int64),
                                MAX_BOARD_HOPS)
        mc_group_deliveries(np.zeros((1, 4), np.int64), NUM_CPUS)

    @property
    def next_tick(self):
        """The first tick a core released now would run."""
        return self.tick + 1 if self.in_tick else self.tick

    # --- session control -------------------------------------------------------
    def running_cores(self):
        out = []
        cores = self.chip.cores
        for p in range(1, NUM_CPUS):
            c = cores[p]
            k = c.kernel
            if k is not None and getattr(k, "lockstep", False) and c.state == CpuState.CPU_STATE_RUN:
                out.append(c)
        return out

    def kick(self, t0):
        """A SYNC signal: cores may have started running; join/continue the session."""
        if not self.in_session:
            self._enter_session()
            self.t0 = t0
            self.tick0 = self.tick
            log.debug("chip %s: session from tick %d", self.chip.me, self.tick)
        self._schedule()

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
        if self._frozen:
            gc.unfreeze()
            self._frozen = False

    def _pacing(self, cores):
        if not cores:
            return None
        if any(c.kernel.fast for c in cores):
            return 0.0
        return max(c.kernel.timer_period_us for c in cores) / 1e6

    def _schedule(self, cores=None):
        if not self.in_session or self.in_tick or self._timer is not None:
            return
        period = self._pacing(self.running_cores() if cores is None else cores)
        if period is None:
            return                     # driven by the neighbours' messages
        if period == 0:
            self._timer = self.chip.call_later(0.0, self._timer_fired)
            return
        due = self.t0 + (self.tick - self.tick0) * period
        # the chip's loop waits in whole milliseconds (rounded up): wake a
        # millisecond early and sleep the rest precisely
        self._timer = self.chip.call_later(max(0.0, due - time.monotonic() - 0.001),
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
            self.begin_tick()

    # --- routing tables -----------------------------------------------------------
    def _own_table(self):
        mc = self.chip.mc
        if mc.version != self._table_version:
            self._table_version = mc.version
            self._own = compact_table(mc.key, mc.mask, mc.route)
            self._board = None
        return self._own

    def _board_table(self):
        """(offsets, keys, masks, routes): every chip's compacted table, in chip order."""
        if self._board is None:
            parts = [self._own if c == self.me else self.tables.get(c) for c in range(N_CHIPS)]
            off = np.zeros(N_CHIPS + 1, np.int64)
            ks, ms, rs = [], [], []
            for c, t in enumerate(parts):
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
            for c in self.dead:
                nb[nb == c] = -1
            self._nb = nb
        return self._nb

    def _mark_dead(self, c):
        if c not in self.dead:
            self.dead.add(c)
            self._backlog.pop(c, None)
            self._live = [x for x in sorted(self.chip_link) if x not in self.dead]
            self._nb = None

    def _send(self, c, payload):
        """Send a message to neighbour chip ``c``; one its inbox has no room for
        (a datagram inbox holds a few frames) waits in order for a retry."""
        q = self._backlog.get(c)
        if q:
            q.append(payload)
            return
        r = self.chip.fabric.try_send(self.chip_link[c], FrameKind.MC, payload)
        if r < 0:
            self._mark_dead(c)
        elif r == 0:
            self._backlog[c] = [payload]
            if self._retry is None:
                self._retry_from = time.monotonic()
                self._retry = self.chip.call_later(RETRY_S, self._flush_backlog)

    def _flush_backlog(self):
        self._retry = None
        fab = self.chip.fabric
        for c, q in list(self._backlog.items()):
            while q:
                r = fab.try_send(self.chip_link[c], FrameKind.MC, q[0])
                if r == 0:
                    break
                q.pop(0)
                if r < 0:
                    self._mark_dead(c)
            if not q:
                self._backlog.pop(c, None)
        if self._backlog:
            if time.monotonic() - self._retry_from > STALL_TIMEOUT:
                for c in list(self._backlog):
                    if not fab.peer_alive(self.chip_link[c]):
                        log.info("chip %s: chip %s is gone: its links are down", self.chip.me,
                                 C.CHIPS[c])
                        self._mark_dead(c)
            if self._backlog:
                self._retry = self.chip.call_later(RETRY_S, self._flush_backlog)

    def _poll_table(self):
        """Every TABLE_POLL_S: a table changed between ticks goes to the neighbours
        at once, before the next tick routes with it."""
        self.chip.call_later(TABLE_POLL_S, self._poll_table)
        if not self.in_tick and self.chip.mc.version != self._sent_version and self._live:
            self._send_table(False)

    def _send_table(self, hello):
        k, m, r = self._own_table()
        payload = (_HDR.pack(KIND_TABLE, self.me, int(hello), self.tick & 0xFFFFFFFF,
                             self._table_version & 0xFFFFFFFF, 0, len(k), 0)
                   + k.astype("<u4").tobytes() + m.astype("<u4").tobytes()
                   + r.astype("<u4").tobytes())
        for c in list(self._live):
            self._send(c, payload)
        self._sent_version = self._table_version

    # --- one tick ----------------------------------------------------------------
    def begin_tick(self):
        if self.session_start is None:
            self.session_start = (time.monotonic(), self.ticks_run)
        t_begin = _clock()
        self.in_tick = True
        self.cores = cores = self.running_cores()
        # the kernel each core runs this tick: SCP (STOP, a reload) may replace or
        # remove it while the tick waits for its neighbours; such a core is left alone
        self.kernels = [c.kernel for c in cores]
        sink = PacketSink()
        t = self.tick
        for c in cores:
            try:
                c.kernel.tick(t - c.time_base, sink)
            except Exception as e:                         # never lose the chip
                c.kernel_failed(f"tick {t}: {e!r}", c.kernel)
        self.sent = sink.arrays()
        self._period = self._pacing(cores)
        self.my_active = any(c.end_tick is None or t + 1 < c.end_tick for c in cores)
        t_routed = _clock()
        self.busy["tick"] += t_routed - t_begin
        if self.chip.mc.version != self._table_version or self.need_hello:
            self._own_table()
            if self.need_hello or self._sent_version != self._table_version:
                self._send_table(self.need_hello)
        self._wait_from = time.monotonic()
        if self._stall is None:
            self._stall = self.chip.call_later(STALL_TIMEOUT / 4, self._watchdog)
        if self.need_hello:
            self.phase = "hello"
            self.busy["route"] += _clock() - t_routed
            self._try_hello()
        else:
            self._route_and_send()
            self.busy["route"] += _clock() - t_routed
            self._try_complete()

    def _try_hello(self):
        got = self.hellos.get(self.tick, ())
        for c in self._live:
            if c not in got:
                return
        self.hellos.pop(self.tick, None)
        self.need_hello = False
        t = _clock()
        self._route_and_send()
        self.busy["route"] += _clock() - t
        self._try_complete()

    def _route_and_send(self):
        keys, pls, flags = self.sent
        me = self.me
        hdr = _HDR.pack
        t = self.tick & 0xFFFFFFFF
        act = int(self.my_active)
        self.phase = "tick"
        if not len(keys):
            self.local_rec = _EMPTY_REC
            empty = hdr(KIND_TICK, me, act, t, 0, 0, 0, 0)
            for c in list(self._live):
                self._send(c, empty)
            return
        off, tk, tm, tr = self._board_table()
        deltas = self._deltas
        deltas[:] = 0
        rec, start = mc_board_route(keys, pls, flags, me, self._board_links(), off, tk, tm, tr,
                                    self.chip.rtr.counters, deltas, MAX_BOARD_HOPS)
        start = start.tolist()
        ext = deltas.tolist()
        self.local_rec = rec[start[me]:start[me + 1]]
        for c in list(self._live):
            a, b = start[c], start[c + 1]
            if a == b:
                self._send(c, hdr(KIND_TICK, me, act, t, 0, ext[c], 0, 0))
            else:
                self._send(c, hdr(KIND_TICK, me, act, t, 0, ext[c], b - a, 0)
                           + rec[a:b].tobytes())

    def _watchdog(self):
        """Every STALL_TIMEOUT / 4 while ticking: a neighbour silent for STALL_TIMEOUT
        while waited for is taken as down (its chip died)."""
        self._stall = None
        if not self.in_tick:
            return
        if time.monotonic() - self._wait_from > STALL_TIMEOUT:
            got = (self.hellos if self.phase == "hello" else self.msgs).get(self.tick, ())
            for c in list(self._live):
                # a slow neighbour (busy machine) is waited for: lockstep means waiting;
                # only one whose process is gone is taken as down
                if c not in got and not self.chip.fabric.peer_alive(self.chip_link[c]):
                    log.info("chip %s: chip %s is gone (tick %d): its links are down",
                             self.chip.me, C.CHIPS[c], self.tick)
                    self._mark_dead(c)
            if self.phase == "hello":
                self._try_hello()
            else:
                self._try_complete()
        if self.in_tick:
            self._stall = self.chip.call_later(STALL_TIMEOUT / 4, self._watchdog)

    def on_batch(self, link, raw):
        """A tick-engine frame from a neighbour (``link``: the arrival link)."""
        kind, sender, flag, tick, _ver, ext, n, _ = _HDR.unpack_from(raw)
        if kind == KIND_TABLE:
            if len(raw) != HDR + 12 * n:
                raise ValueError(f"MC table message of {len(raw)} bytes does not hold {n} entries")
            t = np.frombuffer(raw, "<u4", 3 * n, HDR).astype(np.uint32).reshape(3, n)
            self.tables[sender] = (t[0], t[1], t[2])
            self._board = None
            if not flag:
                return
            self.hellos.setdefault(tick, set()).add(sender)
        elif kind == KIND_TICK:
            if len(raw) != HDR + 32 * n:
                raise ValueError(f"MC tick message of {len(raw)} bytes does not hold {n} rows")
            rec = np.frombuffer(raw, np.int64, 4 * n, HDR).reshape(n, 4) if n else _EMPTY_REC
            self.msgs.setdefault(tick, {})[sender] = (flag, ext, rec)
        else:
            raise ValueError(f"MC message of unknown kind {kind}")
        if not self.in_tick:
            if tick == self.tick:
                if not self.in_session:
                    self._enter_session()   # driven by a neighbour
                if self._timer is not None:
                    self.chip.cancel(self._timer)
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
        if live and (got is None or len(got) < len(live) or any(c not in got for c in live)):
            return
        self.msgs.pop(t, None)
        self.phase = None
        t_fin = _clock()
        active = self.my_active
        parts = [self.local_rec] if len(self.local_rec) else []
        ext_mc = 0
        if got:
            for c in live:
                act, ext, rec = got[c]
                if act:
                    active = True
                ext_mc += ext
                if len(rec):
                    parts.append(rec)
        if ext_mc:
            ctr = self.chip.rtr.counters
            ctr[EXT_MC] = (int(ctr[EXT_MC]) + ext_mc) & 0xFFFFFFFF
        self.board_active = active
        self._finish_tick(parts, t_fin)

    def _finish_tick(self, parts, t_fin):
        t = self.tick
        starts = None
        if parts:
            rec = parts[0] if len(parts) == 1 and parts[0].flags.writeable else np.concatenate(parts)
            ok, op, of, starts = mc_group_deliveries(rec, NUM_CPUS)
            starts = starts.tolist()
        # the cores still running the kernel they began this tick with
        cores = [c for c, k in zip(self.cores, self.kernels) if c.kernel is k]
        self.cores = self.kernels = ()
        for c in cores:
            local = t - c.time_base                 # each core counts its own time from 0
            k = c.kernel
            try:
                if starts is not None:
                    a, b = starts[c.p], starts[c.p + 1]
                    if b > a:
                        k.receive(local, ok[a:b], op[a:b], of[a:b])
                k.end_tick(local)
            except Exception as e:
                c.kernel_failed(f"tick {t}: {e!r}", k)
        period = self._period
        if period:
            deadline = self.t0 + (t + 1 - self.tick0) * period
            if time.monotonic() > deadline:
                self.overruns += 1
                for c in cores:
                    c.overruns += 1
        for c in cores:
            if c.kernel is None:
                continue                            # failed in this tick's end
            c.ticks_run += 1
            if c.end_tick is not None and t + 1 >= c.end_tick:
                c.run_finished(t - c.time_base)
        self.ticks_run += 1
        self.tick = t + 1
        self.in_tick = False
        for d in (self.msgs, self.hellos):
            if d and min(d) < self.tick:
                for k in [k for k in d if k < self.tick]:
                    del d[k]
        self.busy["finish"] += _clock() - t_fin
        if not self.board_active:
            self._leave_session()
            self._report()
            return
        cores = self.running_cores()
        if cores:
            self._schedule(cores)
        elif self.tick in self.msgs or self.tick in self.hellos:
            self.begin_tick()                       # a neighbour has already started it
