"""``make bench``: the emulated board against NEST and Brian2 on the thesis network.

In one invocation on one machine:

1. the thesis reservoir (lsm_app.reservoir: 10 Poisson inputs, 1600 + 400 LIF,
   p = 0.05, 1 ms delays), ``--seconds`` of biological time at dt 1 ms, built the
   same way in each simulator, ``--repeats`` times each: the emulator in fast
   pacing with each of ``--workers`` (loaded over UDP by host_tools, timed from
   SYNC0 to the cores' PAUSE); NEST 3.10 with 1 and 2 threads; Brian2 2.9 runtime
   (cython) and cpp_standalone (run and build time apart). Reported: wall seconds
   per biological second (median, min-max), each as a ratio to the emulator with
   its default workers, and each simulator's mean rate (the same work is done;
   the reference simulators use floating point, the board s16.15). The
   reference simulators run in the bench venv (``--ref-python``, made by ``make
   bench``; ``make test`` never installs them) through ``python -m
   lsm_app.reference``; Brian2's cython target compiles on its first run: one
   untimed warm-up run comes first;
2. the emulator's peak resident memory (all its processes) while it runs the
   network, and its boot time (first boot packet to VER answering ready);
3. real time: ``--real-time`` seconds of the reservoir paced at 1 ms per tick with
   live input (raw EIEIO from a plain socket, 1,000 events/s) and live output,
   overruns counted as sPyNNaker does (provenance) and matched to the stalls an
   independent probe process saw in the same run, and the lateness of each tick
   as the output client sees it;
4. live I/O: ``--live-io`` rates of injected events straight to the gatherer,
   zero loss checked by counting, latency p50/p99;
5. scale: the Sharp et al. 2012 family (``--sharp`` sizes, 400 synapses per
   neuron: 4 M at 10,000) in real time for ``--sharp-seconds`` each;
6. load time: examples/lsm.toml from the file to SYNC0.

Results go to docs/benchmarks.md (regenerated, with the machine and the exact
commands) and as one JSON line on stdout.
"""
import bisect
import json
import os
import platform
import statistics
import subprocess
import sys
import threading
import time

from spinn_emu.cliutil import OneLineParser
from spinn_emu.consts import CpuState, Signal
from spinn_emu.protocol import regions as L
from host_tools import controller as ctl
from host_tools import application as app
from host_tools.board import private_emulator
from host_tools.boot import spinn3_boot_image, version
from host_tools.machine import discover_machine
from host_tools.mapping import map_network
from host_tools.transport import ScpConnection, ScpError, send_boot_image
from lsm_app.reservoir import lsm_network

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def say(text):
    print(f"bench: {text}", file=sys.stderr, flush=True)


# --- the emulator ------------------------------------------------------------------------

def _board_pids(host):
    """The supervisor of the board on ``host`` and its worker processes, each once (a
    forked worker has the supervisor's command line: it used to be counted twice)."""
    sup = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/cmdline", "rb") as f:
                    cmd = f.read().split(b"\0")
            except OSError:
                continue
            if b"spinn_emu" in cmd and b"boot" in cmd and host.encode() in cmd:
                sup.append(int(d))
    kids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    if int(f.read().rsplit(")", 1)[1].split()[1]) in sup:
                        kids.append(int(d))
            except (OSError, IndexError, ValueError):
                pass
    return sorted(set(sup + kids))


def _rss_mb(pids):
    total = 0
    for p in pids:
        try:
            with open(f"/proc/{p}/status") as f:
                for line in f:
                    if line.startswith("VmRSS:"):
                        total += int(line.split()[1])
        except OSError:
            pass
    return total / 1024


class _PeakRss:
    """Samples the summed RSS of ``pids`` every 50 ms while in use."""

    def __init__(self, pids):
        self.pids, self.peak, self._stop = pids, 0.0, threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while not self._stop.is_set():
            self.peak = max(self.peak, _rss_mb(self.pids))
            self._stop.wait(0.05)

    def __enter__(self):
        self._t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join()


def _boot_time(host):
    """(first boot packet -> VER ready, last boot packet -> VER ready) in seconds."""
    t0 = time.monotonic()
    send_boot_image(host, spinn3_boot_image())
    t1 = time.monotonic()
    with ScpConnection(host, timeout=0.02, retries=1) as conn:
        while time.monotonic() - t0 < 30:
            try:
                if version(conn)[0] != 255:
                    t2 = time.monotonic()
                    return t2 - t0, t2 - t1
            except ScpError:
                pass
    raise RuntimeError(f"the board at {host} did not boot within 30 s")


#: a fast run's end is polled for from this share of the expected wall time on
POLL_FROM = 0.8


