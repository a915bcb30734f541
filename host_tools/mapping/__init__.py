"""The mapping pipeline: a :class:`host_tools.network.Network` onto a discovered
machine, one plain function per step (each module's docstring gives its
signature), so a step can be swapped as in rig:

1. :func:`~.partition.partition` -- populations into core-sized slices;
2. :func:`~.place.place` -- slices onto application cores;
3. :func:`~.keys.allocate_keys` -- a key block per slice;
4. :func:`~.synapses.connections` / :func:`~.synapses.ring_buffer_shifts` /
   :func:`~.synapses.synaptic_block` -- connectivity and synaptic matrices;
5. :func:`~.routing.route` -- a multicast tree per slice, its entries per chip;
6. :func:`~.minimise.minimise` -- tables that fit their routers;
7. :mod:`.regions` -- every core's data regions.

:func:`map_network` runs them in that order and returns a :class:`Mapping`,
which :mod:`host_tools.application` loads, runs and reads back.
"""
from dataclasses import dataclass, field

import numpy as np

from host_tools.mapping import regions as rg
from host_tools.network import WEIGHT_SCALE, NetworkError
from host_tools.mapping.keys import allocate_keys
from host_tools.mapping.minimise import minimise
from host_tools.mapping.partition import partition
from host_tools.mapping.place import place
from host_tools.mapping.routing import Net, net_tree, route, defaultable
from host_tools.mapping.synapses import (EXC, INH, connections, ring_buffer_shifts,
                                         synaptic_block, weights_to_int)

ROUTER_ENTRIES = 1023        # a router's entries for applications (entry 1023: SC&MP's)


@dataclass
class Mapping:
    network: object
    machine: object
    slices: list
    placements: dict                 # slice index -> ((x, y), core)
    keys: dict                       # slice index -> (key, mask, colour bits)
    tables: dict                     # chip -> [RoutingEntry], minimised
    regions: dict                    # slice index -> {region id: bytes | size}
    gatherer: tuple = None           # ((x, y), core) of the live packet gatherer
    shifts: dict = field(default_factory=dict)    # post label -> (exc, inh) shift
    n_synapses: int = 0
    unminimised: dict = field(default_factory=dict)   # chip -> entries before minimising
    live_tag: int = 1
    timer_period_us: int = 1000      # dt in µs x time-scale factor (every core's timer)
    time_scale_factor: int = 1
    flags: int = 0                   # the SYSTEM regions' flags

    def slices_of(self, label):
        return [s for s in self.slices if s.pop.label == label]

    def where(self, s):
        return self.placements[s.index]


