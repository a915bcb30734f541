"""Load, run and read back a :class:`host_tools.mapping.Mapping`, over SCP only
(what FEC does after mapping: write regions and routes, load each kernel's
image on its cores by one NN flood fill, START, SYNC0, wait, extract).

* :func:`load` -- regions, routing tables and kernels; the cores wait in SYNC0;
* :func:`run` -- SYNC0 and wait for the cores to pause at the run's end;
* :class:`Stepper` -- run in steps (FEC's run / pause / new runtime / resume, every
  core included, the live injectors and gatherer too, so all share one clock);
* :func:`spikes` -- (neuron, time ms) rows of a population, sorted by time;
* :func:`matrix` -- (times ms, neuron ids, values (time, neuron)) of v / gsyn;
* :func:`provenance` / :func:`provenance_warnings` -- what the cores counted.
"""
import time

import numpy as np

from spinn_emu.consts import CpuState, Signal
from spinn_emu.protocol import regions as L
from spinn_emu.protocol.aplx import build_image
from spinn_emu.protocol.live_io import GathererConfig
from spinn_emu.protocol.simulation import CMD_RUNTIME, SIMULATION_CONTROL_PORT, runtime_args
from host_tools import controller as ctl
from host_tools.loader import load_regions, read_channel, read_provenance

KERNEL = {"lif": "lif", "izk": "izk", "lif_cond": "lif_cond", "poisson": "poisson",
          "injector": "injector",
          "array": "array"}
#: provenance counters worth a warning when non-zero (name -> what it means)
WARN = {"timer_tic_has_overrun": "ticks overran (real time not held)",
        "n_saturations": "ring-buffer additions saturated",
        "n_buffer_overflows": "input buffer overflows (packets lost)",
        "n_late_packets": "packets arrived late",
        "spikes_late": "spikes arrived late",
        "n_invalid_pop_table_hits": "packets matched no master population table entry",
        "rows_out_of_range": "synaptic rows out of range",
        "rate_changes_dropped": "Poisson rate changes dropped"}


def load(conn, mapping, app_id, progress=lambda text: None):
    """Write every core's regions and the routing tables, load the kernels and start
    them; returns the number of cores, waiting in SYNC0."""
    t0 = time.monotonic()
    n = len(mapping.slices)
    for k, s in enumerate(mapping.slices):
        (x, y), p = mapping.where(s)
        s.layout = load_regions(conn, x, y, p, app_id, mapping.regions[s.index])
        if time.monotonic() - t0 > 1.0 and (k + 1) % 8 == 0:
            progress(f"loading: regions of {k + 1} of {n} cores written")
    if mapping.gatherer is not None:
        (x, y), p = mapping.gatherer
        load_regions(conn, x, y, p, app_id, {0: L.build_system_region(
                                                 "gatherer", mapping.timer_period_us,
                                                 mapping.time_scale_factor, 0,
                                                 L.PACING_REAL_TIME, mapping.flags),
                                             1: GathererConfig(sdp_tag=mapping.live_tag).build(),
                                             2: 64})
    for (x, y), entries in sorted(mapping.tables.items()):
        ctl.load_routes(conn, x, y, [(e.key, e.mask, e.route) for e in entries], app_id)
    kernels = {}
    for s in mapping.slices:
        (chip, p) = mapping.where(s)
        kernels.setdefault(KERNEL[s.pop.model], {}).setdefault(chip, []).append(p)
    if mapping.gatherer is not None:
        chip, p = mapping.gatherer
        kernels.setdefault("gatherer", {}).setdefault(chip, []).append(p)
    total = 0
    for kernel, targets in kernels.items():
        ctl.flood_fill_application(conn, targets, build_image(kernel), app_id)
        total += sum(len(v) for v in targets.values())
    ctl.wait_for_state(conn, app_id, CpuState.CPU_STATE_WAIT, total)
    ctl.send_signal(conn, Signal.SIG_START, app_id)
    ctl.wait_for_state(conn, app_id, CpuState.CPU_STATE_SYNC0, total, timeout=120)
    progress(f"loaded {total} cores, {sum(map(len, mapping.tables.values()))} routing "
             f"entries in {time.monotonic() - t0:.1f} s")
    return total


def run(conn, mapping, app_id, n_cores, ticks, timeout=None):
    """SYNC0, then wait until the cores with a run length (not injectors) pause."""
    ctl.send_signal(conn, Signal.SIG_SYNC0, app_id)
    endless = sum(1 for s in mapping.slices if s.pop.model == "injector") + (
        1 if mapping.gatherer is not None else 0)
    ctl.wait_for_state(conn, app_id, CpuState.CPU_STATE_PAUSE, n_cores - endless,
                       timeout=timeout or 60 + ticks / 100, poll=0.05)


def all_cores(mapping):
    """[(x, y, p)] of every core of the mapping: its slices and the live gatherer."""
    out = [(*mapping.where(s)[0], mapping.where(s)[1]) for s in mapping.slices]
    if mapping.gatherer is not None:
        (x, y), p = mapping.gatherer
        out.append((x, y, p))
    return out