def run_once(conn, machine, app_id, ticks, expect_s=None):
    """One fast run of the reservoir: load, SYNC0, wait for every core's PAUSE ->
    (wall s, spikes, mean rate). The host sleeps through ``POLL_FROM`` of ``expect_s``
    (the last run's wall time) and only then polls CMD_COUNT every 5 ms (the default 50
    ms would add up to 25 us per tick at 2000 ticks): polled throughout, the board
    runs 10-30 % slower on 2 cores (docs/performance.md §11), as sPyNNaker, which
    sleeps through a run before it polls, never sees it. A run quicker than expected
    is measured late, never early."""
    net = lsm_network(seed=1)
    m = map_network(net, machine, pacing=L.PACING_FAST, run_ticks=ticks)
    n = app.load(conn, m, app_id)
    t0 = time.monotonic()
    ctl.send_signal(conn, Signal.SIG_SYNC0, app_id)
    if expect_s:
        time.sleep(POLL_FROM * expect_s)
    ctl.wait_for_state(conn, app_id, CpuState.CPU_STATE_PAUSE, n, timeout=600, poll=0.005)
    wall = time.monotonic() - t0
    n_spikes = len(app.spikes(conn, m, "exc")) + len(app.spikes(conn, m, "inh"))
    ctl.stop_application(conn, app_id)
    n_neurons = net.population("exc").size + net.population("inh").size
    return wall, n_spikes, n_spikes / n_neurons / (ticks / 1000)


def warm_cache():
    """One short LSM run on a board of its own, not measured: numba compiles what its
    cache lacks (a cache per state of the sources, see the Makefile) there, not in the
    first measured board, whose peak RSS would otherwise count LLVM at work (~500 MB
    instead of ~220 MB)."""
    say("warm-up: one short LSM run so that numba's cache is complete (not counted)")
    with private_emulator(progress=say, booted=True) as host:
        with ScpConnection(host) as conn:
            run_once(conn, discover_machine(conn), 39, 100)


def bench_emulator(workers, repeats, seconds, phases=False, threads=None):
    from spinn_emu.supervisor import default_threads, default_workers
    n_workers = workers or default_workers()
    label = (f"spinn_emu --workers {n_workers} --threads {threads or default_threads(n_workers)}"
             + (" (default)" if not workers and not threads else ""))
    ticks = int(round(1000 * seconds))
    walls, rates, spikes = [], [], set()
    lines = []
    with private_emulator(progress=say, workers=workers, threads=threads,
                          on_line=lines.append if phases else None) as host:
        pids = _board_pids(host)
        boot_s, ready_s = _boot_time(host)
        with ScpConnection(host) as conn, _PeakRss(pids) as rss:
            machine = discover_machine(conn)
            # one run not counted: the first estimate of a run's wall time
            expect, _, _ = run_once(conn, machine, 39, ticks)
            for i in range(repeats):
                wall, n_spikes, rate = run_once(conn, machine, 40 + i, ticks, expect)
                expect = wall
                walls.append(wall / seconds)
                rates.append(rate)
                spikes.add(n_spikes)
                say(f"{label}, run {i + 1}: {wall:.3f} s for {seconds:g} s, {n_spikes} spikes")
                time.sleep(0.2)
                for ln in lines:                        # the workers' per-session timing
                    if "ticks in" in ln:
                        say(f"  {ln.removeprefix('spinn_emu: ')}")
                lines.clear()
    return dict(config=label, per_bio_s=walls, rate_hz=statistics.median(rates),
                build_s=None, boot_s=boot_s, ready_after_last_packet_s=ready_s,
                peak_rss_mb=rss.peak, spikes=sorted(spikes),
                command=f"spinn_emu boot{f' --workers {workers}' if workers else ''}"
                        f"{f' --threads {threads}' if threads else ''} + "
                        f"host_tools.mapping, {ticks} ticks, fast pacing, the end polled "
                        f"from {POLL_FROM:.0%} of the last run's time")


# --- real time ----------------------------------------------------------------------------

# The stall probe (as cyclictest measures latency): sleep 0.5 ms, again and again, and
# count each wake-up more than 1 ms late. Unlike a busy loop it leaves the CPU to the
# board and the client: on 2 cores a spinning probe would take one of them.
_PROBE = r"""
import sys, time
secs, gaps = float(sys.argv[1]), []
end = time.monotonic() + secs
while True:
    t = time.monotonic()
    if t >= end:
        break
    time.sleep(0.0005)
    late = time.monotonic() - t - 0.0005
    if late > 0.001:
        gaps.append((t, late))
print(len(gaps), sum(g for _, g in gaps), max((g for _, g in gaps), default=0.0))
print(" ".join(f"{t:.6f}:{g:.6f}" for t, g in gaps))
"""
CATCH_UP_TICKS = 50     # issue 7: after a stall the board is back on time within 50 ticks


def attribute_overruns(runs, gaps, period=0.001, catch_up=CATCH_UP_TICKS):
    """Split overrun ticks into those a machine stall explains and the rest.

    ``runs``: [(monotonic s the first overrun tick of a run was seen, ticks)], from the
    board's debug report; ``gaps``: [(monotonic s, length s)] of the stall probe's late
    wake-ups. A tick is explained when it overran while a gap was open or within
    ``catch_up`` ticks after it closed (the ticks the board runs back to back to
    catch up). Returns (explained, unexplained)."""
    merged = []                            # disjoint, sorted [start, end]
    for a, b in sorted((t - period, t + g + catch_up * period) for t, g in gaps):
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    starts = [a for a, _ in merged]
    explained = unexplained = 0
    for t0, n in runs:
        for k in range(n):
            t = t0 + k * period            # back-to-back catch-up ticks: at most a tick apart
            i = bisect.bisect_right(starts, t) - 1
            if i >= 0 and t <= merged[i][1]:
                explained += 1
            else:
                unexplained += 1
    return explained, unexplained


