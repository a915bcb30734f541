"""Learning from demonstration and the hold-and-release experiment (lsm.md §6;
thesis §6.5, proposed there and never run).

* :func:`demonstration_commands` -- the demonstration: the link moved sinusoidally
  between the joint limits (less the transfer function's margin); the motors follow
  (their set points are the antagonistic pair whose equilibrium is where the link
  should be one motor time constant later);
* :func:`fit_readout` -- the linear readout: reservoir states X (each neuron's rate in
  each 20 ms window, plus a constant) against the readout rates y that the inverse
  transfer function gives for the command of the *next* cycle (the loop applies the
  command computed from window k in cycle k + 1); ridge-regularised least squares, the
  ridge chosen on the demonstration's last fifth and the fit then redone on all of it;
* :func:`readout_controller` -- the trained LSM controller for lsm_app.loop;
* :func:`hold_metrics` -- what the experiment reports: trajectory RMSE against the
  demonstration before the hold and after the release, the post-release peak velocity
  (the replay's "catch-up"), and the phase-free deviation (each sample's distance to
  the nearest point of the demonstrated orbit in (angle, velocity), velocity scaled by
  the demonstration's angular frequency), since a controller that resumes smoothly
  is late by the hold and a time-aligned RMSE counts that lateness as error.
"""
import math

import numpy as np

from lsm_app.arm import transfer

RATE_REF = 20.0       # lsm_app.arm.transfer's defaults: x = x_mid + gain (r - rate_ref)
GAIN = 0.0004
MARGIN = math.radians(5)
RIDGES = tuple(10.0 ** k for k in range(0, 9))


def antagonist_table(arm, n=401):
    """(angles, delta): the equilibrium angle of the pair (x_mid + d, x_mid - d)."""
    x_mid = arm.p.x_max / 2
    d = np.linspace(-x_mid, x_mid, n)
    th = np.array([arm.equilibrium(x_mid + v, x_mid - v) for v in d])
    return th, d


def pair_for(theta, table, x_mid):
    th, d = table
    v = float(np.interp(theta, th, d))
    return np.array([x_mid + v, x_mid - v])


def demo_angle(t_s, arm, period_s, amplitude=None):
    p = arm.p
    amp = amplitude if amplitude is not None else (p.theta_max - MARGIN - math.radians(5))
    return amp * math.sin(2 * math.pi * t_s / period_s)


def demonstration_commands(arm, cycles, period_s=4.0, amplitude=None, cycle_ms=20,
                           lead_s=None):
    """One command per cycle: the pair whose equilibrium is the demonstrated angle
    ``lead_s`` (default the motors' time constant) after the cycle's middle."""
    table = antagonist_table(arm)
    lead = arm.p.tau_motor if lead_s is None else lead_s
    x_mid = arm.p.x_max / 2
    return np.array([pair_for(demo_angle((k + 0.5) * cycle_ms / 1000 + lead, arm, period_s,
                                         amplitude), table, x_mid) for k in range(cycles)])


def demonstration_target(arm, period_s=4.0, amplitude=None, cycle_ms=20, lead_s=None):
    """target(window): the demonstrated angle when the command computed from that
    window acts (one cycle later, plus the motors' lead) -- what the
    ``tuning+target`` encoder encodes."""
    lead = arm.p.tau_motor if lead_s is None else lead_s
    return lambda w: demo_angle((w + 1.5) * cycle_ms / 1000 + lead, arm, period_s, amplitude)


def inverse_transfer(x, arm, rate_ref=RATE_REF, gain=GAIN):
    """Readout rates that make :func:`lsm_app.arm.transfer` command ``x`` (inside the
    joint-limit margin, where the transfer is linear)."""
    return rate_ref + (np.asarray(x, np.float64) - arm.p.x_max / 2) / gain


def _ridge(X, Y, lam):
    xm, ym = X.mean(0), Y.mean(0)
    Xc = X - xm
    # the dual form: M windows << N neurons
    K = Xc @ Xc.T
    a = np.linalg.solve(K + lam * np.eye(len(K)), Y - ym)
    W = Xc.T @ a
    b = ym - xm @ W
    return W, b


def fit_readout(states, commands, arm, ridges=RIDGES, skip=10):
    """(W, b, info): readout rates = states @ W + b, trained to give the command of the
    next cycle. ``skip`` windows at the start (the reservoir settling) are left out."""
    X = np.asarray(states, np.float64)[skip:-1]
    Y = inverse_transfer(np.asarray(commands)[skip + 1:], arm)
    cut = int(len(X) * 0.8)
    errs = {}
    for lam in ridges:
        W, b = _ridge(X[:cut], Y[:cut], lam)
        errs[lam] = float(np.sqrt(np.mean((X[cut:] @ W + b - Y[cut:]) ** 2)))
    best = min(errs, key=errs.get)
    W, b = _ridge(X, Y, best)
    fit = float(np.sqrt(np.mean((X @ W + b - Y) ** 2)))
    return W, b, dict(ridge=best, validation_rmse_hz=errs[best], train_rmse_hz=fit,
                      validation=errs, windows=len(X))


def readout_controller(W, b, arm):
    """The trained LSM: readout rates = state @ W + b -> transfer -> motors."""
    return lambda k, s, ro, th, a: transfer(s @ W + b, a, rate_ref=RATE_REF, gain=GAIN,
                                            margin=MARGIN)


def orbit_deviation(theta, omega, demo_theta, demo_omega, w):
    """Each sample's distance (rad) to the nearest demonstrated (theta, omega / w)."""
    dt = np.asarray(demo_theta)[None, :]
    do = np.asarray(demo_omega)[None, :] / w
    d = np.sqrt((np.asarray(theta)[:, None] - dt) ** 2
                + (np.asarray(omega)[:, None] / w - do) ** 2)
    return d.min(1)


def hold_metrics(theta_ms, demo_theta_ms, hold_ms, release_ms, period_s, window_ms=2000):
    """The hold-and-release figures of one trial (angles in rad, one per ms, time-aligned
    with the demonstration; the hold from ``hold_ms`` to ``release_ms``)."""
    th = np.asarray(theta_ms)
    demo = np.asarray(demo_theta_ms)[:len(th)]
    om = np.gradient(th) * 1000.0
    dom = np.gradient(demo) * 1000.0
    w = 2 * math.pi / period_s
    before = slice(max(0, hold_ms - window_ms), hold_ms)
    after = slice(release_ms, min(len(th), release_ms + window_ms))
    rmse = lambda s: float(np.sqrt(np.mean((th[s] - demo[s]) ** 2)))      # noqa: E731
    orbit = orbit_deviation(th[after][::5], om[after][::5], demo[::5], dom[::5], w)
    orbit_b = orbit_deviation(th[before][::5], om[before][::5], demo[::5], dom[::5], w)
    return dict(rmse_before_deg=math.degrees(rmse(before)),
                rmse_after_deg=math.degrees(rmse(after)),
                orbit_before_deg=math.degrees(float(orbit_b.mean())),
                orbit_after_deg=math.degrees(float(orbit.mean())),
                peak_velocity_after_dps=math.degrees(float(np.abs(om[after][:500]).max())),
                peak_velocity_demo_dps=math.degrees(float(np.abs(dom).max())))
