"""The lockstep tick engine: every chip of the board runs tick T together.

Per tick T, on every chip (chip-and-kernels §3.4, §6):

Each core sees its own time, counted from 0 at its application's first tick
(``tick - core.time_base``), as a chip's cores do; the engine's tick is the
board's.

1. each running tick kernel's timer callback, in core order; the packets
   its core sends are routed by this chip's router;
2. exchange rounds over the links: in round r each chip sends every
   neighbour, on every link, one batch (possibly empty) with the packets
   routed out on that link, and waits for one batch from every live link.
   Arriving packets are routed again (default routing, relays, deliveries).
   Each batch header carries the sender's total sent this round; on the
   SpiNN-3 every chip is every other chip's neighbour, so after each round
   every chip knows the board total and all stop after the first round in
   which nobody sent anything. A packet is thus delivered in the tick it was
   sent, however many hops it takes;
3. each core that packets reached processes them (``receive``), then every
   running core ends the tick (``end_tick``).

Pacing: a chip with running cores starts tick T at ``t0 + n * period`` (real
time, ``period`` = the system region's timer period = dt x time_scale_factor,
the slowest of the chip's cores; a tick finishing late
is an overrun, counted in the cores' provenance) or at once (fast). A chip
without running cores is driven by its neighbours' batches. Both pacings run
the same ticks in the same order, so spikes are bit-identical.

The session ends after the first tick in which no chip has a core that will
run the next tick (round-0 headers carry that flag); a SYNC signal starts the
next one, the tick count carrying on.
"""
import logging
import struct
import time

import numpy as np
from construct import Int8ul, Int16ul, Int32ul, Padding, Struct

from spinn_emu.consts import NUM_CPUS, CpuState
from spinn_emu.core.tick_kernel import PacketSink
from spinn_emu.fabric import FrameKind
from spinn_emu.router.mc import LOCAL, compact_table, mc_route

log = logging.getLogger("spinn_emu.tick")

McBatchHeader = Struct(
    "tick" / Int32ul,
    "round" / Int16ul,
    "active" / Int8ul,          # round 0: the sender has cores running tick + 1
    Padding(1),
    "sent_total" / Int32ul,     # packets the sender put on all its links this round
    "n" / Int32ul,              # packets in this batch
)
MC_HDR = McBatchHeader.sizeof()
_MC_HDR = struct.Struct("<IHBxII")         # the same header, precompiled for the hot path
assert _MC_HDR.size == MC_HDR
STALL_TIMEOUT = 2.0             # a neighbour silent this long in a round is taken as dead


class BatchHeader:
    __slots__ = ("tick", "round", "active", "sent_total", "n")

    def __init__(self, tick, rnd, active, sent_total, n):
        self.tick, self.round, self.active, self.sent_total, self.n = tick, rnd, active, sent_total, n


_EMPTY_U32 = np.zeros(0, np.uint32)
_EMPTY_U8 = np.zeros(0, np.uint8)


def encode_batch(tick, rnd, active, sent_total, keys, payloads, flags):
    """An MC batch (header :data:`McBatchHeader`, then keys, payloads, flags)."""
    hdr = _MC_HDR.pack(tick & 0xFFFFFFFF, rnd, int(active), sent_total, len(keys))
    if len(keys) == 0:
        return hdr
    return hdr + keys.astype("<u4").tobytes() + payloads.astype("<u4").tobytes() + \
        flags.astype(np.uint8).tobytes()


def decode_batch(raw):
    tick, rnd, active, sent_total, n = _MC_HDR.unpack_from(raw)
    if len(raw) != MC_HDR + 9 * n:
        raise ValueError(f"MC batch of {len(raw)} bytes does not hold {n} packets")
    h = BatchHeader(tick, rnd, active, sent_total, n)
    if n == 0:
        return h, _EMPTY_U32, _EMPTY_U32, _EMPTY_U8
    o = MC_HDR
    keys = np.frombuffer(raw, "<u4", n, o)
    pls = np.frombuffer(raw, "<u4", n, o + 4 * n)
    flags = np.frombuffer(raw, np.uint8, n, o + 8 * n)
    return h, keys, pls, flags


class _Packets:
    """Packets accumulated for one destination (a link or a core)."""
    __slots__ = ("k", "p", "f")

    def __init__(self):
        self.k, self.p, self.f = [], [], []

    def add(self, k, p, f):
        if len(k):
            self.k.append(k)
            self.p.append(p)
            self.f.append(f)

    def arrays(self):
        if not self.k:
            z = np.zeros(0, np.uint32)
            return z, z, np.zeros(0, np.uint8)
        return np.concatenate(self.k), np.concatenate(self.p), np.concatenate(self.f)

    def __len__(self):
        return sum(len(k) for k in self.k)


