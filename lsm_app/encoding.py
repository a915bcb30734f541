"""The joint angle to input spikes (lsm.md §3; thesis §6.3).

* :func:`angle_to_rate` -- rate coding: the angle between the joint limits maps
  linearly onto [r_min, r_max] Hz;
* :func:`tuning_rates` -- beyond the thesis: population coding, Gaussian tuning curves
  of the input neurons spread evenly over the joint range (as Nengo encodes);
* :func:`poisson_ticks` -- spike ticks of a Poisson train with the thesis' corrected
  intervals (exponential with rate r, i.e. mean 1/r; an interval that rounds down to 0
  ticks becomes 1 tick instead of being dropped), or ``method="exact"``: cumulative
  exponential times floored to ticks (several spikes in a tick are kept), whose mean
  rate is exactly r;
* the refractory variant (``refractory_ms``): intervals are drawn again until longer
  than the refractory period; :func:`refractory_compensated_rate` gives the nominal
  rate that makes the effective rate the requested one (an exponential is memoryless,
  so the kept intervals are refractory + Exp(nominal): mean 1/r needs nominal
  r / (1 - r t_ref)).
"""
import math

import numpy as np


def angle_to_rate(angle, lo, hi, r_min=0.0, r_max=100.0):
    """Linear rate coding of ``angle`` (clipped to [lo, hi])."""
    a = np.clip((np.asarray(angle, np.float64) - lo) / (hi - lo), 0.0, 1.0)
    return r_min + a * (r_max - r_min)


def tuning_rates(angle, lo, hi, n=10, r_max=100.0, width=None):
    """Rates of ``n`` inputs with Gaussian tuning curves centred evenly over [lo, hi]
    (width: the curves' sigma, default the spacing of the centres)."""
    centres = np.linspace(lo, hi, n)
    sigma = width if width is not None else (hi - lo) / max(n - 1, 1)
    a = float(np.clip(angle, lo, hi))
    return r_max * np.exp(-0.5 * ((a - centres) / sigma) ** 2)


def refractory_compensated_rate(rate_hz, refractory_ms):
    """The nominal rate whose refractory train fires at ``rate_hz``."""
    t_ref = refractory_ms / 1000.0
    if rate_hz <= 0:
        return 0.0
    if rate_hz * t_ref >= 1.0:
        raise ValueError(f"{rate_hz} Hz cannot be reached with a {refractory_ms} ms "
                         "refractory period")
    return rate_hz / (1.0 - rate_hz * t_ref)


def poisson_ticks(rate_hz, duration_ms, rng, dt_ms=1.0, refractory_ms=0.0, method="thesis",
                  t0_ms=0.0):
    """Spike ticks (int, sorted; repeated for several spikes in a tick with
    ``method="exact"``) of one source over ``duration_ms`` from ``t0_ms``."""
    if rate_hz <= 0:
        return np.zeros(0, np.int64)
    mean_ms = 1000.0 / rate_hz
    n_guess = int(duration_ms / mean_ms * 1.5 + 20)
    out, t = [], 0.0
    while True:
        isi = rng.exponential(mean_ms, n_guess)
        if refractory_ms > 0:
            bad = isi <= refractory_ms
            while bad.any():                      # draw again until longer
                isi[bad] = rng.exponential(mean_ms, int(bad.sum()))
                bad = isi <= refractory_ms
        if method == "thesis":
            ticks = np.maximum(1, np.floor(isi / dt_ms)).astype(np.int64)
            cum = t + np.cumsum(ticks)
            out.append(cum[cum < duration_ms / dt_ms])
            t = float(cum[-1])
            if t >= duration_ms / dt_ms:
                break
        elif method == "exact":
            cum = t + np.cumsum(isi)
            out.append(np.floor(cum[cum < duration_ms] / dt_ms).astype(np.int64))
            t = float(cum[-1])
            if t >= duration_ms:
                break
        else:
            raise ValueError(f"method {method!r}: 'thesis' or 'exact'")
    ticks = np.concatenate(out) if out else np.zeros(0, np.int64)
    return ticks.astype(np.int64) + int(round(t0_ms / dt_ms))


def thesis_rate(rate_hz, dt_ms=1.0):
    """The mean rate the thesis method actually gives for nominal ``rate_hz`` (its
    intervals are floor(X) ticks, 0 -> 1, X exponential with mean 1000/r ms):
    E[ticks] = 1/(e^(1/mu) - 1) + (1 - e^(-1/mu)), mu the mean in ticks."""
    if rate_hz <= 0:
        return 0.0
    mu = 1000.0 / rate_hz / dt_ms
    mean_ticks = 1.0 / math.expm1(1.0 / mu) + (1.0 - math.exp(-1.0 / mu))
    return 1000.0 / (mean_ticks * dt_ms)


class PoissonEncoder:
    """Live Poisson trains of ``n`` inputs whose rates change from window to window
    (the ROS-SpiNNaker bridge's Poisson source with the thesis' fixes): each input
    keeps its next spike tick across windows; an interval is drawn with the input's
    rate at the time it is drawn (``method="thesis"``: floor(Exp(1/r)) ticks, 0 -> 1;
    with ``refractory_ms`` intervals are drawn again until longer than it, and the
    rate asked for is raised by :func:`refractory_compensated_rate` so the train fires
    at it)."""

    def __init__(self, n, rng, refractory_ms=0.0, dt_ms=1.0):
        self.n = n
        self.rng = rng
        self.refractory_ms = refractory_ms
        self.dt_ms = dt_ms
        self.next = np.full(n, -1, np.int64)       # next spike tick; -1: none drawn

    def _interval(self, rate_hz):
        mean_ms = 1000.0 / rate_hz
        while True:
            isi = self.rng.exponential(mean_ms)
            if isi > self.refractory_ms:
                return max(1, int(math.floor(isi / self.dt_ms)))

    def window(self, rates_hz, t0, ticks):
        """{tick: [input ids]} of the window [t0, t0 + ticks) at ``rates_hz``."""
        rates = np.asarray(rates_hz, np.float64)
        if self.refractory_ms > 0:
            rates = np.array([refractory_compensated_rate(r, self.refractory_ms)
                              for r in rates])
        out = {}
        end = t0 + ticks
        for i in range(self.n):
            r = rates[i]
            if r <= 0:
                self.next[i] = -1
                continue
            if self.next[i] < t0:               # none pending (or the rate was 0)
                self.next[i] = t0 + self._interval(r) - 1
            while self.next[i] < end:
                out.setdefault(int(self.next[i]), []).append(i)
                self.next[i] += self._interval(r)
        return out
