"""Our SpikeSourceArray core's SPIKE_ARRAY_PARAMS (docs/regions.md)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spinn_emu.protocol.errors import ProtocolError
from .common import _need, _words
from .neuron import DEFAULT_N_COLOUR_BITS
from .provenance import FEC_PROVENANCE_FIELDS



# ---------------------------------------------------------------------------
# SPIKE_ARRAY_PARAMS (our "array" kernel: SpikeSourceArray, docs/regions.md)
# ---------------------------------------------------------------------------

@dataclass
class SpikeArrayParams:
    """``[has_key, n_sources, n_colour_bits, n_spikes, keys[n_sources],
    n_spikes x (tick, source)]``, the spikes sorted by (tick, source)."""
    has_key: bool
    n_colour_bits: int
    keys: np.ndarray              # uint32, one per source
    ticks: np.ndarray             # uint32, sorted
    sources: np.ndarray           # uint32, < n_sources

    @property
    def n_sources(self):
        return int(self.keys.size)


def build_spike_array_params(keys, spikes, n_colour_bits: int = DEFAULT_N_COLOUR_BITS,
                             has_key: bool = True) -> bytes:
    """``spikes``: (tick, source) pairs, any order (sorted here)."""
    keys = np.asarray(keys, dtype=np.uint32)
    sp = np.asarray(spikes, dtype=np.int64).reshape(-1, 2)
    if sp.size and (sp.min() < 0 or sp[:, 1].max() >= keys.size or sp[:, 0].max() > 0xFFFFFFFF):
        raise ProtocolError("spike array: a tick is negative or a source is out of range")
    sp = sp[np.lexsort((sp[:, 1], sp[:, 0]))]
    head = np.array([int(bool(has_key)), keys.size, n_colour_bits, len(sp)], "<u4")
    return head.tobytes() + keys.astype("<u4").tobytes() + sp.astype("<u4").tobytes()


def parse_spike_array_params(raw) -> SpikeArrayParams:
    w = _words(raw, "spike array parameters")
    _need(w, 4, "spike array parameters")
    has_key, n, ncb, m = (int(v) for v in w[:4])
    _need(w, 4 + n + 2 * m, "spike array parameters")
    if ncb > 8:
        raise ProtocolError(f"spike array: {ncb} colour bits (at most 8)")
    keys = w[4:4 + n].copy()
    sp = w[4 + n:4 + n + 2 * m].reshape(m, 2)
    ticks, src = sp[:, 0].copy(), sp[:, 1].copy()
    if m and (src.max() >= n or np.any(np.diff(ticks.astype(np.int64)) < 0)):
        raise ProtocolError("spike array: sources out of range or ticks not sorted")
    return SpikeArrayParams(bool(has_key), ncb, keys, ticks, src)


SPIKE_ARRAY_PROVENANCE_FIELDS = FEC_PROVENANCE_FIELDS + ("ticks_run", "spikes_sent")
SPIKE_ARRAY_PROVENANCE_SIZE = 4 * len(SPIKE_ARRAY_PROVENANCE_FIELDS)
