"""Spike encoding of the joint angle and decoding of the readouts (lsm.md §3-§4)."""
import math

import numpy as np
import pytest

from lsm_app import decoding as D
from lsm_app import encoding as E


def poisson_train(rate_hz, seconds, seed=1):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.exponential(1000.0 / rate_hz, int(rate_hz * seconds * 1.2) + 100))
    return t[t < seconds * 1000.0]


def test_a_300_hz_train_decodes_to_300_hz_with_each_kernel():
    t = poisson_train(300.0, 10.0)
    t0, t1 = 0.0, 10_000.0
    win = D.window_rates(t, np.zeros(len(t), int), 1, t0, t1)
    assert abs(win.mean() - 300.0) <= 15.0
    for rate in (D.gaussian_rate(t, t0, t1), D.rectangular_rate(t, t0, t1),
                 D.alpha_rate(t, t0, t1)):
        assert abs(rate[2000:-2000].mean() - 300.0) <= 15.0
    dec = D.AlphaDecoder(1)
    samples, k = [], 0
    for now in np.arange(100.0, 10_000.0, 20.0):          # the 20 ms cycle, causal
        while k < len(t) and t[k] <= now:
            dec.add(0, t[k])
            k += 1
        samples.append(dec.rates(now)[0])
    assert abs(np.mean(samples) - 300.0) <= 15.0


def test_window_rates_count_per_neuron_and_window():
    r = D.window_rates([1.0, 2.0, 25.0, 39.9, 40.0], [0, 1, 1, 1, 0], 2, 0.0, 60.0)
    assert r.tolist() == [[50.0, 50.0], [0.0, 100.0], [50.0, 0.0]]


@pytest.mark.parametrize("rate", [5.0, 50.0, 200.0])
def test_exact_poisson_ticks_give_the_requested_rate(rate):
    rng = np.random.default_rng(2)
    n = len(E.poisson_ticks(rate, 100_000.0, rng, method="exact"))
    want = rate * 100.0
    assert abs(n - want) <= 4 * math.sqrt(want)


@pytest.mark.parametrize("rate", [5.0, 50.0, 200.0])
def test_the_thesis_intervals_give_their_predicted_rate_and_never_drop_a_spike(rate):
    rng = np.random.default_rng(3)
    ticks = E.poisson_ticks(rate, 100_000.0, rng, method="thesis")
    assert (np.diff(ticks) >= 1).all()                     # a zero interval became 1 tick
    want = E.thesis_rate(rate) * 100.0
    assert abs(len(ticks) - want) <= 4 * math.sqrt(want)


def test_the_refractory_variant_is_compensated():
    rng = np.random.default_rng(4)
    rate, t_ref = 80.0, 4.0
    plain = len(E.poisson_ticks(rate, 100_000.0, rng, refractory_ms=t_ref, method="exact"))
    assert plain < 0.8 * rate * 100                         # the refractory period costs spikes
    nominal = E.refractory_compensated_rate(rate, t_ref)
    ticks = E.poisson_ticks(nominal, 100_000.0, rng, refractory_ms=t_ref, method="exact")
    assert abs(len(ticks) - rate * 100) <= 4 * math.sqrt(rate * 100)
    assert np.diff(ticks).min() >= math.floor(t_ref)
    with pytest.raises(ValueError, match="cannot be reached"):
        E.refractory_compensated_rate(300.0, 4.0)


def test_rate_and_population_coding_of_the_angle():
    assert E.angle_to_rate(-1.0, -1.0, 1.0, 10.0, 90.0) == 10.0
    assert E.angle_to_rate(0.0, -1.0, 1.0, 10.0, 90.0) == 50.0
    assert E.angle_to_rate(5.0, -1.0, 1.0, 10.0, 90.0) == 90.0          # clipped
    r = E.tuning_rates(0.25, -1.0, 1.0, n=10, r_max=100.0)
    assert r.argmax() == int(round((0.25 + 1.0) / 2.0 * 9))
    assert r.max() <= 100.0 and r.min() >= 0.0
