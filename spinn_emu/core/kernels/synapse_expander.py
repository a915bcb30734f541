"""sPyNNaker 7.4.1's synapse expander (``synapse_expander.aplx``), bit-exact.

Before a neuron core starts, the expander reads the connection-builder region
(``ConnectorBuilderRegion``, 12) that the host wrote for it and generates the
synaptic matrix (``SynBlocks``, 6) in place.  The chip facts are in
``tests/golden/expander/README.md`` (§2 the algorithm, §3 the arithmetic); the
C is sPyNNaker f905ce88 ``neural_modelling/src/synapse_expander``.

* :func:`parse_connection_builder_region` -- the region's u32 words into a
  :class:`ConnectionBuilderRegion` (header + one :class:`EdgeSpec` per edge);
  malformed input raises :class:`~spinn_emu.protocol.errors.ProtocolError`.
* :func:`expand_synaptic_matrix` -- writes the rows into a ``uint32`` array
  the size of SynBlocks (words it does not write keep their value) and returns
  the RNG states after; what would stop the chip (``rt_error``) raises
  :class:`ExpanderError`.
* :func:`expand_on_core` -- the same, for the board's synapse_expander core;
* :func:`run_golden_case` -- one golden case, compared word for word.

Supported: the static matrix generator (delayed rows of the delay-extension
stages included); the connectors one_to_one, all_to_all, fixed_probability,
fixed_number_pre (with and without replacement), and fixed_number_post /
fixed_total_number from the same C (not covered by the golden cases); all 7
parameter generators.  Not supported (an error naming the id): the kernel,
all_but_me and one_to_one_offset connectors and the STDP, neuromodulation and
change-weight matrices.  The bit-field step that follows is not emulated.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from numba import njit

from spinn_emu.protocol.errors import ProtocolError

from .fixed import mul_k, norminv_urt
from .poisson import _n_steps_until_next as exponential_dist_variate
from .poisson import kiss64_next

__all__ = [
    "ConnectionBuilderRegion", "ExpanderConfig", "EdgeSpec", "StaticMatrixParams",
    "ExpanderResult", "ExpanderError", "DelayParams",
    "parse_connection_builder_region", "expand_synaptic_matrix", "expand_on_core",
    "run_golden_case",
    "parse_delay_params", "check_delay_extension_case",
    "ulr_mul_k", "mul_ulk", "rescale_weight", "rescale_delay", "get_delay",
    "delay_row_index", "build_static_word", "param_generate",
]

# ---------------------------------------------------------------------------
# Type ids: sPyNNaker 7.4.1 Python (ConnectorIDs, PARAM_TYPE_BY_NAME,
# MatrixGeneratorID) -- README §1
# ---------------------------------------------------------------------------

ONE_TO_ONE_CONNECTOR = 0
ALL_TO_ALL_CONNECTOR = 1
FIXED_PROBABILITY_CONNECTOR = 2
FIXED_TOTAL_NUMBER_CONNECTOR = 3
FIXED_NUMBER_PRE_CONNECTOR = 4
FIXED_NUMBER_POST_CONNECTOR = 5
KERNEL_CONNECTOR = 6
ALL_BUT_ME_CONNECTOR = 7
ONE_TO_ONE_OFFSET_CONNECTOR = 8
CONNECTOR_NAMES = {
    0: "one_to_one", 1: "all_to_all", 2: "fixed_probability", 3: "fixed_total_number",
    4: "fixed_number_pre", 5: "fixed_number_post", 6: "kernel", 7: "all_but_me",
    8: "one_to_one_offset",
}
#: connector id -> number of parameter words (README §2; the 7.4.1 Python writers)
CONNECTOR_N_PARAMS = {0: 0, 1: 1, 2: 2, 3: 3, 4: 3, 5: 3}

PARAM_CONSTANT = 0
PARAM_UNIFORM = 1
PARAM_NORMAL = 2
PARAM_NORMAL_CLIPPED = 3
PARAM_NORMAL_CLIPPED_TO_BOUNDARY = 4
PARAM_EXPONENTIAL = 5
PARAM_EXPONENTIAL_CLIPPED = 6
PARAM_NAMES = {
    0: "constant", 1: "uniform", 2: "normal", 3: "normal_clipped",
    4: "normal_clipped_to_boundary", 5: "exponential", 6: "exponential_clipped",
}
#: parameter generator id -> number of s16.15 words
PARAM_N_PARAMS = {0: 1, 1: 2, 2: 2, 3: 4, 4: 4, 5: 1, 6: 3}

STATIC_MATRIX = 0
STDP_MATRIX = 1
NEUROMODULATION_MATRIX = 2
CHANGE_WEIGHT_MATRIX = 3
MATRIX_NAMES = {0: "static", 1: "stdp", 2: "neuromodulation", 3: "change_weight"}
#: words of the static matrix generator's parameters (README §2)
N_STATIC_MATRIX_PARAMS = 12

#: "no region" / "no matrix" marker
INVALID = 0xFFFFFFFF
#: header words before the weight scales (README §2)
N_HEADER_WORDS = 18
#: words of connection_builder_config_t
N_EDGE_CONFIG_WORDS = 9
#: plastic size, fixed size, fixed-plastic size in front of every row
N_ROW_HEADER_WORDS = 3
#: normal_clipped / exponential_clipped give up (rt_error) after this many draws
MAX_REDRAWS = 1000
#: fixed_number_pre/post with replacement: a write is tried this many times
MAX_WRITE_TRIES = 10
#: pre/post ids from 2**24 on cannot have rows in a 128 MiB SDRAM (ours: a bound on the work)
MAX_NEURON_ID = 1 << 24
#: the reservoir arrays live on the DTCM stack; a larger one is refused (ours)
MAX_RESERVOIR = 1 << 20

# SARK rt_error codes
RTE_ABORT = 9
RTE_SWERR = 13


class ExpanderError(ValueError):
    """What would stop the expander on the chip (``rt_error``), or a write the
    chip would make outside the synaptic-matrix region.  ``rt_code`` is the
    SARK code the chip would report (None where the chip has no defined outcome)."""

    def __init__(self, message: str, rt_code: int | None = None):
        super().__init__(message)
        self.rt_code = rt_code


# ---------------------------------------------------------------------------
# Arithmetic (README §3)
# ---------------------------------------------------------------------------

_M32 = np.int64(0xFFFFFFFF)
_U32 = np.uint64(0xFFFFFFFF)
_U31 = np.uint64(0x80000000)
_S32 = np.uint64(32)


@njit(cache=True)
def _w32(v):
    """wrap to int32 (kept as int64): accum + accum."""
    return np.int64(np.int32(v))


@njit(cache=True)
def _shl32(v, n):
    """uint32 ``v << n`` as the ARM LSL-by-register does it (n >= 32 gives 0)."""
    n = n & 0xFF
    if n >= 32:
        return np.int64(0)
    return (np.int64(v) << n) & _M32


@njit(cache=True)
def ulr_mul_k(r, k):
    """``ulrbits(r) * k`` (u0.32 x s16.15 -> s16.15) as GCC does it (README §3):
    both operands as long accum (r loses its low bit), a rounding s32.31
    multiply, then truncation to s16.15: floor(((r>>1)*k + 2^14) / 2^31)."""
    a = np.int64(np.uint32(r)) >> 1
    return _w32((a * np.int64(np.int32(k)) + 16384) >> 31)


@njit(cache=True)
def mul_ulk(a, b):
    """u32.32 x u32.32 as GCC does it (README §3): (a*b + 2^31) >> 32 of the
    128-bit product, wrapped to 64 bits."""
    a = np.uint64(a)
    b = np.uint64(b)
    a0 = a & _U32
    a1 = a >> _S32
    b0 = b & _U32
    b1 = b >> _S32
    lo = (a0 * b0 + _U31) >> _S32
    return ((a1 * b1) << _S32) + a1 * b0 + a0 * b1 + lo


@njit(cache=True)
def rescale_weight(weight, weight_scale):
    """``rescale_weight``: |w| as u32.32, times the scale, ``roundulk(., 32)``,
    the integer part as uint16 (README §2 "Weights")."""
    w = np.int64(np.int32(weight))
    if w < 0:
        w = _w32(-w)              # accum negation (wraps for INT32_MIN)
    u = np.uint64(w << 17)        # accum -> unsigned long accum
    x = mul_ulk(u, np.uint64(weight_scale))
    c = (x >> np.uint64(31)) & np.uint64(1)
    return np.int64(((x >> _S32) + c) & np.uint64(0xFFFF))


@njit(cache=True)
def rescale_delay(delay, timestep_per_delay):
    """``rescale_delay``: accum multiply (floor), a negative result becomes 1.0k,
    then the integer part as uint16 (README §2 "Delays")."""
    ts = np.int64(mul_k(delay, timestep_per_delay))
    if ts < 0:
        ts = np.int64(32768)
    return (ts >> 15) & 0xFFFF


@njit(cache=True)
def get_delay(delay, max_stage, max_delay_per_stage):
    """``get_delay``: (delay within the stage, stage), with the C's uint16 and
    unsigned wrap-arounds (a clamped delay of 0 becomes ``0xFFFFFFFF % mdps + 1``)."""
    d = np.int64(delay) & 0xFFFF
    mdps = np.int64(max_delay_per_stage)
    max_stage = np.int64(max_stage)
    if d < 1:
        d = np.int64(1)
    stage = (((d - 1) & _M32) // mdps) & 0xFFFF
    if stage >= max_stage:
        stage = ((max_stage - 1) & _M32) & 0xFFFF
        d = (stage * mdps) & 0xFFFF
    d = ((((d - 1) & _M32) % mdps) + 1) & 0xFFFF
    return d, stage


@njit(cache=True)
def delay_row_index(pre, stage, n_pre_neurons_per_core, max_stage, n_pre_neurons):
    """``get_delay_row``'s row number in the delayed matrix; the core search
    runs ``while ((core+1)*n_per_core < pre)`` (README §2 "Rows": ``<``)."""
    pre = np.int64(pre)
    npc = np.int64(n_pre_neurons_per_core)
    core = np.int64(0)
    if pre > 0:
        core = (pre - 1) // npc
    remaining = (np.int64(n_pre_neurons) - core * npc) & _M32
    local = (pre - core * npc) & _M32
    n_on_core = npc
    if remaining < npc:
        n_on_core = remaining
    n_delay_per_core = (npc * (np.int64(max_stage) - 1)) & _M32
    return (core * n_delay_per_core + (np.int64(stage) - 1) * n_on_core + local) & _M32


@njit(cache=True)
def build_static_word(weight, delay, synapse_type, post_index,
                      synapse_type_bits, synapse_index_bits, delay_bits):
    """``build_static_word`` (README §2 "Synaptic word")."""
    index_mask = (_shl32(1, synapse_index_bits) - 1) & _M32
    type_mask = (_shl32(1, synapse_type_bits) - 1) & _M32
    delay_mask = (_shl32(1, delay_bits) - 1) & _M32
    wrd = (np.int64(post_index) & 0xFFFF) & index_mask
    wrd |= _shl32(np.int64(synapse_type) & type_mask, synapse_index_bits)
    wrd |= _shl32((np.int64(delay) & 0xFFFF) & delay_mask,
                  (np.int64(synapse_index_bits) + np.int64(synapse_type_bits)) & _M32)
    wrd |= (np.int64(weight) & 0xFFFF) << 16
    return wrd & _M32


# ---------------------------------------------------------------------------
# Parameter generators: every random one draws from core_rng (README §2)
# ---------------------------------------------------------------------------

# status codes of the compiled expansion (negative: the expansion stops)
ST_OK = 0
ERR_ROW_FULL = -1            # a connector that cannot drop a synapse (rt_error RTE_ABORT)
ERR_NO_ROW = -2              # with replacement: 10 tries failed (RTE_ABORT)
ERR_MAX_REDRAWS = -3         # clipped distribution: 1000 draws (RTE_SWERR)
ERR_ROW_OUTSIDE = -4         # a row beyond the synaptic-matrix region (ours)
ERR_NO_UNDELAYED = -5        # a stage-0 synapse, but no undelayed matrix (ours)
ERR_NO_DELAYED = -6          # a delayed synapse, but no delayed matrix (ours)
ERR_ENDLESS = -7             # with replacement and only self connections to draw (ours)

_ENDLESS_DRAWS = 1 << 20


@njit(cache=True)
def param_generate(kind, p, core):
    """One value of parameter generator ``kind`` with s16.15 params ``p``:
    (value, status).  The clipped ones fail on the 1000th draw even when it
    is in range, as the C does (``n_draws == MAX_REDRAWS``)."""
    if kind == PARAM_CONSTANT:
        return _w32(p[0]), ST_OK
    if kind == PARAM_UNIFORM:
        rng = _w32(p[1] - p[0])
        return _w32(p[0] + ulr_mul_k(kiss64_next(core), rng)), ST_OK
    if kind == PARAM_NORMAL:
        v = np.int64(norminv_urt(kiss64_next(core)))
        return _w32(np.int64(mul_k(v, p[1])) + p[0]), ST_OK
    if kind == PARAM_NORMAL_CLIPPED:
        n = 0
        while True:
            v = np.int64(norminv_urt(kiss64_next(core)))
            v = _w32(p[0] + np.int64(mul_k(v, p[1])))
            n += 1
            if not ((v < p[2] or v > p[3]) and n < MAX_REDRAWS):
                break
        if n == MAX_REDRAWS:
            return v, ERR_MAX_REDRAWS
        return v, ST_OK
    if kind == PARAM_NORMAL_CLIPPED_TO_BOUNDARY:
        v = np.int64(norminv_urt(kiss64_next(core)))
        v = _w32(p[0] + np.int64(mul_k(v, p[1])))
        if v < p[2]:
            return _w32(p[2]), ST_OK
        if v > p[3]:
            return _w32(p[3]), ST_OK
        return v, ST_OK
    if kind == PARAM_EXPONENTIAL:
        v = np.int64(exponential_dist_variate(core))
        return np.int64(mul_k(v, p[0])), ST_OK
    # PARAM_EXPONENTIAL_CLIPPED: the C draws rng_normal here, not rng_exponential
    n = 0
    while True:
        v = np.int64(mul_k(norminv_urt(kiss64_next(core)), p[0]))
        n += 1
        if not ((v < p[1] or v > p[2]) and n < MAX_REDRAWS):
            break
    if n == MAX_REDRAWS:
        return v, ERR_MAX_REDRAWS
    return v, ST_OK


# ---------------------------------------------------------------------------
# The compiled expansion of one edge
# ---------------------------------------------------------------------------

# e[]: one edge as int64 (the parsed words, plus what the expansion derives)
E_PRE_LO, E_PRE_HI, E_POST_LO, E_POST_HI = 0, 1, 2, 3
E_CONNECTOR, E_WEIGHT_TYPE, E_DELAY_TYPE = 4, 5, 6
E_SYN_OFFSET, E_DEL_OFFSET = 7, 8          # -1 = no matrix
E_MAX_ROW, E_MAX_DROW = 9, 10
E_M_SYN_TYPE, E_TYPE_BITS, E_INDEX_BITS = 11, 12, 13
E_MAX_STAGE, E_MAX_DELAY_PER_STAGE, E_DELAY_BITS = 14, 15, 16
E_N_PRE, E_N_PRE_PER_CORE = 17, 18
E_C0, E_C1, E_C2 = 19, 20, 21               # connector params
E_SLICE_START, E_SLICE_COUNT = 22, 23
E_TIMESTEP_PER_DELAY = 24
E_SYN_ROWS_FIT, E_DEL_ROWS_FIT = 25, 26     # whole rows inside the region
E_N = 27

# stats[]
S_WRITTEN, S_DROPPED, S_PRE, S_POST, S_STAGE = 0, 1, 2, 3, 4
S_N = 5


@njit(cache=True)
def _setup_rows(matrix, offset, n_rows, max_row_n_words):
    """``setup_rows``: zero the three header words of every row."""
    step = max_row_n_words + N_ROW_HEADER_WORDS
    for i in range(n_rows):
        base = offset + i * step
        matrix[base] = 0
        matrix[base + 1] = 0
        matrix[base + 2] = 0


@njit(cache=True)
def _write_synapse(matrix, e, pre, post_index, weight, delay, weight_scale, stats):
    """``matrix_generator_static_write_synapse``: 1 written, 0 row full, < 0 error."""
    d, stage = get_delay(delay, e[E_MAX_STAGE], e[E_MAX_DELAY_PER_STAGE])
    stats[S_PRE] = pre
    stats[S_POST] = post_index
    stats[S_STAGE] = stage
    if stage == 0:
        if e[E_SYN_OFFSET] < 0:
            return ERR_NO_UNDELAYED
        if pre >= e[E_SYN_ROWS_FIT]:
            return ERR_ROW_OUTSIDE
        max_n = e[E_MAX_ROW]
        row = e[E_SYN_OFFSET] + pre * (max_n + N_ROW_HEADER_WORDS)
    else:
        if e[E_DEL_OFFSET] < 0:
            return ERR_NO_DELAYED
        pre_row = delay_row_index(pre, stage, e[E_N_PRE_PER_CORE], e[E_MAX_STAGE],
                                  e[E_N_PRE])
        if pre_row >= e[E_DEL_ROWS_FIT]:
            return ERR_ROW_OUTSIDE
        max_n = e[E_MAX_DROW]
        row = e[E_DEL_OFFSET] + pre_row * (max_n + N_ROW_HEADER_WORDS)
    pos = np.int64(matrix[row + 1])
    if pos >= max_n:
        stats[S_DROPPED] += 1        # the C logs "already full" and drops it
        return 0
    w = rescale_weight(weight, weight_scale)
    matrix[row + 1] = np.uint32(pos + 1)
    matrix[row + N_ROW_HEADER_WORDS + pos] = np.uint32(build_static_word(
        w, d, e[E_M_SYN_TYPE], post_index, e[E_TYPE_BITS], e[E_INDEX_BITS],
        e[E_DELAY_BITS]))
    stats[S_WRITTEN] += 1
    return 1


@njit(cache=True)
def _weight_and_delay(e, wp, dp, core):
    """weight first, then delay, from the same stream (README §2 "RNG")."""
    w, st = param_generate(e[E_WEIGHT_TYPE], wp, core)
    if st != ST_OK:
        return w, np.int64(0), st
    dv, st = param_generate(e[E_DELAY_TYPE], dp, core)
    if st != ST_OK:
        return w, np.int64(0), st
    return w, rescale_delay(dv, e[E_TIMESTEP_PER_DELAY]), ST_OK


@njit(cache=True)
def _random_in_range_15(seed, n):
    """``pre_random_in_range``: ((rng & 0x7fff) * n) >> 15 in uint32."""
    u = np.int64(kiss64_next(seed)) & 0x7FFF
    return ((u * n) & _M32) >> 15


@njit(cache=True)
def _random_in_range_32(seed, n):
    """fixed_total ``random_in_range``: ``muliulr(n, ulrbits(rng))``."""
    return ((np.int64(kiss64_next(seed)) * n) >> 32) & _M32


@njit(cache=True)
def _post_range(e):
    """post_start, post_end: the post range clipped to the slice (uint32 as in the C)."""
    slice_end = (e[E_SLICE_START] + e[E_SLICE_COUNT] - 1) & _M32
    return max(e[E_SLICE_START], e[E_POST_LO]), min(slice_end, e[E_POST_HI])


@njit(cache=True)
def _one_to_one(matrix, e, wp, dp, ws, core, stats):
    slice_start = e[E_SLICE_START]
    slice_end = (slice_start + e[E_SLICE_COUNT] - 1) & _M32
    if e[E_POST_LO] > slice_end or e[E_POST_HI] < slice_start:
        return ST_OK
    post_start = max(slice_start, e[E_POST_LO])
    post_end = min(slice_end, e[E_POST_HI])
    pre_start = (e[E_PRE_LO] + post_start - e[E_POST_LO]) & _M32
    pre_end = min((pre_start + post_end - post_start) & _M32, e[E_PRE_HI])
    pre = pre_start
    post = post_start
    while pre <= pre_end:
        w, d, st = _weight_and_delay(e, wp, dp, core)
        if st != ST_OK:
            return st
        st = _write_synapse(matrix, e, pre, (post - slice_start) & 0xFFFF, w, d, ws, stats)
        if st < 0:
            return st
        if st == 0:
            return ERR_ROW_FULL      # "Matrix size is wrong!"
        pre += 1
        post += 1
    return ST_OK


@njit(cache=True)
def _all_to_all_or_fixed_prob(matrix, e, wp, dp, ws, core, stats, fixed_prob):
    post_start, post_end = _post_range(e)
    allow_self = e[E_C0] != 0
    p = e[E_C1]
    for pre in range(e[E_PRE_LO], e[E_PRE_HI] + 1):
        for post in range(post_start, post_end + 1):
            if pre == post and not allow_self:
                continue
            if fixed_prob:
                if not (np.int64(kiss64_next(core)) < p):
                    continue
            w, d, st = _weight_and_delay(e, wp, dp, core)
            if st != ST_OK:
                return st
            local_post = (post - e[E_SLICE_START]) & 0xFFFF
            st = _write_synapse(matrix, e, pre, local_post, w, d, ws, stats)
            if st < 0:
                return st
            if st == 0 and not fixed_prob:
                return ERR_ROW_FULL  # all_to_all: "Matrix not sized correctly!"
    return ST_OK


@njit(cache=True)
def _write_from_random_pre(matrix, e, core, n_values, pre_lo, post, local_post, w, d, ws,
                           stats, allow_self, wide):
    """fixed_pre / fixed_total with replacement: draw a pre (15-bit or, ``wide``, 32-bit
    ``random_in_range`` on the core RNG) until its row takes the synapse; a draw counts
    only when the pre is allowed, and 10 counted failures are the C's rt_error
    ("Couldn't find a row to write to!")."""
    n_tries = 0
    n_refused = 0
    while True:
        if wide:
            pre = (_random_in_range_32(core, n_values) + pre_lo) & _M32
        else:
            pre = (_random_in_range_15(core, n_values) + pre_lo) & _M32
        if allow_self or pre != post:
            n_refused = 0
            st = _write_synapse(matrix, e, pre, local_post, w, d, ws, stats)
            if st < 0:
                return st
            if st == 1:
                return ST_OK
            n_tries += 1
            if n_tries >= MAX_WRITE_TRIES:
                return ERR_NO_ROW
        else:
            n_refused += 1
            if n_refused >= _ENDLESS_DRAWS:
                stats[S_PRE] = pre
                stats[S_POST] = post
                return ERR_ENDLESS


@njit(cache=True)
def _fixed_pre(matrix, e, wp, dp, ws, core, stats):
    post_start, post_end = _post_range(e)
    allow_self = e[E_C0] != 0
    with_replacement = e[E_C1] != 0
    n_conns = e[E_C2]
    pre_lo = e[E_PRE_LO]
    n_values = (e[E_PRE_HI] - pre_lo + 1) & _M32
    values = np.zeros(max(n_conns, 1), dtype=np.int64)   # uint16_t values[n_conns]
    for post in range(post_start, post_end + 1):
        local_post = (post - e[E_SLICE_START]) & 0xFFFF
        if with_replacement:
            for _ in range(n_conns):
                w, d, st = _weight_and_delay(e, wp, dp, core)
                if st != ST_OK:
                    return st
                st = _write_from_random_pre(matrix, e, core, n_values, pre_lo, post,
                                            local_post, w, d, ws, stats, allow_self, False)
                if st != ST_OK:
                    return st
        else:
            # reservoir sampling; j == post compares a local index with a global id
            replace_start = n_conns
            for j in range(n_conns):
                if j == post and not allow_self:
                    values[j] = n_conns & 0xFFFF
                    replace_start = n_conns + 1
                else:
                    values[j] = (j + pre_lo) & 0xFFFF
            for j in range(replace_start, n_values):
                if j != post or allow_self:
                    r = _random_in_range_15(core, (j + 1) & _M32)
                    if r < n_conns:
                        values[r] = (j + pre_lo) & 0xFFFF
            for j in range(n_conns):
                w, d, st = _weight_and_delay(e, wp, dp, core)
                if st != ST_OK:
                    return st
                st = _write_synapse(matrix, e, values[j], local_post, w, d, ws, stats)
                if st < 0:
                    return st            # row full: "Could not write to matrix!", dropped
    return ST_OK


@njit(cache=True)
def _fixed_post(matrix, e, wp, dp, ws, core, pop, stats):
    """f905ce88 fixed_post (not covered by the golden cases): posts from population_rng."""
    allow_self = e[E_C0] != 0
    with_replacement = e[E_C1] != 0
    n_conns = e[E_C2]
    post_lo = e[E_POST_LO]
    slice_start = e[E_SLICE_START]
    slice_end = (slice_start + e[E_SLICE_COUNT]) & _M32
    n_values = (e[E_POST_HI] - post_lo + 1) & _M32
    # fixed_post_write takes the scale as accum: u32.32 -> s16.15 -> u32.32
    ws_k = np.int64(np.int32(np.int64(np.uint64(ws) >> np.uint64(17)) & _M32))
    ws = np.uint64(ws_k << 17)
    values = np.zeros(max(n_conns, 1), dtype=np.int64)
    for pre in range(e[E_PRE_LO], e[E_PRE_HI] + 1):
        if with_replacement:
            for _ in range(n_conns):
                n_refused = 0
                while True:
                    post = (_random_in_range_15(pop, n_values) + post_lo) & _M32
                    if allow_self or post != pre:
                        break
                    n_refused += 1
                    if n_refused >= _ENDLESS_DRAWS:
                        stats[S_PRE] = pre
                        stats[S_POST] = post
                        return ERR_ENDLESS
                if post >= slice_start and post < slice_end:
                    w, d, st = _weight_and_delay(e, wp, dp, core)
                    if st != ST_OK:
                        return st
                    st = _write_synapse(matrix, e, pre, (post - slice_start) & 0xFFFF,
                                        w, d, ws, stats)
                    if st < 0:
                        return st
                    if st == 0:
                        return ERR_ROW_FULL
        else:
            replace_start = n_conns
            for j in range(n_conns):
                if j == pre and not allow_self:
                    values[j] = n_conns & 0xFFFF
                    replace_start = n_conns + 1
                else:
                    values[j] = (j + post_lo) & 0xFFFF
            for j in range(replace_start, n_values):
                if j != pre or allow_self:
                    r = _random_in_range_15(pop, (j + 1) & _M32)
                    if r < n_conns:
                        values[r] = (j + post_lo) & 0xFFFF
            for j in range(n_conns):
                if values[j] >= slice_start and values[j] < slice_end:
                    w, d, st = _weight_and_delay(e, wp, dp, core)
                    if st != ST_OK:
                        return st
                    st = _write_synapse(matrix, e, pre, (values[j] - slice_start) & 0xFFFF,
                                        w, d, ws, stats)
                    if st < 0:
                        return st
                    if st == 0:
                        return ERR_ROW_FULL
    return ST_OK


@njit(cache=True)
def _fixed_total_next(pre, post, pre_lo, pre_hi):
    pre += 1
    if pre > pre_hi:
        pre = pre_lo
        post += 1
    return pre, post


@njit(cache=True)
def _fixed_total(matrix, e, wp, dp, ws, core, pop, stats):
    """f905ce88 fixed_total (not covered by the golden cases)."""
    allow_self = e[E_C0] != 0
    with_replacement = e[E_C1] != 0
    n_conns = e[E_C2]
    pre_lo = e[E_PRE_LO]
    pre_hi = e[E_PRE_HI]
    post_lo = e[E_POST_LO]
    post_hi = e[E_POST_HI]
    n_pre = (pre_hi - pre_lo + 1) & _M32
    n_post = (post_hi - post_lo + 1) & _M32
    slice_start = e[E_SLICE_START]
    slice_end = (slice_start + e[E_SLICE_COUNT]) & _M32
    if with_replacement:
        for _ in range(n_conns):
            post = (_random_in_range_32(pop, n_post) + post_lo) & _M32
            if post >= slice_start and post < slice_end:
                local_post = (post - slice_start) & 0xFFFF
                w, d, st = _weight_and_delay(e, wp, dp, core)
                if st != ST_OK:
                    return st
                st = _write_from_random_pre(matrix, e, core, n_pre, pre_lo, post,
                                            local_post, w, d, ws, stats, allow_self, True)
                if st != ST_OK:
                    return st
        return ST_OK
    conn_pre = np.zeros(max(n_conns, 1), dtype=np.int64)
    conn_post = np.zeros(max(n_conns, 1), dtype=np.int64)
    pre = pre_lo
    post = post_lo
    i = 0
    for i in range(n_conns):
        conn_pre[i] = pre
        conn_post[i] = post
        pre, post = _fixed_total_next(pre, post, pre_lo, pre_hi)
        if not allow_self and pre == post:
            pre, post = _fixed_total_next(pre, post, pre_lo, pre_hi)
    i = n_conns
    while pre <= pre_hi and post <= post_hi:
        r = _random_in_range_32(pop, (i + 1) & _M32)
        if r < n_conns:
            conn_pre[r] = pre
            conn_post[r] = post
        pre, post = _fixed_total_next(pre, post, pre_lo, pre_hi)
        if not allow_self and pre == post:
            pre, post = _fixed_total_next(pre, post, pre_lo, pre_hi)
        i += 1
    for k in range(n_conns):
        if conn_post[k] >= slice_start and conn_post[k] < slice_end:
            w, d, st = _weight_and_delay(e, wp, dp, core)
            if st != ST_OK:
                return st
            st = _write_synapse(matrix, e, conn_pre[k], (conn_post[k] - slice_start) & 0xFFFF,
                                w, d, ws, stats)
            if st < 0:
                return st
            if st == 0:
                return ERR_ROW_FULL
    return ST_OK


@njit(cache=True)
def _expand_edge(matrix, e, wp, dp, weight_scale, core, pop, stats):
    """Initialise the edge's rows, then run its connector; returns a status."""
    if e[E_SYN_OFFSET] >= 0:
        _setup_rows(matrix, e[E_SYN_OFFSET], e[E_N_PRE], e[E_MAX_ROW])
    if e[E_DEL_OFFSET] >= 0:
        _setup_rows(matrix, e[E_DEL_OFFSET], e[E_N_PRE] * (e[E_MAX_STAGE] - 1),
                    e[E_MAX_DROW])
    ws = np.uint64(weight_scale)
    c = e[E_CONNECTOR]
    if c == ONE_TO_ONE_CONNECTOR:
        return _one_to_one(matrix, e, wp, dp, ws, core, stats)
    if c == ALL_TO_ALL_CONNECTOR:
        return _all_to_all_or_fixed_prob(matrix, e, wp, dp, ws, core, stats, False)
    if c == FIXED_PROBABILITY_CONNECTOR:
        return _all_to_all_or_fixed_prob(matrix, e, wp, dp, ws, core, stats, True)
    if c == FIXED_NUMBER_PRE_CONNECTOR:
        return _fixed_pre(matrix, e, wp, dp, ws, core, stats)
    if c == FIXED_NUMBER_POST_CONNECTOR:
        return _fixed_post(matrix, e, wp, dp, ws, core, pop, stats)
    return _fixed_total(matrix, e, wp, dp, ws, core, pop, stats)


