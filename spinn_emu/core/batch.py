"""A worker's compiled cores: one tick's work for all of them in two numba calls.

The neuron cores (``lif``, ``lif_cond``, ``izk``), Poisson sources, spike arrays, live
injectors and live packet gatherers (of sPyNNaker's default packets) a worker runs
are a *batch*. Their state lives in a few flat arrays, one *arena* per
dtype: when the batch is made, every array a kernel names in ``batch_fields`` is copied into
its arena and the kernel's attribute rebound to that slice (reshaped, still
C-contiguous), so the kernel object, SC&MP and provenance go on seeing the same
state, and the pinned SDRAM of its recording channels moves with it
(``kernel.rebound()``). ``dirs[j, f] = (offset, rows, cols)`` finds field ``f``
of batch core ``j`` in its arena. A numba call takes a dozen arrays, whatever
the number of cores (a numba list of arrays costs ~3 us per call to unbox).

* :func:`batch_tick` -- every core's timer callback in the engine's order (chip
  by chip, core by core): the same :func:`~.kernels.neuron_core.neuron_core_tick`
  / :func:`~.kernels.poisson_core.poisson_core_tick` a single core runs, its
  packets appended to one buffer (core ``j``'s are ``start[j]:start[j + 1]``);
* :func:`batch_receive` -- every local chip's deliveries of the tick (the rows
  :func:`spinn_emu.router.mc.mc_route_chips` made, here and on the other
  workers) in routing order (:func:`chip_orders`), processed by the batch's
  cores (spike processing / rate changes, a gatherer's buffer), each reading the
  rows with its core bit set where they are (:mod:`.kernels.deliveries`); the
  engine picks out the packets of the cores outside the batch, which it serves
  in Python, from the same order;
* :func:`batch_run` -- whole ticks (the three steps) of a worker alone on the
  board whose cores are all in the batch, several per call.

Recording goes straight into the cores' pinned SDRAM channels, so nothing of a
batch core is left for Python at the end of a tick but sending what its gatherers
hold (:meth:`CoreBatch.flush`, after each call: those are UDP datagrams). Injected
events are queued by the injector's ``on_sdp`` between calls. Kernels with other
Python per-tick work (an FEC injector's send buffer, a gatherer's other packet
formats or key translation) stay outside, with the ``tick``/``receive``/``end_tick``
interface of :mod:`spinn_emu.core.tick_kernel`.
"""
import logging
import os

import numpy as np
from numba import njit, prange

from spinn_emu.router.mc import mc_chip_order, mc_route_chips

from .kernels import gatherer as lg
from .kernels import injector as li
from .kernels import neuron_core as nc
from .kernels import poisson_core as pc
from .kernels import spike_array as sa

NEURON = 1
POISSON = 2
ARRAY = 3
INJECTOR = 4
GATHERER = 5
# columns of ``cfg`` (one row per batch core, in engine order)
B_KIND = 0          # NEURON / POISSON / ARRAY / INJECTOR / GATHERER
B_TIME_BASE = 1     # board tick of the core's local tick 0
B_CHIP = 2          # slot of the core's chip among the worker's chips
B_P = 3             # the core's processor number
N_B = 4

#: the arenas, by dtype, in the order the compiled calls take them
ARENA_DTYPES = (np.int32, np.uint32, np.uint16, np.uint8, np.int64, np.uint64)
_ARENA = {np.dtype(d): i for i, d in enumerate(ARENA_DTYPES)}
log = logging.getLogger("spinn_emu.batch")
MAX_FIELDS = max(len(k.batch_fields) for k in (
    nc.NeuronCore, pc.PoissonSourceCore, sa.SpikeSourceArrayCore, li.SpikeInjector,
    lg.LivePacketGatherer))

