"""SpikeSourcePoisson core ("poisson"): sPyNNaker 7.4.1 ``spike_source_poisson.c``.

Regions (:class:`~spinn_emu.protocol.sdram_layout.PoissonRegion`, ``docs/regions.md``):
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

import copy

import numpy as np
from numba import njit

from spinn_emu.core.app_core import KernelError
from spinn_emu.protocol import sdram_layout as L

from . import poisson as _p
from .neuron_core import RecordingChannels, RegionReader, circular_buffer_capacity
from .recording import RecordingKernel

R = L.PoissonRegion
_REGION_NAMES = {int(r): r.name.lower().replace("_", " ") for r in R}


@njit(cache=True)
def _poisson_record(t, counts, n_words, buf):
    """Fill ``buf`` with ``[t, n_buffers, n_buffers x n_words bitfield words]``.
    Returns the record length in words (0 if nothing spiked)."""
    nb = np.int64(0)
    for i in range(counts.shape[0]):
        if np.int64(counts[i]) > nb:
            nb = np.int64(counts[i])
    if nb == 0:
        return 0
    end = 2 + nb * n_words
    for w in range(2, end):
        buf[w] = 0
    for i in range(counts.shape[0]):
        c = np.int64(counts[i])
        bit = np.uint32(1) << np.uint32(i & 31)
        for b in range(c):
            buf[2 + b * n_words + (i >> 5)] |= bit
    buf[0] = np.uint32(np.int64(t) & 0xFFFFFFFF)
    buf[1] = np.uint32(nb)
    return end


@njit(cache=True)
def _poisson_packets(counts, keys, colour, out_keys, out_payloads):
    """``send_spike_mc_payload`` for each source that spiked: key | colour, payload = count."""
    m = 0
    c = np.uint32(colour)
    for i in range(counts.shape[0]):
        if counts[i] != 0:
            out_keys[m] = keys[i] | c
            out_payloads[m] = counts[i]
            m += 1
    return m


class PoissonSourceCore(RecordingKernel):
    """SpikeSourcePoisson core, kernel name ``poisson``."""

    name = "poisson"
    provenance_region = R.PROVENANCE
    provenance_fields = L.POISSON_PROVENANCE_FIELDS

    def __init__(self, core):
        super().__init__(core)
        self.spikes_generated = 0
        self.packets_sent = 0
        self.rate_changes_applied = 0
        self.rate_changes_dropped = 0
        self._queue_ids = []
        self._queue_payloads = []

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
        self.n_words = L.bit_field_words(n)
        self.rec_buf = np.zeros(2 + max(1, g.max_spikes_per_tick) * self.n_words, dtype=np.uint32)
        self.rate_change_capacity = circular_buffer_capacity(2 * n + 1) // 2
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

    def _warm_up(self):
        """Load the per-tick numba functions now (from numba's cache), not in the first
        tick: a real-time run must not start tens of ms late. They run on copies."""
        m = copy.deepcopy(self.model)
        counts = self.counts.copy()
        m.tick(0, counts)
        if self.n:
            _p.poisson_live_rate(0, 0, m.src, m.glob, m.seed)
        if self.has_key:
            _poisson_packets(counts, self.keys, 0, self.send_keys.copy(),
                             self.send_payloads.copy())
        need = 2 + int(counts.max(initial=0)) * self.n_words
        _poisson_record(0, counts, self.n_words,
                        np.zeros(max(need, self.rec_buf.size), dtype=np.uint32))

    # --- per tick ----------------------------------------------------------------
    def tick(self, t, out):
        self._commit()
        m = self.model
        for sid, payload in zip(self._queue_ids, self._queue_payloads):
            _p.poisson_live_rate(sid, payload, m.src, m.glob, m.seed)
            self.rate_changes_applied += 1
        self._queue_ids.clear()
        self._queue_payloads.clear()
        total = m.tick(t, self.counts)
        if total:
            self.spikes_generated += int(total)
            if self.has_key:
                m = _poisson_packets(self.counts, self.keys, t & self.colour_mask,
                                     self.send_keys, self.send_payloads)
                out.send(self.send_keys[:m].copy(), self.send_payloads[:m].copy())
                self.packets_sent += m
            if self.recording.enabled(0):
                need = 2 + int(self.counts.max()) * self.n_words
                if need > self.rec_buf.size:       # expand_spike_recording_buffer
                    self.rec_buf = np.zeros(need, dtype=np.uint32)
                self._pending = _poisson_record(t, self.counts, self.n_words, self.rec_buf)
        self.tick_done(t)

    def receive(self, t, keys, payloads, has_payload):
        """``multicast_packet_callback`` (MC-with-payload only): queue rate changes."""
        keys = np.asarray(keys, dtype=np.uint32)
        if keys.size == 0:
            return
        sel = np.asarray(has_payload, dtype=np.uint8) != 0
        ids = (keys[sel] & np.uint32(self.set_rate_mask)).astype(np.int64) - self.first_source_id
        pl = np.asarray(payloads, dtype=np.uint32)[sel]
        ok = (ids >= 0) & (ids < self.n)
        for sid, payload in zip(ids[ok].tolist(), pl[ok].tolist()):
            if len(self._queue_ids) < self.rate_change_capacity:
                self._queue_ids.append(sid)
                self._queue_payloads.append(payload)
            else:
                self.rate_changes_dropped += 1

    def _commit(self):
        if self._pending:
            self.recording.record(0, self.rec_buf[:self._pending].astype("<u4").tobytes())
            self._pending = 0

    def _stop_counts(self):
        return f"{self.spikes_generated} spikes in {self.packets_sent} packets"

    def provenance(self) -> dict:
        return dict(
            **self.timer_provenance(),
            times_tdma_fell_behind=0, ticks_run=self.ticks_run,
            spikes_generated=self.spikes_generated, packets_sent=self.packets_sent,
            rate_changes_applied=self.rate_changes_applied,
            rate_changes_dropped=self.rate_changes_dropped)
