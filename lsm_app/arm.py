"""A single-joint arm driven by two antagonistic variable-stiffness tendon actuators
(the Myorobotics arm of thesis §4.2 and Chapter 6, simulated; equations and values in
docs/arm.md).

State: joint angle theta (rad, 0 = hanging straight down), angular velocity omega, and
the two motors' tendon windings x1, x2 (m). Each muscle is a geared motor winding a
tendon through a progressive (non-linear) spring: tendon 1 wraps over the joint's
positive side, tendon 2 over the negative side, both at moment arm r (tendon wrapping
keeps it constant), so

    elongation   d1 = x1 - x0 - r theta,   d2 = x2 - x0 + r theta
    force        F(d) = k1 d + k3 d^3 for d > 0, 0 when the tendon is slack
    torque       tau = r (F(d1) - F(d2)) - m g (L / 2) sin(theta) - b omega
    I domega/dt = tau,  I = m L^2 / 3

Pulling both motors in co-contracts (the springs stiffen, the joint gets stiffer);
pulling one and releasing the other moves the link. The motors are position
controlled (PID on the real arm): first-order towards the command with time constant
tau_m, at most v_max m/s, commands clipped to [0, x_max]. The joint stops inelastically
at its limits: theta never leaves [theta_min, theta_max]. Integrated with semi-implicit
Euler at 1 kHz (``substeps`` per 1 ms step); the angle is read through a 12-bit encoder
(AM4096: 4096 counts per turn).
"""
import math
from dataclasses import dataclass, field

import numpy as np

ENCODER_COUNTS = 4096


@dataclass
class ArmParams:
    mass: float = 0.5                 # kg, the moving link
    length: float = 0.3               # m
    damping: float = 0.02             # N m s / rad, joint friction
    gravity: float = 9.81
    moment_arm: float = 0.02          # m, tendon wrapping radius at the joint
    x0: float = 0.010                 # m of winding at which a tendon becomes taut (theta 0)
    k1: float = 500.0                 # N / m, the spring's linear part
    k3: float = 5.0e6                 # N / m^3, its progressive part
    x_max: float = 0.050              # m, the motors' winding range [0, x_max]
    tau_motor: float = 0.030          # s, position-control time constant
    v_max: float = 0.10               # m / s, motor speed limit
    theta_min: float = math.radians(-60.0)
    theta_max: float = math.radians(60.0)

    @property
    def inertia(self):
        return self.mass * self.length ** 2 / 3.0


@dataclass
class ArmState:
    theta: float = 0.0
    omega: float = 0.0
    x: np.ndarray = field(default_factory=lambda: np.array([0.025, 0.025]))


def tendon_force(d, p):
    d = np.maximum(np.asarray(d, np.float64), 0.0)
    return p.k1 * d + p.k3 * d ** 3


def spring_energy(d, p):
    d = np.maximum(np.asarray(d, np.float64), 0.0)
    return 0.5 * p.k1 * d ** 2 + 0.25 * p.k3 * d ** 4


