"""Replay a captured batch: the compiled part of the tick engine alone, timed.

A worker started with ``SPINN_EMU_CAPTURE=DIR`` writes, at the first tick of each
session, its batch of compiled cores (their state in the arenas, the board's MC
tables and links) to ``DIR/worker_W_tick_T.pkl``. This runs that batch for
``--ticks`` ticks the way the engine does (batch_tick, mc_route_chips of the
worker's chips, batch_receive; packets to other workers' chips are routed but not
delivered) and prints the median time of each call, then of ``batch_run`` doing
the same ticks in one call. No board, no sockets: what the numbers show is the
compiled work, without the engine's Python or the process exchange
(docs/performance.md).

    python -m spinn_emu.replay DIR [--ticks N] [--repeats R] [--threads T]
    python -m spinn_emu.replay DIR --against REV [--ticks N] [--threads T]
    python -m spinn_emu.replay DIR --paced MS [--skip K] [--ticks N] [--threads T]
    python -m spinn_emu.replay --calibrate

``--against REV`` is the lockstep A/B of docs/performance.md §11-§12: the package as
it was at git revision REV (written out of git under another name, beside this one)
and this one run ``batch_run`` over the same ticks of the capture in one process,
taking turns, 32 ticks a call, each on its own copy of the arenas; it prints the
median of the per-call ratios this / REV and whether both end in the same state
(every arena and the router counters), and exits 1 if they do not. Separate runs on
a shared VM differ by up to 2x; calls taking turns see the same machine.

``--paced MS`` runs ``batch_run`` one tick a call, as a paced worker does, a tick
every MS milliseconds (0: back to back), and prints the percentiles of each call's
wall time over the ticks after the first ``--skip`` (the network's start), the share
of them longer than 1 ms, the MC packets the cores sent in each tick, and a least-
squares line through (packets, time): what a tick costs of itself and per packet
(docs/performance.md §13). The worker's own Python, its sockets and the other
processes of a board are not in it: a tick over 1 ms here would overrun on the
board as well.

``--calibrate`` prints the figures docs/performance.md quotes: this machine's
speed at the moment (a numba loop of 5,200 ring-buffer adds: compare runs made at
different times by it), what numba charges per call for arguments (ten numba
typed lists of ten arrays against ten arrays), and what a parallel call costs on
two threads as a worker makes them (``spinn_emu.core.batch.set_threads``): the call
itself, and the CPU the second thread then spins away before it sleeps.
"""
import argparse
import glob
import importlib
import inspect
import io
import os
import pickle
import re
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time

import numpy as np

from spinn_emu.cliutil import OneLineParser
from spinn_emu.consts import NUM_CPUS
from spinn_emu.core import batch as B
from spinn_emu.core.kernels.gatherer import N_GSC
from spinn_emu.router.mc import MAX_BOARD_HOPS, mc_route_chips


def _threads(cap, threads):
    """(part, base, count) of the captured batch's cores on ``threads`` threads (the
    costs from the cores' sizes in the arenas: see :func:`_costs`)."""
    cfg = cap["cfg"]
    part = B.thread_partition(_costs(cap), threads)
    base = np.zeros(len(cfg) + 1, np.int64)
    if threads > 1:
        if "capacity" not in cap:
            raise SystemExit("replay: this capture predates --threads (no packet room per "
                             "core): capture it again")
        base[1:] = np.cumsum(cap["capacity"])
    return part, base, np.zeros(len(cfg) + 1, np.int64)


