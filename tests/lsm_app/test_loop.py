"""The closed loop's host parts without a board: the live Poisson encoder, the
encoders of the angle, the readout fit, the hold, the hold-and-release figures."""
import math

import numpy as np
import pytest

from lsm_app import learning as LR
from lsm_app import loop
from lsm_app.arm import Arm
from lsm_app.encoding import PoissonEncoder, thesis_rate


@pytest.mark.parametrize("rate", [20.0, 100.0, 300.0])
def test_the_live_poisson_encoder_fires_at_the_thesis_rate_across_windows(rate):
    enc = PoissonEncoder(1, np.random.default_rng(1))
    n = sum(len(ids) for k in range(2500) for ids in enc.window([rate], 20 * k, 20).values())
    expect = thesis_rate(rate) * 50.0                      # 50 s
    assert abs(n - expect) < 4 * math.sqrt(expect)


def test_the_refractory_live_encoder_is_compensated_to_the_requested_rate():
    enc = PoissonEncoder(1, np.random.default_rng(2), refractory_ms=2.0)
    spikes = [t for k in range(2500) for t in enc.window([100.0], 20 * k, 20)]
    isi = np.diff(sorted(spikes))
    assert isi.min() >= 2                                   # nothing inside 2 ms
    # the thesis' floor intervals on top of the compensation: within 10 % of 100 Hz
    assert abs(len(spikes) / 50.0 - 100.0) < 10.0


def test_each_window_holds_only_its_own_ticks_and_a_silenced_input_stops():
    enc = PoissonEncoder(3, np.random.default_rng(3))
    w = enc.window([200.0, 0.0, 50.0], 100, 20)
    assert all(100 <= t < 120 for t in w) and all(1 not in ids for ids in w.values())
    assert enc.window([0.0, 0.0, 0.0], 120, 20) == {}


def test_the_encoders_of_the_angle():
    arm = Arm()
    for kind in loop.KINDS:
        e = loop.Encoder(arm, kind=kind)
        r = e.rates(0.3, target=-0.2)
        assert r.shape == (10,) and (r >= 0).all() and r.max() <= loop.INPUT_RATE_MAX
    t = loop.Encoder(arm, kind="tuning+target")
    lo, hi = t.rates(arm.p.theta_min, target=arm.p.theta_max), t.rates(0.0, target=0.0)
    assert lo.argmax() == 0 and lo[5:].argmax() == 4 and hi[:5].argmax() == 2
    with pytest.raises(ValueError, match="encoding 'x'"):
        loop.Encoder(arm, kind="x")


def test_the_readout_fit_recovers_a_linear_map_and_predicts_the_next_command():
    arm = Arm()
    rng = np.random.default_rng(4)
    states = rng.poisson(20.0, (400, 300)).astype(float) * 50
    w = rng.normal(0, 1, (300, 2)) * 1e-7
    cmds = np.empty((400, 2))
    cmds[1:] = arm.p.x_max / 2 + states[:-1] @ w            # command k+1 from state k
    cmds[0] = arm.p.x_max / 2
    W, b, info = LR.fit_readout(states, cmds, arm, skip=0)
    pred = states[:-1] @ W + b
    assert np.abs(pred - LR.inverse_transfer(cmds[1:], arm)).max() < 2.0       # Hz
    assert info["windows"] == 399


def test_a_held_link_stays_while_the_motors_move():
    arm = Arm()
    arm.hold(0.3)
    arm.set_command(0.05, 0.0)
    arm.run(0.5)
    assert arm.s.theta == 0.3 and arm.s.omega == 0.0 and arm.s.x[0] > 0.04
    arm.release()
    arm.run(0.2)
    assert arm.s.theta != 0.3


def test_the_demonstration_moves_the_link_sinusoidally_within_the_limits():
    arm = Arm()
    cmds = LR.demonstration_commands(arm, 200, period_s=4.0)
    th = []
    for c in cmds:
        arm.set_command(*c)
        for _ in range(20):
            arm.step()
            th.append(arm.s.theta)
    th = np.degrees(th)
    assert 45 < th.max() < 55 and -55 < th.min() < -45
    ref = np.degrees([LR.demo_angle(t / 1000, arm, 4.0) for t in range(4000)])
    assert np.sqrt(np.mean((th[500:] - ref[500:]) ** 2)) < 5.0


def test_the_hold_metrics_see_a_catch_up():
    t = np.arange(6000) / 1000
    demo = np.sin(2 * np.pi * t / 4)
    held = demo.copy()
    held[1000:3000] = demo[1000]
    held[3000:3050] = np.linspace(demo[1000], demo[3050], 50)      # the jerk
    m = LR.hold_metrics(held, demo, 1000, 3000, 4.0)
    assert m["rmse_before_deg"] == 0.0
    assert m["peak_velocity_after_dps"] > 5 * m["peak_velocity_demo_dps"]


def test_the_stability_knobs_of_the_network():
    from host_tools.network import FixedProbability, FromList
    from lsm_app.reservoir import lsm_network
    base = lsm_network(n=200)
    proj = {(q.pre, q.post): q for q in base.projections}
    assert proj["exc", "exc"].weight.params["mu"] == pytest.approx(0.2, rel=1e-3)   # 2.828 / sqrt(200)
    assert proj["inh", "exc"].weight.params["mu"] == pytest.approx(0.8, rel=1e-3)
    net = lsm_network(n=2000, mu_e=0.1, mu_i=0.3, input_scaling=False)
    proj = {(q.pre, q.post): q for q in net.projections}
    assert proj["exc", "inh"].weight.params["mu"] == 0.1
    assert proj["inh", "inh"].weight.params["mu"] == 0.3
    assert isinstance(proj["inp", "exc"].connector, FixedProbability)
    assert proj["inp", "exc"].connector.p == 0.3
    bal = lsm_network(n=400, balanced=True, seed=3).validate()
    proj = {(q.pre, q.post): q for q in bal.projections}
    for post, size in (("exc", 320), ("inh", 80)):
        e = np.asarray(proj["exc", post].connector.conns)
        i = np.asarray(proj["inh", post].connector.conns)
        assert isinstance(proj["exc", post].connector, FromList)
        col = np.bincount(e[:, 1].astype(int), e[:, 2], size) - np.bincount(
            i[:, 1].astype(int), i[:, 2], size)
        assert np.abs(col).max() < 1e-9 and len(e) > 0.04 * 320 * size