# ---------------------------------------------------------------------------
# The region
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class ExpanderConfig:
    """``expander_config_t``: the header (README §2 "Region layout")."""
    synaptic_matrix_region: int
    master_pop_region: int
    bitfield_filter_region: int
    structural_region: int
    n_in_edges: int
    post_slice_start: int
    post_slice_count: int
    post_index: int
    n_synapse_types: int
    timestep_per_delay: int          # s16.15 bits (signed)
    population_rng: tuple[int, int, int, int]
    core_rng: tuple[int, int, int, int]
    weight_scales: tuple[int, ...]   # u32.32 bits


@dataclass(frozen=True)
class StaticMatrixParams:
    """``matrix_generator_static_data``, as read from SDRAM (offsets in words)."""
    synaptic_matrix_offset: int
    delayed_matrix_offset: int
    max_row_n_words: int
    max_delayed_row_n_words: int
    synapse_type: int
    synapse_type_bits: int
    synapse_index_bits: int
    max_stage: int
    max_delay_per_stage: int
    delay_bits: int
    n_pre_neurons: int
    n_pre_neurons_per_core: int


@dataclass(frozen=True)
class EdgeSpec:
    """One edge: ``connection_builder_config_t`` and its components' params."""
    index: int
    pre_lo: int
    pre_hi: int
    post_lo: int
    post_hi: int
    synapse_type: int
    matrix_type: int
    connector_type: int
    weight_type: int
    delay_type: int
    matrix: StaticMatrixParams
    connector_params: tuple[int, ...]
    weight_params: tuple[int, ...]    # s16.15 bits (signed)
    delay_params: tuple[int, ...]     # s16.15 bits (signed)
    #: word offsets of the parts (config, matrix, connector, weight, delay)
    offsets: tuple[int, int, int, int, int]


