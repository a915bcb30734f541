"""``make bench``: how fast the emulated board runs the thesis-sized network.

Runs the 2000-neuron reservoir (lsm_app.reservoir, 10 Poisson inputs) on a
private board for TICKS ticks in fast pacing, REPEATS times, and writes the
median wall-clock time per tick (and the spike count, which must not vary)
to docs/benchmarks.md with the command that produced it. Comparisons with
NEST and Brian2 come with the benchmark issue.
"""
import os
import statistics
import sys
import time

from spinn_emu.cliutil import OneLineParser
from spinn_emu.consts import CpuState
from spinn_emu.protocol import sdram_layout as L
from host_tools import controller as ctl
from host_tools import simple_net as sn
from host_tools.board import private_emulator
from host_tools.boot import boot
from host_tools.machine import discover_machine
from host_tools.transport import ScpConnection
from lsm_app.reservoir import lsm_network


def run_once(conn, app_id, ticks):
    pops, projs = lsm_network()
    m = sn.map_network(pops, projs, discover_machine(conn), seed=1, pacing=L.PACING_FAST,
                       run_ticks=ticks)
    n = sn.load(conn, m, app_id)
    t0 = time.monotonic()
    sn.start(conn, app_id)
    ctl.wait_for_state(conn, app_id, CpuState.CPU_STATE_PAUSE, n, timeout=600)
    wall = time.monotonic() - t0
    spikes = len(sn.spikes(conn, m, "exc")) + len(sn.spikes(conn, m, "inh"))
    ctl.stop_application(conn, app_id)
    return wall, spikes


def main(argv=None):
    ap = OneLineParser(prog="python -m spinn_emu.bench", description=__doc__)
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", default="default,4",
                    help="comma-separated worker counts to run the board with (default: "
                         "the board's default, then 4)")
    ap.add_argument("--out", default="docs/benchmarks.md")
    args = ap.parse_args(argv)
    try:
        configs = [None if w == "default" else int(w) for w in args.workers.split(",")]
    except ValueError:
        ap.error(f"--workers {args.workers!r}: expected numbers or 'default', comma-separated")
    from spinn_emu.supervisor import default_workers
    rows, counts = [], set()
    for workers in configs:
        walls = []
        label = f"{workers or default_workers()}{' (default)' if workers is None else ''}"
        with private_emulator(progress=lambda t: print(f"bench: {t}", flush=True),
                              workers=workers) as host:
            boot(host, progress=lambda t: None)
            with ScpConnection(host) as conn:
                for i in range(args.repeats):
                    wall, spikes = run_once(conn, 40 + i, args.ticks)
                    walls.append(wall)
                    counts.add(spikes)
                    print(f"bench: workers {label}, run {i + 1}: {args.ticks} ticks in "
                          f"{wall:.2f} s ({1000 * wall / args.ticks:.3f} ms/tick), "
                          f"{spikes} spikes", flush=True)
        rows.append((label, walls))
    cmd = (f"make bench  (python -m spinn_emu.bench --ticks {args.ticks} --repeats "
           f"{args.repeats} --workers {args.workers})")
    text = (f"# Benchmarks\n\nCommand: `{cmd}`, on {time.strftime('%Y-%m-%d')}, "
            f"{os.cpu_count()} cores.\n\n"
            "2000-neuron LIF reservoir, p = 0.05, 10 Poisson inputs, fast pacing.\n\n"
            "| workers | ticks | runs | median wall time | per tick (median, min-max) | "
            "spikes (every run) |\n|---|---|---|---|---|---|\n")
    for label, walls in rows:
        med = statistics.median(walls)
        text += (f"| {label} | {args.ticks} | {args.repeats} | {med:.2f} s | "
                 f"{1000 * med / args.ticks:.3f} ms ({1000 * min(walls) / args.ticks:.3f}-"
                 f"{1000 * max(walls) / args.ticks:.3f}) | "
                 f"{', '.join(map(str, sorted(counts)))} |\n")
        print(f"bench: workers {label}: median {1000 * med / args.ticks:.3f} ms/tick")
    text += ("\nReal time means 1.000 ms per tick; see tests/board/test_realtime.py for the "
             "paced run with live I/O and its overrun count.\n")
    with open(args.out, "w") as f:
        f.write(text)
    print(f"bench: wrote {args.out}")
    return 0 if len(counts) == 1 else 1


if __name__ == "__main__":
    sys.exit(main())
