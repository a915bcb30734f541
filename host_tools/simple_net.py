"""A first, small network mapper: populations and fixed-probability
projections onto the board's cores, with keys, routes and synaptic matrices,
loaded and run over UDP like any host would.

It is deliberately simple (one slice of <= 256 neurons per core, placement
round-robin over the chips, one routing entry per source core and chip);
the full mapping pipeline with pluggable partition / place / route steps
(style.md §3 ``host_tools/mapping``) replaces its internals later.

Choices (documented in docs/simple_net.md):
* keys: source slice s gets base ``(s + 1) << 12`` and mask 0xFFFFF000;
  neuron i sends ``base + (i << 4) | colour`` (4 colour bits, §3.8); an
  injector slice sends ``base + id`` (no colour bits).
* weights are drawn normal(mean, sd) per synapse and clipped at 0 (a weight
  never changes sign); inhibitory projections carry magnitudes on synapse
  type 1.
* ring-buffer shifts follow sPyNNaker's zero-delay-variance rule: per post
  population and type, the sum over projections of (spikes per tick of the
  source) x w_max x max fan-in (§3.5).
"""
from dataclasses import dataclass, field

import numpy as np

from spinn_emu.consts import CpuState, Signal
from spinn_emu.protocol.aplx import build_image
from spinn_emu.protocol import sdram_layout as L
from spinn_emu.protocol.live_io import GathererConfig, InjectorConfig
from host_tools import controller as ctl
from host_tools.loader import (load_regions, poisson_regions, population_regions,
                               read_provenance, read_spikes)

MAX_PER_CORE = 256
KEY_SHIFT = 12
KEY_MASK = 0xFFFFF000
EXC, INH = 0, 1


@dataclass
class Population:
    label: str
    model: str                      # "lif", "izk", "poisson", "injector"
    size: int
    params: dict = field(default_factory=dict)   # shared PyNN parameters (lif/izk)
    rate_hz: float = 0.0            # poisson
    record: tuple = ("spikes",)
    live_out: bool = False          # send its spikes to the live packet gatherer


@dataclass
class Projection:
    pre: str
    post: str
    p: float
    weight: float                   # mean magnitude, nA
    weight_sd: float = 0.0
    receptor: int = EXC
    delay: int = 1


@dataclass
class Slice:
    pop: Population
    lo: int
    hi: int
    sid: int
    chip: tuple = None
    core: int = None
    layout: object = None

    @property
    def n(self):
        return self.hi - self.lo

    @property
    def key(self):
        return (self.sid + 1) << KEY_SHIFT


@dataclass
class Mapping:
    slices: list
    pops: dict
    routes: dict                    # chip -> [(key, mask, route)]
    regions: dict                   # slice sid -> {region: bytes | size}
    gatherer: tuple = None          # (chip, core)
    live_tag: int = 1


def _first_link(machine, a, b):
    for l in machine.links[a]:
        if machine.neighbour(a, l) == b:
            return l
    raise ValueError(f"no direct link from {a} to {b} (this mapper routes one hop only)")


def _connections(pre, post, proj, rng):
    """(pre index, post index, |weight|) arrays of one fixed-probability projection."""
    mask = rng.random((pre.size, post.size)) < proj.p
    i, j = np.nonzero(mask)
    w = np.abs(proj.weight) + proj.weight_sd * rng.standard_normal(len(i))
    return i, j, np.clip(w, 0.0, None)