@dataclass(frozen=True)
class ConnectionBuilderRegion:
    config: ExpanderConfig
    edges: tuple[EdgeSpec, ...]
    #: where the bit-field step's key-to-atom map starts (words)
    key_atom_map_offset: int


@dataclass(frozen=True)
class ExpanderResult:
    core_rng_after: tuple[int, int, int, int]
    population_rng_after: tuple[int, int, int, int]
    n_synapses: int        # synapse words written
    n_dropped: int         # synapses dropped because their row was full

    def __str__(self):
        return f"{self.n_synapses} synapses written, {self.n_dropped} dropped (row full)"


def _signed(v: int) -> int:
    return v - (1 << 32) if v & 0x80000000 else v


def _as_words(words) -> list[int]:
    try:
        out = [int(w) for w in words]
    except (TypeError, ValueError) as exc:
        raise ProtocolError(f"connection-builder region: not a sequence of words ({exc})") \
            from None
    for i, w in enumerate(out):
        if not 0 <= w <= 0xFFFFFFFF:
            raise ProtocolError(f"connection-builder region: word {i} = {w} is not a u32")
    return out


class _Reader:
    def __init__(self, words: list[int]):
        self.words = words
        self.pos = 0

    def take(self, n: int, what: str) -> list[int]:
        if self.pos + n > len(self.words):
            raise ProtocolError(
                f"connection-builder region truncated: {what} needs {n} words at word "
                f"{self.pos}, the region has {len(self.words)}")
        out = self.words[self.pos:self.pos + n]
        self.pos += n
        return out


