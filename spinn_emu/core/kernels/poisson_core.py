"""SpikeSourcePoisson core ("poisson"): sPyNNaker 7.4.1 ``spike_source_poisson.c``.

Regions (:class:`~spinn_emu.protocol.regions.PoissonRegion`, ``docs/regions.md``):
SYSTEM, POISSON_PARAMS (the 14 ``global_parameters`` words + one key per source), the
rate schedule (EXPANDER as the 7.4.1 host writes it when its ``rate_changed`` word is set,
else RATES as the on-chip expander would leave it), SPIKE_HISTORY (FEC recording header,
one channel), PROVENANCE, and optionally SDRAM_EDGE_PARAMS (which must be empty: direct
SDRAM input to a neuron core is not emulated).

Per tick T:

1. the rate changes received since the last tick are applied in arrival order
   (``poisson_live_rate``: id = key & set_rate_mask, payload = rate as s16.15);
2. ``poisson_tick`` draws every source's count (bit-exact, :mod:`.poisson`);
3. each source that spiked sends **one** MC packet, key ``key[i] | (T & colour_mask)``,
   payload = its count (``send_spike_mc_payload``);
4. a record ``{T, n_buffers, n_buffers x bitfield}`` is staged if anything spiked and
   appended to SDRAM in :meth:`end_tick` (buffer b has bit i set when source i spiked
   more than b times).

Rate-change packets beyond spinn_common's circular-buffer capacity
(``next_pow2(2 n + 1) - 1`` words, two per change) are dropped and counted.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from spinn_emu.core.app_core import KernelError
from spinn_emu.protocol import regions as L
from spinn_emu.router.mc import FLAG_SHIFT

from . import poisson as _p
from .deliveries import as_rows
from .neuron_core import RecordingChannels, RegionReader, circular_buffer_capacity
from .recording import CH_MISSING, CH_SIZE, CH_SPACE, RecordingKernel, put_word

R = L.PoissonRegion
_REGION_NAMES = {int(r): r.name.lower().replace("_", " ") for r in R}


# per-core scalars (int64 array ``sc``)
SC_HAS_KEY = 0
SC_COLOUR_MASK = 1
SC_N_WORDS = 2          # bit-field words per buffer
SC_SET_RATE_MASK = 3
SC_FIRST_SOURCE = 4
SC_N = 5
SC_QUEUE_CAPACITY = 6   # rate changes the input buffer holds
N_SC = 7
# counters (int64 array ``pk``)
PK_SPIKES = 0           # spikes generated
PK_PACKETS = 1          # packets sent
PK_APPLIED = 2          # rate changes applied
PK_DROPPED = 3          # rate changes dropped (input buffer full)
PK_QUEUED = 4           # rate changes waiting in ``queue`` for the next tick
N_PK = 5


@njit(cache=True)
def _record_counts(t, counts, n_words, buf, cb, meta):
    """Append ``{t, n_buffers, n_buffers x bitfield}`` to channel 0 if anything spiked
    (buffer b has bit i set when source i spiked more than b times); as
    ``channel_append`` when the channel is full."""
    nb = np.int64(0)
    for i in range(counts.shape[0]):
        if np.int64(counts[i]) > nb:
            nb = np.int64(counts[i])
    if nb == 0 or meta[0, CH_SPACE] == 0:
        return
    n = 2 + nb * n_words
    size = meta[0, CH_SIZE]
    if size + 4 * n > meta[0, CH_SPACE]:
        if meta[0, CH_MISSING] == 0:
            meta[0, CH_MISSING] = 1
            put_word(buf, cb[0] + 8, (size & 0x7FFFFFFF) | (np.int64(1) << 31))
        return
    o = cb[1] + size
    put_word(buf, o, np.int64(t) & 0xFFFFFFFF)
    put_word(buf, o + 4, nb)
    o += 8
    n_src = counts.shape[0]
    for b in range(nb):
        for w in range(n_words):
            word = np.int64(0)
            for i in range(32 * w, min(32 * w + 32, n_src)):
                if np.int64(counts[i]) > b:
                    word |= np.int64(1) << (i & 31)
            put_word(buf, o, word)
            o += 4
    size += 4 * n
    meta[0, CH_SIZE] = size
    put_word(buf, cb[0] + 8, (size & 0x7FFFFFFF) | (meta[0, CH_MISSING] << 31))


@njit(cache=True)
def poisson_core_tick(t, sc, src, glob, seed, sched_first, sched_rate, sched_start,
                      sched_end, sched_next, counts, keys, queue, pk, tk, buf, cb, meta,
                      out_keys, out_payloads, out_flags, pos):
    """Timer callback of one Poisson core at its tick ``t``: the queued rate changes in
    arrival order, the draws, one packet (payload = count) per source that spiked from
    ``out_*[pos]`` on, the spike record. Returns the new ``pos``. Allocation-free."""
    for j in range(pk[PK_QUEUED]):
        _p.poisson_live_rate(queue[j, 0], queue[j, 1], src, glob, seed)
    pk[PK_APPLIED] += pk[PK_QUEUED]
    pk[PK_QUEUED] = 0
    total = _p.poisson_tick(t, src, glob, seed, sched_first, sched_rate, sched_start,
                            sched_end, sched_next, counts)
    if total:
        pk[PK_SPIKES] += total
        if sc[SC_HAS_KEY]:
            c = np.uint32(t & sc[SC_COLOUR_MASK])
            for i in range(counts.shape[0]):
                if counts[i] != 0:
                    out_keys[pos] = keys[i] | c
                    out_payloads[pos] = counts[i]
                    out_flags[pos] = 1
                    pos += 1
                    pk[PK_PACKETS] += 1
        _record_counts(t, counts, sc[SC_N_WORDS], buf, cb, meta)
    tk[0] += 1
    tk[1] = t
    return pos


@njit(cache=True)
def poisson_core_receive(rows, order, core, sc, queue, pk):
    """``multicast_packet_callback`` (MC-with-payload only) of the deliveries
    ``rows[order[i]]`` to core ``core`` (:mod:`.deliveries`): queue rate changes for the
    next tick, or count them dropped when the input buffer is full."""
    for i in range(order.shape[0]):
        d = order[i]
        word = rows[d, 3]
        if not (word >> core) & 1 or not (word >> FLAG_SHIFT) & 1:
            continue
        sid = (rows[d, 1] & np.int64(np.uint32(sc[SC_SET_RATE_MASK]))) - sc[SC_FIRST_SOURCE]
        if sid < 0 or sid >= sc[SC_N]:
            continue
        q = pk[PK_QUEUED]
        if q < sc[SC_QUEUE_CAPACITY]:
            queue[q, 0] = sid
            queue[q, 1] = rows[d, 2]
            pk[PK_QUEUED] = q + 1
        else:
            pk[PK_DROPPED] += 1


class PoissonSourceCore(RecordingKernel):
    """SpikeSourcePoisson core, kernel name ``poisson``."""

    name = "poisson"
    provenance_region = R.PROVENANCE
    provenance_fields = L.POISSON_PROVENANCE_FIELDS

    def __init__(self, core):
        super().__init__(core)
        self.pk = np.zeros(N_PK, np.int64)

    spikes_generated = property(lambda self: int(self.pk[PK_SPIKES]))
    packets_sent = property(lambda self: int(self.pk[PK_PACKETS]))
    rate_changes_applied = property(lambda self: int(self.pk[PK_APPLIED]))
    rate_changes_dropped = property(lambda self: int(self.pk[PK_DROPPED]))

    def initialise(self):
        core = self.core
        self.load_system_region(R.SYSTEM)
        rd = RegionReader(self, _REGION_NAMES)
        self.mem = rd.mem
        g = rd.parse(R.POISSON_PARAMS, L.parse_poisson_params)
        n = g.n_spike_sources
        sources = None
        if rd.present(R.EXPANDER):
            changed, srcs = rd.parse(R.EXPANDER, L.parse_poisson_expander, n)
            if changed:
                sources = srcs
        if sources is None:
            if not rd.present(R.RATES):
                raise KernelError(f"{rd.label(R.RATES)} is empty and {rd.label(R.EXPANDER)} "
                                  "has no changed rates: no rate schedule for the sources")
            sources = rd.parse(R.RATES, L.parse_poisson_rates, n)
        if rd.present(R.SDRAM_EDGE_PARAMS):
            addr, size, _ = rd.parse(R.SDRAM_EDGE_PARAMS, L.parse_poisson_sdram_edge)
            if addr != 0:
                raise KernelError(f"{rd.label(R.SDRAM_EDGE_PARAMS)}: SDRAM edge to 0x{addr:08x} "
                                  f"({size} bytes): direct Poisson input is not emulated")
        try:
            self.model = _p.poisson_initialise(g.words(), sources)
        except ValueError as e:
            raise KernelError(f"{rd.label(R.POISSON_PARAMS)}: {e}") from None
        self.n = n
        self.has_key = g.has_key
        self.keys = g.keys.astype(np.uint32)
        self.colour_mask = (1 << g.n_colour_bits) - 1
        self.set_rate_mask = g.set_rate_neuron_id_mask
        self.first_source_id = g.first_source_id
        self.counts = self.model.new_counts()
        self.send_keys = np.zeros(n, dtype=np.uint32)
        self.send_payloads = np.zeros(n, dtype=np.uint32)
        self.send_flags = np.zeros(n, dtype=np.uint8)
        self.n_words = L.bit_field_words(n)
        cap = circular_buffer_capacity(2 * n + 1) // 2
        self.queue = np.zeros((max(1, cap), 2), np.int64)
        sc = np.zeros(N_SC, np.int64)
        sc[SC_HAS_KEY] = int(bool(self.has_key))
        sc[SC_COLOUR_MASK] = self.colour_mask
        sc[SC_N_WORDS] = self.n_words
        sc[SC_SET_RATE_MASK] = self.set_rate_mask
        sc[SC_FIRST_SOURCE] = self.first_source_id
        sc[SC_N] = n
        sc[SC_QUEUE_CAPACITY] = cap
        self.sc = sc
        self.recording = RecordingChannels(core, rd, R.SPIKE_HISTORY, 1)
        rd.pointer(R.PROVENANCE)
        self.check_output_region(R.PROVENANCE, rd.label(R.PROVENANCE))
        self._warm_up()
        self._initialised = True
        src = self.model.src
        fast = src[_p.R_IS_FAST] != 0
        faster = fast & (src[_p.R_SQRT_LAMBDA].view(np.int32) > 0)
        core.log(f"poisson: {n} sources ({int((~fast).sum())} slow, "
                 f"{int((fast & ~faster).sum())} fast, {int(faster.sum())} faster), "
                 f"key {'0x%08x' % int(self.keys[0]) if self.has_key and n else 'none'}, "
                 f"seed {list(g.seed)}, recording "
                 f"{'on' if self.recording.enabled(0) else 'off'}\n")

    #: the arrays a worker's batch moves into its arenas, in :func:`poisson_core_tick`'s order
    batch_fields = ("sc", "model.src", "model.glob", "model.seed", "model.sched_first",
                    "model.sched_rate", "model.sched_start", "model.sched_end",
                    "model.sched_next", "counts", "keys", "queue", "pk", "tk",
                    "recording.backing", "recording.cb", "recording.meta")

    def tick_args(self):
        """The arrays :func:`poisson_core_tick` takes after ``t``."""
        m, rc = self.model, self.recording
        return (self.sc, m.src, m.glob, m.seed, m.sched_first, m.sched_rate, m.sched_start,
                m.sched_end, m.sched_next, self.counts, self.keys, self.queue, self.pk,
                self.tk, rc.backing, rc.cb, rc.meta)

    def rebound(self):
        """A batch moved the arrays in ``batch_fields``: re-point the pinned SDRAM."""
        self.recording.repin()

    def _warm_up(self):
        """Load the per-tick numba functions now (from numba's cache), not in the first
        tick: a real-time run must not start tens of ms late. They run on copies."""
        args = list(self.tick_args())
        args[-3] = np.zeros(1, np.uint8)     # not the recording's (large) backing: with
        args = [a.copy() for a in args]      # no channel space nothing is written
        args[-1][:] = 0
        poisson_core_tick(0, *args, self.send_keys.copy(), self.send_payloads.copy(),
                          self.send_flags.copy(), 0)
        poisson_core_receive(*as_rows([]), args[0], args[11], args[12])
        from spinn_emu.core.batch import warm_up
        warm_up()

    # --- per tick ----------------------------------------------------------------
    def tick(self, t, out):
        m = poisson_core_tick(t, *self.tick_args(), self.send_keys, self.send_payloads,
                              self.send_flags, 0)
        if m:
            out.send(self.send_keys[:m].copy(), self.send_payloads[:m].copy())

    def receive(self, t, keys, payloads, has_payload):
        if len(keys):
            poisson_core_receive(*as_rows(keys, payloads, has_payload), self.sc, self.queue,
                                 self.pk)

    def _commit(self):
        pass                        # poisson_core_tick records as it goes

    def _stop_counts(self):
        return f"{self.spikes_generated} spikes in {self.packets_sent} packets"

    def provenance(self) -> dict:
        return dict(
            **self.timer_provenance(),
            times_tdma_fell_behind=0, ticks_run=self.ticks_run,
            spikes_generated=self.spikes_generated, packets_sent=self.packets_sent,
            rate_changes_applied=self.rate_changes_applied,
            rate_changes_dropped=self.rate_changes_dropped)
