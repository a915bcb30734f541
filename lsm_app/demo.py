"""``make demo``: start an emulated SpiNN-3 and drive it as a host would.

1. boot it over UDP (54321) and discover it (CMD_VER, P2P table, CMD_INFO);
2. map the thesis-sized reservoir (2000 LIF neurons, p = 0.05, 10 Poisson
   inputs; lsm_app.reservoir) onto its cores, load it over SCP, run 1000
   ticks, read the spike recordings and the cores' provenance back;
3. print a summary and write out/raster.png: the spike raster (time in ms,
   neuron index, E and I coloured) above the population rate histogram.

The closed-loop LSM with the simulated arm replaces step 2 when lsm_app is
built (its issue); the demo shows what exists today.
"""
import os
import sys
import time

from spinn_emu.consts import CpuState, Signal
from spinn_emu.protocol import regions as L
from host_tools import controller as ctl
from host_tools import plotting
from host_tools import application as app
from host_tools.board import private_emulator
from host_tools.boot import boot
from host_tools.machine import discover, discover_machine
from host_tools.mapping import map_network
from host_tools.transport import ScpConnection
from lsm_app.reservoir import lsm_network

TICKS = 1000
RASTER = "out/raster.png"
APP = 30


def say(text):
    print(f"demo: {text}", flush=True)


def main():
    t_start = time.monotonic()
    with private_emulator(progress=say) as host:
        x, y, name, ver = boot(host, progress=say)
        say(f"booted: {name} {ver}, boot chip ({x},{y})")
        with ScpConnection(host) as conn:
            chips = discover(conn)
            say(f"discovered {len(chips)} chips, {sum(c.n_cores for c in chips.values())} cores, "
                f"{min(c.largest_sdram_block for c in chips.values())} bytes of SDRAM per chip")
            net = lsm_network(seed=1)
            m = map_network(net, discover_machine(conn), pacing=L.PACING_FAST, run_ticks=TICKS)
            say(f"mapped with host_tools.mapping: {len(m.slices)} cores, {m.n_synapses} synapses")
            n = app.load(conn, m, APP, progress=say)
            say(f"loaded {n} cores: "
                f"{', '.join(f'{p.label} {p.size} {p.model}' for p in net.populations)}")
            t0 = time.monotonic()
            ctl.send_signal(conn, Signal.SIG_SYNC0, APP)
            ctl.wait_for_state(conn, APP, CpuState.CPU_STATE_PAUSE, n, timeout=600)
            wall = time.monotonic() - t0
            exc, inh = ([(t, i) for i, t in app.spikes(conn, m, lab).tolist()]
                        for lab in ("exc", "inh"))
            prov = list(app.provenance(conn, m).values())
            ctl.stop_application(conn, APP)
    ne, ni = net.population("exc").size, net.population("inh").size
    secs = TICKS / 1000
    say(f"ran {TICKS} ticks (1 ms each) in {wall:.1f} s of wall clock (fast pacing)")
    say(f"spikes: exc {len(exc)} ({len(exc) / ne / secs:.1f} Hz), "
        f"inh {len(inh)} ({len(inh) / ni / secs:.1f} Hz)")
    say(f"synaptic events processed: {sum(p.get('n_pre_synaptic_events', 0) for p in prov)}, "
        f"ring-buffer saturations: {sum(p.get('n_saturations', 0) for p in prov)}")
    os.makedirs("out", exist_ok=True)
    n_in = net.population("inp").size
    title = (f"Thesis reservoir on the emulated SpiNN-3: {ne} exc + {ni} inh LIF, p = 0.05, "
             f"{n_in} Poisson inputs\n{TICKS} ticks of 1 ms, fast pacing, seed 1")
    plotting.save(plotting.raster([("exc", ne, exc), ("inh", ni, inh)], TICKS, title=title),
                  RASTER)
    say(f"wrote {RASTER} (spike raster and population rates)")
    say(f"done in {time.monotonic() - t_start:.1f} s; the closed-loop LSM is still to come")
    return 0


if __name__ == "__main__":
    sys.exit(main())