def parse_connection_builder_region(words) -> ConnectionBuilderRegion:
    """The region's u32 words (README §2) -> :class:`ConnectionBuilderRegion`.

    Raises ProtocolError for a truncated region, an unknown or unsupported
    component id, or values the chip could not use (a zero divisor, a
    synapse type without a weight scale, an empty or inverted range)."""
    rd = _Reader(_as_words(words))
    h = rd.take(N_HEADER_WORDS, "the header")
    n_types = h[8]
    scales = rd.take(2 * n_types, f"the weight scales of {n_types} synapse types")
    config = ExpanderConfig(
        synaptic_matrix_region=h[0], master_pop_region=h[1], bitfield_filter_region=h[2],
        structural_region=h[3], n_in_edges=h[4], post_slice_start=h[5],
        post_slice_count=h[6], post_index=h[7], n_synapse_types=n_types,
        timestep_per_delay=_signed(h[9]),
        population_rng=tuple(h[10:14]), core_rng=tuple(h[14:18]),
        # low word = fraction, high word = integer part
        weight_scales=tuple(scales[2 * t] | (scales[2 * t + 1] << 32) for t in range(n_types)))
    if config.post_slice_count == 0:
        raise ProtocolError("connection-builder region: post_slice_count is 0")
    if config.post_slice_start + config.post_slice_count > 1 << 32:
        raise ProtocolError("connection-builder region: the post slice runs past 2^32")
    edges = [_parse_edge(rd, k, config) for k in range(config.n_in_edges)]
    return ConnectionBuilderRegion(config, tuple(edges), rd.pos)