def _start_probe(seconds):
    """The stall probe (:data:`_PROBE`) as a process of its own, for ``seconds``."""
    return subprocess.Popen([sys.executable, "-c", _PROBE, str(seconds)],
                            stdout=subprocess.PIPE, text=True)


def _probe_gaps(probe):
    """Wait for the probe's end -> (stalls, stalled s, longest s, [(monotonic s, length
    s)] of its stalls)."""
    summary, _, gap_list = probe.communicate(timeout=30)[0].partition("\n")
    n_gaps, gap_s, gap_max = summary.split()
    gaps = [tuple(map(float, g.split(":"))) for g in gap_list.split()]
    return int(n_gaps), float(gap_s), float(gap_max), gaps


def _overrun_runs(lines, before=None):
    """[(monotonic s, ticks)]: the overrun runs of the board's debug reports in
    ``lines`` (its output); with ``before``, only their ticks before the session's
    tick ``before`` (the measured cores' run: a session goes on while live I/O cores
    still run, its ticks then not in the cores' provenance)."""
    runs = []
    for ln in lines:
        if "overrun runs" in ln:
            for r in ln.split(")")[-1].split():
                t, n, *first = r.split(":")
                n = int(n)
                if before is not None and first:
                    n = min(n, before - int(first[0]))
                if n > 0:
                    runs.append((float(t), n))
    return runs


def _booted(host):
    """Boot the board at ``host``; an open ScpConnection once VER answers with real
    coordinates."""
    send_boot_image(host, spinn3_boot_image())
    conn = ScpConnection(host)
    while True:
        try:
            if version(conn)[0] != 255:
                return conn
        except ScpError:
            pass


def _cpu_s(pid):
    """User + system CPU seconds of process ``pid`` so far (/proc/PID/stat)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def bench_poll_cost(seconds=3.0, rounds=3):
    """What a host polling the core count costs an idle board: CMD_COUNT to (0, 0) back
    to back for ``seconds``, ``rounds`` times (what ``wait_for_state`` sends every few
    ms) -> {"polls", "board_cpu_us_per_poll", "wall_us_per_poll"} per round, the CPU
    summed over the board's processes."""
    out = []
    with private_emulator(progress=say) as host:
        with _booted(host) as conn:
            time.sleep(1.0)
            pids = _board_pids(host)
            for _ in range(rounds):
                c0, t0, n = sum(_cpu_s(p) for p in pids), time.monotonic(), 0
                while time.monotonic() - t0 < seconds:
                    ctl.count_state(conn, 30, CpuState.CPU_STATE_RUN)
                    n += 1
                wall = time.monotonic() - t0
                cpu = sum(_cpu_s(p) for p in pids) - c0
                out.append(dict(polls=n, board_cpu_us_per_poll=1e6 * cpu / n,
                                wall_us_per_poll=1e6 * wall / n))
    return out