# neuron fields (nc.NeuronCore.batch_fields order)
NF_SC, NF_PARAMS, NF_SYN, NF_STATE, NF_RING, NF_RB_SHIFTS, NF_KEYS, NF_REC = range(8)
NF_SPIKED, NF_VAR_META, NF_VAR_IDX, NF_VAR_BUF, NF_BF_META, NF_BF_IDX = range(8, 14)
NF_BF_BUF, NF_K, NF_TK, NF_REC_BUF, NF_REC_CB, NF_REC_META, NF_PT, NF_AL = range(14, 22)
NF_ROW_OFF, NF_ROW_WORDS, NF_CF, NF_IN_BUF = range(22, 26)
# Poisson fields (pc.PoissonSourceCore.batch_fields order)
PF_SC, PF_SRC, PF_GLOB, PF_SEED, PF_FIRST, PF_RATE, PF_START, PF_END = range(8)
PF_NEXT, PF_COUNTS, PF_KEYS, PF_QUEUE, PF_PK, PF_TK, PF_REC_BUF, PF_REC_CB = range(8, 16)
# spike-array fields (sa.SpikeSourceArrayCore.batch_fields order)
AF_SC, AF_TICKS, AF_SOURCES, AF_KEYS, AF_TK = range(5)
PF_REC_META = 16
# injector fields (li.SpikeInjector.batch_fields), gatherer fields (lg.LivePacketGatherer's)
IF_SC, IF_QUEUE = range(2)
GF_SC, GF_KEYS, GF_TICKS = range(3)


def batch_kind(kernel):
    """NEURON / POISSON / ARRAY / INJECTOR / GATHERER for a started kernel the batch can
    run, else 0."""
    if not getattr(kernel, "_initialised", False):
        return 0
    if isinstance(kernel, nc.NeuronCore):
        return NEURON
    if isinstance(kernel, pc.PoissonSourceCore):
        return POISSON
    if isinstance(kernel, sa.SpikeSourceArrayCore):
        return ARRAY
    if isinstance(kernel, li.SpikeInjector) and not kernel.fec:
        return INJECTOR
    if isinstance(kernel, lg.LivePacketGatherer) and kernel.compiled:
        return GATHERER
    return 0


def _out_capacity(kind, kernel):
    """The packets a batch core may send in one tick."""
    if kind == POISSON:
        return kernel.n
    if kind == INJECTOR:
        return li.MAX_PENDING
    if kind == GATHERER:
        return 0
    return kernel.send_buf.size


def _get(obj, path):
    for name in path.split("."):
        obj = getattr(obj, name)
    return obj


def _set(obj, path, value):
    *head, last = path.split(".")
    for name in head:
        obj = getattr(obj, name)
    setattr(obj, last, value)


def _copy_into(dst, src):
    """dst[:] = src, leaving the untouched (zero) 4 KiB pages of a large array
    unwritten, so that a recording buffer's unused space stays unresident."""
    if src.size < 1 << 16:
        dst[...] = src
        return
    flat_d, flat_s = dst.reshape(-1), src.reshape(-1)
    step = 4096 // src.itemsize
    for a in range(0, flat_s.size, step):
        chunk = flat_s[a:a + step]
        if chunk.any():
            flat_d[a:a + step] = chunk


