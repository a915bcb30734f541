"""Why a real-time run's ticks overran: the anatomy of a worker's tick log.

A worker started with ``SPINN_EMU_TICKLOG=DIR`` times every paced tick and writes,
at the end of each session, ``DIR/worker_W_ticks_N.npy``: one row per tick of
:data:`COLUMNS` (CLOCK_MONOTONIC seconds and the worker thread's CPU seconds; the
last three are -1 for a tick that did not take the one-call path: then ``end`` is
when the worker's own part of it returned, before any other worker's packets; the
log is exact for a worker alone on the board, the usual real-time case). This reads
such files and sorts each run of overrun ticks by what its first tick shows
(docs/performance.md §10):

- ``late``: it started more than ``late_s`` after its time (the worker woke late);
- ``heavy``: it started on time and its own work took more than ``heavy_s`` of CPU;
- ``preempted``: on time and light, but its wall time exceeds its CPU by more than
  ``preempt_s`` (the worker was off the CPU during it);
- ``other``: none of these (a tick that overran by little).

    python -m spinn_emu.ticklog DIR_OR_FILE ...
"""
import glob
import os
import sys

import numpy as np

from spinn_emu.cliutil import OneLineParser

#: a row of the tick log: the tick's time, when it started and ended, the CPU of its
#: work; of a one-call tick, the compiled call's CPU, the live output's (the
#: gatherers' flush), and the MC packets the cores sent
COLUMNS = ("due", "start", "end", "cpu", "compiled", "flush", "packets")
CAUSES = ("late", "heavy", "preempted", "other")


def overrun_anatomy(ticks, period=0.001, late_s=0.0003, heavy_s=0.0006, preempt_s=0.0003):
    """The overruns of one tick log (rows of :data:`COLUMNS`) -> dict: ticks,
    overruns (ticks ending after the next one's time), runs (maximal runs of them),
    by_cause (runs by their first tick, see the module doc), start_late_us and
    cpu_us (percentiles 50 / 90 / 99 / 99.9 over every tick) and, for the ticks with
    more than ``heavy_s`` of CPU, their median compiled and flush CPU (us)."""
    t = np.asarray(ticks, np.float64).reshape(-1, len(COLUMNS))
    due, start, end, cpu, compiled, flush = (t[:, i] for i in range(6))
    over = end > due + period
    first = over & ~np.concatenate(([False], over[:-1]))
    by_cause = dict.fromkeys(CAUSES, 0)
    for i in np.flatnonzero(first):
        if start[i] - due[i] > late_s:
            by_cause["late"] += 1
        elif cpu[i] > heavy_s:
            by_cause["heavy"] += 1
        elif (end[i] - start[i]) - cpu[i] > preempt_s:
            by_cause["preempted"] += 1
        else:
            by_cause["other"] += 1
    pct = (lambda x: [round(1e6 * float(np.percentile(x, q)), 1) for q in (50, 90, 99, 99.9)]
           if x.size else [])
    heavy = (cpu > heavy_s) & (compiled >= 0)
    med = (lambda x: round(1e6 * float(np.median(x)), 1) if x.size else None)
    return dict(ticks=int(t.shape[0]), overruns=int(over.sum()), runs=int(first.sum()),
                by_cause=by_cause, start_late_us=pct(start - due), cpu_us=pct(cpu),
                heavy_ticks=int(heavy.sum()), heavy_compiled_us=med(compiled[heavy]),
                heavy_flush_us=med(flush[heavy]))


def _files(paths):
    out = []
    for p in paths:
        out += sorted(glob.glob(os.path.join(p, "worker_*_ticks_*.npy"))) if os.path.isdir(p) \
            else [p]
    return out


def main(argv=None):
    ap = OneLineParser(prog="python -m spinn_emu.ticklog",
                       description="Why a real-time run's ticks overran, from the tick logs "
                                   "a board writes with SPINN_EMU_TICKLOG=DIR.")
    ap.add_argument("paths", nargs="+", help="a SPINN_EMU_TICKLOG directory or .npy files")
    args = ap.parse_args(argv)
    files = _files(args.paths)
    if not files:
        ap.error(f"no tick log (worker_*_ticks_*.npy) in {' '.join(args.paths)}")
    for f in files:
        try:
            a = overrun_anatomy(np.load(f))
        except (OSError, ValueError) as e:
            ap.error(f"{f}: not a tick log ({e})")
        print(f"{os.path.basename(f)}: {a['ticks']} ticks, {a['overruns']} overran in "
              f"{a['runs']} runs; runs by their first tick: "
              + ", ".join(f"{k} {v}" for k, v in a["by_cause"].items()))
        print(f"  start lateness us p50/p90/p99/p99.9 {a['start_late_us']}; CPU per tick us "
              f"{a['cpu_us']}; {a['heavy_ticks']} heavy ticks (compiled / flush median us "
              f"{a['heavy_compiled_us']} / {a['heavy_flush_us']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
