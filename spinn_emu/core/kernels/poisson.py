"""SpikeSourcePoisson: sPyNNaker 7.x ``spike_source_poisson.c``, bit-exact.

See ``shared/spec/chip-and-kernels.md`` §5 and ``tests/golden/README.md`` §5.

* RNG: Marsaglia's KISS64 (``mars_kiss64``), one stream per core shared by all
  sources, state ``seed = uint32[4]`` in the order x, y, z, c.
* Per source, lambda = ``(bits(rate_s1615) * seconds_per_tick) >> 32`` (s16.15):

  - slow (lambda < slow cutoff): ``time_to_spike`` in 1/1000 ticks; every
    interval is ``roundk(E * 1000) * mean_isi`` with E from von Neumann's
    exponential; setting a slow rate draws the first interval at once;
  - fast (lambda < fast cutoff): Knuth's multiplication method against
    ``exp_minus_lambda = expk(-lambda)`` as u0.32;
  - faster: ``x = norminv_urt(U) * 0.5k + sqrtk(lambda)``, count = roundk(x*x).

Data layout (struct of arrays over the ``n`` sources of one core):

``src``: ``uint32[N_SRC_ROWS, n]``, rows ``R_START, R_END, R_NEXT, R_IS_FAST,
    R_EXP_MINUS_LAMBDA, R_SQRT_LAMBDA (s16.15 bits), R_MEAN_ISI,
    R_TIME_TO_SPIKE, R_INDEX`` (the ``spike_source_t`` fields + schedule index)
``glob``: ``int64[G_N]`` global parameters (``G_*`` indices)
``seed``: ``uint32[4]`` x, y, z, c -- mutated by every draw
schedule (``source_info`` of every source, flattened):
    ``sched_first: int64[n+1]`` (source i owns entries first[i]..first[i+1]-1),
    ``sched_rate: uint64[m]`` (u32.32 Hz), ``sched_start``/``sched_end``/
    ``sched_next: uint32[m]`` (ticks, precomputed with the chip's ms_to_ticks)
``counts``: ``uint32[n]``: spikes of each source in this tick (output)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from spinn_emu.protocol.regions import mars_kiss_seed as create_mars_kiss_seed  # noqa: F401

from .fixed import (
    expk, k_to_uint, mul_k, mul_k_int, neg_k, norminv_urt, roundk, smul_ulr, sqrtk,
)

END_OF_TIME = 0xFFFFFFFF
#: ``DURATION_FOREVER`` as it arrives in the rate schedule (U3232 of 0xFFFFFFFF)
DURATION_FOREVER_U3232 = 0xFFFFFFFF << 32
ISI_SCALE_FACTOR = 1000

# src rows
R_START = 0
R_END = 1
R_NEXT = 2
R_IS_FAST = 3
R_EXP_MINUS_LAMBDA = 4
R_SQRT_LAMBDA = 5
R_MEAN_ISI = 6
R_TIME_TO_SPIKE = 7
R_INDEX = 8
N_SRC_ROWS = 9

# glob entries (global_parameters, in host word order, plus derived values)
G_HAS_KEY = 0
G_SET_RATE_MASK = 1
G_SECONDS_PER_TICK = 2   # U032
G_TICKS_PER_MS = 3       # U1616
G_SLOW_CUTOFF = 4        # S1615 (signed)
G_FAST_CUTOFF = 5        # S1615 (signed)
G_FIRST_SOURCE = 6
G_N_SOURCES = 7
G_MAX_SPIKES = 8
G_N_COLOUR_BITS = 9
G_TS_PER_SECOND = 10     # U1616 bits of 1000 * ticks_per_ms (wrapped to 32 bits)
G_N = 11

#: number of words of ``global_parameters`` (10 + the 4-word seed)
N_GLOBAL_WORDS = 14

_M32 = np.uint64(0xFFFFFFFF)


# ---------------------------------------------------------------------------
# RNG
# ---------------------------------------------------------------------------

@njit(cache=True)
def kiss64_next(seed):
    """One ``mars_kiss64`` draw; ``seed`` is uint32[4] (x, y, z, c), updated in place."""
    x = (np.uint64(314527869) * np.uint64(seed[0]) + np.uint64(1234567)) & _M32
    y = np.uint64(seed[1])
    y = (y ^ (y << np.uint64(5))) & _M32
    y = y ^ (y >> np.uint64(7))
    y = (y ^ (y << np.uint64(22))) & _M32
    t = np.uint64(4294584393) * np.uint64(seed[2]) + np.uint64(seed[3])
    c = t >> np.uint64(32)
    z = t & _M32
    seed[0] = np.uint32(x)
    seed[1] = np.uint32(y)
    seed[2] = np.uint32(z)
    seed[3] = np.uint32(c)
    return np.uint32((x + y + z) & _M32)


@njit(cache=True)
def kiss64_fill(seed, out):
    """Fill ``out`` (uint32) with successive draws."""
    for k in range(out.shape[0]):
        out[k] = kiss64_next(seed)


# ---------------------------------------------------------------------------
# Draws
# ---------------------------------------------------------------------------

@njit(cache=True)
def _n_steps_until_next(seed):
    """von Neumann's exponential variate as s16.15 (``n_steps_until_next``)."""
    a = np.int64(0)
    while True:
        u = kiss64_next(seed)
        u0 = u
        while True:
            ustar = kiss64_next(seed)
            if u < ustar:
                # A + (REAL) ulrbits(U0): u0.32 -> s16.15 truncates (>> 17)
                return np.int32(a + np.int64(u0 >> np.uint32(17)))
            u = kiss64_next(seed)
            if not (u < ustar):
                break
        a = np.int64(np.int32(a + 32768))   # A += 1.0k