class CoreBatch:
    """The batch of ``cores`` (AppCores whose kernels :func:`batch_kind` accepts, in the
    engine's order) on the worker's ``chips`` (chip indices, in order)."""

    def __init__(self, cores, chips, threads=None):
        self.cores = cores
        self.kernels = [c.kernel for c in cores]
        slot = {c: i for i, c in enumerate(chips)}
        self.cfg = np.zeros((len(cores), N_B), np.int64)
        self.dirs = np.zeros((len(cores), MAX_FIELDS, 3), np.int64)
        sizes = [0] * len(ARENA_DTYPES)
        fields = []
        n_out = 0
        self.capacity = []
        for j, (c, k) in enumerate(zip(cores, self.kernels)):
            row = self.cfg[j]
            row[B_KIND] = batch_kind(k)
            row[B_TIME_BASE] = c.time_base or 0     # None before its first run: see set_time_bases
            row[B_CHIP] = slot[c.chip.index]
            row[B_P] = c.p
            self.capacity.append(_out_capacity(row[B_KIND], k))
            n_out += self.capacity[-1]
            for f, path in enumerate(k.batch_fields):
                a = _get(k, path)
                if not a.flags.c_contiguous or a.ndim > 2:
                    raise ValueError(f"{k.name}.{path} is not a contiguous 1-d/2-d array")
                ai = _ARENA[a.dtype]
                self.dirs[j, f] = (sizes[ai], a.shape[0], a.shape[1] if a.ndim == 2 else 0)
                sizes[ai] += a.size
                fields.append((k, path, a, ai))
        self.arenas = [np.zeros(max(1, n), d) for n, d in zip(sizes, ARENA_DTYPES)]
        pos = [0] * len(ARENA_DTYPES)
        for k, path, a, ai in fields:
            view = self.arenas[ai][pos[ai]:pos[ai] + a.size].reshape(a.shape)
            pos[ai] += a.size
            _copy_into(view, a)
            _set(k, path, view)
        for k in self.kernels:
            k.rebound()
        self.out_keys = np.zeros(n_out + 1, np.uint32)
        self.out_payloads = np.zeros(n_out + 1, np.uint32)
        self.out_flags = np.zeros(n_out + 1, np.uint8)
        self.start = np.zeros(len(cores) + 1, np.int64)
        self.alive = np.ones(len(cores), np.uint8)
        # each core's own room in out_* (for threads) and what it sent
        self.base = np.zeros(len(cores) + 1, np.int64)
        self.count = np.zeros(len(cores) + 1, np.int64)
        self.base[1:] = np.cumsum(self.capacity)[:len(cores)] if cores else 0
        threads = _threads if threads is None else max(1, int(threads))
        self.threads = threads if len(cores) > 1 else 1
        costs = [core_cost(k) for k in self.kernels]
        self.part = thread_partition(costs, self.threads)
        self.part_one = thread_partition(costs, 1)
        # tick-at-a-time (paced) ticks share the threads only when the batch is heavy
        self.share_paced = self.threads > 1 and sum(costs) >= PACED_THREADS_COST
        self.gatherers = [(c, k) for c, k, kind in zip(cores, self.kernels, self.cfg[:, B_KIND])
                          if kind == GATHERER]

    def flush(self):
        """Send what the batch's gatherers hold (after each compiled call)."""
        for c, k in self.gatherers:
            if c.kernel is k and (k.gsc[lg.G_N] or k.gsc[lg.G_LOST]):
                try:
                    k.flush()
                except Exception as e:                  # never lose the board
                    c.kernel_failed(f"live output: {e!r}", k)

    def set_time_bases(self):
        """Take each core's time base (the board tick of its local tick 0, fixed when
        it first runs: a batch may be made before that)."""
        for j, c in enumerate(self.cores):
            self.cfg[j, B_TIME_BASE] = c.time_base or 0

    def tick(self, t):
        """Every core's timer callback at board tick ``t``; core ``j``'s packets are
        ``out_*[start[j]:start[j + 1]]``. This and :meth:`receive` (the engine's
        tick-at-a-time path: paced ticks, several workers) share the threads only if
        the batch is heavy (``share_paced``): measured in real time with live I/O on 2
        cores, sharing the LSM's ticks (even only the heavy ticks' spike processing)
        gave 2-3x the overruns, the threads' waits and wake-ups taking CPU the live
        I/O client needs (docs/performance.md)."""
        if self.share_paced:
            batch_tick_threads(t, self.cfg, self.dirs, self.part, self.base, self.count,
                               *self.arenas, self.out_keys, self.out_payloads,
                               self.out_flags, self.start)
        else:
            batch_tick(t, self.cfg, self.dirs, *self.arenas, self.out_keys,
                       self.out_payloads, self.out_flags, self.start)

    def run(self, t0, n_ticks, bounds, chips, nb, tab_off, tab_key, tab_mask, tab_route,
            max_hops, counters, paced=False):
        """:func:`batch_run`: ``n_ticks`` whole ticks of a worker alone on the board
        (``paced``: a paced tick, on the caller's thread unless ``share_paced``) ->
        the ticks run (fewer once a gatherer's buffer is half full)."""
        part = self.part if self.share_paced or not paced else self.part_one
        return batch_run(t0, n_ticks, self.cfg, self.dirs, self.alive, part, self.base,
                  self.count, bounds, chips, nb, tab_off, tab_key, tab_mask,
                  tab_route, max_hops, counters, self.out_keys, self.out_payloads,
                  self.out_flags, self.start, *self.arenas)

    def receive(self, t, rows, blocks, chips):
        """Deliver the tick's packets to the batch's cores on the worker's chips
        (``chips``, by slot): the blocks (source chip, destination chip, a, b) of
        ``rows`` from every source (see :func:`spinn_emu.router.mc.mc_route_chips`)."""
        if self.share_paced:
            batch_receive_threads(t, self.cfg, self.dirs, self.alive, self.part, rows, blocks,
                                  chips, *self.arenas)
        else:
            batch_receive(t, self.cfg, self.dirs, self.alive, rows, blocks, chips,
                          *self.arenas)


