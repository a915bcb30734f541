"""SpikeSourceArray core ("array"): each source sends its spikes at the ticks the
host gave, nothing else (no state, no input).

Regions (:class:`~spinn_emu.protocol.regions.SpikeArrayRegion`, our own
layout, docs/regions.md): SYSTEM, SPIKE_ARRAY_PARAMS (keys and the (tick, source)
pairs, sorted), PROVENANCE.

Per tick T (the core's own time, from 0 at its first run): every pair with tick
T, in source order, sends one MC packet without payload, key ``key[source] | (T &
colour_mask)``, as a neuron's spike would be keyed (chip-and-kernels §3.8).
Pairs whose tick has passed (a run that started later) are skipped.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from spinn_emu.core.app_core import KernelError
from spinn_emu.protocol import regions as L

from .neuron_core import RegionReader
from .recording import RecordingKernel

R = L.SpikeArrayRegion
_REGION_NAMES = {int(r): r.name.lower().replace("_", " ") for r in R}

# per-core scalars and counters (int64 array ``sc``)
SC_HAS_KEY = 0
SC_COLOUR_MASK = 1
SC_NEXT = 2             # the first pair not sent yet
SC_SENT = 3             # spikes sent
N_SC = 4


@njit(cache=True)
def spike_array_tick(t, sc, ticks, sources, keys, tk, out_keys, pos):
    """Tick ``t``: append the keys of its spikes to ``out_keys`` from ``pos``; returns
    the new end."""
    i = sc[SC_NEXT]
    n = ticks.shape[0]
    while i < n and np.int64(ticks[i]) < t:
        i += 1
    colour = np.uint32(np.int64(t) & sc[SC_COLOUR_MASK])
    while i < n and np.int64(ticks[i]) == t:
        if sc[SC_HAS_KEY]:
            out_keys[pos] = keys[sources[i]] | colour
            pos += 1
            sc[SC_SENT] += 1
        i += 1
    sc[SC_NEXT] = i
    tk[0] += 1
    tk[1] = t
    return pos


class SpikeSourceArrayCore(RecordingKernel):
    """SpikeSourceArray core, kernel name ``array``."""

    name = "array"
    provenance_region = R.PROVENANCE
    provenance_fields = L.SPIKE_ARRAY_PROVENANCE_FIELDS

    def initialise(self):
        self.load_system_region(R.SYSTEM)
        rd = RegionReader(self, _REGION_NAMES)
        try:
            prm = rd.parse(R.SPIKE_ARRAY_PARAMS, L.parse_spike_array_params)
        except L.ProtocolError as e:
            raise KernelError(str(e)) from None
        self.n = prm.n_sources
        self.keys = prm.keys.astype(np.uint32)
        self.ticks = prm.ticks.astype(np.uint32)
        self.sources = prm.sources.astype(np.uint32)
        sc = np.zeros(N_SC, np.int64)
        sc[SC_HAS_KEY] = int(prm.has_key)
        sc[SC_COLOUR_MASK] = (1 << prm.n_colour_bits) - 1
        self.sc = sc
        # most spikes in one tick: the send buffer's size
        if self.ticks.size:
            _, counts = np.unique(self.ticks, return_counts=True)
            self.max_per_tick = int(counts.max())
        else:
            self.max_per_tick = 0
        self.send_buf = np.zeros(max(1, self.max_per_tick), np.uint32)
        rd.pointer(R.PROVENANCE)
        self.check_output_region(R.PROVENANCE, rd.label(R.PROVENANCE))
        self._warm_up()
        self._initialised = True
        self.core.log(f"array: {self.n} sources, {self.ticks.size} spikes over ticks "
                      f"{int(self.ticks[0]) if self.ticks.size else '-'}.."
                      f"{int(self.ticks[-1]) if self.ticks.size else '-'}\n")

    spikes_sent = property(lambda self: int(self.sc[SC_SENT]))

    #: the arrays a worker's batch moves into its arenas, in :func:`spike_array_tick`'s order
    batch_fields = ("sc", "ticks", "sources", "keys", "tk")

    def tick_args(self):
        return (self.sc, self.ticks, self.sources, self.keys, self.tk)

    def rebound(self):
        pass

    def _warm_up(self):
        args = [a.copy() for a in self.tick_args()]
        spike_array_tick(0, *args, self.send_buf.copy(), 0)
        from spinn_emu.core.batch import warm_up
        warm_up()

    def tick(self, t, out):
        m = spike_array_tick(t, *self.tick_args(), self.send_buf, 0)
        if m:
            out.send(self.send_buf[:m].copy())

    def _commit(self):
        pass

    def _stop_counts(self):
        return f"{self.spikes_sent} spikes sent"

    def provenance(self) -> dict:
        return dict(**self.timer_provenance(), ticks_run=self.ticks_run,
                    spikes_sent=self.spikes_sent)
