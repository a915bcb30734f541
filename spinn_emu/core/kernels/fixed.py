"""Bit-exact s16.15 / u0.32 fixed-point arithmetic of the SpiNNaker kernels.

Everything a neuron or Poisson kernel computes on the chip goes through the
numba functions here.  They reproduce what GCC emits for the ARM968 with the
ISO TR 18037 fixed-point types (see ``shared/spec/chip-and-kernels.md`` §3.1
and ``tests/golden/README.md`` §2):

* ``accum`` (s16.15, ``REAL``) is an int32 word; ``+``/``-`` wrap mod 2**32;
  ``accum * accum`` is the signed 64-bit product shifted right by 15 (a floor)
  and wrapped to 32 bits, without saturation;
* ``unsigned long fract`` (u0.32, ``UFRACT``) is a uint32 word;
* the spinn_common library functions ``expk``, ``expulr`` (via ``__expi64``),
  ``sqrtk``, ``norminv_urt`` and ``roundk`` and the sPyNNaker helpers
  ``kdivk``, ``kdivui``, ``decay_s1615``, ``decay_s1615_to_u032`` are
  re-implemented from their algorithms (the numeric tables are transcribed,
  with the file they come from).

Implementation rule used throughout: numba promotes mixed integer types in
surprising ways (``uint32 << k`` is uint64, ``uint64 + int`` is int64 or
float64), so every value is first widened explicitly to ``np.int64`` or
``np.uint64``, the arithmetic is done in 64 bits, and the result is narrowed
with ``np.int32(...)``/``np.uint32(...)`` (which truncate, i.e. wrap).  All
constants in unsigned 64-bit code are ``np.uint64`` literals.

The host-side encoders (``s1615``, ``u032``, ``u1616``, ``u3232``, ``to_signed32``,
``from_s1615``) are plain Python and live in :mod:`spinn_emu.protocol.fixed_encoding`;
they are re-exported here under the same names.
"""
from __future__ import annotations

import numpy as np
from numba import njit

# host-side encoders: one pure-Python implementation in the protocol package, re-exported
from spinn_emu.protocol.fixed_encoding import (
    from_s1615, s1615, to_signed32, u032, u1616, u3232,
)

__all__ = [
    "add_k", "sub_k", "neg_k", "mul_k", "mul_k_int", "half_k",
    "decay_s1615", "decay_s1615_to_u032", "kdivk", "kdivui",
    "expi64", "expk", "expulr", "sqrtk", "norminv_rbits", "norminv_urt",
    "roundk", "k_to_uint", "smul_ulr", "clz32",
    "s1615", "u032", "u1616", "u3232", "to_signed32", "from_s1615",
    "S1615_ONE", "ULR_ONE",
]

#: raw bits of 1.0k
S1615_ONE = 1 << 15
#: raw bits of the C literal ``1.0ulr`` (GCC saturates it to the max of u0.32)
ULR_ONE = 0xFFFFFFFF

_M32 = np.uint64(0xFFFFFFFF)
_BIT31 = np.uint64(0x80000000)
_U0 = np.uint64(0)
_U1 = np.uint64(1)


# ---------------------------------------------------------------------------
# accum (s16.15) basics
# ---------------------------------------------------------------------------

@njit(cache=True)
def add_k(a, b):
    """accum + accum: 32-bit wrapping add."""
    return np.int32(np.int64(a) + np.int64(b))


@njit(cache=True)
def sub_k(a, b):
    """accum - accum: 32-bit wrapping subtract."""
    return np.int32(np.int64(a) - np.int64(b))


@njit(cache=True)
def neg_k(a):
    """unary minus on accum (wraps: -INT32_MIN == INT32_MIN)."""
    return np.int32(-np.int64(a))


@njit(cache=True)
def mul_k(a, b):
    """accum * accum as GCC's inline ARM ``mulsa3``: floor, no saturation."""
    return np.int32((np.int64(a) * np.int64(b)) >> 15)