def _parse_edge(rd: _Reader, k: int, config: ExpanderConfig) -> EdgeSpec:
    at_config = rd.pos
    (pre_lo, pre_hi, post_lo, post_hi, syn_type, matrix_type, connector_type,
     weight_type, delay_type) = rd.take(N_EDGE_CONFIG_WORDS, f"edge {k}'s config")
    if matrix_type != STATIC_MATRIX:
        name = MATRIX_NAMES.get(matrix_type)
        raise ProtocolError(
            f"edge {k}: matrix generator {matrix_type} ({name}) is not supported"
            if name else f"edge {k}: unknown matrix generator id {matrix_type}")
    if connector_type not in CONNECTOR_N_PARAMS:
        name = CONNECTOR_NAMES.get(connector_type)
        raise ProtocolError(
            f"edge {k}: connector {connector_type} ({name}) is not supported"
            if name else f"edge {k}: unknown connector id {connector_type}")
    for what, t in (("weight", weight_type), ("delay", delay_type)):
        if t not in PARAM_N_PARAMS:
            raise ProtocolError(f"edge {k}: unknown {what} parameter generator id {t}")
    at_matrix = rd.pos
    matrix = StaticMatrixParams(*rd.take(N_STATIC_MATRIX_PARAMS, f"edge {k}'s matrix params"))
    at_conn = rd.pos
    conn = tuple(rd.take(CONNECTOR_N_PARAMS[connector_type],
                         f"edge {k}'s {CONNECTOR_NAMES[connector_type]} params"))
    at_weight = rd.pos
    wp = tuple(_signed(v) for v in rd.take(
        PARAM_N_PARAMS[weight_type], f"edge {k}'s {PARAM_NAMES[weight_type]} weight params"))
    at_delay = rd.pos
    dp = tuple(_signed(v) for v in rd.take(
        PARAM_N_PARAMS[delay_type], f"edge {k}'s {PARAM_NAMES[delay_type]} delay params"))

    if syn_type >= config.n_synapse_types:
        raise ProtocolError(f"edge {k}: synapse type {syn_type} has no weight scale "
                            f"({config.n_synapse_types} synapse types)")
    if pre_hi < pre_lo or post_hi < post_lo:
        raise ProtocolError(f"edge {k}: empty range pre {pre_lo}..{pre_hi} "
                            f"post {post_lo}..{post_hi}")
    if pre_hi >= MAX_NEURON_ID or post_hi >= MAX_NEURON_ID:
        raise ProtocolError(f"edge {k}: neuron id beyond {MAX_NEURON_ID - 1} "
                            f"(pre_hi {pre_hi}, post_hi {post_hi})")
    if matrix.max_delay_per_stage == 0 or matrix.max_stage == 0:
        raise ProtocolError(f"edge {k}: max_delay_per_stage {matrix.max_delay_per_stage}, "
                            f"max_stage {matrix.max_stage}: get_delay would divide by 0")
    if matrix.max_stage > 1 and matrix.n_pre_neurons_per_core == 0:
        raise ProtocolError(f"edge {k}: n_pre_neurons_per_core is 0 with delay stages")
    if connector_type in (3, 4, 5) and conn[2] > MAX_RESERVOIR:
        raise ProtocolError(f"edge {k}: {conn[2]} connections per neuron is more than "
                            f"the expander can hold ({MAX_RESERVOIR})")
    return EdgeSpec(k, pre_lo, pre_hi, post_lo, post_hi, syn_type, matrix_type,
                    connector_type, weight_type, delay_type, matrix, conn, wp, dp,
                    (at_config, at_matrix, at_conn, at_weight, at_delay))