def bench_real_time(seconds, rate_events, phases=False, threads=None):
    """The reservoir paced in real time for ``seconds`` with live input (raw EIEIO from a
    plain socket to a reverse IP tag of the injector) and live output (the gatherer's
    EIEIO through a stripping IP tag), beside an independent probe process counting
    the machine's own stalls (a 0.5 ms sleep that wakes more than 1 ms late)."""
    import socket
    import struct
    from spinn_emu.protocol.eieio import decode_eieio
    ticks = int(seconds * 1000)
    rx_port = 23456
    lines = []
    # the board's debug report says when its overruns were (matched to the probe's gaps)
    debug = os.environ.get("SPINN_EMU_DEBUG")
    os.environ["SPINN_EMU_DEBUG"] = "1"
    with private_emulator(progress=say, on_line=lines.append, threads=threads) as host:
        if debug is None:
            os.environ.pop("SPINN_EMU_DEBUG")
        with _booted(host) as conn:
            m = map_network(lsm_network(inputs="injector", live_out=True, seed=9),
                            discover_machine(conn), pacing=L.PACING_REAL_TIME, run_ticks=ticks)
            out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            out.bind(("127.0.0.1", 0))
            out.setblocking(False)
            ctl.iptag_set(conn, m.live_tag, "127.0.0.1", out.getsockname()[1], strip=True)
            n = app.load(conn, m, 60)
            (x, y), p = next(m.where(s) for s in m.slices if s.pop.model == "injector")
            ctl.reverse_iptag_set(conn, 2, rx_port, x, y, p)
            probe = _start_probe(seconds + 1)
            sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            ctl.send_signal(conn, Signal.SIG_SYNC0, 60)
            t0 = time.monotonic()
            period = 0.01
            per_packet = max(1, int(rate_events * period))
            sent = received = 0
            last_tick = {}                       # tick -> first arrival of its output
            nxt = t0
            while time.monotonic() - t0 < seconds + 0.5:
                now = time.monotonic()
                if now >= nxt:
                    ids = [(sent + k) % 10 for k in range(per_packet)]
                    sender.sendto(struct.pack(f"<BB{len(ids)}H", len(ids), 0, *ids),
                                  (host, rx_port))
                    sent += len(ids)
                    nxt += period
                try:
                    raw = out.recv(4096)
                except BlockingIOError:
                    time.sleep(0.0002)
                    continue
                # the gatherer's 0x38nn packets: count, 0x38, u32 timestamp, keys (a
                # light client: decode_eieio checks every field, at 125 k events/s
                # it would compete with the board for the CPU)
                if len(raw) >= 6 and raw[1] == 0x38:
                    received += raw[0]
                    last_tick.setdefault(struct.unpack_from("<I", raw, 2)[0], time.monotonic())
                else:
                    msg = decode_eieio(raw)
                    received += len(msg.keys)
                    last_tick.setdefault(msg.payload_prefix, time.monotonic())
            ctl.wait_for_state(conn, 60, CpuState.CPU_STATE_PAUSE, n - 2, timeout=120)
            prov = [q for lab, q in app.provenance(conn, m).items()
                    if lab.startswith(("exc", "inh"))]
            ctl.stop_application(conn, 60)
            n_gaps, gap_s, gap_max, gaps = _probe_gaps(probe)
            time.sleep(0.3)
            for ln in lines:
                if "ticks in" in ln and phases:
                    say(f"  {ln.removeprefix('spinn_emu: ')}")
    overruns = max(q["timer_tic_has_overrun"] for q in prov)
    ran = max(q["ticks_run"] for q in prov)
    explained, unexplained = attribute_overruns(_overrun_runs(lines, before=ran), gaps)
    # lateness of each tick's end as a live-output client sees it: arrival of its first
    # output packet less the earliest consistent schedule (t_start + (T + 1) ms)
    ts = sorted(last_tick)
    arr = [last_tick[t] for t in ts]
    start = min(a - (t + 1) / 1000 for t, a in zip(ts, arr)) if ts else 0.0
    late = sorted(a - start - (t + 1) / 1000 for t, a in zip(ts, arr))
    pct = (lambda q: 1000 * late[min(len(late) - 1, int(q * len(late)))]) if late else \
        (lambda q: float("nan"))
    return dict(seconds=seconds, ticks_run=ran, overrun_ticks=overruns,
                overrun_pct=100.0 * overruns / max(ran, 1),
                overruns_explained=explained, overruns_unexplained=unexplained,
                unexplained_pct=100.0 * unexplained / max(ran, 1), events_in=sent, spikes_out=received,
                lateness_ms={"p50": pct(0.5), "p99": pct(0.99), "max": pct(1.0)},
                output_ticks_seen=len(ts), probe_stalls=int(n_gaps),
                probe_stalled_ms=1000 * float(gap_s), probe_max_stall_ms=1000 * float(gap_max))


def bench_live_io(rates, seconds, n_ids=4000, per_packet=100):
    """Live I/O throughput and latency: a live injector (``n_ids`` keys) whose packets
    all go to the live packet gatherer, paced in real time. For each rate in
    ``rates`` (events/s), ``seconds`` of raw EIEIO (16-bit keys, ``per_packet`` per
    datagram) from a plain socket to the injector's reverse IP tag, the gatherer's
    output read back through a stripping IP tag. Events in = events out is zero loss;
    latency = arrival of a key less the last time it was sent (keys come round again
    only every ``n_ids / rate`` s, longer than any latency measured here)."""
    import socket
    import struct

    import numpy as np

    from host_tools.network import Network, Population
    rx_port = 23457
    total = sum(1 for _ in rates) * (seconds + 1.0) + 1.0
    out_rows = []
    with private_emulator(progress=say) as host:
        with _booted(host) as conn:
            net = Network([Population("inj", "injector", n_ids, live_output=True)], seed=3)
            m = map_network(net, discover_machine(conn), pacing=L.PACING_REAL_TIME,
                            run_ticks=int(1000 * total))
            out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            out.bind(("127.0.0.1", 0))
            out.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
            out.setblocking(False)
            ctl.iptag_set(conn, m.live_tag, "127.0.0.1", out.getsockname()[1], strip=True)
            app.load(conn, m, 61)
            (x, y), p = next(m.where(s) for s in m.slices if s.pop.model == "injector")
            ctl.reverse_iptag_set(conn, 3, rx_port, x, y, p)
            sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            ctl.send_signal(conn, Signal.SIG_SYNC0, 61)
            time.sleep(0.5)
            base = next(m.keys[s.index][0] for s in m.slices if s.pop.model == "injector")
            for rate in rates:
                last_sent = np.zeros(n_ids)
                lat = []
                sent = received = 0
                period = per_packet / rate
                t0 = time.monotonic()
                nxt = t0
                i = 0
                while True:
                    now = time.monotonic()
                    if now - t0 < seconds and now >= nxt:
                        ids = [(i + k) % n_ids for k in range(per_packet)]
                        i += per_packet
                        sender.sendto(struct.pack(f"<BB{per_packet}H", per_packet, 0, *ids),
                                      (host, rx_port))
                        last_sent[ids] = now
                        sent += per_packet
                        nxt += period
                        continue
                    if now - t0 > seconds + 0.5:
                        break
                    try:
                        raw = out.recv(4096)
                    except BlockingIOError:
                        time.sleep(0.0001)
                        continue
                    t = time.monotonic()
                    keys = np.frombuffer(raw, "<u4", raw[0], 6) - base
                    received += len(keys)
                    lat.append(t - last_sent[keys & 0xFFF])
                lat = np.sort(np.concatenate(lat)) if lat else np.zeros(1)
                row = dict(rate=rate, events_in=sent, events_out=received,
                           lost=sent - received, p50_ms=1000 * float(np.median(lat)),
                           p99_ms=1000 * float(lat[int(0.99 * (len(lat) - 1))]))
                say(f"live I/O at {rate} events/s: {sent} in, {received} out, latency p50 "
                    f"{row['p50_ms']:.2f} ms, p99 {row['p99_ms']:.2f} ms")
                out_rows.append(row)
            ctl.stop_application(conn, 61)
    return out_rows