class Stepper:
    """Run a loaded mapping ``ticks`` at a time, pausing in between, as sPyNNaker's
    ``run(t)`` called repeatedly does: each step gives every core (injectors and the
    gatherer included, so their clocks stay with the neurons') a new run time over
    its simulation-control port -- each answers once it has taken it, so whatever
    was sent to a core before (live input) has reached it -- then the sync signal
    it waits for, then waits until all have paused. ``steps`` counts the steps run;
    the time the cores have reached is ``now``."""

    def __init__(self, conn, mapping, app_id, poll=0.001):
        self.conn, self.mapping, self.app_id = conn, mapping, app_id
        self.cores = all_cores(mapping)
        self.now = 0
        self.steps = 0
        self.poll = poll

    def _runtime(self, ticks):
        for x, y, p in self.cores:
            a1, a2, a3, data = runtime_args(ticks, self.now)
            self.conn.call(x, y, p, CMD_RUNTIME, a1, a2, a3, data=data,
                           port=SIMULATION_CONTROL_PORT)

    def start_free(self, ticks=None):
        """Start every core for ``ticks`` (None: until stopped) without waiting."""
        self._runtime(ticks)
        ctl.send_signal(self.conn, Signal.SIG_SYNC0, self.app_id)
        self.steps += 1

    def step(self, ticks, timeout=None):
        self._runtime(ticks)
        sig = Signal.SIG_SYNC0 if self.steps % 2 == 0 else Signal.SIG_SYNC1
        ctl.send_signal(self.conn, sig, self.app_id)
        ctl.wait_for_state(self.conn, self.app_id, CpuState.CPU_STATE_PAUSE, len(self.cores),
                           timeout=timeout or 30 + ticks / 100, poll=self.poll)
        self.steps += 1
        self.now += ticks


def spikes(conn, mapping, label):
    """(n, 2) int64 array of (neuron id, time ms) of population ``label``, sorted by
    time then neuron."""
    rows = []
    for s in mapping.slices_of(label):
        pop = s.pop
        if "spikes" not in pop.record or s.layout is None:
            continue
        (x, y), _ = mapping.where(s)
        ids = pop.recorded("spikes")
        local = ids[(ids >= s.lo) & (ids < s.hi)] - s.lo
        if not local.size:
            continue
        if pop.model == "poisson":
            raw = read_channel(conn, x, y, s.layout, L.PoissonRegion.SPIKE_HISTORY, 0)
            recs = L.parse_poisson_spike_records(raw, s.n)
        else:
            # after the matrix channels: v, gsyn_exc, gsyn_inh (izk's u is never asked for)
            raw = read_channel(conn, x, y, s.layout, L.PopulationRegion.RECORDING,
                               len(L.LIF_RECORDABLES))
            recs = L.parse_spike_records(raw, len(local))
        for t, idx in recs:
            if pop.model == "poisson":        # a count per source (several in a tick)
                glob = np.repeat(np.arange(s.n, dtype=np.int64), idx)
                glob = glob[np.isin(glob, local)] + s.lo
            else:
                glob = local[np.asarray(idx, np.int64)] + s.lo
            rows.append(np.stack([glob, np.full(len(glob), t, np.int64)], 1))
    if not rows:
        return np.zeros((0, 2), np.int64)
    out = np.concatenate(rows)
    return out[np.lexsort((out[:, 0], out[:, 1]))]


def matrix(conn, mapping, label, var):
    """(times ms, neuron ids, values float (time, neuron)) of ``var`` (v, gsyn_exc,
    gsyn_inh) recorded from population ``label``, in mV / nA as the chip holds them
    (s16.15 / 32768)."""
    cols, ids_all, times = [], [], None
    for s in mapping.slices_of(label):
        pop = s.pop
        ids = pop.recorded(var)
        local = ids[(ids >= s.lo) & (ids < s.hi)] - s.lo
        if not local.size or s.layout is None:
            continue
        (x, y), _ = mapping.where(s)
        ch = L.LIF_RECORDABLES.index(var)
        raw = read_channel(conn, x, y, s.layout, L.PopulationRegion.RECORDING, ch)
        t, vals = L.parse_matrix_records(raw, len(local))
        times = np.asarray(t, np.int64) if times is None else times
        cols.append(np.asarray(vals, np.int64)[:len(times)] / 32768.0)
        ids_all.append(local + s.lo)
    if not cols:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 0))
    n = min(len(c) for c in cols)
    return times[:n], np.concatenate(ids_all), np.concatenate([c[:n] for c in cols], 1)


def provenance(conn, mapping):
    """{slice label: {counter: value}} of every neuron and Poisson core."""
    out = {}
    for s in mapping.slices:
        if s.pop.model in ("lif", "izk", "lif_cond", "poisson") and s.layout is not None:
            (x, y), _ = mapping.where(s)
            kind = "poisson" if s.pop.model == "poisson" else "neuron"
            out[s.label] = read_provenance(conn, x, y, s.layout, kind)
    return out


def provenance_warnings(prov):
    """One line per non-zero counter of :data:`WARN`, summed over the cores."""
    tot = {}
    for counters in prov.values():
        for k, v in counters.items():
            if k in WARN and v:
                tot[k] = tot.get(k, 0) + int(v)
    return [f"warning: {v} {WARN[k]} ({k})" for k, v in tot.items()]
