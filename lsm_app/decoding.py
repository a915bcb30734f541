"""Readout spikes to rates (lsm.md §4; thesis §5.2.2, §6.6).

* :func:`window_rates` -- mean rate of each neuron in consecutive windows (20 ms: the
  thesis' NEST loop cycle, chosen to match the HBP Neurorobotics Platform);
* :class:`AlphaDecoder` -- causal and live: each neuron's last ``fifo`` spikes (10 in
  the thesis) weighted by the alpha kernel ``f(x) = a x e^(2 - a x)``, x the time since
  the spike in ms (a = 0.3), scaled to Hz;
* :func:`gaussian_rate` / :func:`rectangular_rate` -- offline, non-causal kernels for
  comparison (thesis Table 6.3: a 300 Hz train decodes to 314.0 rectangular, 310.4
  Gaussian sigma 4 ms, 311.7 alpha).

Spike times are in ms (floats or ticks).
"""
import math
from collections import deque

import numpy as np

ALPHA = 0.3                 # 1/ms
FIFO = 10                   # spikes kept per neuron
WINDOW_MS = 20.0


def window_rates(times_ms, ids, n_neurons, t0_ms, t1_ms, window_ms=WINDOW_MS):
    """(n_windows, n_neurons) mean rates in Hz of the windows [t0 + k w, t0 + (k+1) w)."""
    n_win = int(math.floor((t1_ms - t0_ms) / window_ms + 1e-9))
    out = np.zeros((max(n_win, 0), n_neurons))
    t = np.asarray(times_ms, np.float64)
    i = np.asarray(ids, np.int64)
    k = np.floor((t - t0_ms) / window_ms).astype(np.int64)
    sel = (k >= 0) & (k < n_win) & (i >= 0) & (i < n_neurons)
    np.add.at(out, (k[sel], i[sel]), 1.0)
    return out * (1000.0 / window_ms)


def alpha_kernel(x_ms, alpha=ALPHA):
    """``alpha x e^(2 - alpha x)`` for x >= 0 (0 before the spike); its integral is
    e^2 / alpha ms."""
    x = np.asarray(x_ms, np.float64)
    return np.where(x >= 0, alpha * x * np.exp(2.0 - alpha * x), 0.0)


class AlphaDecoder:
    """Causal alpha-kernel rates of ``n`` neurons from their last ``fifo`` spikes."""

    def __init__(self, n, alpha=ALPHA, fifo=FIFO):
        self.alpha = alpha
        self.spikes = [deque(maxlen=fifo) for _ in range(n)]
        self.scale = 1000.0 * alpha / math.e ** 2      # kernel integral -> 1 spike = 1 Hz s

    def add(self, neuron, t_ms):
        self.spikes[neuron].append(float(t_ms))

    def add_many(self, ids, times_ms):
        for i, t in zip(ids, times_ms):
            self.spikes[int(i)].append(float(t))

    def rates(self, t_ms):
        """Each neuron's rate in Hz at time ``t_ms`` (spikes after it are ignored)."""
        out = np.zeros(len(self.spikes))
        for n, q in enumerate(self.spikes):
            if q:
                x = t_ms - np.fromiter(q, np.float64, len(q))
                out[n] = self.scale * float(alpha_kernel(x, self.alpha).sum())
        return out


def _binned(times_ms, t0, t1, dt):
    n = int(round((t1 - t0) / dt))
    b = np.zeros(n)
    k = np.floor((np.asarray(times_ms, np.float64) - t0) / dt).astype(np.int64)
    k = k[(k >= 0) & (k < n)]
    np.add.at(b, k, 1.0)
    return b


def gaussian_rate(times_ms, t0, t1, sigma_ms=4.0, dt=0.1):
    """Offline: the spike train convolved with a Gaussian (sigma in ms) scaled to Hz
    (thesis: the kernel's integral times dt, inverted); one value per ``dt``."""
    b = _binned(times_ms, t0, t1, dt)
    half = int(math.ceil(4 * sigma_ms / dt))
    n = np.arange(-half, half + 1) * dt
    g = np.exp(-n ** 2 / (2 * sigma_ms ** 2))
    return np.convolve(b, g, mode="same") * (1000.0 / (g.sum() * dt))


def rectangular_rate(times_ms, t0, t1, width_ms=WINDOW_MS, dt=0.1):
    """Offline: spikes in a sliding ``width_ms`` window, in Hz, one value per ``dt``."""
    b = _binned(times_ms, t0, t1, dt)
    w = np.ones(int(round(width_ms / dt)))
    return np.convolve(b, w, mode="same") * (1000.0 / width_ms)


def alpha_rate(times_ms, t0, t1, alpha=ALPHA, dt=0.1):
    """Offline: the train convolved with the (causal) alpha kernel, in Hz."""
    b = _binned(times_ms, t0, t1, dt)
    x = np.arange(0, int(math.ceil(40.0 / alpha / dt))) * dt
    f = alpha_kernel(x, alpha)
    return np.convolve(b, f)[:len(b)] * (1000.0 / (f.sum() * dt))
