"""The closed loop: arm -> encoder -> board (live injection) -> live output ->
decoder -> readout -> transfer function -> motors, one 20 ms cycle at a time
(lsm.md §3-§6; thesis Fig. 6.12 with UDP live I/O in place of ROS topics).

:class:`LsmBoard` deploys the LSM through host_tools (map, load, live endpoints)
and advances it a window at a time, in one of two modes with one code path:

* ``lockstep``: the board runs each window's 20 ticks and pauses (FEC's run /
  pause / resume, :class:`host_tools.application.Stepper`); deterministic, as fast
  as the board computes;
* ``realtime``: the board is paced at 1 ms per tick and never pauses; a window is
  over when the wall clock has passed its end (plus ``margin_ms`` for the last
  tick's packets).

Input spikes are sent as timestamped EIEIO for the ticks they are due at, a window
ahead, so neither mode waits for them. The schedule of cycle k (both modes):

1. read the encoder: theta_k (the arm at 20 k ms);
2. encode theta_k into window k+1's input spikes and send them;
3. the arm moves through cycle k under command c_k;
4. the board runs window k (its inputs were sent in cycle k-1); its live output
   becomes the reservoir state s_k (each neuron's rate in the window) and the
   spiking readouts' rates;
5. the controller turns them into c_{k+1}.

So the joint angle reaches the motors two cycles later (40 ms), in both modes.
"""
import math
import socket
import time
from dataclasses import dataclass, field

import numpy as np

from spinn_emu.protocol import regions as L
from host_tools import application as app
from host_tools import controller as ctl
from host_tools.live import LiveConnection
from host_tools.machine import discover_machine
from host_tools.mapping import map_network
from lsm_app import decoding, encoding
from lsm_app.arm import transfer

CYCLE_MS = 20
INPUT_RATE_MAX = 200.0      # Hz at the top of an input's range
RESERVOIR = ("exc", "inh")


def thesis_lsm(n=2000, model="lif", seed=1, **knobs):
    """The closed-loop LSM: 10 live inputs, N reservoir, 2 readouts, live output;
    ``knobs``: lsm_app.reservoir.lsm_network's stability knobs (mu_e, mu_i,
    input_scaling, balanced)."""
    from lsm_app.reservoir import lsm_network
    return lsm_network(n=n, inputs="injector", live_out=True, seed=seed, record=(),
                       readouts=2, model=model, **knobs)


class LsmBoard:
    """The LSM on a board, loaded and waiting to run (through host_tools only)."""

    margin_s = 0.002        # real time: a window's last packets come this late at most

    def __init__(self, conn, host, network, app_id, realtime=False, progress=lambda t: None):
        self.conn, self.host, self.app_id = conn, host, app_id
        self.realtime = realtime
        self.network = network
        self.mapping = map_network(network, discover_machine(conn),
                                   pacing=L.PACING_REAL_TIME if realtime else L.PACING_FAST,
                                   run_ticks=0)
        self.n_cores = app.load(conn, self.mapping, app_id, progress=progress)
        self.live = LiveConnection(host, self.mapping, conn=conn)
        self.live.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.stepper = app.Stepper(conn, self.mapping, app_id)
        sizes = {p.label: p.size for p in network.populations}
        self.n_reservoir = sum(sizes[lab] for lab in RESERVOIR)
        self.offsets = {}
        off = 0
        for lab in RESERVOIR:
            self.offsets[lab] = off
            off += sizes[lab]
        self.n_readouts = sizes.get("readout", 0)
        self.t_start = None
        self.started = False
        self.k = 0                      # the next window to run
        self._clock_seen = False

    def endpoints(self):
        return self.live.endpoints

    # --- in -------------------------------------------------------------------------
    def send_window(self, spikes_by_tick):
        for tick, ids in sorted(spikes_by_tick.items()):
            self.live.send_at("inp", tick, ids)

    # --- the clock ------------------------------------------------------------------
    def start(self, total_ticks=None):
        """Real time: SYNC0 once (every core runs ``total_ticks``, or until stopped)."""
        if self.realtime:
            self.stepper.start_free(total_ticks)
            self.t_start = time.monotonic()
        self.started = True

    def advance(self, k):
        """Run / wait out window k; returns its live output (pop, neuron, tick)."""
        end = (k + 1) * CYCLE_MS
        if self.realtime:
            wake = self.t_start + end / 1000.0 + self.margin_s
            left = wake - time.monotonic()
            if left > 0:
                time.sleep(left)
        else:
            self.stepper.step(CYCLE_MS)
        self.k = k + 1
        out = self.live.receive_arrays(0.0)
        if self.realtime and len(out[2]):
            # tick T's packets leave at the end of tick T: an arrival bounds the board's
            # tick 0 from above (SYNC0's send time bounds it from below)
            est = time.monotonic() - (int(out[2].max()) + 1) / 1000.0
            self.t_start = est if not self._clock_seen else min(self.t_start, est)
            self._clock_seen = True
        return out

    def board_tick_now(self):
        return (time.monotonic() - self.t_start) * 1000.0 if self.t_start else 0.0

    def close(self):
        self.live.close()

    def stop(self):
        ctl.stop_application(self.conn, self.app_id)


