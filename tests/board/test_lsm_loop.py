"""The closed loop on a board (issue 9's acceptance, short versions): timed live
injection, the lockstep loop's determinism, the learning experiment (tracking
against the zero command, hold and release) and the loop in real time."""
import math

import numpy as np
import pytest

from host_tools import application as app
from host_tools import controller as ctl
from host_tools.live import LiveConnection
from host_tools.machine import discover_machine
from host_tools.mapping import map_network
from host_tools.network import AllToAll, Network, Population, Projection
from host_tools.transport import ScpConnection
from spinn_emu.protocol import regions as L
from lsm_app import experiment as E
from lsm_app import loop
from lsm_app.arm import Arm

pytestmark = pytest.mark.board


def test_timed_input_reaches_the_network_at_its_tick_and_late_input_is_dropped(booted_board):
    net = Network([Population("inp", "injector", 2),
                   Population("out", "lif", 2, live_output=True)],
                  [Projection("inp", "out", AllToAll(), 8.0)], seed=1)
    host = booted_board.host
    with ScpConnection(host) as conn:
        m = map_network(net, discover_machine(conn), pacing=L.PACING_FAST)
        app.load(conn, m, 70)
        with LiveConnection(host, m, conn=conn) as live:
            step = app.Stepper(conn, m, 70)
            live.send_at("inp", 25, [1])
            step.step(20)
            first = live.receive_arrays(0.2)
            live.send_at("inp", 5, [0])              # already past: dropped
            live.send_at("inp", 33, [0])
            step.step(20)
            second = live.receive_arrays(0.2)
        ctl.stop_application(conn, 70)
    assert len(first[2]) == 0
    ticks = sorted(set(second[2].tolist()))
    # an input at tick T reaches the neuron with the 1 ms delay; it fires a few
    # ticks later, and not at all for the late input (it would have gone at 20)
    assert ticks and 26 <= ticks[0] <= 29, second
    assert any(34 <= t <= 37 for t in ticks) and not any(29 < t < 34 for t in ticks), second
    assert step.now == 40


def _short_loop(host, conn, app_id):
    lsm = loop.LsmBoard(conn, host, loop.thesis_lsm(200), app_id)
    try:
        arm = Arm()
        enc = loop.Encoder(arm, rng=np.random.default_rng(5))
        log = loop.run_loop(lsm, arm, loop.spiking_readout_controller(arm), 40, enc,
                            target=lambda w: 0.5 * math.sin(w / 10))
    finally:
        lsm.close()
        lsm.stop()
    return log


def test_the_lockstep_loop_is_deterministic(booted_board):
    with ScpConnection(booted_board.host) as conn:
        a = _short_loop(booted_board.host, conn, 71)
        b = _short_loop(booted_board.host, conn, 72)
    assert sum(a.n_spikes) > 100
    assert np.array_equal(np.asarray(a.states), np.asarray(b.states))
    assert a.theta_ms == b.theta_ms and np.array_equal(a.command, b.command)


@pytest.fixture(scope="module")
def experiment(booted_board):
    """The learning experiment as make demo runs it (N = 2000, lockstep)."""
    with ScpConnection(booted_board.host) as conn:
        lsm = loop.LsmBoard(conn, booted_board.host, loop.thesis_lsm(2000), 73)
        try:
            res = E.run(lsm)
        finally:
            lsm.close()
            lsm.stop()
    print("\n".join(E.summary_lines(res)))
    return res


def test_the_trained_lsm_tracks_the_slow_target_better_than_the_zero_command(experiment):
    lo, hi = experiment["limits_deg"]
    assert lo <= -experiment["max_abs_deg"] and experiment["max_abs_deg"] <= hi
    assert len(experiment["track"]["theta"]) == 5000            # 5 s
    assert experiment["track"]["rmse_deg"] < 0.6 * experiment["zero"]["rmse_deg"]


def test_after_the_release_the_lsm_does_not_jerk_to_catch_up_as_the_replay_does(experiment):
    r = experiment["hold"]["replay"]["metrics"]
    s = experiment["hold"]["lsm"]["metrics"]
    assert r["peak_velocity_after_dps"] > 10 * r["peak_velocity_demo_dps"]
    assert s["peak_velocity_after_dps"] < 0.5 * r["peak_velocity_after_dps"]


@pytest.mark.xfail(strict=True, reason="measured (docs/lsm.md): after the release the "
                   "trained LSM deviates more from the demonstration than the replay "
                   "(rmse 25.1 vs 13.3 deg over 2 s): the replay jerks back onto the "
                   "trajectory, the LSM comes back late and noisy")
def test_after_the_release_the_lsm_deviates_less_from_the_demonstration(experiment):
    r = experiment["hold"]["replay"]["metrics"]
    s = experiment["hold"]["lsm"]["metrics"]
    assert s["rmse_after_deg"] < r["rmse_after_deg"]


def test_the_loop_in_real_time_reports_its_latency(booted_board):
    with ScpConnection(booted_board.host) as conn:
        lsm = loop.LsmBoard(conn, booted_board.host, loop.thesis_lsm(500), 74, realtime=True)
        try:
            arm = Arm()
            enc = loop.Encoder(arm, rng=np.random.default_rng(6))
            log = loop.run_loop(lsm, arm, loop.spiking_readout_controller(arm), 100, enc)
        finally:
            lsm.close()
            lsm.stop()
    th = np.asarray(log.theta_ms)
    assert len(log.latency_ms) == 100 and sum(log.n_spikes) > 0
    assert (th >= arm.p.theta_min).all() and (th <= arm.p.theta_max).all()
    assert log.wall_s >= 1.9                                      # paced: 2 s of cycles
    print(f"real time: latency p50 {np.percentile(log.latency_ms, 50):.2f} ms, p99 "
          f"{np.percentile(log.latency_ms, 99):.2f} ms, late windows {log.late_windows}")