class TickEngine:
    def __init__(self, chip):
        self.chip = chip
        self.tick = 0                 # the next tick to run
        self.in_session = False
        self.in_tick = False
        self.t0 = 0.0
        self.tick0 = 0
        self.dead_links = set()
        self.batches = {}             # (tick, round) -> {link: (header, keys, pls, flags)}
        self.round = 0
        self._table = None
        self._table_version = None
        self._timer = None
        self._stall = None
        self.overruns = 0
        self.ticks_run = 0
        self.busy = {"tick": 0.0, "route": 0.0, "finish": 0.0}   # s of CPU per phase
        self.session_start = None
        self._warm_up()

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
        mc_route(z, np.full(1, LOCAL, np.int64), z, z, z, np.zeros(16, np.uint32), z)

    @property
    def next_tick(self):
        """The first tick a core released now would run."""
        return self.tick + 1 if self.in_tick else self.tick

    # --- session control -------------------------------------------------------
    def running_cores(self):
        out = []
        for p in range(1, NUM_CPUS):
            c = self.chip.cores[p]
            k = c.kernel
            if k is not None and getattr(k, "lockstep", False) and c.state == CpuState.CPU_STATE_RUN:
                out.append(c)
        return out

    def kick(self, t0):
        """A SYNC signal: cores may have started running; join/continue the session."""
        if not self.in_session:
            self.in_session = True
            self.t0 = t0
            self.tick0 = self.tick
            log.debug("chip %s: session from tick %d", self.chip.me, self.tick)
        self._schedule()

    def _pacing(self, cores):
        if not cores:
            return None
        if any(c.kernel.fast for c in cores):
            return 0.0
        return max(c.kernel.timer_period_us for c in cores) / 1e6

    def _schedule(self):
        if not self.in_session or self.in_tick or self._timer is not None:
            return
        period = self._pacing(self.running_cores())
        if period is None:
            return                     # driven by the neighbours' batches
        delay = 0.0 if period == 0 else self.t0 + (self.tick - self.tick0) * period - time.monotonic()
        self._timer = self.chip.call_later(max(0.0, delay), self._timer_fired)

    def _timer_fired(self):
        self._timer = None
        if not self.in_tick and self.in_session:
            self.begin_tick()

    # --- one tick ----------------------------------------------------------------
    def _router_table(self):
        mc = self.chip.mc
        if mc.version != self._table_version:
            self._table_version = mc.version
            self._table = compact_table(mc.key, mc.mask, mc.route)
        return self._table

    def _dest(self, table, key):
        d = table.get(key)
        if d is None:
            d = table[key] = _Packets()
        return d

    def _route(self, keys, pls, flags, src_link):
        """Route a batch; deliveries to self.inbox, link output to self.out."""
        if len(keys) == 0:
            return
        tk, tm, tr = self._router_table()
        routes = np.zeros(len(keys), np.uint32)
        src = np.full(len(keys), src_link, np.int64)
        mc_route(keys, src, tk, tm, tr, self.chip.rtr.counters, routes)
        used = int(np.bitwise_or.reduce(routes))
        for l in range(6):
            if used >> l & 1:
                idx = np.nonzero((routes >> np.uint32(l)) & 1)[0]
                self._dest(self.out, l).add(keys[idx], pls[idx], flags[idx])
        for p in range(1, NUM_CPUS):
            if used >> (6 + p) & 1:
                idx = np.nonzero((routes >> np.uint32(6 + p)) & 1)[0]
                self._dest(self.inbox, p).add(keys[idx], pls[idx], flags[idx])

    def begin_tick(self):
        chip = self.chip
        if self.session_start is None:
            self.session_start = (time.monotonic(), self.ticks_run)
        t_begin = time.perf_counter()
        self.in_tick = True
        self.cores = self.running_cores()
        self.started = time.monotonic()
        self.inbox = {}
        self.out = {}
        sink = PacketSink()
        t = self.tick
        for c in self.cores:
            try:
                c.kernel.tick(t - c.time_base, sink)
            except Exception as e:                         # never lose the chip
                c.kernel_failed(f"tick {t}: {e!r}")
        keys, pls, flags = sink.arrays()
        t_routed = time.perf_counter()
        self.busy["tick"] += t_routed - t_begin
        self._route(keys, pls, flags, LOCAL)
        self.round = 0
        self._send_round()
        self.busy["route"] += time.perf_counter() - t_routed

    def _active_after(self):
        t = self.tick
        return any(c.end_tick is None or t + 1 < c.end_tick for c in self.cores)

    def _live_links(self):
        return [l for l in self.chip.links if l not in self.dead_links]

    def _send_round(self):
        chip = self.chip
        live = self._live_links()
        out = self.out
        sent_total = sum(len(out[l]) for l in live if l in out)
        active = self._active_after() if self.round == 0 else False
        self.my_active = active if self.round == 0 else self.my_active
        self.my_sent = sent_total
        empty = None
        for l in live:
            if l in out:
                k, p, f = out[l].arrays()
                payload = encode_batch(self.tick, self.round, active, sent_total, k, p, f)
            else:
                if empty is None:
                    empty = encode_batch(self.tick, self.round, active, sent_total,
                                         _EMPTY_U32, _EMPTY_U32, _EMPTY_U8)
                payload = empty
            if not chip.fabric.send_link(l, FrameKind.MC, payload):
                self.dead_links.add(l)
        self.out = {}
        self.round_started = time.monotonic()
        if self._stall is None:
            self._stall = self.chip.call_later(STALL_TIMEOUT / 4, self._watchdog)
        self._try_complete_round()

    def _watchdog(self):
        """Every STALL_TIMEOUT / 4 while ticking: a link silent for STALL_TIMEOUT
        in the current round is taken as down (its chip died)."""
        self._stall = None
        if not self.in_tick:
            return
        if time.monotonic() - self.round_started > STALL_TIMEOUT:
            got = self.batches.get((self.tick, self.round), {})
            for l in self._live_links():
                if l not in got:
                    log.info("chip %s: no batch on link %d for tick %d: link taken as down",
                             self.chip.me, l, self.tick)
                    self.dead_links.add(l)
            self._try_complete_round()
        if self.in_tick:
            self._stall = self.chip.call_later(STALL_TIMEOUT / 4, self._watchdog)

    def on_batch(self, link, raw):
        h, keys, pls, flags = decode_batch(raw)
        self.batches.setdefault((h.tick, h.round), {})[link] = (h, keys, pls, flags)
        if not self.in_tick:
            if h.tick == self.tick and h.round == 0:
                self.in_session = True      # driven by a neighbour
                if self._timer is not None:
                    self.chip.cancel(self._timer)
                    self._timer = None
                self.begin_tick()
            return
        if h.tick == self.tick and h.round == self.round:
            self._try_complete_round()

    def _try_complete_round(self):
        if not self.in_tick:
            return
        key = (self.tick, self.round)
        got = self.batches.get(key, {})
        live = self._live_links()
        if any(l not in got for l in live):
            return
        self.batches.pop(key, None)
        t_round = time.perf_counter()
        board_sent = self.my_sent
        seen = set()
        any_active = self.my_active
        for l in sorted(got):
            h, keys, pls, flags = got[l]
            nb = self.chip.fabric.neighbour.get(l)
            if nb not in seen:
                seen.add(nb)
                board_sent += h.sent_total
            if self.round == 0 and h.active:
                any_active = True
            self._route(np.ascontiguousarray(keys), np.ascontiguousarray(pls),
                        np.ascontiguousarray(flags), l)
        if self.round == 0:
            self.board_active = any_active
        self.busy["route"] += time.perf_counter() - t_round
        if board_sent == 0:
            self._finish_tick()
        else:
            self.round += 1
            self._send_round()

    def _finish_tick(self):
        t_fin = time.perf_counter()
        t = self.tick
        for c in self.cores:
            local = t - c.time_base                 # each core counts its own time from 0
            try:
                box = self.inbox.get(c.p)
                if box is not None:
                    k, p, f = box.arrays()
                    c.kernel.receive(local, k, p, f)
                c.kernel.end_tick(local)
            except Exception as e:
                c.kernel_failed(f"tick {t}: {e!r}")
        period = self._pacing(self.cores)
        if period:
            deadline = self.t0 + (t + 1 - self.tick0) * period
            if time.monotonic() > deadline:
                self.overruns += 1
                for c in self.cores:
                    c.overruns += 1
        for c in self.cores:
            c.ticks_run += 1
            if c.end_tick is not None and t + 1 >= c.end_tick:
                c.run_finished(t - c.time_base)
        self.ticks_run += 1
        self.tick = t + 1
        self.in_tick = False
        self.batches = {k: v for k, v in self.batches.items() if k[0] >= self.tick}
        self.busy["finish"] += time.perf_counter() - t_fin
        if not self.board_active:
            self.in_session = False
            self._report()
            return
        pending = self.batches.get((self.tick, 0))
        if self.running_cores():
            self._schedule()
        elif pending:
            self.begin_tick()                       # a neighbour has already started it