# --- views of a core's fields in the arenas ----------------------------------------

@njit(cache=True, inline="always")
def _v1(arena, d, f):
    o = d[f, 0]
    return arena[o:o + d[f, 1]]


@njit(cache=True, inline="always")
def _v2(arena, d, f):
    o = d[f, 0]
    return arena[o:o + d[f, 1] * d[f, 2]].reshape((d[f, 1], d[f, 2]))


@njit(cache=True)
def _neuron_tick(t, d, i32, u32, u16, u8, i64, out_keys, pos):
    return nc.neuron_core_tick(
        t, _v1(i64, d, NF_SC), _v2(i32, d, NF_PARAMS), _v2(u32, d, NF_SYN),
        _v2(i32, d, NF_STATE), _v1(u16, d, NF_RING), _v1(u32, d, NF_RB_SHIFTS),
        _v1(u32, d, NF_KEYS), _v2(i32, d, NF_REC), _v1(u8, d, NF_SPIKED),
        _v2(i64, d, NF_VAR_META), _v2(i64, d, NF_VAR_IDX), _v2(i32, d, NF_VAR_BUF),
        _v1(i64, d, NF_BF_META), _v1(i64, d, NF_BF_IDX), _v1(u32, d, NF_BF_BUF),
        _v1(i64, d, NF_K), _v1(i64, d, NF_TK), _v1(u8, d, NF_REC_BUF),
        _v1(i64, d, NF_REC_CB), _v2(i64, d, NF_REC_META), out_keys, pos)


@njit(cache=True)
def _poisson_tick(t, d, u32, u8, i64, u64, out_keys, out_payloads, out_flags, pos):
    return pc.poisson_core_tick(
        t, _v1(i64, d, PF_SC), _v2(u32, d, PF_SRC), _v1(i64, d, PF_GLOB),
        _v1(u32, d, PF_SEED), _v1(i64, d, PF_FIRST), _v1(u64, d, PF_RATE),
        _v1(u32, d, PF_START), _v1(u32, d, PF_END), _v1(u32, d, PF_NEXT),
        _v1(u32, d, PF_COUNTS), _v1(u32, d, PF_KEYS), _v2(i64, d, PF_QUEUE),
        _v1(i64, d, PF_PK), _v1(i64, d, PF_TK), _v1(u8, d, PF_REC_BUF),
        _v1(i64, d, PF_REC_CB), _v2(i64, d, PF_REC_META), out_keys, out_payloads,
        out_flags, pos)


