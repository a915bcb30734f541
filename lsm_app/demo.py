"""``make demo``: the thesis LSM on an emulated SpiNN-3, driven as a host would drive
a real board (everything over UDP, through host_tools):

1. boot the board (54321) and discover it (CMD_VER, P2P table, CMD_INFO);
2. the stability verdict of the thesis' stable setting (N = 200, mean E 0.2 nA / I
   0.8 nA: activity after a 40 ms stimulus) -- out/stability.png;
3. the open-loop reservoir: 2000 LIF neurons with 10 Poisson inputs for 1000 ticks,
   its spikes read back from SDRAM recording -- out/raster.png;
4. the closed loop (lockstep): the LSM deployed with live input and output, the
   simulated tendon-driven arm, the demonstration, the readout trained by least
   squares, tracking against the zero command, hold and release (replay vs the
   LSM) -- out/lsm.png;
5. the trained LSM in closed loop in real time (1 ms per tick) for 5 s: tracking and
   per-cycle latency.

Prints the key numbers; about two minutes on a laptop.
"""
import math
import os
import sys
import time

import numpy as np

from spinn_emu.consts import CpuState, Signal
from spinn_emu.protocol import regions as L
from host_tools import application as app
from host_tools import controller as ctl
from host_tools import plotting
from host_tools.board import private_emulator
from host_tools.boot import boot
from host_tools.machine import discover, discover_machine
from host_tools.mapping import map_network
from host_tools.transport import ScpConnection
from lsm_app import experiment as E
from lsm_app import learning as LR
from lsm_app import loop, stability
from lsm_app.arm import Arm
from lsm_app.reservoir import lsm_network

TICKS = 1000
OUT = "out"
APP_OPEN, APP_STAB, APP_LOOP, APP_RT = 30, 31, 32, 33


def say(text):
    print(f"demo: {text}", flush=True)


def open_loop(conn, machine):
    net = lsm_network(seed=1)
    m = map_network(net, machine, pacing=L.PACING_FAST, run_ticks=TICKS)
    n = app.load(conn, m, APP_OPEN)
    t0 = time.monotonic()
    ctl.send_signal(conn, Signal.SIG_SYNC0, APP_OPEN)
    ctl.wait_for_state(conn, APP_OPEN, CpuState.CPU_STATE_PAUSE, n, timeout=600)
    wall = time.monotonic() - t0
    exc, inh = ([(t, i) for i, t in app.spikes(conn, m, lab).tolist()] for lab in ("exc", "inh"))
    prov = list(app.provenance(conn, m).values())
    ctl.stop_application(conn, APP_OPEN)
    ne, ni = net.population("exc").size, net.population("inh").size
    say(f"open loop: {n} cores, {m.n_synapses} synapses, {TICKS} ticks in {wall:.1f} s "
        f"(fast pacing): exc {len(exc)} spikes ({len(exc) / ne:.1f} Hz), inh {len(inh)} "
        f"({len(inh) / ni:.1f} Hz); {sum(p.get('n_pre_synaptic_events', 0) for p in prov)} "
        f"synaptic events")
    title = (f"Thesis reservoir on the emulated SpiNN-3: {ne} exc + {ni} inh LIF, p = 0.05, "
             "10 Poisson inputs at 50 Hz\n1000 ticks of 1 ms, fast pacing, seed 1")
    plotting.save(plotting.raster([("exc", ne, exc), ("inh", ni, inh)], TICKS, title=title),
                  os.path.join(OUT, "raster.png"))


def realtime_tracking(conn, host, res, seconds=5.0):
    """The readout trained in lockstep drives the same network paced in real time (the
    same seed draws the same synapses, so the trained weights still fit)."""
    lsm = loop.LsmBoard(conn, host, loop.thesis_lsm(2000), APP_RT, realtime=True)
    try:
        arm = Arm()
        enc = loop.Encoder(arm, kind=res["encoding"], rng=np.random.default_rng(2))
        per = int(round(res["period_s"] * 1000 / loop.CYCLE_MS))
        cmds = LR.demonstration_commands(arm, per, period_s=res["period_s"])
        target = LR.demonstration_target(arm, res["period_s"])
        W, b = res["readout"]
        ctl_lsm = LR.readout_controller(W, b, arm)
        n = int(round(seconds * 1000 / loop.CYCLE_MS))
        # one demonstrated period to get onto the trajectory, then the LSM
        loop.run_loop(lsm, arm, loop.replay_controller(cmds, 0), per, enc,
                      first_command=cmds[0], target=target)
        log = loop.run_loop(lsm, arm, ctl_lsm, n, enc, first_command=cmds[0], target=target)
    finally:
        lsm.close()
        lsm.stop()
    th = np.asarray(log.theta_ms)
    ref = E.phase_ref(res["ref_period"], per, len(th))
    rmse = math.degrees(float(np.sqrt(np.mean((th - ref) ** 2))))
    lat = np.asarray(log.latency_ms)
    say(f"real time: {seconds:g} s of the trained LSM in closed loop at 1 ms per tick in "
        f"{log.wall_s:.1f} s of wall clock: rmse {rmse:.1f} deg; window end -> motor "
        f"command p50 {np.percentile(lat, 50):.2f} ms, p99 {np.percentile(lat, 99):.2f} ms, "
        f"max {lat.max():.2f} ms; windows with late input {log.late_windows}")


def main():
    t_start = time.monotonic()
    os.makedirs(OUT, exist_ok=True)
    with private_emulator(progress=say) as host:
        x, y, name, ver = boot(host, progress=say)
        say(f"booted: {name} {ver}, boot chip ({x},{y})")
        with ScpConnection(host) as conn:
            chips = discover(conn)
            machine = discover_machine(conn)
            say(f"discovered {len(chips)} chips, {sum(c.n_cores for c in chips.values())} "
                "cores")
            row = stability.run_setting(conn, machine, 200, "E 0.2 / I 0.8", 0.2, 0.8,
                                        APP_STAB)
            say(f"stability (N = 200, mean E 0.2 / I 0.8 nA, 40 ms stimulus): {row['verdict']}"
                f"; spectral radius {row['measured']:.2f}")
            plotting.save(plotting.stability([row], title="Stability: spectrum of J and the "
                                             "activity after a 40 ms stimulus"),
                          os.path.join(OUT, "stability.png"))
            open_loop(conn, machine)
            say("closed loop (lockstep): deploying the LSM (10 live inputs, 2000 reservoir, "
                "2 readouts, live output)")
            lsm = loop.LsmBoard(conn, host, loop.thesis_lsm(2000), APP_LOOP, progress=say)
            try:
                res = E.run(lsm, progress=say)
            finally:
                lsm.close()
                lsm.stop()
            for line in E.summary_lines(res):
                say(line)
            E.plot(res, os.path.join(OUT, "lsm.png"))
            realtime_tracking(conn, host, res)
    say(f"wrote {OUT}/stability.png, {OUT}/raster.png, {OUT}/lsm.png")
    say(f"done in {time.monotonic() - t_start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