# ---------------------------------------------------------------------------
# Expansion
# ---------------------------------------------------------------------------

def _edge_vector(edge: EdgeSpec, config: ExpanderConfig, n_words: int) -> np.ndarray:
    m = edge.matrix
    e = np.zeros(E_N, dtype=np.int64)
    e[E_PRE_LO], e[E_PRE_HI], e[E_POST_LO], e[E_POST_HI] = (
        edge.pre_lo, edge.pre_hi, edge.post_lo, edge.post_hi)
    e[E_CONNECTOR], e[E_WEIGHT_TYPE], e[E_DELAY_TYPE] = (
        edge.connector_type, edge.weight_type, edge.delay_type)
    for i, v in enumerate(edge.connector_params):
        e[E_C0 + i] = v
    e[E_MAX_ROW], e[E_MAX_DROW] = m.max_row_n_words, m.max_delayed_row_n_words
    e[E_M_SYN_TYPE], e[E_TYPE_BITS], e[E_INDEX_BITS] = (
        m.synapse_type, m.synapse_type_bits, m.synapse_index_bits)
    e[E_MAX_STAGE], e[E_MAX_DELAY_PER_STAGE], e[E_DELAY_BITS] = (
        m.max_stage, m.max_delay_per_stage, m.delay_bits)
    e[E_N_PRE], e[E_N_PRE_PER_CORE] = m.n_pre_neurons, m.n_pre_neurons_per_core
    e[E_SLICE_START], e[E_SLICE_COUNT] = config.post_slice_start, config.post_slice_count
    e[E_TIMESTEP_PER_DELAY] = config.timestep_per_delay

    k = edge.index
    for name, off, row_words, n_rows, i_off, i_fit in (
            ("undelayed", m.synaptic_matrix_offset, m.max_row_n_words,
             m.n_pre_neurons, E_SYN_OFFSET, E_SYN_ROWS_FIT),
            ("delayed", m.delayed_matrix_offset, m.max_delayed_row_n_words,
             m.n_pre_neurons * (m.max_stage - 1), E_DEL_OFFSET, E_DEL_ROWS_FIT)):
        if off == INVALID:
            e[i_off] = -1
            continue
        step = row_words + N_ROW_HEADER_WORDS
        if n_rows and off + n_rows * step > n_words:
            raise ExpanderError(
                f"edge {k}: the {name} matrix ({n_rows} rows of {step} words at word "
                f"{off}) overruns the {n_words}-word synaptic matrix region")
        e[i_off] = min(off, n_words)
        e[i_fit] = max(0, n_words - off) // step
    return e