@njit(cache=True)
def _core_tick(j, t, cfg, dirs, i32, u32, u16, u8, i64, u64, out_keys, out_payloads,
               out_flags, pos):
    """Batch core ``j``'s timer callback at board tick ``t``, its packets written from
    ``out_*[pos]`` on. Returns the new ``pos``."""
    tl = t - cfg[j, B_TIME_BASE]
    d = dirs[j]
    a = pos
    if cfg[j, B_KIND] == NEURON:
        pos = _neuron_tick(tl, d, i32, u32, u16, u8, i64, out_keys, pos)
    elif cfg[j, B_KIND] == POISSON:
        return _poisson_tick(tl, d, u32, u8, i64, u64, out_keys, out_payloads, out_flags,
                             pos)
    elif cfg[j, B_KIND] == INJECTOR:
        return li.injector_tick(tl, _v2(i64, d, IF_QUEUE), _v1(i64, d, IF_SC), out_keys,
                                out_payloads, out_flags, pos)
    elif cfg[j, B_KIND] == GATHERER:
        return pos
    else:
        pos = sa.spike_array_tick(tl, _v1(i64, d, AF_SC), _v1(u32, d, AF_TICKS),
                                  _v1(u32, d, AF_SOURCES), _v1(u32, d, AF_KEYS),
                                  _v1(i64, d, AF_TK), out_keys, pos)
    for q in range(a, pos):
        out_payloads[q] = 0
        out_flags[q] = 0
    return pos


@njit(cache=True)
def batch_tick(t, cfg, dirs, i32, u32, u16, u8, i64, u64, out_keys, out_payloads,
               out_flags, start):
    """Every batch core's timer callback at board tick ``t`` (see the module doc)."""
    pos = 0
    for j in range(cfg.shape[0]):
        start[j] = pos
        pos = _core_tick(j, t, cfg, dirs, i32, u32, u16, u8, i64, u64, out_keys,
                         out_payloads, out_flags, pos)
    start[cfg.shape[0]] = pos


@njit(cache=True, parallel=True)
def batch_tick_threads(t, cfg, dirs, part, base, count, i32, u32, u16, u8, i64, u64,
                       out_keys, out_payloads, out_flags, start):
    """:func:`batch_tick` on the worker's threads: thread ``h`` runs the cores
    ``part[part[h]:part[h + 1]]`` (see :func:`thread_partition`), core ``j`` writing its
    packets from ``base[j]`` on (its own room in ``out_*``); then they are closed up in
    core order, so the result is :func:`batch_tick`'s to the bit."""
    n_threads = part[0] - 1
    for h in prange(n_threads):
        for q in range(part[h], part[h + 1]):
            j = part[q]
            count[j] = _core_tick(j, t, cfg, dirs, i32, u32, u16, u8, i64, u64, out_keys,
                                  out_payloads, out_flags, base[j]) - base[j]
    _close_up(base, count, out_keys, out_payloads, out_flags, start)


@njit(cache=True)
def _close_up(base, count, out_keys, out_payloads, out_flags, start):
    """The packets core ``j`` wrote from ``base[j]`` on (``count[j]`` of them) moved
    together in core order, as :func:`batch_tick` writes them; ``start`` as there."""
    pos = 0
    n = start.shape[0] - 1
    for j in range(n):
        start[j] = pos
        b = base[j]
        if b != pos:                            # pos <= b: moving down, in order
            for q in range(count[j]):
                out_keys[pos + q] = out_keys[b + q]
                out_payloads[pos + q] = out_payloads[b + q]
                out_flags[pos + q] = out_flags[b + q]
        pos += count[j]
    start[n] = pos


@njit(cache=True)
def chip_orders(rows, blocks, chips):
    """Each local chip's deliveries (the rows and blocks of :func:`spinn_emu.router.mc.
    mc_route_chips`, from every source) in routing order (:func:`mc_chip_order`) ->
    (order, cstart): chip slot ``s``'s rows are ``order[cstart[s]:cstart[s + 1]]``,
    which its cores take where they are (:mod:`.kernels.deliveries`)."""
    n_slots = chips.shape[0]
    order = np.empty(rows.shape[0] + 1, np.int64)
    cstart = np.zeros(n_slots + 1, np.int64)
    sel = np.empty(blocks.shape[0] + 1, np.int64)
    order_keys = np.empty(rows.shape[0] + 1, np.int64)
    for s in range(n_slots):
        n = mc_chip_order(rows, blocks, chips[s], sel, order_keys, order[cstart[s]:])
        cstart[s + 1] = cstart[s] + n
    return order, cstart