@dataclass
class CycleLog:
    """What one run of the loop saw, a row per cycle."""
    theta: list = field(default_factory=list)          # rad, at each cycle's start
    command: list = field(default_factory=list)        # (x1, x2) applied in the cycle
    states: list = field(default_factory=list)         # reservoir rates of window k (Hz)
    readout: list = field(default_factory=list)        # spiking readouts' alpha rates
    n_spikes: list = field(default_factory=list)       # reservoir spikes in window k
    latency_ms: list = field(default_factory=list)     # real time: window end -> command
    late_windows: int = 0                              # real time: inputs sent late
    held: list = field(default_factory=list)
    wall_s: float = 0.0
    theta_ms: list = field(default_factory=list)       # the arm each ms (for plots)
    spikes: list = field(default_factory=list)         # (pop, neuron, tick) per window

    def arrays(self):
        """The log as arrays; the live output spikes as ``spike_population`` (an index
        into ``labels``), ``spike_neuron`` and ``spike_tick``."""
        out = {k: np.asarray(v) for k, v in self.__dict__.items()
               if isinstance(v, list) and k != "spikes"}
        for j, name in enumerate(("spike_population", "spike_neuron", "spike_tick")):
            out[name] = (np.concatenate([s[j] for s in self.spikes]) if self.spikes
                         else np.zeros(0, np.int64))
        return out


def window_state(pop, nrn, tick, board, t0):
    """Reservoir rates (Hz) of the window [t0, t0 + 20) from live output arrays."""
    sel = (tick >= t0) & (tick < t0 + CYCLE_MS)
    idx = np.zeros(int(sel.sum()), np.int64)
    p, n = pop[sel], nrn[sel]
    ok = np.zeros(len(p), bool)
    for lab in RESERVOIR:
        if lab in board.live.labels:
            m = p == board.live.labels.index(lab)
            idx[m] = n[m] + board.offsets[lab]
            ok |= m
    counts = np.bincount(idx[ok], minlength=board.n_reservoir)[:board.n_reservoir]
    return counts * (1000.0 / CYCLE_MS)


KINDS = ("tuning+target", "rate", "tuning", "tuning+velocity")


class Encoder:
    """The joint angle to the 10 inputs' rates:

    * ``rate``: the thesis -- every input at the rate the angle sets, linear over the
      joint range (5 .. r_max Hz);
    * ``tuning``: population coding, Gaussian tuning curves over the joint range
      (beyond the thesis; its future work);
    * ``tuning+velocity``: 7 tuning curves for the angle and 3 for its rate of change
      (the encoder's difference over the last cycle, over +-``omega_max`` rad/s);
    * ``tuning+target`` (default): 5 tuning curves for the angle and 5 for the target
      angle of the task (the angle the link should have when the window's command
      acts): an inverse model, as thesis §6.5 describes the readout's job ("how to
      change the motor displacements to bring about the next joint position").
    """

    def __init__(self, arm, kind="tuning+target", n=10, rng=None, refractory_ms=0.0,
                 r_max=INPUT_RATE_MAX, omega_max=1.5):
        self.arm, self.kind, self.n, self.r_max = arm, kind, n, r_max
        if kind not in KINDS:
            raise ValueError(f"encoding {kind!r}: {', '.join(KINDS)}")
        self.omega_max = omega_max
        self.last = None
        self.poisson = encoding.PoissonEncoder(n, rng or np.random.default_rng(0),
                                               refractory_ms=refractory_ms)

    def rates(self, theta, target=None):
        p = self.arm.p
        if self.kind == "rate":
            return np.full(self.n, float(encoding.angle_to_rate(theta, p.theta_min, p.theta_max,
                                                                5.0, self.r_max)))
        if self.kind == "tuning":
            return encoding.tuning_rates(theta, p.theta_min, p.theta_max, self.n, self.r_max)
        if self.kind == "tuning+target":
            h = self.n // 2
            tgt = theta if target is None else target
            return np.concatenate([
                encoding.tuning_rates(theta, p.theta_min, p.theta_max, h, self.r_max),
                encoding.tuning_rates(tgt, p.theta_min, p.theta_max, self.n - h, self.r_max)])
        omega = 0.0 if self.last is None else (theta - self.last) / (CYCLE_MS / 1000.0)
        self.last = theta
        na = self.n - 3
        return np.concatenate([
            encoding.tuning_rates(theta, p.theta_min, p.theta_max, na, self.r_max),
            encoding.tuning_rates(omega, -self.omega_max, self.omega_max, 3, self.r_max)])

    def window(self, theta, t0, target=None):
        return self.poisson.window(self.rates(theta, target), t0, CYCLE_MS)


