"""A Poisson core's POISSON_PARAMS, RATES, EXPANDER and SDRAM_EDGE_PARAMS."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from construct import Array, Int32ul, Struct

from spinn_emu.protocol.errors import ProtocolError
from .common import _need, _pack, _words, encode_s1615, encode_u032, encode_u1616, encode_u3232
from .neuron import DEFAULT_N_COLOUR_BITS


# ---------------------------------------------------------------------------
# Poisson: POISSON_PARAMS, RATES, EXPANDER, SDRAM_EDGE_PARAMS
# (spike_source_poisson_machine_vertex.py; spike_source_poisson.c global_parameters)
# ---------------------------------------------------------------------------

POISSON_GLOBAL_WORDS = 14
SLOW_RATE_PER_TICK_CUTOFF = 0.01
FAST_RATE_PER_TICK_CUTOFF = 10.0
DURATION_FOREVER_U3232 = 0xFFFFFFFF << 32

PoissonGlobalsStruct = Struct(
    "has_key" / Int32ul,                    # 0
    "set_rate_neuron_id_mask" / Int32ul,    # 4
    "seconds_per_tick" / Int32ul,           # 8  U032
    "ticks_per_ms" / Int32ul,               # 12 U1616
    "slow_rate_per_tick_cutoff" / Int32ul,  # 16 read as REAL (s16.15)
    "fast_rate_per_tick_cutoff" / Int32ul,  # 20 read as REAL (s16.15)
    "first_source_id" / Int32ul,            # 24
    "n_spike_sources" / Int32ul,            # 28
    "max_spikes_per_tick" / Int32ul,        # 32
    "n_colour_bits" / Int32ul,              # 36
    "seed" / Array(4, Int32ul),             # 40 x, y, z, c
    # then keys[n_spike_sources]
)


@dataclass(frozen=True)
class PoissonGlobals:
    has_key: bool
    set_rate_neuron_id_mask: int
    seconds_per_tick: int
    ticks_per_ms: int
    slow_rate_per_tick_cutoff: int
    fast_rate_per_tick_cutoff: int
    first_source_id: int
    n_spike_sources: int
    max_spikes_per_tick: int
    n_colour_bits: int
    seed: tuple
    keys: np.ndarray = field(repr=False, default=None)

    def words(self) -> list:
        """The 14 ``global_parameters`` words, as ``poisson_initialise`` takes them."""
        return [int(self.has_key), self.set_rate_neuron_id_mask, self.seconds_per_tick,
                self.ticks_per_ms, self.slow_rate_per_tick_cutoff,
                self.fast_rate_per_tick_cutoff, self.first_source_id, self.n_spike_sources,
                self.max_spikes_per_tick, self.n_colour_bits, *self.seed]


def build_poisson_params(n_sources: int, seed: Sequence[int], keys=None, dt_ms: float = 1.0,
                         set_rate_neuron_id_mask: int = 0, first_source_id: int = 0,
                         max_spikes_per_tick: int = 1,
                         n_colour_bits: int = DEFAULT_N_COLOUR_BITS,
                         cutoff_encoding: str = "s1615") -> bytes:
    """POISSON_PARAMS: the 14 global words then ``keys[n_sources]``.

    ``seed``: x, y, z, c (:func:`mars_kiss_seed`). ``set_rate_neuron_id_mask`` is
    ``~mask`` of the live rate-control partition (0 = none). ``cutoff_encoding``:
    "s1615" writes S1615(0.01) = 328 and S1615(10) = 327680, as golden/README §5 and the C
    (REAL fields) expect; "spynnaker741" writes what the 7.4.1 host actually writes,
    ``DataType.U1616`` (655 and 655360), which the C then reads as 0.02 and 20 per tick.
    """
    if len(seed) != 4:
        raise ProtocolError("the KISS64 seed is 4 words (x, y, z, c)")
    if keys is not None and len(keys) != n_sources:
        raise ProtocolError(f"Poisson params: {len(keys)} keys for {n_sources} sources")
    if cutoff_encoding == "s1615":
        enc = encode_s1615
    elif cutoff_encoding == "spynnaker741":
        enc = encode_u1616
    else:
        raise ProtocolError(f"unknown cutoff encoding {cutoff_encoding!r}")
    slow, fast = enc(SLOW_RATE_PER_TICK_CUTOFF), enc(FAST_RATE_PER_TICK_CUTOFF)
    g = PoissonGlobalsStruct.build(dict(
        has_key=int(keys is not None), set_rate_neuron_id_mask=set_rate_neuron_id_mask,
        seconds_per_tick=encode_u032(dt_ms / 1000.0), ticks_per_ms=encode_u1616(1.0 / dt_ms),
        slow_rate_per_tick_cutoff=slow, fast_rate_per_tick_cutoff=fast,
        first_source_id=first_source_id, n_spike_sources=n_sources,
        max_spikes_per_tick=max_spikes_per_tick, n_colour_bits=n_colour_bits,
        seed=[int(s) & 0xFFFFFFFF for s in seed]))
    return g + _pack(keys if keys is not None else [0] * n_sources)


def parse_poisson_params(raw) -> PoissonGlobals:
    w = _words(raw, "Poisson params")
    _need(w, POISSON_GLOBAL_WORDS, "Poisson params")
    g = PoissonGlobalsStruct.parse(bytes(w[:POISSON_GLOBAL_WORDS].astype("<u4").tobytes()))
    n = g.n_spike_sources
    if g.has_key not in (0, 1):
        raise ProtocolError(f"Poisson params: has_key {g.has_key} is neither 0 nor 1")
    _need(w, POISSON_GLOBAL_WORDS + n, f"Poisson params with {n} keys")
    if g.seconds_per_tick == 0 or g.ticks_per_ms == 0:
        raise ProtocolError("Poisson params: seconds_per_tick or ticks_per_ms is 0")
    if g.n_colour_bits > 16:
        raise ProtocolError(f"Poisson params: {g.n_colour_bits} colour bits (at most 16)")
    if g.seed[1] == 0:
        raise ProtocolError("Poisson params: seed y is 0 (the xorshift part of KISS64 sticks)")
    sgn = lambda v: v - (1 << 32) if v & 0x80000000 else v       # noqa: E731
    if sgn(g.slow_rate_per_tick_cutoff) > sgn(g.fast_rate_per_tick_cutoff):
        raise ProtocolError("Poisson params: slow cutoff above fast cutoff")
    keys = w[POISSON_GLOBAL_WORDS:POISSON_GLOBAL_WORDS + n].copy()
    if g.has_key and g.n_colour_bits and np.any(keys & np.uint32((1 << g.n_colour_bits) - 1)):
        i = int(np.nonzero(keys & np.uint32((1 << g.n_colour_bits) - 1))[0][0])
        raise ProtocolError(f"Poisson params: key 0x{int(keys[i]):08x} of source {i} has its "
                            "colour bits set")
    return PoissonGlobals(bool(g.has_key), g.set_rate_neuron_id_mask, g.seconds_per_tick,
                          g.ticks_per_ms, g.slow_rate_per_tick_cutoff,
                          g.fast_rate_per_tick_cutoff, g.first_source_id, n,
                          g.max_spikes_per_tick, g.n_colour_bits, tuple(g.seed), keys)


def poisson_rate_entry(rate_hz: float, start_ms: float = 0.0,
                       duration_ms: float | None = None) -> tuple:
    """-> (rate, start, duration) as u32.32 ints; duration None = forever."""
    dur = DURATION_FOREVER_U3232 if duration_ms is None else encode_u3232(duration_ms)
    return encode_u3232(rate_hz), encode_u3232(start_ms), dur


def _u64_words(v: int) -> list:
    return [v & 0xFFFFFFFF, (v >> 32) & 0xFFFFFFFF]


def _source_info_words(entries) -> list:
    out = [len(entries), 0]
    for rate, start, dur in entries:
        out += _u64_words(int(rate)) + _u64_words(int(start)) + _u64_words(int(dur))
    return out


def _as_u3232_entries(src) -> list:
    out = []
    for e in src:
        if all(isinstance(x, (int, np.integer)) for x in e) and len(e) == 3:
            out.append(tuple(int(x) for x in e))
        else:
            out.append(poisson_rate_entry(*e))
    if not out:
        raise ProtocolError("a Poisson source needs at least one rate entry")
    return out


def build_poisson_rates(sources: Sequence[Sequence]) -> bytes:
    """RATES (``source_info`` per source, as the expander leaves it): per source
    ``[n_rates, index 0, n_rates x (rate, start, duration) as u32.32 lo, hi words]``.
    Entries are float tuples ``(rate_hz, start_ms, duration_ms | None)`` or raw u32.32
    int triples."""
    words = []
    for src in sources:
        words += _source_info_words(_as_u3232_entries(src))
    return _pack(words)


def build_poisson_expander(sources: Sequence[Sequence], rate_changed: bool = True) -> bytes:
    """EXPANDER (what the 7.4.1 host writes): ``[rate_changed, n_items, items]`` with each
    item ``[count, n_rates, index 0, details...]`` for ``count`` consecutive sources that
    share one rate list."""
    items: list = []
    for src in sources:
        ent = _as_u3232_entries(src)
        if items and items[-1][1] == ent:
            items[-1][0] += 1
        else:
            items.append([1, ent])
    words = [int(rate_changed), len(items)]
    for count, ent in items:
        words += [count] + _source_info_words(ent)
    return _pack(words)


def _read_source_info(w, pos, what):
    if pos + 2 > w.size:
        raise ProtocolError(f"{what}: truncated at word {pos}")
    n_rates = int(w[pos])
    if n_rates == 0:
        raise ProtocolError(f"{what}: a source with 0 rates")
    end = pos + 2 + 6 * n_rates
    if end > w.size:
        raise ProtocolError(f"{what}: {n_rates} rates run past the region end")
    d = w[pos + 2:end].astype(np.uint64).reshape(n_rates, 3, 2)
    vals = d[:, :, 0] | (d[:, :, 1] << np.uint64(32))
    return [tuple(int(x) for x in row) for row in vals], end


def parse_poisson_rates(raw, n_sources: int) -> list:
    w = _words(raw, "Poisson rates")
    pos, out = 0, []
    for i in range(n_sources):
        ent, pos = _read_source_info(w, pos, f"Poisson rates (source {i})")
        out.append(ent)
    return out


def parse_poisson_expander(raw, n_sources: int) -> tuple:
    """-> (rate_changed, per-source rate lists); checks the counts add up to n_sources."""
    w = _words(raw, "Poisson expander")
    _need(w, 2, "Poisson expander")
    changed, n_items = bool(w[0]), int(w[1])
    pos, out = 2, []
    for k in range(n_items):
        if pos >= w.size:
            raise ProtocolError(f"Poisson expander: item {k} of {n_items} missing")
        count = int(w[pos])
        ent, pos = _read_source_info(w, pos + 1, f"Poisson expander item {k}")
        out += [ent] * count
    if changed and len(out) != n_sources:
        raise ProtocolError(f"Poisson expander: items describe {len(out)} sources, the "
                            f"parameters say {n_sources}")
    return changed, out


def build_poisson_sdram_edge() -> bytes:
    """SDRAM_EDGE_PARAMS with no SDRAM edge: ``[address 0, size 0, offset 0]``."""
    return _pack([0, 0, 0])


def parse_poisson_sdram_edge(raw) -> tuple:
    w = _words(raw, "Poisson SDRAM edge params")
    _need(w, 3, "Poisson SDRAM edge params")
    return int(w[0]), int(w[1]), int(w[2])


_MARS_C_MAX = 698769068
_ARBITRARY_Y = 13031301


def mars_kiss_seed(numpy_seed) -> list[int]:
    """sPyNNaker-py ``create_mars_kiss_seeds(numpy.random.RandomState(numpy_seed))``
    -> [x, y, z, c] (also ``spinn_emu.core.kernels.poisson.create_mars_kiss_seed``).

    Host side: four ``randint(-2**31, 2**31 - 1) + 2**31`` words (x, y, z, c);
    y = 0 becomes 13031301; c becomes ``c % 698769068 + 1``.
    """
    rng = np.random.RandomState(numpy_seed)
    seed = [int(rng.randint(-0x80000000, 0x7FFFFFFF)) + 0x80000000 for _ in range(4)]
    if seed[1] == 0:
        seed[1] = _ARBITRARY_Y
    seed[3] = seed[3] % _MARS_C_MAX + 1
    return seed