@njit(cache=True)
def _core_receive(j, t, cfg, dirs, alive, rows, order, cstart, i32, u32, u16, u8, i64, u64):
    """Batch core ``j``'s deliveries of the tick, read from its chip's rows in routing
    order (:func:`chip_orders`), if it still runs the kernel it began the tick with
    (``alive``)."""
    if not alive[j]:
        return
    s = cfg[j, B_CHIP]
    a = cstart[s]
    b = cstart[s + 1]
    if b <= a:
        return
    p = cfg[j, B_P]
    tl = t - cfg[j, B_TIME_BASE]
    d = dirs[j]
    if cfg[j, B_KIND] == NEURON:
        nc._receive(tl, rows, order[a:b], p, _v2(i64, d, NF_PT), _v2(i64, d, NF_AL),
                    _v1(i64, d, NF_ROW_OFF), _v1(u32, d, NF_ROW_WORDS), _v1(u16, d, NF_RING),
                    _v1(i64, d, NF_CF), _v1(i64, d, NF_K), _v2(i64, d, NF_IN_BUF))
    elif cfg[j, B_KIND] == POISSON:
        pc.poisson_core_receive(rows, order[a:b], p, _v1(i64, d, PF_SC),
                                _v2(i64, d, PF_QUEUE), _v1(i64, d, PF_PK))
    elif cfg[j, B_KIND] == GATHERER:
        lg.gatherer_receive(tl, rows, order[a:b], p, _v1(i64, d, GF_SC),
                            _v1(u32, d, GF_KEYS), _v1(u32, d, GF_TICKS))


@njit(cache=True)
def _gatherers_full(cfg, dirs, u32, i64, n):
    """Would ``n`` more deliveries fill a gatherer's buffer past half?"""
    for j in range(cfg.shape[0]):
        if cfg[j, B_KIND] == GATHERER:
            d = dirs[j]
            if _v1(i64, d, GF_SC)[lg.G_N] + n > d[GF_KEYS, 1] // 2:
                return True
    return False


@njit(cache=True)
def batch_receive(t, cfg, dirs, alive, rows, blocks, chips, i32, u32, u16, u8, i64, u64):
    """Each local chip's deliveries in routing order (:func:`chip_orders`), processed
    on the batch's cores that still run the kernel they began the tick with
    (``alive``)."""
    order, cstart = chip_orders(rows, blocks, chips)
    for j in range(cfg.shape[0]):
        _core_receive(j, t, cfg, dirs, alive, rows, order, cstart, i32, u32, u16, u8, i64,
                      u64)


@njit(cache=True, parallel=True)
def batch_receive_threads(t, cfg, dirs, alive, part, rows, blocks, chips, i32, u32, u16, u8,
                          i64, u64):
    """:func:`batch_receive` with the cores' spike processing on the worker's threads
    (``part``: :func:`thread_partition`). Each core takes its own deliveries in the
    same order into its own state, so the result is the same to the bit."""
    order, cstart = chip_orders(rows, blocks, chips)
    n_threads = part[0] - 1
    for h in prange(n_threads):
        for q in range(part[h], part[h + 1]):
            _core_receive(part[q], t, cfg, dirs, alive, rows, order, cstart, i32, u32, u16,
                          u8, i64, u64)