# --- the reference simulators ---------------------------------------------------------------

def bench_reference(python, args, repeats, seconds, warm_up=False):
    cmd = [python, "-m", "lsm_app.reference", *args, "--seconds", str(seconds)]
    env = dict(os.environ, PYTHONPATH=ROOT)
    runs = []
    for i in range(repeats + int(warm_up)):
        r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=1800)
        if r.returncode != 0:
            tail = (r.stderr.strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"{' '.join(cmd[1:])} failed: {tail}")
        res = json.loads(r.stdout.strip().splitlines()[-1])
        if warm_up and i == 0:
            say(f"{' '.join(args)}: warm-up run (compiles), not counted")
            continue
        runs.append(res)
        say(f"{' '.join(args)}, run {len(runs)}: {res['run_s']:.3f} s for {seconds:g} s, "
            f"{res['rate_hz']:.1f} Hz")
    return dict(config=" ".join(args), per_bio_s=[r["run_s"] / seconds for r in runs],
                rate_hz=statistics.median(r["rate_hz"] for r in runs),
                build_s=statistics.median(r["build_s"] for r in runs),
                command=f"python -m lsm_app.reference {' '.join(args)} --seconds {seconds:g}")


# --- report ------------------------------------------------------------------------------

# --- scale: Sharp et al. 2012 -------------------------------------------------------------

def sharp2012_network(n, fan_in=400, seed=1, spike_buffer=4096):
    """The family of Sharp et al. 2012's SpiNNaker benchmark (10,000 Izhikevich
    neurons, 80 % regular spiking / 20 % fast spiking, ~4 M synapses): ``n`` neurons,
    each receiving ``fan_in`` synapses from distinct neurons (80 % from RS, 20 % from
    FS), so n = 10,000 gives 4 M; Izhikevich 2003's cells (RS a 0.02 b 0.2 c -65 d 8;
    FS a 0.1 b 0.2 c -65 d 2) and weights (excitatory uniform(0, 0.5), inhibitory
    uniform(0, 1) as voltage jumps), divided by the 5 ms of the exponential synapses
    that carry them here; the thalamic noise of the original as 100 Poisson sources at
    100 Hz, 5 onto each neuron at 2 nA. 1 ms delays. The neuron cores' input spike
    buffer holds ``spike_buffer`` spikes (sPyNNaker's incoming_spike_buffer_size; its
    default 256 is too small for ~200 spikes a tick arriving on every core at once, as
    the emulator delivers a tick's packets in one burst)."""
    from host_tools.network import (Distribution, FixedNumberPre, Network, Population,
                                    Projection)
    ne = int(0.8 * n)
    fe = int(0.8 * fan_in)
    pops = [Population("noise", "poisson", 100, rate=100.0),
            Population("rs", "izk", ne, params=dict(a=0.02, b=0.2, c=-65.0, d=8.0),
                       record={"spikes": "all"}, incoming_spike_buffer_size=spike_buffer),
            Population("fs", "izk", n - ne, params=dict(a=0.1, b=0.2, c=-65.0, d=2.0),
                       record={"spikes": "all"}, incoming_spike_buffer_size=spike_buffer)]
    projs = []
    for post in ("rs", "fs"):
        projs += [Projection("noise", post, FixedNumberPre(5), 2.0),
                  Projection("rs", post, FixedNumberPre(fe),
                             Distribution("uniform", {"low": 0.0, "high": 0.1})),
                  Projection("fs", post, FixedNumberPre(fan_in - fe),
                             Distribution("uniform", {"low": 0.0, "high": 0.2}),
                             receptor="inhibitory")]
    return Network(pops, projs, seed=seed).validate()


