"""The thesis' learning experiment, end to end on a board (lsm.md §6):

1. **demonstration**: the link moved sinusoidally between the joint limits (period
   ``period_s``) for ``demo_periods`` periods while the LSM runs in the loop, its
   reservoir state recorded every 20 ms window;
2. **training**: the linear readout by ridge-regularised least squares
   (:func:`lsm_app.learning.fit_readout`);
3. **tracking**: the trained LSM in closed loop for ``track_s`` seconds against the
   demonstrated trajectory, and the fixed zero command for the same time;
4. **hold and release**: the link held still for ``hold_s`` after ``free_s`` of
   running, then released and watched for ``after_s`` -- once with the recorded
   commands replayed, once with the trained LSM in control.

Everything runs on the board in one loaded application, one cycle at a time
(lockstep, deterministic) or paced in real time; :func:`run` returns the figures and
the traces for the plots.
"""
import math
import time

import numpy as np

from lsm_app import learning as LR
from lsm_app import loop
from lsm_app.arm import Arm

CYCLE_S = loop.CYCLE_MS / 1000.0


def phase_ref(demo_period_theta, k0, n_ms):
    """The demonstrated angle (one recorded period, phase 0 at window 0) for the ms
    from window ``k0`` on."""
    per_ms = len(demo_period_theta)
    idx = (k0 * loop.CYCLE_MS + np.arange(n_ms)) % per_ms
    return np.asarray(demo_period_theta)[idx]


def run(board, *, period_s=4.0, demo_periods=3, track_s=5.0, free_s=1.0, hold_s=2.0,
        after_s=3.0, encoding="tuning+target", seed=1, progress=lambda t: None):
    arm = Arm()
    enc = loop.Encoder(arm, kind=encoding, rng=np.random.default_rng(seed))
    per = int(round(period_s / CYCLE_S))
    cmds = LR.demonstration_commands(arm, per, period_s=period_s)
    target = LR.demonstration_target(arm, period_s) if encoding == "tuning+target" else None
    out = dict(period_s=period_s, encoding=encoding, n=board.n_reservoir,
               mode="real time" if board.realtime else "lockstep")
    t0 = time.monotonic()

    progress(f"demonstration: {demo_periods} periods of {period_s:g} s")
    demo = loop.run_loop(board, arm, loop.replay_controller(cmds, 0), demo_periods * per, enc,
                         first_command=cmds[0], target=target, progress=progress)
    th = np.asarray(demo.theta_ms)
    ref_period = th[(demo_periods - 1) * per * loop.CYCLE_MS:demo_periods * per * loop.CYCLE_MS]
    out["demo"] = demo
    out["reservoir_rate_hz"] = float(np.mean(demo.n_spikes) / board.n_reservoir / CYCLE_S)

    progress("training the readout (ridge least squares)")
    W, b, info = LR.fit_readout(demo.states, demo.command, arm)
    out["fit"] = info
    out["readout"] = (W, b)
    out["ref_period"] = ref_period
    lsm = LR.readout_controller(W, b, arm)

    def first(log):
        return lsm(board.k - 1, log.states[-1], None, 0.0, arm)

    progress(f"tracking: the trained LSM in closed loop for {track_s:g} s")
    k0 = board.k
    n_track = int(round(track_s / CYCLE_S))
    track = loop.run_loop(board, arm, lsm, n_track, enc, first_command=first(demo),
                          target=target, progress=progress)
    ref = phase_ref(ref_period, k0, len(track.theta_ms))
    t_lsm = np.asarray(track.theta_ms)
    out["track"] = dict(theta=t_lsm, ref=ref,
                        rmse_deg=math.degrees(float(np.sqrt(np.mean((t_lsm - ref) ** 2)))))

    k1 = board.k
    zero = loop.run_loop(board, arm, loop.zero_controller(arm), n_track, enc,
                         first_command=loop.zero_controller(arm)(0, None, None, 0, arm),
                         target=target)
    ref_z = phase_ref(ref_period, k1, len(zero.theta_ms))
    t_zero = np.asarray(zero.theta_ms)
    out["zero"] = dict(theta=t_zero, ref=ref_z,
                       rmse_deg=math.degrees(float(np.sqrt(np.mean((t_zero - ref_z) ** 2)))))
    out["limits_deg"] = (math.degrees(arm.p.theta_min), math.degrees(arm.p.theta_max))
    out["max_abs_deg"] = math.degrees(float(np.abs(np.concatenate([t_lsm, t_zero])).max()))

    hold_c, rel_c = int(round(free_s / CYCLE_S)), int(round((free_s + hold_s) / CYCLE_S))
    n_trial = int(round((free_s + hold_s + after_s) / CYCLE_S))
    events = {hold_c: lambda a: a.hold(), rel_c: lambda a: a.release()}
    trials = {}
    # both trials start at phase 0 of the demonstration, after at least one more
    # demonstrated period has put the link back on the trajectory
    for name in ("replay", "lsm"):
        settle = (-board.k) % per + per
        loop.run_loop(board, arm, loop.replay_controller(cmds, 0), settle, enc,
                      first_command=cmds[board.k % per], target=target)
        k2 = board.k
        ctl = loop.replay_controller(cmds, 0) if name == "replay" else lsm
        progress(f"hold and release: {name} ({free_s:g} s free, held {hold_s:g} s, "
                 f"{after_s:g} s after)")
        log = loop.run_loop(board, arm, ctl, n_trial, enc, events=dict(events),
                            first_command=cmds[k2 % per], target=target)
        ref = phase_ref(ref_period, k2, len(log.theta_ms))
        m = LR.hold_metrics(log.theta_ms, ref, hold_c * loop.CYCLE_MS, rel_c * loop.CYCLE_MS,
                            period_s)
        trials[name] = dict(theta=np.asarray(log.theta_ms), ref=ref, metrics=m,
                            hold_ms=hold_c * loop.CYCLE_MS, release_ms=rel_c * loop.CYCLE_MS,
                            latency_ms=log.latency_ms, late_windows=log.late_windows)
    out["hold"] = trials
    out["wall_s"] = time.monotonic() - t0
    return out