def _error_message(status: int, edge: EdgeSpec, stats: np.ndarray, n_words: int):
    k = edge.index
    pre, post, stage = int(stats[S_PRE]), int(stats[S_POST]), int(stats[S_STAGE])
    conn = CONNECTOR_NAMES[edge.connector_type]
    if status == ERR_ROW_FULL:
        return (f"edge {k} ({conn}): row of pre {pre} stage {stage} is full "
                f"(\"Matrix not sized correctly!\")", RTE_ABORT)
    if status == ERR_NO_ROW:
        return (f"edge {k} ({conn}): no row to write to after {MAX_WRITE_TRIES} tries "
                f"(post {post})", RTE_ABORT)
    if status == ERR_MAX_REDRAWS:
        return (f"edge {k}: clipped distribution exceeded {MAX_REDRAWS} redraws", RTE_SWERR)
    if status == ERR_ROW_OUTSIDE:
        return (f"edge {k}: the row of pre {pre} stage {stage} lies outside the "
                f"{n_words}-word synaptic matrix region", None)
    if status == ERR_NO_UNDELAYED:
        return (f"edge {k}: pre {pre} has a stage-0 synapse but the edge has no "
                f"undelayed matrix", None)
    if status == ERR_NO_DELAYED:
        return (f"edge {k}: pre {pre} has a stage-{stage} synapse but the edge has no "
                f"delayed matrix", None)
    if status == ERR_ENDLESS:
        return (f"edge {k} ({conn}): only self connections can be drawn "
                f"(pre {pre}, post {post}); the chip would loop forever", None)
    return f"edge {k}: expansion failed with status {status}", None


def expand_synaptic_matrix(region, matrix: np.ndarray) -> ExpanderResult:
    """Expand every edge of ``region`` (a :class:`ConnectionBuilderRegion` or
    its words) into ``matrix`` (the SynBlocks region as uint32, in place).

    All edges are checked before anything is written; an ExpanderError during
    the expansion leaves the matrix as far as the chip would have got."""
    if not isinstance(region, ConnectionBuilderRegion):
        region = parse_connection_builder_region(region)
    if not (isinstance(matrix, np.ndarray) and matrix.dtype == np.uint32
            and matrix.ndim == 1):
        raise TypeError("matrix must be a 1-D numpy uint32 array")
    if not matrix.flags.writeable:
        raise ValueError("matrix is read-only")
    cfg = region.config
    n_words = int(matrix.shape[0])
    vectors = [_edge_vector(edge, cfg, n_words) for edge in region.edges]
    core = np.array(cfg.core_rng, dtype=np.uint32)
    pop = np.array(cfg.population_rng, dtype=np.uint32)
    stats = np.zeros(S_N, dtype=np.int64)
    for edge, e in zip(region.edges, vectors):
        wp = np.zeros(4, dtype=np.int64)
        dp = np.zeros(4, dtype=np.int64)
        wp[:len(edge.weight_params)] = edge.weight_params
        dp[:len(edge.delay_params)] = edge.delay_params
        status = _expand_edge(matrix, e, wp, dp,
                              np.uint64(cfg.weight_scales[edge.synapse_type]),
                              core, pop, stats)
        if status != ST_OK:
            msg, rt_code = _error_message(int(status), edge, stats, n_words)
            raise ExpanderError(msg, rt_code)
    return ExpanderResult(tuple(int(x) for x in core), tuple(int(x) for x in pop),
                          int(stats[S_WRITTEN]), int(stats[S_DROPPED]))


def expand_on_core(words, matrix: np.ndarray) -> ExpanderResult:
    """What the board's synapse_expander core calls: the region's words (trailing
    words beyond the key-to-atom map are ignored) into ``matrix`` in place."""
    return expand_synaptic_matrix(parse_connection_builder_region(words), matrix)


# ---------------------------------------------------------------------------
# The delay extension's host-written regions (README "How to read the delay-extension rows")
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class DelayParams:
    """``struct delay_parameters`` (delay_extension.h), region DELAY_PARAMS (1)."""
    has_key: int
    key: int
    incoming_key: int
    incoming_mask: int
    n_atoms: int
    n_delay_stages: int
    n_delay_in_a_stage: int
    clear_packets: int
    n_colour_bits: int


def parse_delay_params(words) -> DelayParams:
    w = _as_words(words)
    if len(w) != 9:
        raise ProtocolError(f"delay_params: {len(w)} words, expected 9")
    return DelayParams(*w)


