"""Stability of the reservoir (lsm.md §2; thesis §6.4.1, Fig. 6.13).

* :func:`weight_matrix` -- the dense N x N matrix J (post x pre, nA) of a reservoir
  drawn as the network is (p = 0.05 for every E/I pair, normal weights of sd
  sqrt(1/N) clipped to their sign, inhibitory columns negative);
* :func:`spectral_radius` and :func:`rajan_abbott_radius` -- the measured radius of
  J's eigenvalues (its largest |lambda|) against Rajan and Abbott's (2006) prediction
  ``sqrt(1 + f muE^2 + (1 - f) muI^2)``, with the means in the normalised units of
  their model (the mean connection strength times sqrt(N));
* :func:`sparse_radius` -- the radius this sparse, non-zero-mean J actually has: the
  larger of the bulk ``sqrt(N (f varE + (1 - f) varI))`` (per-entry variances of a
  connection drawn with probability p) and the outlier ``N p (f muE - (1 - f) muI)`` of
  the mean structure (it vanishes when the columns balance);
* :func:`stability_network` -- the reservoir with its 10 inputs driven by Poisson
  spikes for the stimulus only (40 ms, a spike array), the mean weights of a setting;
* :func:`verdict` -- stable when the reservoir's last spike comes within
  ``settle_ms`` (60 ms: silent by 100 ms after a 40 ms stimulus, as the thesis
  watched it) of the stimulus' end.

:data:`FIG_6_13` are the thesis' settings at N = 200: mean E weight 0.2, 0.8, 1.4,
2.0 nA with a mean inhibitory weight of 0.8 nA (only the first is stable there), and
the inhibition-stabilised one (mean inhibitory 4 x excitatory). The thesis does not say
at which excitatory mean it raised inhibition; at 0.8 nA (inhibitory 3.2) the reservoir
here is stable, at 1.4 (5.6) it falls silent only at ~150 ms and at 2.0 (8.0) not at all
(docs/lsm.md), so FIG_6_13 takes 0.8.
"""
import math

import numpy as np

from host_tools.network import (Distribution, FixedProbability, Network, Population,
                                Projection)
from lsm_app.encoding import poisson_ticks

STIMULUS_MS = 40.0
SETTLE_MS = 60.0
INPUT_RATE_HZ = 50.0
#: (label, mean E weight nA, mean I weight nA) at N = 200
FIG_6_13 = [("E 0.2 / I 0.8", 0.2, 0.8), ("E 0.8 / I 0.8", 0.8, 0.8),
            ("E 1.4 / I 0.8", 1.4, 0.8), ("E 2.0 / I 0.8", 2.0, 0.8),
            ("E 0.8 / I 3.2 (inhibition-stabilised)", 0.8, 3.2)]
#: the thesis' expectation for each setting
THESIS_STABLE = [True, False, False, False, True]


def sizes(n, f=0.8):
    ne = int(round(f * n))
    return ne, n - ne


def weight_matrix(n, mu_e, mu_i, p=0.05, f=0.8, seed=1):
    """J[post, pre] in nA: an entry per connection drawn with probability p, normal
    (mean mu, sd sqrt(1/N)) clipped at 0, inhibitory columns negated."""
    rng = np.random.default_rng(seed)
    ne, _ = sizes(n, f)
    sd = math.sqrt(1.0 / n)
    conn = rng.random((n, n)) < p
    w = rng.normal(0.0, sd, (n, n))
    w[:, :ne] += mu_e
    w[:, ne:] += mu_i
    w = np.clip(w, 0.0, None) * conn
    w[:, ne:] *= -1.0
    return w


def spectral_radius(j):
    return float(np.abs(np.linalg.eigvals(j)).max())


def rajan_abbott_radius(n, mu_e, mu_i, p=0.05, f=0.8):
    """sqrt(1 + f muE^2 + (1 - f) muI^2) with mu = (mean entry of a column type) x
    sqrt(N) (the mean entry is p x the mean weight)."""
    me, mi = p * mu_e * math.sqrt(n), p * mu_i * math.sqrt(n)
    return math.sqrt(1.0 + f * me ** 2 + (1.0 - f) * mi ** 2)