def bench_sharp(sizes, seconds, phases=False):
    """Each size of the Sharp 2012 family paced in real time for ``seconds``: overrun
    ticks (provenance, worst core) and how many of them a stall of the probe process
    explains (as :func:`bench_real_time`), mean rates, synapses, map and load time
    (``phases``: and the workers' timing of each run)."""
    out = []
    ticks = int(seconds * 1000)
    lines = []
    debug = os.environ.get("SPINN_EMU_DEBUG")
    os.environ["SPINN_EMU_DEBUG"] = "1"             # the overruns' times (debug report)
    with private_emulator(progress=say, on_line=lines.append) as host:
        if debug is None:
            os.environ.pop("SPINN_EMU_DEBUG")
        with _booted(host) as conn:
            machine = discover_machine(conn)
            for k, n in enumerate(sizes):
                net = sharp2012_network(n)
                t0 = time.monotonic()
                m = map_network(net, machine, pacing=L.PACING_REAL_TIME, run_ticks=ticks)
                t_map = time.monotonic() - t0
                cores = app.load(conn, m, 70 + k)
                t_load = time.monotonic() - t0 - t_map
                lines.clear()
                probe = _start_probe(seconds + 1)
                ctl.send_signal(conn, Signal.SIG_SYNC0, 70 + k)
                ctl.wait_for_state(conn, 70 + k, CpuState.CPU_STATE_PAUSE, cores,
                                   timeout=seconds * 20 + 60)
                rates = {lab: len(app.spikes(conn, m, lab)) / net.population(lab).size / seconds
                         for lab in ("rs", "fs")}
                prov = [q for lab, q in app.provenance(conn, m).items()
                        if lab.startswith(("rs", "fs"))]
                ctl.stop_application(conn, 70 + k)
                n_gaps, _, _, gaps = _probe_gaps(probe)
                time.sleep(0.3)                         # the session's debug report
                over = max(q["timer_tic_has_overrun"] for q in prov)
                explained, unexplained = attribute_overruns(_overrun_runs(lines), gaps)
                for ln in lines:
                    if "ticks in" in ln and phases:
                        say(f"  {ln.removeprefix('spinn_emu: ')}")
                lost = sum(q.get("n_buffer_overflows", 0) for q in prov)
                row = dict(n=n, synapses=m.n_synapses, cores=cores, map_s=t_map, load_s=t_load,
                           overrun_ticks=over, overrun_pct=100.0 * over / ticks,
                           overruns_unexplained=unexplained,
                           unexplained_pct=100.0 * unexplained / ticks, probe_stalls=n_gaps,
                           rs_hz=rates["rs"], fs_hz=rates["fs"], input_overflows=lost)
                say(f"Sharp 2012 family, n = {n}: {m.n_synapses} synapses on {cores} cores, "
                    f"{over} overrun ticks of {ticks} ({row['overrun_pct']:.2f} %; "
                    f"{unexplained} not explained by the probe's {n_gaps} stalls), RS "
                    f"{rates['rs']:.1f} Hz, FS {rates['fs']:.1f} Hz")
                out.append(row)
    return out


def bench_load_time(path, repeats=3):
    """examples/lsm.toml from the file to every core in SYNC0 (read, discover, map,
    load over SCP), ``repeats`` times on one board."""
    from host_tools.netfile import load_network
    out = []
    with private_emulator(progress=say) as host:
        with _booted(host) as conn:
            for k in range(repeats):
                t0 = time.monotonic()
                net = load_network(path)
                m = map_network(net, discover_machine(conn), pacing=L.PACING_FAST,
                                run_ticks=1000)
                t_map = time.monotonic() - t0
                app.load(conn, m, 80 + k)
                out.append(dict(total_s=time.monotonic() - t0, map_s=t_map,
                                synapses=m.n_synapses))
                ctl.stop_application(conn, 80 + k)
                say(f"load time of {path}: {out[-1]['total_s']:.2f} s (map {t_map:.2f} s)")
    return out