def map_network(pops, projs, machine, seed=1, pacing=L.PACING_REAL_TIME, run_ticks=0,
                time_scale_factor=1, live_tag=1):
    """Partition, place, key, route and build every core's regions on ``machine``
    (:func:`host_tools.machine.discover_machine`)."""
    board, eth = machine.chips, machine.eth_chip
    pops = {p.label: p for p in pops}
    rng = np.random.default_rng(seed)
    slices = []
    for p in pops.values():
        step = p.size if p.model == "injector" else MAX_PER_CORE
        for lo in range(0, p.size, step):
            slices.append(Slice(p, lo, min(p.size, lo + step), len(slices)))
    live = any(p.live_out for p in pops.values())
    # placement: the gatherer and injectors on the Ethernet chip, the rest round-robin
    free = {c: list(range(1, machine.cores_per_chip)) for c in board}
    gatherer = (eth, free[eth].pop(0)) if live else None
    order = [s for s in slices if s.pop.model == "injector"] + \
            [s for s in slices if s.pop.model != "injector"]
    rr = 0
    for s in order:
        if s.pop.model == "injector":
            chip = eth
        else:
            for _ in board:
                chip = board[rr % len(board)]
                rr += 1
                if free[chip]:
                    break
        if not free[chip]:
            raise ValueError("the network needs more cores than the board has")
        s.chip, s.core = chip, free[chip].pop(0)
    by_pop = {lab: [s for s in slices if s.pop.label == lab] for lab in pops}

    # connectivity, per post slice: {pre slice sid: rows}
    incoming = {s.sid: {} for s in slices}
    max_w = {lab: [0.0, 0.0] for lab in pops}
    for pr in projs:
        pre, post = pops[pr.pre], pops[pr.post]
        i, j, w = _connections(pre, post, pr, rng)
        fan_in = np.bincount(j, minlength=post.size).max() if len(j) else 0
        rate = (1 if pre.model != "poisson"
                else L.poisson_max_spikes_per_tick(pre.rate_hz))
        max_w[pr.post][pr.receptor] += rate * (w.max() if len(w) else 0.0) * fan_in
        pr._conn = (i, j, w)
    shifts = {lab: [L.ring_buffer_shift(max_w[lab][t]) for t in (EXC, INH)] for lab in pops}
    for pr in projs:
        i, j, w = pr._conn
        for ps in by_pop[pr.pre]:
            for qs in by_pop[pr.post]:
                sel = (i >= ps.lo) & (i < ps.hi) & (j >= qs.lo) & (j < qs.hi)
                if not sel.any():
                    continue
                rows = incoming[qs.sid].setdefault(ps.sid, [[] for _ in range(ps.n)])
                sh = shifts[pr.post][pr.receptor]
                for a, b, ww in zip(i[sel] - ps.lo, j[sel] - qs.lo, w[sel]):
                    rows[a].append(L.Synapse(int(b), L.weight_to_int(ww, sh), pr.delay, pr.receptor))

    # routes: from each source slice to the cores of its targets (and the gatherer)
    targets = {s.sid: set() for s in slices}
    for q in slices:
        for sid in incoming[q.sid]:
            targets[sid].add((q.chip, q.core))
    for s in slices:
        if s.pop.live_out:
            targets[s.sid].add(gatherer)
    routes = {c: [] for c in board}
    for s in slices:
        if not targets[s.sid]:
            continue
        chips = {c for c, _ in targets[s.sid]}
        for c in board:
            route = 0
            for tc, tp in targets[s.sid]:
                if tc == c:
                    route |= 1 << (6 + tp)
            if c == s.chip:
                for other in chips - {c}:
                    route |= 1 << _first_link(machine, c, other)
            if route:
                routes[c].append((s.key, KEY_MASK, route))

    # regions
    regions = {}
    for s in slices:
        m = s.pop.model
        if m in ("lif", "izk"):
            srcs = [L.SynapticSource(slices[sid].key, KEY_MASK, rows, n_neurons=slices[sid].n,
                                     n_colour_bits=0 if slices[sid].pop.model == "injector" else 4)
                    for sid, rows in sorted(incoming[s.sid].items())]
            regions[s.sid] = population_regions(
                m, [dict(s.pop.params)] * s.n, base_key=s.key, sources=srcs,
                shifts=tuple(shifts[s.pop.label]), record=s.pop.record, run_ticks=run_ticks,
                pacing=pacing, timer_period_us=1000 * time_scale_factor,
                time_scale_factor=time_scale_factor)
        elif m == "poisson":
            regions[s.sid] = poisson_regions([s.pop.rate_hz] * s.n, base_key=s.key,
                                             seed=seed * 1000 + s.sid, run_ticks=run_ticks,
                                             pacing=pacing, timer_period_us=1000 * time_scale_factor)
        elif m == "injector":
            regions[s.sid] = {0: L.build_system_region("injector", 1000 * time_scale_factor,
                                                       time_scale_factor, 0, pacing),
                              1: InjectorConfig(prefix=s.key, prefix_type=1).build(), 4: 64}
        else:
            raise ValueError(f"population {s.pop.label}: unknown model {m!r}")
    return Mapping(slices, pops, routes, regions, gatherer, live_tag)


def load(conn, mapping, app_id, progress=lambda text: None):
    """Write every core's regions and routes, load the kernels; cores wait in SYNC0."""
    n = 0
    for s in mapping.slices:
        (x, y), p = s.chip, s.core
        s.layout = load_regions(conn, x, y, p, app_id, mapping.regions[s.sid])
        n += 1
    if mapping.gatherer is not None:
        (x, y), p = mapping.gatherer
        load_regions(conn, x, y, p, app_id, {0: L.build_system_region("gatherer"),
                                             1: GathererConfig(sdp_tag=mapping.live_tag).build(),
                                             2: 64})
    for c, entries in mapping.routes.items():
        ctl.load_routes(conn, c[0], c[1], entries, app_id)
    progress(f"regions of {n} cores and {sum(map(len, mapping.routes.values()))} routes written")
    kernels = {}
    for s in mapping.slices:
        kernels.setdefault(s.pop.model, {}).setdefault(s.chip, []).append(s.core)
    if mapping.gatherer is not None:
        kernels.setdefault("gatherer", {}).setdefault(mapping.gatherer[0], []).append(mapping.gatherer[1])
    total = 0
    for kernel, targets in kernels.items():
        ctl.load_application(conn, targets, build_image(kernel), app_id)
        total += sum(len(v) for v in targets.values())
    ctl.wait_for_state(conn, app_id, CpuState.CPU_STATE_WAIT, total)
    ctl.send_signal(conn, Signal.SIG_START, app_id)
    ctl.wait_for_state(conn, app_id, CpuState.CPU_STATE_SYNC0, total, timeout=120)
    return total


def start(conn, app_id):
    ctl.send_signal(conn, Signal.SIG_SYNC0, app_id)


def spikes(conn, mapping, label):
    """[(tick, neuron id)] of a lif / izk population, from its recordings."""
    out = []
    for s in mapping.slices:
        if s.pop.label == label:
            for t, ids in read_spikes(conn, s.chip[0], s.chip[1], s.layout, s.pop.model, s.n):
                out += [(t, s.lo + i) for i in ids]
    return sorted(out)


def provenance(conn, mapping, label):
    out = []
    for s in mapping.slices:
        if s.pop.label == label:
            kind = "poisson" if s.pop.model == "poisson" else "neuron"
            out.append(read_provenance(conn, s.chip[0], s.chip[1], s.layout, kind))
    return out