@njit(cache=True)
def mul_k_int(a, n):
    """accum * int: the exact product of the raw bits, wrapped to 32 bits."""
    return np.int32(np.int64(a) * np.int64(n))


@njit(cache=True)
def half_k(a):
    """``REAL_HALF(x)`` = ``x * 0.5k`` = floor(x / 2)."""
    return np.int32(np.int64(a) >> 1)


@njit(cache=True)
def decay_s1615(x, d):
    """sPyNNaker ``decay.h``: ``(int64 bits(x) * uint32 d) >> 32`` (floor)."""
    return np.int32((np.int64(x) * np.int64(np.uint32(d))) >> 32)


@njit(cache=True)
def decay_s1615_to_u032(x, d):
    """sPyNNaker ``decay.h``: ``(uint64 bits(x) * d) >> 15`` as a u0.32."""
    s = np.uint64(np.int64(np.int32(x)))  # sign-extends, like the C cast
    return np.uint32((s * np.uint64(np.uint32(d))) >> np.uint64(15))


@njit(cache=True)
def kdivk(a, b):
    """``maths-util.h`` kdivk: unsigned truncating ``(bits(a) << 15) / bits(b)``."""
    num = np.uint64(np.int64(np.int32(a))) << np.uint64(15)
    den = np.uint64(np.int64(np.int32(b)))
    return np.int32(np.uint32(num // den))


@njit(cache=True)
def kdivui(a, n):
    """``maths-util.h`` kdivui: unsigned ``bits(a) / n``."""
    num = np.uint64(np.int64(np.int32(a)))
    return np.int32(np.uint32(num // np.uint64(np.uint32(n))))


@njit(cache=True)
def roundk(x, n):
    """spinn_common ``roundk``/``__stdfix_round_s32``: round half up at bit n."""
    v = np.int64(np.int32(x))
    c = (v >> (n - 1)) & 1
    r = v >> n
    return np.int32((r + c) << n)


@njit(cache=True)
def k_to_uint(x):
    """``(uint32_t)`` of an accum: the integer part rounded toward zero, wrapped.

    (Only non-negative values occur in the kernels; a negative value is
    truncated toward zero and then wrapped, which is the usual C behaviour.)
    """
    v = np.int64(np.int32(x))
    if v >= 0:
        q = v >> 15
    else:
        q = -((-v) >> 15)
    return np.uint32(q)


@njit(cache=True)
def smul_ulr(x, y):
    """spinn_common ``__stdfix_smul_ulr``: u0.32 * u0.32, saturating."""
    p = (np.uint64(np.uint32(x)) * np.uint64(np.uint32(y))) >> np.uint64(32)
    if p > _M32:
        return np.uint32(0xFFFFFFFF)
    return np.uint32(p)


@njit(cache=True)
def clz32(x):
    """Count leading zeros of a 32-bit word (``__builtin_clz``; 32 for 0)."""
    v = np.uint64(np.uint32(x))
    n = 0
    bit = np.uint64(0x80000000)
    while n < 32 and (v & bit) == _U0:
        n += 1
        bit = bit >> _U1
    return n


# ---------------------------------------------------------------------------
# Exponential: spinn_common src/stdfix-exp.c (Dave Lester, 2014)
# ---------------------------------------------------------------------------

# Table constants transcribed from spinn_common src/stdfix-exp.c
# (commit de627fa6, release 7.1.0): __exp_hi[26] = exp(k), k = -13..12, as u32.32.
_EXP_HI = np.array([
    9708, 26389, 71733, 194991, 530041, 1440801,
    3916503, 10646160, 28939262, 78665070, 213833830,
    581260615, 1580030169, 4294967296, 11674931555, 31735754293,
    86266724208, 234497268814, 637429664642, 1732713474316, 4710003551159,
    12803117065094, 34802480465680, 94602950235157, 257157480542844,
    699026506411923,
], dtype=np.uint64)

# spinn_common src/stdfix-exp.c __expm1_mid[16]: 1 - exp(-j/16) as u0.32.
_EXPM1_MID = np.array([
    0, 260218914, 504671961, 734314346,
    950043403, 1152702096, 1343082321, 1521927990,
    1689937949, 1847768698, 1996036966, 2135322113,
    2266168400, 2389087112, 2504558555, 2613033936,
], dtype=np.uint64)

# spinn_common src/stdfix-exp.c __exp_series[3]: series for 1 - exp(-x/2^15).
_EXP_SERIES0 = np.uint64(5294)
_EXP_SERIES1 = np.uint64(4293434720)
_EXP_SERIES2 = np.uint64(2081624032)

#: saturation limits of expk/expulr (raw s16.15 argument)
EXP_ARG_MAX = 363408
EXP_ARG_MIN = -340695


@njit(cache=True)
def _coef_mult(c, x):
    """uint32 c * uint32 x, high word (u0.32 product, truncated)."""
    return (c * x) >> np.uint64(32)


@njit(cache=True)
def _exp_series(x):
    # tmp = s1 - c(s2, x), in uint32 arithmetic
    t = (_EXP_SERIES1 - _coef_mult(_EXP_SERIES2, x)) & _M32
    t = _coef_mult(t, x)
    return (t + _EXP_SERIES0) & _M32


@njit(cache=True)
def _round64(v):
    """utils.h round64: high word, plus one if the low word >= 0x7FFFFFFF."""
    r = v >> np.uint64(32)
    if (v & _M32) >= np.uint64(0x7FFFFFFF):
        r = r + _U1
    return r


@njit(cache=True)
def _scale64(x, y):
    """utils.h scale64: uint64 x times the u0.32 y, rounding the low part."""
    r = _round64((x & _M32) * y)
    return r + (x >> np.uint64(32)) * y


@njit(cache=True)
def expi64(n):
    """``__expi64``: exp(n / 2**15) as u32.32 (uint64), for the unsaturated range."""
    n = np.int64(np.int32(n))
    z = n >> 15              # floor of the integer part
    f = n - (z << 15)        # fractional remainder in [0, 32767]
    if f > 0:
        z += 1
        f = 32768 - f
        tmp = _EXP_HI[13 + z]
        tmp = tmp - _scale64(tmp, _EXPM1_MID[f >> 11])
        y = np.uint64(f & 0x7FF) << np.uint64(17)
        tmp = tmp - _scale64(tmp, _exp_series(y))
    else:
        tmp = _EXP_HI[13 + z]
    return tmp


@njit(cache=True)
def expk(x):
    """spinn_common ``expk``: s16.15 exp, saturating to 0 / INT32_MAX."""
    n = np.int64(np.int32(x))
    if n > EXP_ARG_MAX:
        return np.int32(0x7FFFFFFF)
    if n < EXP_ARG_MIN:
        return np.int32(0)
    return np.int32(expi64(n) >> np.uint64(17))


@njit(cache=True)
def expulr(x):
    """spinn_common ``expulr``: the low 32 bits of ``__expi64`` (u0.32 exp).

    Note ``expulr(0) == 0`` (exp(0) = 2**32 does not fit) and arguments above
    the saturation limit give INT32_MAX, exactly as the C does.
    """
    n = np.int64(np.int32(x))
    if n > EXP_ARG_MAX:
        return np.uint32(0x7FFFFFFF)
    if n < EXP_ARG_MIN:
        return np.uint32(0)
    return np.uint32(expi64(n) & _M32)


# ---------------------------------------------------------------------------
# Square root: spinn_common src/sqrt.c (Newton iteration on 1/sqrt)
# ---------------------------------------------------------------------------

# spinn_common src/sqrt.c __SQRT_HALF: sqrt(1/2) as u0.32
_SQRT_HALF = np.uint64(3037000500)
_BIT63 = np.uint64(1) << np.uint64(63)
_S32 = np.uint64(32)


@njit(cache=True)
def _x_u64_ulr(x, y):
    """uint64 x times u0.32 y, >> 32, rounding the low partial product."""
    r = (x & _M32) * y
    r = (r >> _S32) + ((r & _BIT31) >> np.uint64(31))
    return r + (x >> _S32) * y


@njit(cache=True)
def _newton_xr(x, r):
    t = x * r
    return (x << _S32) - (t >> _U1)


@njit(cache=True)
def _newton_xlr(x, r):
    t = _x_u64_ulr(r, x)
    return (x << _S32) - (t >> _U1)


@njit(cache=True)
def _newton_lxr(x, r):
    return x - _x_u64_ulr(x, r >> _U1)


@njit(cache=True)
def _newton_lxlr(x, r):
    r = r >> _U1
    lo_r = r & _M32
    hi_r = r >> _S32
    lo_x = x & _M32
    hi_x = x >> _S32
    res = lo_x * lo_r
    res = hi_x * lo_r + ((res & _BIT31) >> np.uint64(31))
    tmp = lo_x * hi_r + (res & _M32)
    res = (res >> _S32) + (tmp >> _S32) + ((tmp & _BIT31) >> np.uint64(31))
    res = res + hi_x * hi_r
    return x - res


@njit(cache=True)
def _sqrt_improve(x, r):
    """One coarse Newton step: x is u1.31, r a u0.32 (both in uint64)."""
    t = _newton_lxr(_newton_xr(x, r), r) - _BIT63
    neg = np.int64(t) < 0
    if neg:
        t = _U0 - t
    t = t - _x_u64_ulr(t, r >> _U1)
    if neg:
        t = _U0 - t
    t = t << _U1
    return t + (r << _S32)


@njit(cache=True)
def _sqrt_ximprove(x, r):
    """One fine Newton step with a 64-bit estimate r."""
    t = _newton_lxlr(_newton_xlr(x, r), r) - _BIT63
    neg = np.int64(t) < 0
    if neg:
        t = _U0 - t
    d = _x_u64_ulr(t, (r >> np.uint64(33)) & _M32)
    d = d + (_x_u64_ulr(t, (r >> _U1) & _M32) >> _S32)
    t = t - d
    if neg:
        t = _U0 - t
    t = t << _U1
    return t + r


@njit(cache=True)
def _recip_normalized_root(x):
    init = (x & np.uint64(0x7FFFFFFF)) >> _U1
    r = _sqrt_improve(x, init)
    r = _sqrt_improve(x, r >> _S32)
    r = _sqrt_improve(x, r >> _S32)
    r = _sqrt_ximprove(x, r)
    r = _sqrt_ximprove(x, r)
    return r


@njit(cache=True)
def sqrtk(x):
    """spinn_common ``sqrtk``: s16.15 square root (negative input -> 0)."""
    v = np.int64(np.int32(x))
    if v < 0:
        v = 0
    if v == 0 or v == 32768:
        return np.int32(v)
    n = clz32(v)
    xn = (np.uint64(v) << np.uint64(n)) & _M32
    t = _recip_normalized_root(xn)
    t = _newton_xlr(xn, t)
    sh = 16 + ((n - 16) >> 1)   # arithmetic shift of a possibly negative int
    t = t >> np.uint64(sh)
    if (n & 1) == 1:
        t = _x_u64_ulr(t, _SQRT_HALF)
    return np.int32(t >> _S32)


# ---------------------------------------------------------------------------
# Inverse normal CDF: spinn_common src/normal.c (__norminv_rbits)
# ---------------------------------------------------------------------------

# Tables transcribed from spinn_common src/normal.c (commit de627fa6).
# low_values[33]: extreme quantiles as s16.15 (7.0, 4.1695..., ...)
_NORM_LOW = np.array([
    229376, 136628, 131359, 128187, 125892, 124086, 122593, 121318,
    120204, 119213, 118321, 117508, 116762, 116072, 115430, 114830,
    114265, 113733, 113229, 112751, 112295, 111860, 111444, 111045,
    110662, 110294, 109939, 109596, 109265, 108945, 108635, 108334,
    108042,
], dtype=np.int64)
# offset[6] and multiplier[6] for central_approx()
_NORM_OFFSET = np.array([7200, 6272, 4608, 2048, 0, 0], dtype=np.int64)
_NORM_MULT = np.array([32, 16, 8, 6, 6, 0], dtype=np.int64)
# leading_terms[11]
_NORM_LEAD = np.array(
    [98304, 98304, 65536, 65536, 65536, 16, 14, 13, 11, 10, 0], dtype=np.int64)
# polynomials[11][5] (Horner order: highest coefficient first)
_NORM_POLY = np.array([
    [489693536, -966086639, 1048652819, -1202555181, 638185482],
    [510971994, -1008958387, 1097593202, -1269255408, 208850025],
    [535062308, -1057614622, 1153468280, -1347876992, 1901851228],
    [562587223, -1113360216, 1217886707, -1442344496, 1417447081],
    [594357355, -1177895230, 1292890733, -1558625637, 896662126],
    [1364524482, 4157352, 893590920, 482307216, -56131990],
    [1594011413, 34197350, 980366094, 540913971, 14157698],
    [2059946197, 130876674, 1126841309, 628910107, -391651081],
    [669410721, 151375990, 657881394, 208981697, -111730420],
    [135763632, 134215538, 347443147, -134393924, 14235314],
    [0, 0, 0, 0, 0],
], dtype=np.int64)


@njit(cache=True)
def _w32(v):
    """wrap an int64 to the int32 range (kept as int64)."""
    return np.int64(np.int32(v))


@njit(cache=True)
def _lo16(v):
    """the bottom 16 bits of v as a signed int16 (kept as int64)."""
    return np.int64(np.int16(v))


@njit(cache=True)
def _horner_b(row, x):
    """polynomial.h __horner_int_b with the ARM DSP path (SMLAWB, 32-bit)."""
    dx = _lo16(x)
    r = _NORM_POLY[row, 0]
    for k in range(1, 5):
        r = _w32(_NORM_POLY[row, k] + ((r * dx) >> 16))
    return r


@njit(cache=True)
def _round_s32(x, n):
    c = (x >> (n - 1)) & 1
    return _w32(((x >> n) + c) << n)


@njit(cache=True)
def _lo_approx(approx, x):
    r = _horner_b(approx, x)
    r = _round_s32(r, 15)
    return _w32(_NORM_LEAD[approx] + (r >> 16))


@njit(cache=True)
def _mid_approx(approx, x):
    r = _horner_b(approx + 5, x)
    return _w32(r + _w32(x << 14))


@njit(cache=True)
def _tail_approx(approx, p):
    p = p - (1 << (14 - approx))
    p = _w32(p << (approx + 1))
    return _lo_approx(9 - approx, p)


@njit(cache=True)
def _central_approx(approx, p):
    z = (_lo16(p) * _lo16(p)) >> 17          # __smulbb(z, z) >> 17
    z = z - _NORM_OFFSET[5 - approx]
    z = _w32(z * _NORM_MULT[5 - approx])
    z = _w32(z << 1)
    r = _mid_approx(5 - approx, z)
    r = r >> 16
    r = _w32(r + (_NORM_LEAD[10 - approx] << 13))
    return _w32((r * _lo16(p)) >> 16)        # __smulwb(r, p)


@njit(cache=True)
def norminv_rbits(x):
    """``__norminv_rbits``: x is a signed 16-bit value p - 0.5; s16.15 result."""
    x = np.int64(x)
    neg = x < 0
    if x + 32768 <= 31:
        r = _NORM_LOW[x + 32768]
    elif 32767 - x + 1 <= 31:
        r = _NORM_LOW[32767 - x + 1]
    else:
        if x < 0:
            x = -x
        shift = clz32(32768 - x) - 17
        if shift > 4:
            r = _tail_approx(shift, 32768 - x)
        else:
            r = _central_approx(shift + 1, x)
    if neg:
        r = -r
    return np.int32(r)


@njit(cache=True)
def norminv_urt(u):
    """``norminv_urt``: inverse normal CDF of the top 16 bits of uint32 u."""
    s = np.int64(np.int32(np.uint32(u)))
    return norminv_rbits(s >> 16)

