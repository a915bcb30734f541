"""The simulated arm (lsm_app/arm.py, docs/arm.md): limits, energy, equilibrium and
stiffness, and the transfer function's guarantee."""
import math

import numpy as np

from lsm_app.arm import Arm, ArmParams, ArmState, transfer


def test_joint_limits_are_never_crossed_even_under_full_pull():
    arm = Arm()
    arm.set_command(0.050, 0.0)                 # one motor all in, the other slack
    lo, hi = arm.p.theta_min, arm.p.theta_max
    seen = []
    for _ in range(3000):
        arm.step()
        seen.append(arm.s.theta)
    assert min(seen) >= lo and max(seen) <= hi
    assert max(seen) == hi                      # it did reach the stop
    arm.set_command(0.0, 0.050)
    for _ in range(3000):
        arm.step()
        assert lo <= arm.s.theta <= hi


def test_energy_never_grows_without_input():
    arm = Arm(state=ArmState(theta=0.6, omega=-2.0, x=np.array([0.016, 0.014])))
    e = [arm.energy()]
    for _ in range(5000):
        arm.step()
        e.append(arm.energy())
    e = np.array(e)
    assert (np.diff(e) <= 1e-6).all()           # damping and the stops only take energy
    assert e[-1] < 0.2 * e[0]


def test_asymmetric_commands_move_the_equilibrium_the_expected_way():
    arm = Arm()
    base = arm.equilibrium(0.015, 0.015)
    assert abs(base) < 1e-6
    assert arm.equilibrium(0.018, 0.015) > base + math.radians(2)    # muscle 1: positive
    assert arm.equilibrium(0.015, 0.018) < base - math.radians(2)
    arm.set_command(0.018, 0.015)
    arm.run(3.0)
    assert abs(arm.s.theta - arm.equilibrium(0.018, 0.015)) < math.radians(0.5)


def test_co_contraction_stiffens_the_joint():
    arm = Arm()
    soft = arm.stiffness(0.0, np.array([0.012, 0.012]), gravity=False)
    stiff = arm.stiffness(0.0, np.array([0.025, 0.025]), gravity=False)
    assert stiff > 3 * soft                     # progressive springs: co-contraction stiffens
    assert abs(arm.equilibrium(0.025, 0.025)) < 1e-6 and abs(arm.equilibrium(0.012, 0.012)) < 1e-6
    # and the stiffer joint is pushed less far by the same disturbance torque
    push = []
    for x in (0.012, 0.025):
        a = Arm(state=ArmState(x=np.array([x, x])))
        a.set_command(x, x)
        for _ in range(3000):
            a.s.omega += a.dt * 0.2 / a.p.inertia     # a constant 0.2 N m push
            a.step()
        push.append(abs(a.s.theta))
    assert push[1] < 0.5 * push[0]


def test_the_encoder_has_12_bits():
    arm = Arm(state=ArmState(theta=0.123456))
    q = 2 * math.pi / 4096
    assert abs(arm.encoder() - 0.123456) <= q / 2 and round(arm.encoder() / q) == \
        arm.encoder() / q


def test_the_transfer_function_never_commands_beyond_the_joint_limits():
    arm = Arm(ArmParams())
    rng = np.random.default_rng(1)
    for rates in [(0.0, 400.0), (400.0, 0.0), (1000.0, 0.0)] + [tuple(r) for r in
                                                               rng.uniform(0, 300, (50, 2))]:
        x = transfer(rates, arm)
        th = arm.equilibrium(*x)
        assert arm.p.theta_min < th < arm.p.theta_max
        assert (0.0 <= x).all() and (x <= arm.p.x_max).all()
    hi = transfer((60.0, 20.0), arm)
    assert arm.equilibrium(*hi) > 0 > arm.equilibrium(*transfer((20.0, 60.0), arm))