@njit(cache=True)
def slow_time_to_spike(seed, mean_isi):
    """``slow_spike_source_get_time_to_spike``: roundk(E * 1000) * mean_isi (uint32)."""
    e = _n_steps_until_next(seed)
    value = k_to_uint(roundk(mul_k_int(e, ISI_SCALE_FACTOR), 15))
    return np.uint32((np.uint64(value) * np.uint64(mean_isi)) & _M32)


@njit(cache=True)
def fast_num_spikes(seed, exp_minus_lambda):
    """Knuth: ``p = 1.0ulr; do {k++; p = p*U} while (p > exp(-lambda)); k - 1``."""
    eml = np.uint32(exp_minus_lambda)
    if eml == 0:
        return np.uint32(0)
    p = np.uint32(0xFFFFFFFF)
    k = 0
    while True:
        k += 1
        p = smul_ulr(p, kiss64_next(seed))
        if not (p > eml):
            break
    return np.uint32(k - 1)


@njit(cache=True)
def faster_num_spikes(seed, sqrt_lambda):
    """Gaussian on the sqrt scale: ``roundk((norminv_urt(U)*0.5k + sqrt(lambda))**2)``."""
    u = kiss64_next(seed)
    x = np.int32(np.int64(mul_k(norminv_urt(u), 16384)) + np.int64(np.int32(sqrt_lambda)))
    return k_to_uint(roundk(mul_k(x, x), 15))


# ---------------------------------------------------------------------------
# Rates
# ---------------------------------------------------------------------------

@njit(cache=True)
def rate_u3232_to_s1615(rate_u3232):
    """``bitsk(rate)`` of an unsigned long accum argument: u32.32 -> s16.15 (>> 17)."""
    return np.int32((np.uint64(rate_u3232) >> np.uint64(17)) & _M32)


@njit(cache=True)
def rate_s1615_to_u3232(rate_s1615):
    """REAL -> unsigned long accum, as for a live rate-change payload (<< 17)."""
    return np.uint64(np.int64(np.int32(rate_s1615))) << np.uint64(17)