@njit(cache=True, parallel=True)
def _receive_and_tick_threads(t, cfg, dirs, alive, part, base, count, rows, order, cstart,
                              i32, u32, u16, u8, i64, u64, out_keys, out_payloads,
                              out_flags):
    """Each core's deliveries of tick ``t``, then its timer callback of tick ``t + 1``,
    on the threads in one go (a core's two steps stay in order, and no core's tick
    needs another's deliveries: the next route needs them all, and comes after)."""
    n_threads = part[0] - 1
    for h in prange(n_threads):
        for q in range(part[h], part[h + 1]):
            j = part[q]
            _core_receive(j, t, cfg, dirs, alive, rows, order, cstart, i32, u32, u16, u8,
                          i64, u64)
            count[j] = _core_tick(j, t + 1, cfg, dirs, i32, u32, u16, u8, i64, u64,
                                  out_keys, out_payloads, out_flags, base[j]) - base[j]


@njit(cache=True)
def batch_run(t0, n_ticks, cfg, dirs, alive, part, base, count, bounds, chips, nb,
              tab_off, tab_key, tab_mask, tab_route, max_hops, counters, out_keys,
              out_payloads, out_flags, start, i32, u32, u16, u8, i64, u64):
    """Board ticks ``t0 .. t0 + n_ticks - 1`` of a worker alone on the board whose cores
    are all in the batch: per tick :func:`batch_tick`, the board route of the chips'
    packets (``bounds[s]:bounds[s + 1]`` are chip slot ``s``'s cores) with its
    diagnostic counts added to ``counters`` (chip slot x 16, wrapping as the 32-bit
    registers do), and :func:`batch_receive` -- what one tick of the engine does, with
    no Python between the ticks. With more than one thread in ``part``
    (:func:`thread_partition`) the cores' work is shared among them, one parallel step
    per tick after the chips' routing order (:func:`chip_orders`): each core's receive
    of tick t followed by its timer callback of tick t + 1. Returns the ticks run: fewer
    than ``n_ticks`` when a tick's deliveries could fill a gatherer's buffer past half
    (that tick is the last; the caller sends what the buffer holds)."""
    n_slots = chips.shape[0]
    seg = np.empty(n_slots + 1, np.int64)
    threads = part[0] > 2
    if threads and n_ticks > 0:
        batch_tick_threads(t0, cfg, dirs, part, base, count, i32, u32, u16, u8, i64, u64,
                           out_keys, out_payloads, out_flags, start)
    for k in range(n_ticks):
        t = t0 + k
        if not threads:     # (with threads, tick t ran with the deliveries of tick t - 1)
            batch_tick(t, cfg, dirs, i32, u32, u16, u8, i64, u64, out_keys, out_payloads,
                       out_flags, start)
        for s in range(n_slots + 1):
            seg[s] = start[bounds[s]]
        n = seg[n_slots]
        rows, blocks, counts = mc_route_chips(out_keys[:n], out_payloads[:n], out_flags[:n],
                                              seg, chips, nb, tab_off, tab_key, tab_mask,
                                              tab_route, max_hops)
        for s in range(n_slots):
            c = chips[s]
            for i in range(16):
                if counts[c, i]:
                    counters[s, i] = np.uint32((np.int64(counters[s, i]) + counts[c, i])
                                               & 0xFFFFFFFF)
        last = k == n_ticks - 1 or _gatherers_full(cfg, dirs, u32, i64, n)
        if not threads:
            batch_receive(t, cfg, dirs, alive, rows, blocks, chips, i32, u32, u16, u8, i64,
                          u64)
            if last:
                return k + 1
        elif last:
            batch_receive_threads(t, cfg, dirs, alive, part, rows, blocks, chips, i32, u32,
                                  u16, u8, i64, u64)
            return k + 1
        else:
            order, cstart = chip_orders(rows, blocks, chips)
            _receive_and_tick_threads(t, cfg, dirs, alive, part, base, count, rows, order,
                                      cstart, i32, u32, u16, u8, i64, u64, out_keys,
                                      out_payloads, out_flags)
            _close_up(base, count, out_keys, out_payloads, out_flags, start)
    return n_ticks