def _req(d, *keys):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            raise ValueError(f"missing field {k!r}")
        d = d[k]
    return d


def check_delay_extension_case(case: dict, post_case: dict | None = None
                               ) -> tuple[str | None, int]:
    """The delay core's regions: delay_params parses and is consistent (with
    itself, its vertex label and, given ``post_case``, with the delayed rows
    the post core's expander writes).  Returns (first problem or None, words checked)."""
    regions = {r.get("label"): r for r in _req(case, "regions")}
    reg = regions.get("delay_params")
    if reg is None:
        raise ValueError("no delay_params region")
    words = reg.get("words") or []
    dp = parse_delay_params(words)
    if reg.get("size") != 4 * len(words):
        return f"delay_params: size {reg.get('size')} for {len(words)} words", len(words)
    if dp.has_key not in (0, 1) or dp.clear_packets not in (0, 1):
        return f"delay_params: has_key {dp.has_key} clear_packets {dp.clear_packets}", 9
    if dp.n_delay_stages < 1 or dp.n_delay_in_a_stage < 1:
        return (f"delay_params: {dp.n_delay_stages} stages of "
                f"{dp.n_delay_in_a_stage} delays"), 9
    if dp.incoming_key & ~dp.incoming_mask & 0xFFFFFFFF:
        return (f"delay_params: incoming key 0x{dp.incoming_key:08x} has bits outside "
                f"its mask 0x{dp.incoming_mask:08x}"), 9
    m = re.search(r"with (\d+) atoms", str(case.get("vertex", "")))
    if m and int(m.group(1)) != dp.n_atoms:
        return f"delay_params: n_atoms {dp.n_atoms}, vertex label says {m.group(1)}", 9
    if post_case is None:
        return None, 9
    region = parse_connection_builder_region(
        _req(post_case, "inputs", "connection_builder_region_words"))
    delayed = [e for e in region.edges if e.matrix.delayed_matrix_offset != INVALID]
    if not delayed:
        return "post case: no edge with a delayed matrix", 9
    for e in delayed:
        got = (e.matrix.max_stage, e.matrix.max_delay_per_stage, e.matrix.n_pre_neurons)
        want = (dp.n_delay_stages + 1, dp.n_delay_in_a_stage, dp.n_atoms)
        if got != want:
            return (f"edge {e.index}: (max_stage, max_delay_per_stage, n_pre_neurons) "
                    f"{got}, the delay core implies {want}"), 9
    rows = [r for r in _req(post_case, "outputs", "rows") if r.get("matrix") == "delayed"]
    if len(rows) != dp.n_atoms * dp.n_delay_stages:
        return (f"post case: {len(rows)} delayed rows, the delay core has "
                f"{dp.n_atoms} x {dp.n_delay_stages}"), 9
    max_total = (dp.n_delay_stages + 1) * dp.n_delay_in_a_stage
    for r in rows:
        if not 1 <= r["stage"] <= dp.n_delay_stages:
            return f"post case: delayed row of stage {r['stage']}", 9
        for s in r["synapses"]:
            t = s["total_delay_timesteps"]
            if not r["stage"] * dp.n_delay_in_a_stage < t <= max_total:
                return f"post case: stage {r['stage']} synapse with delay {t}", 9
    return None, 9


# ---------------------------------------------------------------------------
# Golden cases (tests/golden/expander)
# ---------------------------------------------------------------------------

def run_golden_case(case: dict, post_case: dict | None = None) -> tuple[str | None, int]:
    """One golden case of model "synapse_expander": fill the matrix with
    ``initial_synaptic_matrix_fill_word``, expand the region, compare every
    word and the RNG states.  Returns (first difference or None, words checked).

    A delay-extension case (the delay core's own regions, no "inputs") is
    checked by :func:`check_delay_extension_case` (``post_case``: the post
    core's case to cross-check against)."""
    if "inputs" not in case and "regions" in case:
        return check_delay_extension_case(case, post_case)
    inp = _req(case, "inputs")
    words = _req(inp, "connection_builder_region_words")
    n_words = int(_req(inp, "synaptic_matrix_region_n_words"))
    fill = int(_req(case, "initial_synaptic_matrix_fill_word"))
    exp = _req(case, "outputs")
    expected = [int(w) for w in _req(exp, "synaptic_matrix_words")]

    region = parse_connection_builder_region(words)
    cfg = region.config
    checks = [
        ("inputs.core_rng_seed", list(cfg.core_rng), inp.get("core_rng_seed")),
        ("inputs.population_rng_seed", list(cfg.population_rng), inp.get("population_rng_seed")),
        ("inputs.words_consumed_by_connectors", region.key_atom_map_offset,
         inp.get("words_consumed_by_connectors")),
    ]
    for i, ann in enumerate(inp.get("edges", [])):
        if i >= len(region.edges):
            return f"inputs.edges: {len(inp['edges'])} annotated, {len(region.edges)} parsed", 0
        ed = region.edges[i]
        got = {"config_at": ed.offsets[0], "matrix_params_at": ed.offsets[1],
               "connector_params_at": ed.offsets[2], "weight_params_at": ed.offsets[3],
               "delay_params_at": ed.offsets[4],
               "matrix_type": MATRIX_NAMES[ed.matrix_type],
               "connector_type": CONNECTOR_NAMES[ed.connector_type],
               "weight_type": PARAM_NAMES[ed.weight_type],
               "delay_type": PARAM_NAMES[ed.delay_type]}
        checks += [(f"inputs.edges[{i}].{k}", v, ann[k]) for k, v in got.items() if k in ann]
    for name, got, want in checks:
        if want is not None and got != want:
            return f"{name}: parsed {got!r}, the case says {want!r}", 0

    matrix = np.full(n_words, fill, dtype=np.uint32)
    res = expand_synaptic_matrix(region, matrix)
    if len(expected) != n_words:
        return f"synaptic_matrix_words: {len(expected)} words, region has {n_words}", 0
    diff = np.nonzero(matrix != np.array(expected, dtype=np.uint32))[0]
    if diff.size:
        i = int(diff[0])
        return (f"synaptic_matrix_words[{i}]: got 0x{int(matrix[i]):08x} expected "
                f"0x{expected[i]:08x} ({diff.size} words differ)"), n_words
    for name, got in (("core_rng_after", res.core_rng_after),
                      ("population_rng_after", res.population_rng_after)):
        want = [int(x) for x in _req(exp, name)]
        if list(got) != want:
            return f"outputs.{name}: got {list(got)} expected {want}", n_words
    if "n_synapses" in exp and res.n_synapses != int(exp["n_synapses"]):
        return f"outputs.n_synapses: got {res.n_synapses} expected {exp['n_synapses']}", n_words
    return None, n_words