@njit(cache=True)
def poisson_rate_per_tick(rate_u3232, seconds_per_tick):
    """lambda (s16.15) = ``(uint64(bits(rate_s1615)) * seconds_per_tick) >> 32``."""
    r = np.uint64(np.int64(rate_u3232_to_s1615(rate_u3232)))  # sign-extends
    return np.int32(((r * np.uint64(np.uint32(seconds_per_tick))) >> np.uint64(32)) & _M32)


@njit(cache=True)
def poisson_set_rate(i, rate_u3232, src, glob, seed):
    """``set_spike_source_rate(i, rate)``; a slow source draws its first interval now."""
    rate_u3232 = np.uint64(rate_u3232)
    lam = np.int64(poisson_rate_per_tick(rate_u3232, glob[G_SECONDS_PER_TICK]))
    if lam >= glob[G_SLOW_CUTOFF]:
        src[R_IS_FAST, i] = 1
        src[R_MEAN_ISI, i] = 0
        src[R_TIME_TO_SPIKE, i] = 0
        if lam >= glob[G_FAST_CUTOFF]:
            src[R_SQRT_LAMBDA, i] = np.uint32(sqrtk(lam))
            src[R_EXP_MINUS_LAMBDA, i] = 0
        else:
            # (UFRACT) EXP(-lambda): s16.15 -> u0.32 is a plain << 17
            e = np.uint64(np.int64(expk(neg_k(lam))))
            src[R_EXP_MINUS_LAMBDA, i] = np.uint32((e << np.uint64(17)) & _M32)
            src[R_SQRT_LAMBDA, i] = 0
    else:
        if rate_u3232 > np.uint64(0):
            ts_per_second = np.uint64(glob[G_TS_PER_SECOND]) << np.uint64(16)  # uk -> ulk
            src[R_MEAN_ISI, i] = np.uint32((ts_per_second // rate_u3232) & _M32)
        else:
            src[R_MEAN_ISI, i] = 0
        src[R_EXP_MINUS_LAMBDA, i] = 0
        src[R_SQRT_LAMBDA, i] = 0
        src[R_IS_FAST, i] = 0
        src[R_TIME_TO_SPIKE, i] = slow_time_to_spike(seed, src[R_MEAN_ISI, i])


@njit(cache=True)
def poisson_set_details(i, rate_changed, src, glob, seed, sched_first, sched_rate,
                        sched_start, sched_end, sched_next):
    """``set_spike_source_details``: (re)load source i from schedule entry R_INDEX."""
    k = sched_first[i] + np.int64(src[R_INDEX, i])
    if rate_changed:
        poisson_set_rate(i, sched_rate[k], src, glob, seed)
    src[R_START, i] = sched_start[k]
    src[R_END, i] = sched_end[k]
    src[R_NEXT, i] = sched_next[k]


@njit(cache=True)
def poisson_live_rate(sub_id, payload, src, glob, seed):
    """A rate-change MC packet for source ``sub_id`` with an s16.15 payload.

    The chip queues these and applies them in arrival order at the start of
    the next tick, before :func:`poisson_tick` (``timer_callback``).
    """
    poisson_set_rate(sub_id, rate_s1615_to_u3232(np.int32(np.uint32(payload))),
                     src, glob, seed)


@njit(cache=True)
def poisson_tick(time, src, glob, seed, sched_first, sched_rate, sched_start, sched_end,
                 sched_next, counts):
    """One ``timer_callback`` of a Poisson core at tick ``time`` (0, 1, 2, ...).

    First every source whose next schedule entry starts now moves to it; then,
    in index order, each source active in ``[start, end)`` draws its spike
    count into ``counts[i]`` (0 otherwise).  Allocation-free.  Returns the total.
    """
    n = src.shape[1]
    t = np.uint32(time)
    for i in range(n):
        if t >= src[R_NEXT, i]:
            idx = np.int64(src[R_INDEX, i])
            n_rates = sched_first[i + 1] - sched_first[i]
            if idx + 1 < n_rates:
                src[R_INDEX, i] = np.uint32(idx + 1)
                poisson_set_details(i, True, src, glob, seed, sched_first, sched_rate,
                                    sched_start, sched_end, sched_next)
    total = 0
    for i in range(n):
        c = np.uint32(0)
        if src[R_IS_FAST, i] != 0:
            if t >= src[R_START, i] and t < src[R_END, i]:
                if np.int32(src[R_SQRT_LAMBDA, i]) > 0:
                    c = faster_num_spikes(seed, src[R_SQRT_LAMBDA, i])
                else:
                    c = fast_num_spikes(seed, src[R_EXP_MINUS_LAMBDA, i])
        else:
            if t >= src[R_START, i] and t < src[R_END, i] and src[R_MEAN_ISI, i] != 0:
                count = 0
                while src[R_TIME_TO_SPIKE, i] < ISI_SCALE_FACTOR:
                    count += 1
                    src[R_TIME_TO_SPIKE, i] = np.uint32(
                        (np.uint64(src[R_TIME_TO_SPIKE, i])
                         + np.uint64(slow_time_to_spike(seed, src[R_MEAN_ISI, i]))) & _M32)
                c = np.uint32(count)
                src[R_TIME_TO_SPIKE, i] = np.uint32(
                    (np.uint64(src[R_TIME_TO_SPIKE, i]) + np.uint64(0x100000000 - 1000))
                    & _M32)
        counts[i] = c
        total += np.int64(c)
    return total


# ---------------------------------------------------------------------------
# Initialisation (chip side, the parts done once in Python)
# ---------------------------------------------------------------------------

def ms_to_ticks(ms_u3232: int, ticks_per_ms_u1616: int) -> int:
    """The chip's ``ms_to_ticks``: ``(uint32)(ms * ticks_per_ms + 0.5k)``.

    ``ms`` is an unsigned long accum (u32.32) and ``ticks_per_ms`` an unsigned
    accum, promoted to u32.32; the product truncates.
    """
    prod = (ms_u3232 * (ticks_per_ms_u1616 << 16)) >> 32
    return ((prod + (1 << 31)) >> 32) & 0xFFFFFFFF


def _accum_roundtrip_u3232(v_u3232: int) -> int:
    """u32.32 -> accum -> u32.32, as ``accum next_start = details[i+1].start`` does."""
    s = (v_u3232 >> 17) & 0xFFFFFFFF
    if s & 0x80000000:
        s -= 1 << 32
    return (s << 17) & 0xFFFFFFFFFFFFFFFF


@dataclass
class PoissonCore:
    """The arrays of one SpikeSourcePoisson core (see the module docstring)."""

    n: int
    glob: np.ndarray
    seed: np.ndarray
    src: np.ndarray
    sched_first: np.ndarray
    sched_rate: np.ndarray
    sched_start: np.ndarray
    sched_end: np.ndarray
    sched_next: np.ndarray

    @property
    def colour_mask(self) -> int:
        return (1 << int(self.glob[G_N_COLOUR_BITS])) - 1

    def new_counts(self) -> np.ndarray:
        return np.zeros(self.n, dtype=np.uint32)

    def tick(self, time: int, counts: np.ndarray) -> int:
        return poisson_tick(time, self.src, self.glob, self.seed, self.sched_first,
                            self.sched_rate, self.sched_start, self.sched_end,
                            self.sched_next, counts)

    def set_rate_u3232(self, i: int, rate_u3232: int) -> None:
        poisson_set_rate(i, np.uint64(rate_u3232), self.src, self.glob, self.seed)

    def live_rate(self, key: int, payload: int) -> bool:
        """Apply a rate-change MC packet (``multicast_packet_callback``); False if not ours."""
        sid = (key & int(self.glob[G_SET_RATE_MASK])) - int(self.glob[G_FIRST_SOURCE])
        if sid < 0 or sid >= self.n:
            return False
        poisson_live_rate(sid, payload & 0xFFFFFFFF, self.src, self.glob, self.seed)
        return True


def poisson_initialise(global_words, sources, next_time: int = 0) -> PoissonCore:
    """Chip-side ``initialize()`` of a Poisson core with ``rate_changed = 1``.

    ``global_words``: the 14 ``global_parameters`` words (has_key, set-rate
    mask, seconds_per_tick U032, ticks_per_ms U1616, slow cutoff S1615, fast
    cutoff S1615, first source id, n sources, max spikes per tick, n colour
    bits, seed x, y, z, c).
    ``sources``: for each source a list of ``(rate_u3232, start_u3232,
    duration_u3232)`` schedule entries (u32.32: Hz, ms, ms;
    ``DURATION_FOREVER_U3232`` for "forever").

    Sources are set up in index order; slow sources consume RNG draws here.
    """
    gw = [int(w) & 0xFFFFFFFF for w in global_words]
    if len(gw) < N_GLOBAL_WORDS:
        raise ValueError(f"Poisson: {len(gw)} global words, {N_GLOBAL_WORDS} needed")
    n = gw[7]
    if len(sources) != n:
        raise ValueError(f"Poisson: {len(sources)} sources given, header says {n}")

    def sgn(w):
        return w - (1 << 32) if w & 0x80000000 else w

    glob = np.zeros(G_N, dtype=np.int64)
    glob[G_HAS_KEY] = gw[0]
    glob[G_SET_RATE_MASK] = gw[1]
    glob[G_SECONDS_PER_TICK] = gw[2]
    glob[G_TICKS_PER_MS] = gw[3]
    glob[G_SLOW_CUTOFF] = sgn(gw[4])
    glob[G_FAST_CUTOFF] = sgn(gw[5])
    glob[G_FIRST_SOURCE] = gw[6]
    glob[G_N_SOURCES] = gw[7]
    glob[G_MAX_SPIKES] = gw[8]
    glob[G_N_COLOUR_BITS] = gw[9]
    glob[G_TS_PER_SECOND] = (1000 * gw[3]) & 0xFFFFFFFF
    seed = np.array(gw[10:14], dtype=np.uint32)

    tpm = gw[3]
    first = [0]
    rates, starts, ends, nexts, init_index = [], [], [], [], []
    for entries in sources:
        entries = list(entries)
        if not entries:
            raise ValueError("Poisson: a source needs at least one rate entry")
        for k, (rate, start, duration) in enumerate(entries):
            st = ms_to_ticks(int(start), tpm)
            if int(duration) == DURATION_FOREVER_U3232:
                en = END_OF_TIME
            else:
                en = (st + ms_to_ticks(int(duration), tpm)) & 0xFFFFFFFF
            if k + 1 >= len(entries):
                nx = END_OF_TIME
            else:
                nx = ms_to_ticks(_accum_roundtrip_u3232(int(entries[k + 1][1])), tpm)
            rates.append(int(rate))
            starts.append(st)
            ends.append(en)
            nexts.append(nx)
        # read_rates: the entry in force at next_time
        idx = 0
        while idx + 1 < len(entries) and next_time >= ms_to_ticks(int(entries[idx + 1][1]), tpm):
            idx += 1
        init_index.append(idx)
        first.append(first[-1] + len(entries))

    core = PoissonCore(
        n=n, glob=glob, seed=seed,
        src=np.zeros((N_SRC_ROWS, n), dtype=np.uint32),
        sched_first=np.array(first, dtype=np.int64),
        sched_rate=np.array(rates, dtype=np.uint64),
        sched_start=np.array(starts, dtype=np.uint32),
        sched_end=np.array(ends, dtype=np.uint32),
        sched_next=np.array(nexts, dtype=np.uint32),
    )
    for i in range(n):
        core.src[R_INDEX, i] = init_index[i]
        poisson_set_details(i, True, core.src, core.glob, core.seed, core.sched_first,
                            core.sched_rate, core.sched_start, core.sched_end,
                            core.sched_next)
    return core