def map_network(network, machine, *, run_ticks=0, pacing=None, placer="spread",
                router_entries=None, time_scale_factor=1, live_tag=1, max_atoms=None,
                entries_per_neuron=False, sdram=None, busy_cores=None, flags=0):
    """Run the pipeline. ``router_entries``: {chip: free entries} from discovery
    (default ROUTER_ENTRIES each), ``sdram``: {chip: largest free SDRAM block} (each
    core's regions are one block; checked when given), ``busy_cores``: {chip: cores
    another application holds}; ``run_ticks`` 0 runs until stopped.
    ``entries_per_neuron`` routes each neuron's key with an entry of its own (as a
    naive router would), not one per slice: tables then need minimising (the tests
    use it to exercise minimisation on a board whose 63 cores never need 1,024
    entries otherwise)."""
    network.validate()
    slices = partition(network, max_atoms)
    live = any(p.live_output for p in network.populations)
    placements, gatherer = place(slices, machine, placer, live, busy_cores)
    keys = allocate_keys(slices)
    by_pop = {}
    for s in slices:
        by_pop.setdefault(s.pop.label, []).append(s)

    # connectivity: all projections, in file order, from one seeded stream
    rng = np.random.default_rng([network.seed, 1])
    conns = {k: connections(network, pr, rng) for k, pr in enumerate(network.projections)}
    shifts = ring_buffer_shifts(network, conns)

    # per (pre slice, post slice): the synapses of every projection between them
    pair = {}
    n_syn = 0
    for k, pr in enumerate(network.projections):
        i, j, w, d = conns[k]
        n_syn += len(i)
        t = INH if pr.receptor == "inhibitory" else EXC
        wi = weights_to_int(w * WEIGHT_SCALE.get(network.population(pr.post).model, 1.0),
                            shifts[pr.post][t])
        pre_sl, post_sl = by_pop[pr.pre], by_pop[pr.post]
        pre_lo = np.array([s.lo for s in pre_sl])
        post_lo = np.array([s.lo for s in post_sl])
        a = np.searchsorted(pre_lo, i, side="right") - 1
        b = np.searchsorted(post_lo, j, side="right") - 1
        code = a * len(post_sl) + b
        order = np.argsort(code, kind="stable")
        code_s = code[order]
        bounds = np.flatnonzero(np.diff(code_s)) + 1
        for sel in np.split(order, bounds) if len(order) else []:
            ps, qs = pre_sl[a[sel[0]]], post_sl[b[sel[0]]]
            pair.setdefault((ps.index, qs.index), []).append(
                (i[sel] - ps.lo, j[sel] - qs.lo, wi[sel], d[sel], np.full(len(sel), t)))

    blocks = {}
    targets = {s.index: set() for s in slices}
    for (pi, qi), parts in pair.items():
        pre, post, wi, d, t = (np.concatenate(x) for x in zip(*parts))
        ps = slices[pi]
        rl, words = synaptic_block(pre, post, wi, d, t, ps.n)
        key, mask, colour = keys[pi]
        blocks.setdefault(qi, []).append((key, mask, colour, ps.n, rl, words))
        targets[pi].add(placements[qi])
    for s in slices:
        if s.pop.live_output:
            targets[s.index].add(gatherer)
        controlled = getattr(s.pop, "controls", None)
        if controlled is not None:                 # rate changes to the Poisson cores
            targets[s.index] |= {placements[q.index] for q in by_pop[controlled]}

    # routing: one net per source slice that reaches anything
    nets = []
    for s in slices:
        if not targets[s.index]:
            continue
        key, mask, colour = keys[s.index]
        if entries_per_neuron:
            step = 1 << colour
            nets += [Net(key + i * step, (0xFFFFFFFF << colour) & 0xFFFFFFFF,
                         placements[s.index][0], targets[s.index], f"{s.label}#{i}")
                     for i in range(s.n)]
        else:
            nets.append(Net(key, mask, placements[s.index][0], targets[s.index], s.label))
    raw = route(nets, machine)
    protected = _defaulted(nets, machine)
    for s in slices:            # sent, routed nowhere: dropped at the source, so no cover
        if not targets[s.index]:
            protected.setdefault(placements[s.index][0], []).append(keys[s.index][:2])
    tables = {}
    for chip, entries in raw.items():
        free = (router_entries or {}).get(chip, ROUTER_ENTRIES)
        tables[chip] = minimise(entries, free, protected.get(chip, ()), f" of chip {chip}")

    regions = {}
    pops_rng = np.random.default_rng([network.seed, 0])
    params = {p.label: rg.neuron_parameters(p, pops_rng) for p in network.populations}
    for s in slices:
        if s.pop.label not in params:
            params[s.pop.label] = {}                 # a rate-control injector
        regions[s.index] = rg.slice_regions(
            s, keys[s.index], params[s.pop.label], blocks.get(s.index, []),
            shifts.get(s.pop.label, (0, 0)), run_ticks=run_ticks, pacing=pacing,
            time_scale_factor=time_scale_factor, seed=network.seed,
            dt_ms=network.timestep_ms, flags=flags)
    if sdram:
        _check_sdram(slices, placements, regions, sdram)
    return Mapping(network, machine, slices, placements, keys, tables, regions, gatherer,
                   shifts, n_syn, raw, live_tag,
                   int(round(network.timestep_ms * 1000)) * time_scale_factor,
                   time_scale_factor, flags)


def _check_sdram(slices, placements, regions, sdram):
    """Each core's regions must fit the chip's largest free block, and all of a
    chip's cores its free SDRAM (an estimate: blocks are not merged)."""
    from spinn_emu.protocol.regions import layout_regions
    per_chip = {}
    for s in slices:
        chip = placements[s.index][0]
        size = layout_regions(0, regions[s.index]).total_size + 16
        if size > sdram.get(chip, 1 << 62):
            raise NetworkError(f"slice {s.label} needs {size} bytes of SDRAM; chip {chip} "
                               f"has a largest free block of {sdram[chip]}")
        per_chip[chip] = per_chip.get(chip, 0) + size
    for chip, need in per_chip.items():
        if need > sdram.get(chip, 1 << 62):
            raise NetworkError(f"chip {chip}: its cores need {need} bytes of SDRAM, "
                               f"{sdram[chip]} are free (place with fewer cores per chip)")


def _defaulted(nets, machine):
    """{chip: [(key, mask)]} of nets whose packets cross the chip by default routing
    (no entry there): a merged entry must not capture them."""
    out = {}
    trees = {}
    for net in nets:
        words, parent = net_tree(machine, net, trees)
        for chip, w in words.items():
            if w and defaultable(chip, w, net, parent):
                out.setdefault(chip, []).append((net.key, net.mask))
    return out