class Arm:
    def __init__(self, params=None, state=None, dt=0.001, substeps=1):
        self.p = params or ArmParams()
        self.s = state or ArmState()
        self.dt = dt
        self.substeps = substeps
        self.command = self.s.x.copy()
        self.held = None                  # angle a hand holds the link at, or None

    def hold(self, theta=None):
        """A hand holds the link still (at ``theta``, default where it is) until
        :meth:`release`: the motors go on moving, the link does not."""
        self.held = self.s.theta if theta is None else float(theta)
        self.s.theta, self.s.omega = self.held, 0.0

    def release(self):
        self.held = None

    # --- physics -------------------------------------------------------------------
    def elongations(self, theta=None, x=None):
        p = self.p
        th = self.s.theta if theta is None else theta
        x = self.s.x if x is None else x
        return np.array([x[0] - p.x0 - p.moment_arm * th, x[1] - p.x0 + p.moment_arm * th])

    def torque(self, theta=None, omega=None, x=None):
        p = self.p
        th = self.s.theta if theta is None else theta
        om = self.s.omega if omega is None else omega
        f = tendon_force(self.elongations(th, x), p)
        return (p.moment_arm * (f[0] - f[1]) - p.mass * p.gravity * p.length / 2 * math.sin(th)
                - p.damping * om)

    def stiffness(self, theta=None, x=None, gravity=True):
        """d(-tau)/d(theta) of the springs (and gravity) at rest (N m / rad)."""
        p = self.p
        th = self.s.theta if theta is None else theta
        d = np.maximum(self.elongations(th, x), 0.0)
        dfd = np.where(d > 0, p.k1 + 3 * p.k3 * d ** 2, 0.0)
        g = p.mass * p.gravity * p.length / 2 * math.cos(th) if gravity else 0.0
        return p.moment_arm ** 2 * float(dfd.sum()) + g

    def energy(self):
        """Kinetic + gravitational (0 hanging down) + the springs' energy (J)."""
        p = self.p
        return (0.5 * p.inertia * self.s.omega ** 2
                + p.mass * p.gravity * p.length / 2 * (1 - math.cos(self.s.theta))
                + float(spring_energy(self.elongations(), p).sum()))

    def set_command(self, x1, x2):
        """Motor set points (m of winding), clipped to the motors' range."""
        self.command = np.clip(np.array([x1, x2], np.float64), 0.0, self.p.x_max)

    def step(self):
        """Advance one ``dt``."""
        p = self.p
        h = self.dt / self.substeps
        for _ in range(self.substeps):
            # motors: first order towards the command, speed limited
            v = np.clip((self.command - self.s.x) / p.tau_motor, -p.v_max, p.v_max)
            self.s.x = np.clip(self.s.x + v * h, 0.0, p.x_max)
            if self.held is not None:
                continue
            self.s.omega += h * self.torque() / p.inertia
            th = self.s.theta + h * self.s.omega
            if th <= p.theta_min:
                th, self.s.omega = p.theta_min, max(self.s.omega, 0.0)
            elif th >= p.theta_max:
                th, self.s.omega = p.theta_max, min(self.s.omega, 0.0)
            self.s.theta = th

    def run(self, seconds):
        for _ in range(int(round(seconds / self.dt))):
            self.step()

    # --- sensing -------------------------------------------------------------------
    def encoder(self):
        """The joint angle as the 12-bit encoder reports it (rad)."""
        count = int(round(self.s.theta / (2 * math.pi) * ENCODER_COUNTS))
        return count * 2 * math.pi / ENCODER_COUNTS

    # --- statics -------------------------------------------------------------------
    def equilibrium(self, x1, x2):
        """The angle at which the springs and gravity balance with the motors at (x1,
        x2), clipped to the joint limits (bisection: the static torque falls with
        theta)."""
        x = np.array([x1, x2], np.float64)
        lo, hi = self.p.theta_min, self.p.theta_max
        if self.torque(lo, 0.0, x) <= 0:
            return lo
        if self.torque(hi, 0.0, x) >= 0:
            return hi
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if self.torque(mid, 0.0, x) > 0:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)


def transfer(rates_hz, arm, rate_ref=20.0, gain=0.0004, x_mid=0.025, margin=math.radians(5)):
    """The two readout rates (Hz) to motor set points: each motor winds
    ``gain`` m per Hz above ``rate_ref`` around ``x_mid``, clipped to the motors' range;
    the pair is then pulled towards its common mean until the equilibrium it commands
    lies ``margin`` inside the joint limits, so no command ever drives the link beyond
    them."""
    p = arm.p
    x = np.clip(x_mid + gain * (np.asarray(rates_hz, np.float64) - rate_ref), 0.0, p.x_max)
    lo, hi = p.theta_min + margin, p.theta_max - margin
    mean = x.mean()
    for _ in range(40):
        th = arm.equilibrium(*x)
        if lo <= th <= hi:
            return x
        x = mean + 0.8 * (x - mean)
    return np.array([mean, mean])
