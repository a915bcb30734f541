"""Regions: every core's data, as FEC's data specification would write it
(layouts in spinn_emu.protocol.regions, docs/regions.md).

* :func:`neuron_parameters` -- per-neuron values of a population (numbers,
  per-neuron lists and distributions resolved with the network's seed);
* :func:`slice_regions` -- {region id: bytes | size} of one slice's core. A
  SpikeSourceArray spike at time t ms is sent in tick round(t / dt) and reaches its
  targets ``delay`` ticks later.
"""

import numpy as np

from spinn_emu.protocol import regions as L
from spinn_emu.protocol.live_io import InjectorConfig
from host_tools.loader import poisson_regions, population_regions
from host_tools.mapping.synapses import synaptic_data
from host_tools.mapping.keys import KEY_SHIFT
from host_tools.network import DEFAULTS, INITIAL, NEURON_MODELS, NetworkError, values

RATE_ID_MASK = (1 << KEY_SHIFT) - 1        # the source id bits of a rate-control key


def neuron_parameters(pop, rng):
    """{name: float array of pop.size}: PyNN parameters and initial state (lif/izk),
    or {"rate": ...} (poisson). Drawn in a fixed order (parameters by name, then
    initial values by name) so adding a population does not change the others' draws
    -- each population draws from ``rng`` in file order."""
    n = pop.size
    where = f"population {pop.label}"
    if pop.model in DEFAULTS:
        out = {}
        for name in sorted(DEFAULTS[pop.model]):
            out[name] = values(pop.params.get(name, DEFAULTS[pop.model][name]), n, rng,
                               f"{where}: {name}")
        for name in sorted(INITIAL[pop.model]):
            out[name] = values(pop.initial.get(name, INITIAL[pop.model][name]), n, rng,
                               f"{where}: initial {name}")
        return out
    if pop.model == "poisson":
        r = values(pop.rate, n, rng, f"{where}: rate")
        if r.min() < 0:
            raise NetworkError(f"{where}: negative rate {r.min():g} Hz")
        start = values(pop.start, n, rng, f"{where}: start")
        dur = (np.full(n, np.inf) if pop.duration is None
               else values(pop.duration, n, rng, f"{where}: duration"))
        if start.min() < 0 or dur.min() < 0:
            raise NetworkError(f"{where}: negative start or duration")
        return {"rate": r, "start": start, "duration": dur}
    return {}


def slice_regions(s, key, params, blocks, shifts, *, run_ticks=0, pacing=None,
                  time_scale_factor=1, seed=1, dt_ms=1.0, flags=0):
    """``dt_ms``: the time step; ``flags``: the SYSTEM region's (FLAG_RECORDING_PER_RUN)."""
    (base, _mask, colour) = key
    pop = s.pop
    period = int(round(dt_ms * 1000)) * time_scale_factor
    if pop.model in NEURON_MODELS:
        neurons = [{k: float(v[i]) for k, v in params.items()} for i in range(s.lo, s.hi)]
        record, ids = [], {}
        for var in pop.record:
            sel = pop.recorded(var)
            local = sel[(sel >= s.lo) & (sel < s.hi)] - s.lo
            if local.size:
                record.append(var)
                ids[var] = local.tolist()
        return population_regions(
            pop.model, neurons, base_key=base, shifts=tuple(shifts), record=tuple(record),
            run_ticks=run_ticks, pacing=pacing, timer_period_us=period,
            time_scale_factor=time_scale_factor, n_colour_bits=colour,
            synaptic_data=synaptic_data(blocks) if blocks else None, record_ids=ids,
            incoming_spike_buffer_size=pop.incoming_spike_buffer_size, dt_ms=dt_ms,
            flags=flags)
    if pop.model == "poisson":
        # live rates: a change is an MC packet with payload from the control injector,
        # key = its base + source id; the core takes id = key & mask - first id
        sl = slice(s.lo, s.hi)
        return poisson_regions(params["rate"][sl].tolist(), base_key=base,
                               seed=seed * 1000 + s.index, run_ticks=run_ticks,
                               pacing=pacing, timer_period_us=period, n_colour_bits=colour,
                               set_rate_mask=RATE_ID_MASK if pop.live_rates else 0,
                               first_source_id=s.lo, max_rate=pop.max_rate,
                               starts=params["start"][sl].tolist(),
                               durations=params["duration"][sl].tolist(), dt_ms=dt_ms,
                               time_scale_factor=time_scale_factor, flags=flags)
    if pop.model == "injector":
        return {0: L.build_system_region("injector", period, time_scale_factor, 0,
                                         L.PACING_REAL_TIME if pacing is None else pacing,
                                         flags),
                1: InjectorConfig(prefix=base, prefix_type=1).build(), 4: 64}
    if pop.model == "array":
        pairs = [(int(round(t / dt_ms)), i - s.lo) for i in range(s.lo, s.hi)
                 for t in pop.spike_times[i]]
        if any(t < 0 for t, _ in pairs):
            raise NetworkError(f"population {pop.label}: a spike time is negative")
        keys = [base | (i << colour) for i in range(s.n)]
        R = L.SpikeArrayRegion
        return {R.SYSTEM: L.build_system_region("array", period, time_scale_factor, run_ticks,
                                                L.PACING_REAL_TIME if pacing is None else pacing,
                                                flags),
                R.SPIKE_ARRAY_PARAMS: L.build_spike_array_params(keys, pairs, colour),
                R.PROVENANCE: L.SPIKE_ARRAY_PROVENANCE_SIZE}
    raise NetworkError(f"population {pop.label}: model {pop.model!r} has no kernel on the "
                       "board")