def core_cost(kernel):
    """A batch core's work per tick, roughly, in arbitrary units (for sharing the cores
    among threads): its neurons or sources, and its synapses (spike processing grows
    with them)."""
    n = getattr(kernel, "n", 0) or 0
    words = getattr(kernel, "row_words", None)
    return 4 * n + (0 if words is None else int(words.size) // 8) + 1


def thread_partition(costs, n_threads):
    """Cores (by their ``costs``, in engine order) shared among ``n_threads`` threads,
    each core to the least loaded thread, the costliest first -> int64 array
    ``part``: thread ``h``'s cores are ``part[part[h]:part[h + 1]]`` (in engine order),
    ``part[0] - 1`` is the number of threads. The sharing only decides which thread
    does a core's work, never what the work gives."""
    n_threads = max(1, int(n_threads))
    load = [0] * n_threads
    mine = [[] for _ in range(n_threads)]
    for j in sorted(range(len(costs)), key=lambda j: (-costs[j], j)):
        h = min(range(n_threads), key=lambda h: (load[h], h))
        load[h] += costs[j]
        mine[h].append(j)
    part = [0] * (n_threads + 1)
    body = []
    for h in range(n_threads):
        part[h] = n_threads + 1 + len(body)
        body += sorted(mine[h])
    part[n_threads] = n_threads + 1 + len(body)
    return np.array(part + body, np.int64)


#: threads sharing a batch's cores in this process (set_threads); 1: the caller's alone
_threads = 1
#: a batch whose cores cost this much (core_cost) shares its threads in paced ticks
#: too: ~0.5 ms of work a tick on one thread (Sharp 2012 at n = 7,500 and up: with
#: less, the threads' wake-ups cost more than they save; docs/performance.md §8)
PACED_THREADS_COST = 350_000
#: libgomp's spin before a waiting thread sleeps (iterations of its pause loop: ~55 us
#: of CPU here, against 4.7 ms with libgomp's default; ``python -m spinn_emu.replay
#: --calibrate``): long enough to bridge the gap between a tick's two parallel calls,
#: short enough that an idle worker never keeps a core from the host program
GOMP_SPINCOUNT = "3000"


def set_threads(n):
    """Use ``n`` threads for the batches of this process (a worker, once, before its
    first batch). numba's OpenMP layer: its threads spin only briefly, then sleep (the
    workqueue layer costs ~20 us per parallel call here). Returns the number in use:
    1 if the layer cannot be loaded."""
    global _threads
    n = max(1, int(n))
    if n > 1:
        os.environ.setdefault("GOMP_SPINCOUNT", GOMP_SPINCOUNT)
        import numba
        try:
            numba.config.THREADING_LAYER = "omp"
            n = min(n, numba.config.NUMBA_NUM_THREADS)
            numba.set_num_threads(n)
        except (ValueError, ImportError, RuntimeError) as e:
            log.warning("one thread per worker: numba's OpenMP layer is unavailable (%s)", e)
            n = 1
    _threads = n
    return n


_warm = False


def warm_up():
    """Load the batch's compiled calls (from numba's cache) once per process, while a
    kernel starts (under its heartbeat grace), not in a run's first tick."""
    global _warm
    if _warm:
        return
    _warm = True
    z = np.zeros(1, np.uint32)
    for n in sorted({1, _threads}):
        b = CoreBatch([], [])
        b.threads, b.part = n, thread_partition([], n)
        for b.share_paced in sorted({False, n > 1}):
            b.tick(0)
            b.receive(0, np.zeros((0, 4), np.int64), np.zeros((0, 4), np.int64),
                      np.zeros(1, np.int64))
        chip_orders(np.zeros((0, 4), np.int64), np.zeros((0, 4), np.int64),
                    np.zeros(1, np.int64))                   # (the engine's Python cores)
        counters = np.zeros((2, 32), np.uint32)[:, 4:20]      # a strided view, as in a worker
        b.run(0, 0, np.zeros(2, np.int64), np.zeros(1, np.int64),
              np.full((1, 6), -1, np.int64), np.zeros(2, np.int64), z, z, z, 1, counters)