def summary_lines(res):
    """The key numbers, one per line."""
    f = res["fit"]
    h = res["hold"]
    r, s = h["replay"]["metrics"], h["lsm"]["metrics"]
    lines = [
        f"{res['mode']}, N = {res['n']}, encoding {res['encoding']}, demonstration period "
        f"{res['period_s']:g} s; reservoir {res['reservoir_rate_hz']:.1f} Hz during it",
        f"readout: ridge {f['ridge']:g}, {f['windows']} windows, fit {f['train_rmse_hz']:.1f} Hz, "
        f"held-out {f['validation_rmse_hz']:.1f} Hz (rms error in readout rate)",
        f"tracking {len(res['track']['theta']) / 1000:g} s: trained LSM rmse "
        f"{res['track']['rmse_deg']:.1f} deg, fixed zero command {res['zero']['rmse_deg']:.1f} "
        f"deg; largest angle {res['max_abs_deg']:.1f} deg (limits "
        f"{res['limits_deg'][0]:.0f}..{res['limits_deg'][1]:.0f})",
        "hold and release (replay / LSM): rmse before the hold "
        f"{r['rmse_before_deg']:.1f} / {s['rmse_before_deg']:.1f} deg, after the release "
        f"{r['rmse_after_deg']:.1f} / {s['rmse_after_deg']:.1f} deg; orbit deviation after "
        f"{r['orbit_after_deg']:.1f} / {s['orbit_after_deg']:.1f} deg; peak velocity after "
        f"the release {r['peak_velocity_after_dps']:.0f} / {s['peak_velocity_after_dps']:.0f} "
        f"deg/s (the demonstration's {r['peak_velocity_demo_dps']:.0f})",
    ]
    lat = h["lsm"]["latency_ms"]
    if lat:
        lines.append(f"real time: window end -> command p50 {np.percentile(lat, 50):.2f} ms, "
                     f"p99 {np.percentile(lat, 99):.2f} ms; windows whose input was sent late: "
                     f"{h['lsm']['late_windows'] + h['replay']['late_windows']}")
    return lines


def plot(res, path):
    from host_tools import plotting
    plt = plotting.plt
    fig, ax = plt.subplots(4, 1, figsize=(11, 12))
    demo = np.degrees(np.asarray(res["demo"].theta_ms))
    ax[0].plot(np.arange(len(demo)) / 1000, demo, lw=1)
    ax[0].set_title(f"Demonstration: the link moved sinusoidally (period {res['period_s']:g} s)")
    tr, z = res["track"], res["zero"]
    t = np.arange(len(tr["theta"])) / 1000
    ax[1].plot(t, np.degrees(tr["ref"]), "k--", lw=1, label="demonstrated")
    ax[1].plot(t, np.degrees(tr["theta"]), lw=1.2,
               label=f"trained LSM (rmse {tr['rmse_deg']:.1f} deg)")
    ax[1].plot(t, np.degrees(z["theta"]), lw=1.2,
               label=f"fixed zero command (rmse {z['rmse_deg']:.1f} deg)")
    ax[1].set_title("Closed loop on the board: tracking the demonstrated trajectory")
    ax[1].legend(fontsize=8, loc="upper right")
    for a, name in ((ax[2], "replay"), (ax[3], "lsm")):
        h = res["hold"][name]
        t = np.arange(len(h["theta"])) / 1000
        a.axvspan(h["hold_ms"] / 1000, h["release_ms"] / 1000, color="0.85", label="held")
        a.plot(t, np.degrees(h["ref"]), "k--", lw=1, label="demonstrated")
        m = h["metrics"]
        a.plot(t, np.degrees(h["theta"]), lw=1.2,
               label=f"{'replayed commands' if name == 'replay' else 'trained LSM'}: rmse after "
                     f"{m['rmse_after_deg']:.1f} deg, peak {m['peak_velocity_after_dps']:.0f} deg/s")
        a.set_title(f"Hold and release: {'replay' if name == 'replay' else 'LSM controller'}")
        a.legend(fontsize=8, loc="upper right")
    for a in ax:
        a.set_ylabel("joint angle (deg)")
    ax[-1].set_xlabel("time (s)")
    fig.suptitle(f"Thesis LSM (N = {res['n']}) controlling the simulated tendon-driven arm "
                 f"({res['mode']})")
    fig.tight_layout()
    plotting.save(fig, path)