def run_loop(board, arm, controller, cycles, encoder, events=None, progress=None,
             first_command=None, target=None, keep_spikes=False):
    """Run the closed loop for ``cycles`` cycles of 20 ms; ``events`` {cycle: fn(arm)}
    (hold / release); ``target(window)``: the task's target angle encoded into that
    window (for the ``tuning+target`` encoder); ``keep_spikes`` keeps the live output's
    spikes in the log; returns a :class:`CycleLog`. The board must be loaded and not
    started; each call continues where the last stopped (its own cycle count)."""
    log = CycleLog()
    k0 = board.k
    alpha = decoding.AlphaDecoder(max(board.n_readouts, 1))
    command = np.asarray(first_command if first_command is not None else arm.command)
    t_wall = time.monotonic()
    if not board.started:
        board.send_window(encoder.window(arm.encoder(), k0 * CYCLE_MS,
                                         target(k0) if target else None))
        board.start()
    for j in range(cycles):
        k = k0 + j
        if events and j in events:
            events[j](arm)
        theta = arm.encoder()                                   # 1.
        log.theta.append(theta)
        log.held.append(arm.held is not None)
        t_next = (k + 1) * CYCLE_MS
        if board.realtime and board.board_tick_now() > t_next:
            log.late_windows += 1
        board.send_window(encoder.window(theta, t_next,         # 2.
                                         target(k + 1) if target else None))
        arm.set_command(*command)                               # 3.
        log.command.append(arm.command.copy())
        for _ in range(CYCLE_MS):
            arm.step()
            log.theta_ms.append(arm.s.theta)
        pop, nrn, tick = board.advance(k)                       # 4.
        if keep_spikes:
            log.spikes.append((pop, nrn, tick))
        state = window_state(pop, nrn, tick, board, k * CYCLE_MS)
        if board.n_readouts and "readout" in board.live.labels:
            m = pop == board.live.labels.index("readout")
            alpha.add_many(nrn[m], tick[m])
        ro = alpha.rates(t_next)
        log.states.append(state)
        log.readout.append(ro)
        log.n_spikes.append(int(state.sum() * CYCLE_MS / 1000))
        command = np.asarray(controller(k, state, ro, theta, arm), np.float64)   # 5.
        if board.realtime:
            log.latency_ms.append(board.board_tick_now() - t_next)
        if progress and j and j % 250 == 0:
            progress(f"cycle {j} of {cycles}: theta {math.degrees(theta):+.1f} deg, "
                     f"{log.n_spikes[-1]} reservoir spikes in the window")
    log.wall_s = time.monotonic() - t_wall
    return log


# --- controllers: (cycle, reservoir state, readout rates, theta, arm) -> (x1, x2) ---
def zero_controller(arm):
    """The fixed command: both motors at mid winding (the link hangs at 0)."""
    x = np.array([arm.p.x_max / 2, arm.p.x_max / 2])
    return lambda k, s, ro, th, a: x


def spiking_readout_controller(arm, **kw):
    """The thesis' untrained loop: the two spiking readouts' alpha rates -> transfer."""
    return lambda k, s, ro, th, a: transfer(ro, a, **kw)


def replay_controller(commands, k_first):
    """Play recorded commands back by cycle (``commands[c]`` for cycle k_first + c,
    repeating)."""
    commands = np.asarray(commands)
    return lambda k, s, ro, th, a: commands[(k + 1 - k_first) % len(commands)]