def _costs(cap):
    """:func:`spinn_emu.core.batch.core_cost` of each captured core, from its fields."""
    out = []
    for j in range(len(cap["cfg"])):
        d = cap["dirs"][j]
        if cap["cfg"][j, B.B_KIND] == B.NEURON:
            n = d[B.NF_STATE, 2]
            out.append(4 * n + d[B.NF_ROW_WORDS, 1] // 8 + 1)
        elif cap["cfg"][j, B.B_KIND] == B.POISSON:
            out.append(4 * d[B.PF_KEYS, 1] + 1)
        else:
            out.append(1)
    return out


def _empty_gatherers(cfg, dirs, arenas):
    """What the engine's flush does to the gatherers' buffers (the packets unsent)."""
    i64 = arenas[B.ARENA_DTYPES.index(np.int64)]
    for j in np.flatnonzero(cfg[:, B.B_KIND] == B.GATHERER):
        o = dirs[j, B.GF_SC, 0]
        i64[o:o + N_GSC] = 0


def replay(cap, ticks, threads=1):
    """One pass over ``ticks`` ticks -> per-tick seconds of (tick, route, receive)."""
    cfg, dirs = cap["cfg"], cap["dirs"]
    part, base, count = _threads(cap, threads)
    arenas = [a.copy() for a in cap["arenas"]]
    off, tk, tm, tr = cap["table"]
    nb, local, bounds = cap["nb"], cap["local"], cap["bounds"]
    n_out = cap["n_out"]
    ok, op, of = np.zeros(n_out, np.uint32), np.zeros(n_out, np.uint32), np.zeros(n_out, np.uint8)
    start = np.zeros(len(cfg) + 1, np.int64)
    alive = np.ones(len(cfg), np.uint8)
    times = []
    t0 = cap["tick"]
    for i in range(ticks):
        a = time.perf_counter()
        if threads > 1:
            B.batch_tick_threads(t0 + i, cfg, dirs, part, base, count, *arenas, ok, op, of,
                                 start)
        else:
            B.batch_tick(t0 + i, cfg, dirs, *arenas, ok, op, of, start)
        b = time.perf_counter()
        n = int(start[-1])
        rows, blocks, _ = mc_route_chips(ok[:n], op[:n], of[:n], start[bounds], local, nb, off,
                                         tk, tm, tr, MAX_BOARD_HOPS)
        c = time.perf_counter()
        if threads > 1:
            B.batch_receive_threads(t0 + i, cfg, dirs, alive, part, rows, blocks, local,
                                    *arenas)
        else:
            B.batch_receive(t0 + i, cfg, dirs, alive, rows, blocks, local, *arenas)
        _empty_gatherers(cfg, dirs, arenas)
        times.append((b - a, c - b, time.perf_counter() - c))
    return times


def _run_args(cap, threads):
    """``batch_run``'s arguments after ``(t0, n_ticks)`` on a fresh copy of the
    capture's state -> (them, the arenas among them, the packet starts among them)."""
    cfg, dirs = cap["cfg"], cap["dirs"]
    part, base, count = _threads(cap, threads)
    arenas = [a.copy() for a in cap["arenas"]]
    off, tk, tm, tr = cap["table"]
    n_out = cap["n_out"]
    start = np.zeros(len(cfg) + 1, np.int64)
    args = (cfg, dirs, np.ones(len(cfg), np.uint8), part, base, count, cap["bounds"],
            cap["local"], cap["nb"], off, tk, tm, tr, MAX_BOARD_HOPS,
            np.zeros((len(cap["local"]), 32), np.uint32)[:, 8:24],
            np.zeros(n_out, np.uint32), np.zeros(n_out, np.uint32), np.zeros(n_out, np.uint8),
            start, *arenas)
    return args, arenas, start


def replay_run(cap, ticks, per_call=8, threads=1):
    args, arenas, _ = _run_args(cap, threads)
    a = time.perf_counter()
    t, end = cap["tick"], cap["tick"] + ticks
    while t < end:
        t += B.batch_run(t, min(per_call, end - t), *args)
        _empty_gatherers(cap["cfg"], cap["dirs"], arenas)
    return (time.perf_counter() - a) / ticks


def old_package(rev, repo=None):
    """This package as it was at git revision ``rev`` of the checkout ``repo`` (default:
    this one's), importable beside it as ``spinn_emu_at_<commit>`` (its absolute imports
    of ``spinn_emu`` pointed at itself), kept in ``.numba_cache/against/`` so that numba's
    cache of it lasts from run to run -> the package's name."""
    repo = repo or os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    got = subprocess.run(["git", "-C", repo, "rev-parse", "--verify", "-q", rev + "^{commit}"],
                         capture_output=True, text=True)
    if got.returncode:
        raise SystemExit(f"replay: --against {rev!r}: not a revision of a git checkout at {repo}")
    name = "spinn_emu_at_" + got.stdout.strip()[:12]
    root = os.path.join(repo, ".numba_cache", "against")
    pkg = os.path.join(root, name)
    if not os.path.isdir(pkg):
        os.makedirs(root, exist_ok=True)
        tar = subprocess.run(["git", "-C", repo, "archive", got.stdout.strip(), "spinn_emu"],
                             capture_output=True, check=True).stdout
        tmp = tempfile.mkdtemp(dir=root)
        with tarfile.open(fileobj=io.BytesIO(tar)) as t:
            t.extractall(tmp, filter="data")
        for d, _, files in os.walk(os.path.join(tmp, "spinn_emu")):
            for f in (os.path.join(d, f) for f in files if f.endswith(".py")):
                with open(f) as fh:
                    text = fh.read()
                with open(f, "w") as fh:
                    fh.write(re.sub(r"^(\s*(?:from|import)\s+)spinn_emu\b", r"\g<1>" + name,
                                    text, flags=re.M))
        os.rename(os.path.join(tmp, "spinn_emu"), pkg)
        os.rmdir(tmp)
    if root not in sys.path:
        sys.path.insert(0, root)
    return name


def lockstep(cap, old, ticks, threads=1, per_call=32):
    """``batch_run`` of the batch module ``old`` and of this one (:mod:`spinn_emu.core.
    batch`) over the same ``ticks`` ticks of the capture, taking turns (which goes
    first alternates), ``per_call`` ticks a call, each on its own copy of everything it
    changes -> (seconds per tick of each of old's calls, of this one's, whether both
    ended in the same state: every arena and the router counters)."""
    cfg, dirs = cap["cfg"], cap["dirs"]
    off, tk, tm, tr = cap["table"]
    n_out = cap["n_out"]
    runs = []
    for mod in (old, B):
        part = mod.thread_partition(_costs(cap), threads)
        _, base, count = _threads(cap, threads)
        arenas = [a.copy() for a in cap["arenas"]]
        vals = dict(cfg=cfg, dirs=dirs, alive=np.ones(len(cfg), np.uint8), part=part,
                    base=base, count=count, bounds=cap["bounds"], chips=cap["local"],
                    n_cores=NUM_CPUS, nb=cap["nb"], tab_off=off, tab_key=tk, tab_mask=tm,
                    tab_route=tr, max_hops=MAX_BOARD_HOPS,
                    counters=np.zeros((len(cap["local"]), 32), np.uint32)[:, 8:24],
                    out_keys=np.zeros(n_out, np.uint32),
                    out_payloads=np.zeros(n_out, np.uint32),
                    out_flags=np.zeros(n_out, np.uint8),
                    start=np.zeros(len(cfg) + 1, np.int64),
                    **dict(zip(("i32", "u32", "u16", "u8", "i64", "u64"), arenas)))
        names = list(inspect.signature(mod.batch_run.py_func).parameters)
        unknown = [p for p in names if p not in vals and p not in ("t0", "n_ticks")]
        if unknown:
            raise SystemExit(f"replay: {mod.__name__}.batch_run takes {', '.join(unknown)}, "
                             "which this replay does not give")
        runs.append((mod, names, vals, arenas, []))

    def call(run, t, k):
        mod, names, vals, arenas, times = run
        vals.update(t0=t, n_ticks=k)
        a = time.perf_counter()
        n = mod.batch_run(*(vals[p] for p in names))
        times.append((time.perf_counter() - a) / max(n, 1))
        _empty_gatherers(cfg, dirs, arenas)
        return n

    t = cap["tick"]
    for run in runs:                                    # load the compiled code
        call(run, t, 1)
        run[4].clear()
    t += 1
    end, i = cap["tick"] + 1 + ticks, 0
    while t < end:
        k = min(per_call, end - t)
        ns = [call(run, t, k) for run in (runs if i % 2 else runs[::-1])]
        if ns[0] != ns[1]:
            return runs[0][4], runs[1][4], False
        t += ns[0]
        i += 1
    (_, _, vo, ao, to), (_, _, vn, an, tn) = runs
    same = (all(np.array_equal(x, y) for x, y in zip(ao, an))
            and np.array_equal(vo["counters"], vn["counters"]))
    return to, tn, same


def paced(cap, ticks, period_s=0.0, threads=1):
    """``batch_run`` over ``ticks`` ticks of the capture, one tick a call, each call
    started ``period_s`` after the one before (0: back to back) -> (each call's wall
    seconds, the MC packets the cores sent in its tick), after a warm-up of 20 ticks
    that loads the compiled code (not returned)."""
    args, arenas, start = _run_args(cap, threads)
    wall = np.zeros(ticks)
    packets = np.zeros(ticks, np.int64)
    t = cap["tick"]
    due = time.monotonic()
    for i in range(-20, ticks):
        if period_s and i >= 0:
            due += period_s
            gap = due - time.monotonic()
            if gap > 0:
                time.sleep(gap)
        a = time.perf_counter()
        B.batch_run(t, 1, *args)
        if i >= 0:
            wall[i] = time.perf_counter() - a
            packets[i] = start[-1]
        elif i == -1:
            due = time.monotonic()
        _empty_gatherers(cap["cfg"], cap["dirs"], arenas)
        t += 1
    return wall, packets


def paced_summary(wall, packets):
    """The figures ``--paced`` prints, as a dict (us, percentiles 10/50/90/99/99.9)."""
    q = (10, 50, 90, 99, 99.9)
    fit = np.polyfit(packets, wall, 1) if np.ptp(packets) else (0.0, float(np.mean(wall)))
    return dict(us=[round(1e6 * float(np.percentile(wall, p))) for p in q],
                over_1ms=float(np.mean(wall > 0.001)),
                packets=[float(np.percentile(packets, p)) for p in q],
                fixed_us=1e6 * float(fit[1]), per_packet_us=1e6 * float(fit[0]))


def calibrate(n=2000):
    """(us for 5,200 saturating ring-buffer adds, us per call with 10 typed lists, us
    per call with 10 arrays): medians of ``n`` calls."""
    from numba import njit
    from numba.typed import List

    @njit
    def ring_adds(ring, idx, w):
        for i in range(idx.shape[0]):
            acc = np.int64(ring[idx[i]]) + w[i]
            if acc & 0x10000:
                acc = 0xFFFF
            ring[idx[i]] = acc

    @njit
    def ten(a, b, c, d, e, f, g, h, i, j):
        return 0

    rng = np.random.default_rng(0)
    ring = np.zeros(8192, np.uint16)
    idx = rng.integers(0, 8192, 5200)
    w = rng.integers(0, 100, 5200)
    lists = []
    for _ in range(10):
        lst = List()
        for _ in range(10):
            lst.append(np.zeros(5))
        lists.append(lst)
    arrays = [np.zeros(5) for _ in range(10)]
    out = []
    for fn, args in ((ring_adds, (ring, idx, w)), (ten, lists), (ten, arrays)):
        fn(*args)
        ts = []
        for _ in range(n):
            a = time.perf_counter()
            fn(*args)
            ts.append(time.perf_counter() - a)
        out.append(1e6 * statistics.median(ts))
    return tuple(out)


def calibrate_threads(n=2000, idle_calls=100):
    """(us per parallel call of two trivial iterations, median of ``n``; us of the other
    threads' CPU per call when each call is followed by 20 ms of sleep), on 2 threads
    as a worker sets them up; (None, None) if they cannot be had."""
    if B.set_threads(2) < 2:
        return None, None
    from numba import njit, prange

    @njit(parallel=True)
    def region(a):
        for h in prange(2):
            a[h] += 1

    def others_cpu():               # s on the CPU (schedstat: ns, unlike stat's ticks)
        tot = 0
        for d in glob.glob(f"/proc/{os.getpid()}/task/*"):
            if int(d.rsplit("/", 1)[1]) != os.getpid():
                with open(d + "/schedstat") as f:
                    tot += int(f.read().split()[0])
        return tot / 1e9

    a = np.zeros(2)
    region(a)
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        region(a)
        ts.append(time.perf_counter() - t)
    c0 = others_cpu()
    for _ in range(idle_calls):
        region(a)
        time.sleep(0.02)
    return 1e6 * statistics.median(ts), 1e6 * (others_cpu() - c0) / idle_calls


def main(argv=None):
    ap = OneLineParser(prog="python -m spinn_emu.replay", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir", nargs="?", help="the SPINN_EMU_CAPTURE directory")
    ap.add_argument("--calibrate", action="store_true",
                    help="time a fixed numba loop and numba's per-call argument cost")
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1,
                    help="threads sharing the cores' work (as spinn_emu boot --threads)")
    ap.add_argument("--against", metavar="REV",
                    help="lockstep A/B of batch_run against git revision REV (see above)")
    ap.add_argument("--paced", type=float, metavar="MS",
                    help="one tick a call every MS ms (0: back to back), each timed (see "
                         "above)")
    ap.add_argument("--skip", type=int, default=0, metavar="K",
                    help="with --paced: run the first K ticks, count the rest")
    args = ap.parse_args(argv)
    if args.paced is not None and not (0 <= args.paced <= 1000):
        ap.error(f"--paced {args.paced}: give a period of 0 to 1000 ms")
    if args.paced is not None and not 0 <= args.skip < args.ticks:
        ap.error(f"--skip {args.skip}: give 0 to --ticks - 1 ({args.ticks - 1})")
    if args.calibrate:
        adds, lists, arrays = calibrate()
        print(f"5,200 ring-buffer adds: {adds:.1f} us; a call taking 10 typed lists of 10 "
              f"arrays: {lists:.1f} us, taking 10 arrays: {arrays:.2f} us")
        call, spin = calibrate_threads()
        if call is not None:
            print(f"a parallel call on 2 threads: {call:.1f} us; the second thread's CPU "
                  f"per call when the caller then idles: {spin:.0f} us")
        return 0
    if not args.dir:
        ap.error("give the SPINN_EMU_CAPTURE directory, or --calibrate")
    files = sorted(glob.glob(os.path.join(args.dir, "worker_*_tick_*.pkl")))
    if not files:
        print(f"replay: no captured batch (worker_*_tick_*.pkl) in {args.dir}", file=sys.stderr)
        return 2
    for f in files:
        with open(f, "rb") as fh:
            cap = pickle.load(fh)
        if args.threads > 1:
            B.set_threads(args.threads)
        if args.against:
            old = importlib.import_module(old_package(args.against) + ".core.batch")
            to, tn, same = lockstep(cap, old, args.ticks, args.threads)
            r = np.array(tn) / np.array(to)
            print(f"{os.path.basename(f)}: batch_run against {args.against}, {len(r)} calls: "
                  f"us per tick {1e6 * np.median(to):.1f} there, {1e6 * np.median(tn):.1f} "
                  f"here; per-call ratio here / there median {np.median(r):.3f} (p25 "
                  f"{np.percentile(r, 25):.3f}, p75 {np.percentile(r, 75):.3f}); "
                  f"state identical: {same}")
            if not same:
                return 1
            continue
        if args.paced is not None:
            wall, packets = paced(cap, args.ticks, args.paced / 1000, args.threads)
            r = paced_summary(wall[args.skip:], packets[args.skip:])
            print(f"{os.path.basename(f)}: batch_run one tick a call every {args.paced:g} ms, "
                  f"{args.ticks - args.skip} ticks after {args.skip}: us p10/50/90/99/99.9 "
                  f"{'/'.join(map(str, r['us']))}; over 1 ms {100 * r['over_1ms']:.2f} %; "
                  f"packets p10/50/90/99/99.9 {'/'.join(f'{x:g}' for x in r['packets'])}; "
                  f"fit {r['fixed_us']:.0f} us + {r['per_packet_us']:.2f} us a packet")
            continue
        replay(cap, 20, args.threads)                    # load the compiled code
        med = []
        for _ in range(args.repeats):
            ts = replay(cap, args.ticks, args.threads)
            med.append([statistics.median(x[k] for x in ts) for k in range(3)])
        tick, route, rx = (1e6 * statistics.median(m[k] for m in med) for k in range(3))
        run = 1e6 * statistics.median(replay_run(cap, args.ticks, threads=args.threads)
                                      for _ in range(args.repeats))
        print(f"{os.path.basename(f)}: {len(cap['cfg'])} cores on {len(cap['local'])} chips; "
              f"per tick (median): batch_tick {tick:.1f} us, route {route:.1f} us, "
              f"batch_receive {rx:.1f} us; batch_run {run:.1f} us per tick")
    return 0


if __name__ == "__main__":
    sys.exit(main())
