"""NEURON_RECORDING, the RECORDING header and the records the kernels append
(FEC recording.c, sPyNNaker neuron_recording.h); the record parsers are the unpackers of
what the kernels write."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from spinn_emu.protocol.errors import ProtocolError
from .common import _need, _pack, _words, bit_field_words


# ---------------------------------------------------------------------------
# NEURON_RECORDING (neuron_recorder.write_neuron_recording_region; neuron_recording.h)
# ---------------------------------------------------------------------------

#: matrix variables of the standard neuron impl, in recording-channel order
LIF_RECORDABLES = ("v", "gsyn_exc", "gsyn_inh")
#: IF_cond_exp: the same three; gsyn is the conductance G = g >> 10 (µS), as sPyNNaker
LIF_COND_RECORDABLES = LIF_RECORDABLES
#: IZK: sPyNNaker 7.4.1 records the same three; a 4th, "u", is our extension
IZK_RECORDABLES = ("v", "gsyn_exc", "gsyn_inh", "u")
BITFIELD_RECORDABLES = ("spikes",)
S1615_SIZE = 4


@dataclass(frozen=True)
class RecordedVariable:
    """One variable's recording info. ``indices[i]`` is neuron i's slot in the record;
    ``n_recording`` (one past the last slot) means "not recorded". ``rate`` is the
    sampling interval in ticks (0 = off). ``element_size`` is None for bitfields."""
    rate: int
    n_recording: int
    indices: np.ndarray
    element_size: int | None = S1615_SIZE


def recording_indices(n_neurons: int, neurons=None) -> tuple:
    """-> (n_recording, uint16 indices) for recording ``neurons`` (None = all)."""
    if neurons is None:
        return n_neurons, np.arange(n_neurons, dtype=np.uint16)
    chosen = sorted(set(int(i) for i in neurons))
    if chosen and not 0 <= chosen[0] <= chosen[-1] < n_neurons:
        raise ProtocolError(f"recorded neuron ids must be in 0..{n_neurons - 1}")
    idx = np.full(n_neurons, len(chosen), dtype=np.uint16)
    idx[chosen] = np.arange(len(chosen), dtype=np.uint16)
    return len(chosen), idx


def _ceil2(n):
    return (n + 1) & ~1


def build_neuron_recording(n_neurons: int, rates: Mapping[str, int] | None = None,
                           neurons: Mapping[str, Sequence[int]] | None = None,
                           model: str = "lif") -> bytes:
    """NEURON_RECORDING for ``model`` ("lif", "lif_cond" or "izk").

    ``rates``: sampling interval in ticks per variable ("v", "gsyn_exc", "gsyn_inh",
    "spikes", and for izk optionally "u"; absent = 0 = not recorded). ``neurons``: the
    neuron ids recorded per variable (default all). Layout::

        [n_vars, n_bitfield_vars]
        n_vars x [rate, n_recording, element_size, uint16 indices[ceil2(n)]]
        n_bitfield_vars x [rate, n_recording, uint16 indices[ceil2(n)]]
    """
    if model not in ("lif", "lif_cond", "izk"):
        raise ProtocolError(f"unknown model {model!r}")
    rates = dict(rates or {})
    neurons = dict(neurons or {})
    names = {"lif": LIF_RECORDABLES, "lif_cond": LIF_COND_RECORDABLES,
             "izk": IZK_RECORDABLES}[model]
    unknown = set(rates) - set(names) - set(BITFIELD_RECORDABLES)
    if unknown:
        raise ProtocolError(f"{model} cannot record {sorted(unknown)}")
    if model == "izk" and "u" not in rates:
        names = LIF_RECORDABLES          # sPyNNaker's 3 variables unless u is asked for
    out = _pack([len(names), len(BITFIELD_RECORDABLES)])

    def indices(var, rate):
        if rate == 0:
            n_rec, idx = 0, np.zeros(n_neurons, dtype=np.uint16)
        else:
            n_rec, idx = recording_indices(n_neurons, neurons.get(var))
        full = np.zeros(_ceil2(n_neurons), dtype=np.uint16)
        full[:n_neurons] = idx
        if n_neurons % 2:
            full[n_neurons:] = n_rec
        return n_rec, full.astype("<u2").tobytes()

    for var in names:
        rate = int(rates.get(var, 0))
        n_rec, ib = indices(var, rate)
        out += _pack([rate, n_rec, S1615_SIZE]) + ib
    for var in BITFIELD_RECORDABLES:
        rate = int(rates.get(var, 0))
        n_rec, ib = indices(var, rate)
        out += _pack([rate, n_rec]) + ib
    return out


def parse_neuron_recording(raw, n_neurons: int, max_vars: int = 3) -> tuple:
    """-> (matrix_vars, bitfield_vars) lists of :class:`RecordedVariable`."""
    w = _words(raw, "neuron recording")
    _need(w, 2, "neuron recording")
    n_vars, n_bf = int(w[0]), int(w[1])
    if not 1 <= n_vars <= max_vars:
        raise ProtocolError(f"neuron recording: {n_vars} variables, this model records "
                            f"{max_vars} at most")
    if n_bf != 1:
        raise ProtocolError(f"neuron recording: {n_bf} bitfield variables, expected 1 (spikes)")
    iw = _ceil2(n_neurons) // 2
    need = 2 + n_vars * (3 + iw) + n_bf * (2 + iw)
    if w.size != need:
        raise ProtocolError(f"neuron recording: {w.size} words, {need} expected for {n_vars}+"
                            f"{n_bf} variables of {n_neurons} neurons")
    pos = 2
    out = ([], [])
    for k in range(n_vars + n_bf):
        is_bf = k >= n_vars
        rate, n_rec = int(w[pos]), int(w[pos + 1])
        esize = None if is_bf else int(w[pos + 2])
        pos += 2 if is_bf else 3
        idx = w[pos:pos + iw].astype("<u4").view("<u2")[:n_neurons].astype(np.uint16)
        pos += iw
        what = f"neuron recording variable {k}"
        if not is_bf and esize != S1615_SIZE:
            raise ProtocolError(f"{what}: element size {esize}, only 4-byte s16.15 is supported")
        if n_rec > n_neurons:
            raise ProtocolError(f"{what}: records {n_rec} of {n_neurons} neurons")
        if rate and np.any(idx > n_rec):
            raise ProtocolError(f"{what}: an index exceeds n_recording {n_rec}")
        out[int(is_bf)].append(RecordedVariable(rate, n_rec, idx, esize))
    return out


# ---------------------------------------------------------------------------
# RECORDING (FEC recording_utilities.get_recording_header_array; recording.c)
# ---------------------------------------------------------------------------

RECORDING_CHANNEL_WORDS = 3


@dataclass(frozen=True)
class RecordingChannel:
    """``recording_region_t``: ``space`` bytes reserved; ``size`` bytes written so far at
    ``data`` (0 until the core allocates it); ``missing`` = data was lost (buffer full)."""
    space: int
    size: int = 0
    missing: bool = False
    data: int = 0


def build_recording_header(spaces: Sequence[int]) -> bytes:
    """``[n_regions, n x (space, 0, 0)]``; the core allocates each buffer at start-up."""
    return _pack([len(spaces)] + [x for s in spaces for x in (int(s), 0, 0)])


def parse_recording_header(raw) -> list:
    w = _words(raw, "recording header")
    _need(w, 1, "recording header")
    n = int(w[0])
    _need(w, 1 + RECORDING_CHANNEL_WORDS * n, f"recording header with {n} channels")
    out = []
    for i in range(n):
        space, sm, data = (int(x) for x in w[1 + 3 * i:4 + 3 * i])
        out.append(RecordingChannel(space, sm & 0x7FFFFFFF, bool(sm >> 31), data))
    return out


def recording_channel_words(ch: RecordingChannel) -> tuple:
    return (ch.space, (ch.size & 0x7FFFFFFF) | (int(ch.missing) << 31), ch.data)


# --- host-side decoders of recorded data ---

def parse_spike_records(data, n_recording: int) -> list:
    """Neuron spike channel: records ``{time, bits[ceil(n_recording/32)]}`` written only on
    ticks with at least one spike. -> list of (time, array of recorded-neuron slots)."""
    nw = bit_field_words(n_recording)
    w = _words(data, "spike records")
    if w.size % (1 + nw):
        raise ProtocolError(f"spike records: {w.size} words are not whole {1 + nw}-word records")
    recs = w.reshape(-1, 1 + nw)
    out = []
    for r in recs:
        bits = np.unpackbits(r[1:].astype("<u4").view(np.uint8), bitorder="little")
        out.append((int(r[0]), np.nonzero(bits[:n_recording])[0]))
    return out


def parse_matrix_records(data, n_recording: int) -> tuple:
    """V / gsyn (/ u) channel: records ``{time, int32 s16.15[n_recording]}``.
    -> (times int64[k], values int32[k, n_recording])."""
    w = _words(data, "matrix records")
    if w.size % (1 + n_recording):
        raise ProtocolError(f"matrix records: {w.size} words are not whole "
                            f"{1 + n_recording}-word records")
    recs = w.reshape(-1, 1 + n_recording)
    return recs[:, 0].astype(np.int64), recs[:, 1:].view(np.int32).copy()


def parse_packets_per_timestep(data) -> np.ndarray:
    """sPyNNaker's per-timestep channel: ``{time, packets}`` -> int64[k, 2]."""
    w = _words(data, "packets-per-timestep records")
    if w.size % 2:
        raise ProtocolError("packets-per-timestep records: odd number of words")
    return w.reshape(-1, 2).astype(np.int64)


def parse_poisson_spike_records(data, n_sources: int) -> list:
    """Poisson channel: ``{time, n_buffers, n_buffers x bits[ceil(n/32)]}``; source i spiked
    ``k`` times when its bit is set in the first k buffers. -> list of (time, counts)."""
    nw = bit_field_words(n_sources)
    w = _words(data, "Poisson spike records")
    out, pos = [], 0
    while pos < w.size:
        if pos + 2 > w.size:
            raise ProtocolError("Poisson spike records: truncated record header")
        t, nb = int(w[pos]), int(w[pos + 1])
        pos += 2
        if pos + nb * nw > w.size:
            raise ProtocolError(f"Poisson spike records: record at tick {t} truncated")
        counts = np.zeros(n_sources, dtype=np.int64)
        for b in range(nb):
            bits = np.unpackbits(w[pos:pos + nw].astype("<u4").view(np.uint8), bitorder="little")
            counts += bits[:n_sources]
            pos += nw
        out.append((t, counts))
    return out
