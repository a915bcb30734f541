"""Unit tests of the fixed-point helpers against the worked examples of
shared/spec/chip-and-kernels.md §3.3 and tests/golden/README.md §2."""
import math
from statistics import NormalDist

import numpy as np
import pytest

from spinn_emu.core.kernels import fixed as F
from spinn_emu.core.kernels.exp_synapse import exp_decay_and_init
from spinn_emu.core.kernels.izk import MAGIC_MULTIPLIER, SIMPLE_TQ_OFFSET
from spinn_emu.core.kernels.lif import lif_ceil_accum

ONE = 1 << 15
INT32_MAX = 0x7FFFFFFF


# ---------------------------------------------------------------- basic ops

def test_mul_k_floor_and_wrap():
    # golden README §2 edge cases
    assert F.mul_k(-1, ONE // 2) == -1
    assert F.mul_k(-3, ONE // 2) == -2
    assert F.mul_k(INT32_MAX, INT32_MAX) == -131072
    assert F.mul_k(3 * ONE, 2 * ONE) == 6 * ONE
    # floor, not round-to-nearest: 0.75 * 2^-15 -> 0
    assert F.mul_k(3, ONE * 3 // 4 // 3) == 0


def test_mul_k_matches_int64_reference():
    rng = np.random.default_rng(1)
    a = rng.integers(-2**31, 2**31, 2000)
    b = rng.integers(-2**31, 2**31, 2000)
    for x, y in zip(a.tolist(), b.tolist()):
        want = F.to_signed32(((x * y) >> 15) & 0xFFFFFFFF)
        assert F.mul_k(x, y) == want


def test_add_wraps_and_half():
    assert F.add_k(INT32_MAX, 1) == -2**31
    assert F.sub_k(-2**31, 1) == INT32_MAX
    assert F.neg_k(-2**31) == -2**31
    assert F.half_k(-3) == -2
    assert F.mul_k_int(3, 1000) == 3000
    assert F.mul_k_int(2**30, 4) == 0


def test_decay_helpers():
    assert F.decay_s1615(ONE, 0xFFFFFFFF) == ONE - 1
    assert F.decay_s1615(-ONE, 0x80000000) == -ONE // 2
    assert F.decay_s1615(-1, 1) == -1           # floor
    # init for tau_s = 5: decay_s1615_to_u032(5.0k, 1.0ulr - decay)
    assert F.decay_s1615_to_u032(5 * ONE, 0xFFFFFFFF - 3516490311) == 3892384920


def test_kdivk_kdivui():
    assert F.kdivk(ONE, 20 * ONE) == 1638          # 0.0499878
    assert F.kdivk(20 * ONE, ONE) == 655360        # R = 20/1
    assert F.kdivk(3277, ONE) == 3277              # tau_refrac 0.1 / 1 ms
    assert F.kdivk(ONE, 3 * ONE) == 10922          # truncating
    assert F.kdivui(ONE, 1) == ONE
    assert F.kdivui(ONE, 3) == 10922


def test_lif_ceil():
    assert lif_ceil_accum(3277) == 1
    assert lif_ceil_accum(2 * ONE) == 2
    assert lif_ceil_accum(2 * ONE + 1) == 3
    assert lif_ceil_accum(0) == 0


def test_roundk_and_conversions():
    assert F.roundk(ONE + ONE // 2, 15) == 2 * ONE        # half rounds up
    assert F.roundk(ONE + ONE // 2 - 1, 15) == ONE
    assert F.roundk(-ONE - ONE // 2, 15) == -ONE          # half up (toward +inf)
    assert F.k_to_uint(5 * ONE + 123) == 5
    assert F.smul_ulr(0xFFFFFFFF, 0xFFFFFFFF) == 0xFFFFFFFE
    assert F.smul_ulr(0x80000000, 0x80000000) == 0x40000000
    assert F.clz32(1) == 31 and F.clz32(0x80000000) == 0 and F.clz32(0) == 32


# ---------------------------------------------------------------- exp

def test_exp_tc_examples():
    assert F.expk(-F.kdivk(ONE, 20 * ONE)) == 31170
    assert F.expk(-F.kdivk(ONE, 10 * ONE)) == 29650


@pytest.mark.parametrize("tau, decay, init", [
    (5, 3516490311, 3892384920),
    (1, 1580030169, 2714937126),
    (10, 3886339153, 4086281420),
])
def test_decay_init_examples(tau, decay, init):
    d, k = exp_decay_and_init(tau * ONE, ONE, 1)
    assert (int(d), int(k)) == (decay, init)


def test_expk_saturation_and_special_values():
    assert F.expk(0) == ONE
    assert F.expk(363409) == INT32_MAX
    assert F.expk(-340696) == 0
    assert F.expulr(0) == 0                       # exp(0) = 2^32 does not fit
    assert F.expulr(-340696) == 0
    assert F.expulr(363409) == INT32_MAX


def test_expk_accuracy_over_range():
    for n in range(-340695, 363408, 997):
        got = int(F.expk(n))
        want = math.exp(n / ONE) * ONE
        assert abs(got - want) <= 2 + want * 2e-6, n


def test_expulr_accuracy():
    for n in range(-340695, 0, 313):
        got = int(F.expulr(n))
        want = math.exp(n / ONE) * 2**32
        assert abs(got - want) <= 8 + want * 2e-6, n


def test_poisson_exp_minus_lambda_examples():
    # golden poisson constants: exp(-lambda) as u0.32 = expk(-lambda) << 17
    assert (int(F.expk(-983)) << 17) == 4167958528     # 30 Hz
    assert (int(F.expk(-9830)) << 17) == 3181772800    # 300 Hz
    assert int(F.expk(-163839)) == 220                 # lambda ~ 5 -> 220/32768


# ---------------------------------------------------------------- sqrt

def test_sqrtk_examples():
    assert F.sqrtk(655359) == 146542                   # sqrt(19.99997)
    assert F.sqrtk(4 * ONE) == 2 * ONE
    assert F.sqrtk(ONE) == ONE
    assert F.sqrtk(0) == 0
    assert F.sqrtk(-5) == 0
    assert F.sqrtk(100 * ONE) == 10 * ONE


def test_sqrtk_close_to_exact():
    xs = list(range(1, 5000)) + list(range(5000, 2**31 - 1, 104729))
    for x in xs:
        exact = math.isqrt(x << 15)        # floor(sqrt(x / 2^15) * 2^15)
        assert abs(int(F.sqrtk(x)) - exact) <= 1, x


# ---------------------------------------------------------------- normal

def test_norminv_symmetry_monotone_and_accuracy():
    nd = NormalDist()
    vals = [int(F.norminv_rbits(x)) for x in range(-32768, 32768)]
    assert vals[32768] == 0                             # x = 0 -> 0
    assert vals[0] == -7 * ONE                          # the -7.0 clamp
    # non-decreasing over the whole input range
    assert all(a <= b for a, b in zip(vals, vals[1:]))
    for x in range(-32736, 32737, 7):
        if x == 0:
            continue
        # odd symmetry away from the tabulated extremes
        assert vals[x + 32768] == -vals[-x + 32768]
    for x in range(-32700, 32701, 37):
        p = (x + 32768) / 65536.0
        want = nd.inv_cdf(p)
        assert abs(vals[x + 32768] / ONE - want) < 2e-3, x


def test_norminv_urt_uses_top_16_bits():
    assert F.norminv_urt(0x80000000) == -7 * ONE
    assert F.norminv_urt(0x0000FFFF) == 0
    assert F.norminv_urt(0xC0000000) == F.norminv_rbits(-16384)


# ---------------------------------------------------------------- literals and encoders

def test_c_literals_truncate():
    assert SIMPLE_TQ_OFFSET == 60620 == int(1.85 * ONE)
    assert MAGIC_MULTIPLIER == 1311
    assert F.ULR_ONE == 0xFFFFFFFF


def test_host_encoders():
    assert F.s1615(0.1) == 3277          # tau_refrac 0.1 (host rounds; C literal 0.1k = 3276)
    assert F.s1615(0.02) == 655
    assert F.s1615(-65.0) == -2129920
    assert F.s1615(1.85) == 60621        # host half-even vs C literal truncation 60620
    assert F.u032(0.001) == 4294967
    assert F.u1616(1.0) == 65536
    assert F.u3232(30.0) == 30 << 32
    assert F.u3232(0.5) == 1 << 31
    # half-even on the decimal string: 0.5 LSB cases
    assert F.s1615(1.5 / ONE) == 2 and F.s1615(2.5 / ONE) == 2
    with pytest.raises(ValueError):
        F.s1615(70000.0)
    assert F.to_signed32(0xFFFFFFFF) == -1
    assert F.from_s1615(0xFFFF8000) == -1.0