def sparse_radius(n, mu_e, mu_i, p=0.05, f=0.8):
    sd2 = 1.0 / n

    def var(mu):
        return p * (mu * mu + sd2) - (p * mu) ** 2
    bulk = math.sqrt(n * (f * var(mu_e) + (1.0 - f) * var(mu_i)))
    outlier = abs(n * p * (f * mu_e - (1.0 - f) * mu_i))
    return max(bulk, outlier)


def stability_network(n, mu_e, mu_i, seed=1, stimulus_ms=STIMULUS_MS,
                      input_rate_hz=INPUT_RATE_HZ, model="lif"):
    """The reservoir of ``n`` (80 % E) with mean weights mu_e / mu_i (nA, sd
    sqrt(1/N)), p = 0.05, its 10 inputs (p_in = 0.3 sqrt(200 / N), 3 nA) spiking as
    Poisson trains for ``stimulus_ms`` only."""
    ne, ni = sizes(n)
    rng = np.random.default_rng([seed, 7])
    times = [[float(t) for t in poisson_ticks(input_rate_hz, stimulus_ms, rng)]
             for _ in range(10)]
    sd = math.sqrt(1.0 / n)
    p_in = min(1.0, 0.3 * math.sqrt(200.0) / math.sqrt(n))
    pops = [Population("inp", "array", 10, spike_times=times),
            Population("exc", model, ne, record={"spikes": "all"}),
            Population("inh", model, ni, record={"spikes": "all"})]
    projs = [Projection("inp", post, FixedProbability(p_in), 3.0) for post in ("exc", "inh")]
    for pre, mu, receptor in (("exc", mu_e, "excitatory"), ("inh", mu_i, "inhibitory")):
        for post in ("exc", "inh"):
            projs.append(Projection(pre, post, FixedProbability(0.05),
                                    Distribution("normal", {"mu": mu, "sigma": sd}),
                                    receptor=receptor))
    return Network(pops, projs, seed=seed).validate()


def verdict(spike_times_ms, stimulus_ms=STIMULUS_MS, settle_ms=SETTLE_MS):
    """(stable, last spike ms or None): stable when nothing fires after stimulus end +
    ``settle_ms``."""
    t = np.asarray(spike_times_ms, np.float64)
    last = float(t.max()) if t.size else None
    return (last is None or last <= stimulus_ms + settle_ms), last


def run_setting(conn, machine, n, label, mu_e, mu_i, app_id, ticks=300):
    """Run one setting on the board (fast pacing) and return its table row: spikes,
    last spike, verdict, and J's measured, sparse and Rajan-Abbott radii."""
    from spinn_emu.protocol import regions as L
    from host_tools import application as app
    from host_tools import controller as ctl
    from host_tools.mapping import map_network
    m = map_network(stability_network(n, mu_e, mu_i), machine, run_ticks=ticks,
                    pacing=L.PACING_FAST)
    cores = app.load(conn, m, app_id)
    app.run(conn, m, app_id, cores, ticks)
    sp = np.concatenate([app.spikes(conn, m, "exc"), app.spikes(conn, m, "inh")])
    ctl.stop_application(conn, app_id)
    times = sp[:, 1] if len(sp) else []
    stable, last = verdict(times)
    ev = np.linalg.eigvals(weight_matrix(n, mu_e, mu_i))
    return dict(label=label, n=n, mu_e=mu_e, mu_i=mu_i, eigenvalues=ev,
                radius=sparse_radius(n, mu_e, mu_i), measured=float(np.abs(ev).max()),
                rajan_abbott=rajan_abbott_radius(n, mu_e, mu_i), stimulus_ms=STIMULUS_MS,
                n_ticks=ticks, spike_times=times, spikes=len(sp), last=last, stable=stable,
                verdict=("stable" if stable else "unstable")
                + (f", last spike {last:.0f} ms" if last is not None else ""))