def _machine():
    model = "?"
    try:
        with open("/proc/cpuinfo") as f:
            model = next(ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{os.cpu_count()} cores ({model}), Python {platform.python_version()}, {platform.system()}"


def report(rows, args, path, rt=None, lio=None, sharp=None, load=None):
    base = statistics.median(rows[0]["per_bio_s"])
    cmd = (f"make bench (python -m spinn_emu.bench --workers {args.workers} --repeats "
           f"{args.repeats} --seconds {args.seconds:g} --real-time {args.real_time:g} --live-io {args.live_io} "
           f"--sharp {args.sharp} --sharp-seconds {args.sharp_seconds:g} "
           f"--ref-python .venv-bench/bin/python)")
    lines = [
        "# Benchmarks", "",
        f"Command: `{cmd}`, on {time.strftime('%Y-%m-%d')}; machine: {_machine()}.", "",
        f"The thesis reservoir (10 Poisson inputs at 50 Hz, 1600 + 400 LIF, p = 0.05, "
        f"~202 k synapses, 1 ms delays), {args.seconds:g} s biological at dt 1 ms, "
        f"{args.repeats} runs each. Wall seconds per biological second (median, min-max); "
        f"ratio = that / the emulator with its default workers and threads (below 1: faster "
        f"than it); `--threads` shares a worker's cores among its threads in fast pacing "
        f"(docs/performance.md §7). The emulator's runs are timed from SYNC0 to the host "
        f"seeing every core in PAUSE; the host sleeps through {POLL_FROM:.0%} of the "
        f"last run's time (one run before each configuration's, not counted, gives the "
        f"first) and then polls every 5 ms: polled throughout, the board runs 10-30 % "
        f"slower on 2 cores (docs/performance.md §11).", "",
        "| configuration | wall s per bio s | min-max | ratio | mean rate (Hz) | build s |",
        "|---|---|---|---|---|---|"]
    for r in rows:
        med = statistics.median(r["per_bio_s"])
        build = "" if r.get("build_s") is None else f"{r['build_s']:.2f}"
        lines.append(f"| {r['config']} | {med:.4f} | {min(r['per_bio_s']):.4f}-"
                     f"{max(r['per_bio_s']):.4f} | {med / base:.2f} | {r['rate_hz']:.1f} | "
                     f"{build} |")
    lines += ["", "Commands:", ""] + [f"- {r['config']}: `{r['command']}`" for r in rows]
    emu = [r for r in rows if "boot_s" in r]
    lines += ["", "| emulator | peak RSS, all processes (MB) | boot: first packet to VER "
              "ready (s) | last packet to VER ready (s) | spikes (every run) |",
              "|---|---|---|---|---|"]
    for r in emu:
        lines.append(f"| {r['config']} | {r['peak_rss_mb']:.0f} | {r['boot_s']:.2f} | "
                     f"{r['ready_after_last_packet_s']:.2f} | "
                     f"{', '.join(map(str, r['spikes']))} |")
    lines += ["", "Boot: host_tools' 28-block SC&MP image sent 10 ms apart (as spinnman "
              "paces it), then VER polled every 20 ms until it answers with real coordinates. "
              "Before the first emulator configuration, one short LSM run on a board of its "
              "own (not counted) completes numba's cache, so that no peak RSS counts LLVM "
              "compiling."]
    if rt:
        la = rt["lateness_ms"]
        lines += ["", f"## Real time with live I/O ({rt['seconds']:g} s)", "",
                  f"`--real-time {rt['seconds']:g}`: the reservoir with its 10 inputs as a live "
                  f"injector fed raw EIEIO from a plain UDP socket (one packet every 10 ms, "
                  f"{rt['events_in']} events in all) and every reservoir spike sent live to a "
                  f"listening socket ({rt['spikes_out']} received), paced at 1 ms per tick, "
                  f"the default workers; beside it an independent probe process (a 0.5 ms "
                  f"sleep, again and again; a wake-up more than 1 ms late is a stall).", "",
                  "| ticks run | overrun ticks (sPyNNaker's count, worst core) | of them not "
                  "explained by a probe stall | tick lateness seen by the output client p50 / "
                  "p99 / max (ms) | probe: stalls > 1 ms, total, longest (ms) |",
                  "|---|---|---|---|---|",
                  f"| {rt['ticks_run']} | {rt['overrun_ticks']} ({rt['overrun_pct']:.2f} %) | "
                  f"{rt['overruns_unexplained']} ({rt['unexplained_pct']:.2f} %) | "
                  f"{la['p50']:.2f} / {la['p99']:.2f} / {la['max']:.2f} | "
                  f"{rt['probe_stalls']}, {rt['probe_stalled_ms']:.0f}, "
                  f"{rt['probe_max_stall_ms']:.1f} |", "",
                  f"An overrun is explained by a stall when the tick overran while the probe "
                  f"was stalled or within {CATCH_UP_TICKS} ticks after (the ticks the board "
                  f"runs back to back to catch up; the target: caught up within 50 ticks); "
                  f"the board's debug report gives the times of its overruns "
                  f"(CLOCK_MONOTONIC, shared with the probe)."]
    if lio:
        lines += ["", "## Live I/O throughput and latency", "",
                  "`--live-io`: a live injector of 4000 keys whose packets all go to the live "
                  "packet gatherer, paced at 1 ms per tick, the default workers; for each rate "
                  "5 s of raw EIEIO (100 16-bit keys per datagram) from a plain UDP socket to "
                  "its reverse IP tag, the output read back through a stripping IP tag. "
                  "Latency: a key's arrival less the last time it was sent.", "",
                  "| events/s offered | events in | events out | lost | latency p50 / p99 "
                  "(ms) |", "|---|---|---|---|---|"]
        for r in lio:
            lines.append(f"| {r['rate']} | {r['events_in']} | {r['events_out']} | "
                         f"{r['lost']} | {r['p50_ms']:.2f} / {r['p99_ms']:.2f} |")
    if sharp:
        ok = [r["n"] for r in sharp if r["overrun_pct"] <= 0.1]
        lines += ["", "## Scale: the Sharp et al. 2012 family in real time", "",
                  f"`--sharp {','.join(str(r['n']) for r in sharp)}`: n Izhikevich neurons "
                  f"(80 % RS, 20 % FS), 400 synapses onto each (n = 10,000: 4 M, Sharp et "
                  f"al. 2012's SpiNNaker benchmark; spinn_emu.bench.sharp2012_network), 100 "
                  f"Poisson noise sources, paced at 1 ms per tick for {args.sharp_seconds:g} "
                  f"s, the default workers. Largest n with <= 0.1 % overrun ticks: "
                  f"{max(ok) if ok else 'none of those tried'}.", "",
                  "| n | synapses | cores | map s | load s | overrun ticks | of them not "
                  "explained by a probe stall (stalls) | RS / FS rate (Hz) | input buffer "
                  "overflows |", "|---|---|---|---|---|---|---|---|---|"]
        for r in sharp:
            lines.append(f"| {r['n']} | {r['synapses']} | {r['cores']} | {r['map_s']:.1f} | "
                         f"{r['load_s']:.1f} | {r['overrun_ticks']} ({r['overrun_pct']:.2f} %) "
                         f"| {r['overruns_unexplained']} ({r['unexplained_pct']:.2f} %; "
                         f"{r['probe_stalls']}) | {r['rs_hz']:.1f} / {r['fs_hz']:.1f} | "
                         f"{r['input_overflows']} |")
    if load:
        tot = [r["total_s"] for r in load]
        lines += ["", "## Load time", "",
                  f"examples/lsm.toml (10 + 2000 LIF, {load[0]['synapses']} synapses) from the "
                  f"file to every core in SYNC0 (read, discover, map, load over SCP with 8 "
                  f"writes in flight, images by flood fill), {len(load)} times: median "
                  f"{statistics.median(tot):.2f} s (min-max {min(tot):.2f}-{max(tot):.2f}; "
                  f"mapping {statistics.median(r['map_s'] for r in load):.2f} s of it)."]
    lines += ["", "The reference simulators compute in floating point and draw their own "
              "Poisson inputs and connections (same rules, same seed for numpy), so their "
              "spikes differ from the board's; the mean rates show the same work is done.",
              ""]
    with open(path, "w") as f:
        f.write("\n".join(lines))


def main(argv=None):
    ap = OneLineParser(prog="python -m spinn_emu.bench", description=__doc__)
    ap.add_argument("--seconds", type=float, default=2.0, help="biological seconds per run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", default="default,1x1,2,4",
                    help="comma-separated emulator configurations: 'default', N (workers) "
                         "or NxT (N workers of T threads)")
    ap.add_argument("--ref-python", metavar="PYTHON",
                    help="interpreter with nest-simulator 3.10 and brian2 2.9 (make bench's "
                         ".venv-bench); without it only the emulator is measured")
    ap.add_argument("--real-time", type=float, default=60.0, metavar="S",
                    help="seconds of the paced run with live I/O (0: skip it)")
    ap.add_argument("--live-io", default="10000,50000,100000,200000", metavar="RATES",
                    help="events/s offered to a live injector routed to the gatherer, "
                         "5 s each, comma-separated (0: skip it)")
    ap.add_argument("--phases", action="store_true",
                    help="print each worker's CPU per tick by phase (tick, route, finish) "
                         "after each emulator run (the board's SPINN_EMU_DEBUG timing)")
    ap.add_argument("--sharp", default="500,1000,2500,5000,10000", metavar="SIZES",
                    help="sizes of the Sharp et al. 2012 family run in real time, "
                         "comma-separated (0: skip it)")
    ap.add_argument("--sharp-seconds", type=float, default=10.0, metavar="S")
    ap.add_argument("--out", default="docs/benchmarks.md")
    args = ap.parse_args(argv)
    if args.phases:
        os.environ["SPINN_EMU_DEBUG"] = "1"             # inherited by the private boards
    try:
        configs = [(None, None) if w == "default" else
                   tuple(int(x) for x in w.split("x")) if "x" in w else (int(w), None)
                   for w in args.workers.split(",")]
        if any(len(c) != 2 for c in configs):
            raise ValueError
    except ValueError:
        ap.error(f"--workers {args.workers!r}: expected 'default', N or NxT, comma-separated")
    if args.repeats < 1 or args.seconds <= 0:
        ap.error("--repeats must be >= 1 and --seconds > 0")
    try:
        rates = [int(r) for r in args.live_io.split(",") if r] if args.live_io != "0" else []
    except ValueError:
        ap.error(f"--live-io {args.live_io!r}: expected events/s, comma-separated, or 0")
    try:
        sharp_sizes = [int(v) for v in args.sharp.split(",") if v] if args.sharp != "0" else []
    except ValueError:
        ap.error(f"--sharp {args.sharp!r}: expected sizes, comma-separated, or 0")
    warm_cache()
    rows = [bench_emulator(w, args.repeats, args.seconds, args.phases, t) for w, t in configs]
    if args.ref_python:
        py = args.ref_python
        rows.append(bench_reference(py, ["nest", "--threads", "1"], args.repeats, args.seconds))
        rows.append(bench_reference(py, ["nest", "--threads", "2"], args.repeats, args.seconds))
        rows.append(bench_reference(py, ["brian2", "--target", "cython"], args.repeats,
                                    args.seconds, warm_up=True))
        rows.append(bench_reference(py, ["brian2", "--target", "cpp_standalone"], args.repeats,
                                    args.seconds))
    rt = bench_real_time(args.real_time, 1000, args.phases) if args.real_time else None
    lio = bench_live_io(rates, 5.0) if rates else None
    sharp = (bench_sharp(sharp_sizes, args.sharp_seconds, args.phases) if sharp_sizes
             else None)
    load = bench_load_time(os.path.join(os.path.dirname(os.path.dirname(
        os.path.abspath(__file__))), "examples", "lsm.toml"))
    report(rows, args, args.out, rt, lio, sharp, load)
    say(f"wrote {args.out}")
    print(json.dumps({"machine": _machine(), "seconds": args.seconds, "results": [
        {k: v for k, v in r.items() if k != "command"} for r in rows], "real_time": rt,
        "live_io": lio, "sharp2012": sharp, "load_time": load}))
    spikes = {tuple(r["spikes"]) for r in rows if "spikes" in r}
    return 0 if len(spikes) == 1 and all(len(s) == 1 for s in spikes) else 1


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (RuntimeError, OSError) as e:
        print(f"bench: error: {e}", file=sys.stderr)
        sys.exit(1)
