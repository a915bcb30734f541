"""Loading a core's configuration as FEC does: allocate SDRAM (tag 200 + p),
write the data-spec pointer table and the regions, point vcpu user0 at the
table (protocols §7.2). Region layouts come from spinn_emu.protocol."""
from spinn_emu.consts import VCPU_BASE, VCPU_SIZE
from spinn_emu.protocol.regions import layout_regions
from host_tools.controller import sdram_alloc

USER0 = 112
DSG_TAG_BASE = 200          # FEC: the region table is allocated with tag 200 + core


def load_regions(conn, x, y, p, app_id, regions):
    """``regions``: {region id: bytes | reserved size}. Returns the RegionLayout."""
    # regions are 16-byte aligned in absolute terms and SARK's pointers are only
    # 8-byte aligned, so allow for the padding shifting by up to 15 bytes
    size = layout_regions(0, regions).total_size + 16
    base = sdram_alloc(conn, x, y, size, app_id, tag=DSG_TAG_BASE + p)
    lay = layout_regions(base, regions)
    for addr, data in lay.writes:
        conn.write(x, y, addr, data)
    conn.write(x, y, VCPU_BASE + VCPU_SIZE * p + USER0, base.to_bytes(4, "little"))
    return lay


# --- region sets of the computing kernels (layouts: docs/regions.md) ------------

def population_regions(model, neurons, *, base_key, sources=(), shifts=(5, 5),
                       record=("spikes",), run_ticks=0, pacing=None, timer_period_us=1000,
                       time_scale_factor=1, max_delay_slots=16, record_space=None,
                       n_colour_bits=4, synaptic_data=None, record_ids=None,
                       incoming_spike_buffer_size=256, dt_ms=1.0, flags=0):
    """Regions of a lif / izk core: ``neurons`` are PyNN parameter dicts,
    ``sources`` the :class:`SynapticSource` entries of its master population
    table (or ``synaptic_data``: its (POPULATION_TABLE, SYNAPTIC_MATRIX) bytes, made
    by host_tools.mapping.synapses), ``record`` a subset of v, gsyn_exc, gsyn_inh,
    (u), spikes; ``record_ids``: {variable: local neuron ids} (default: all).
    ``record_space``: bytes of every recording channel; by default each recorded
    channel gets what the run needs (:func:`recording_spaces`), the others none."""
    from spinn_emu.protocol import regions as L
    from host_tools.mapping import rules
    R = L.PopulationRegion
    n = len(neurons)
    if synaptic_data is None:
        pt, mat = rules.build_synaptic_data(list(sources), max_delay_slots=max_delay_slots)
    else:
        pt, mat = synaptic_data
    build = {"lif": L.build_lif_params, "izk": L.build_izk_params,
             "lif_cond": L.build_lif_cond_params}[model]
    rates = {v: 1 for v in record}
    n_vars = len(L.IZK_RECORDABLES if model == "izk" else L.LIF_RECORDABLES)
    regions = {
        R.SYSTEM: L.build_system_region(model, timer_period_us, time_scale_factor, run_ticks,
                                        L.PACING_REAL_TIME if pacing is None else pacing,
                                        flags),
        R.CORE_PARAMS: L.build_core_params(n, shifts, rules.neuron_keys(base_key, n, n_colour_bits),
                                           n_colour_bits),
        R.NEURON_PARAMS: build(neurons, dt_ms=dt_ms),
        R.CURRENT_SOURCE_PARAMS: L.build_current_source_params(),
        R.SYNAPSE_PARAMS: L.build_synapse_params(
            shifts, max_delay_slots, incoming_spike_buffer_size=incoming_spike_buffer_size),
        R.NEURON_RECORDING: L.build_neuron_recording(n, rates, model=model,
                                                     neurons=record_ids),
        R.PROVENANCE_DATA: L.NEURON_PROVENANCE_SIZE,
        R.RECORDING: L.build_recording_header(
            [record_space] * (n_vars + 2) if record_space is not None else
            recording_spaces(model, n, record, record_ids, run_ticks, n_vars + 2)),
    }
    if sources or synaptic_data is not None:
        regions[R.POPULATION_TABLE] = pt
        regions[R.SYNAPTIC_MATRIX] = mat
    return regions


MIN_RECORD_SPACE = 64 * 1024        # bytes a recorded channel gets at least
ENDLESS_RECORD_SPACE = 1 << 20      # ... and for a run without an end


def recording_spaces(model, n, record, record_ids, run_ticks, n_channels):
    """Bytes per recording channel (v, gsyn_exc, gsyn_inh, [u], spikes, packets per
    tick, then unused): a recorded channel holds ``run_ticks`` records (at least
    MIN_RECORD_SPACE; ENDLESS_RECORD_SPACE for a run without an end, or more ticks
    added by a later runtime), an unrecorded one nothing, as sPyNNaker sizes its
    recording by the run time."""
    from spinn_emu.protocol import regions as L
    ids = record_ids or {}

    def space(words_per_tick):
        if not run_ticks:
            return ENDLESS_RECORD_SPACE
        return max(MIN_RECORD_SPACE, 4 * run_ticks * words_per_tick)
    names = list(L.LIF_RECORDABLES) + (["u"] if model == "izk" and "u" in record else [])
    out = [space(1 + len(ids.get(v, range(n)))) if v in record else 0 for v in names]
    n_spk = len(ids.get("spikes", range(n)))
    out.append(space(1 + L.bit_field_words(n_spk)) if "spikes" in record else 0)
    out.append(0)                               # packets per tick: not recorded
    return (out + [0] * n_channels)[:n_channels]


def poisson_regions(rates_hz, *, base_key, seed, run_ticks=0, pacing=None,
                    timer_period_us=1000, record_space=1 << 20, n_colour_bits=4,
                    set_rate_mask=0, first_source_id=0, max_rate=None, starts=None,
                    durations=None, dt_ms=1.0, time_scale_factor=1, flags=0):
    """Regions of a poisson core: one rate per source, from ``starts`` (ms, default 0)
    for ``durations`` (ms, inf or None: forever), changed live by rate packets when
    ``set_rate_mask`` is given (``max_rate`` bounds them)."""
    from spinn_emu.protocol import regions as L
    from host_tools.mapping import rules
    R = L.PoissonRegion
    n = len(rates_hz)
    starts = starts or [0.0] * n
    durations = durations or [None] * n
    sources = [[(float(r), float(a), None if d is None or d == float("inf") else float(d))]
               for r, a, d in zip(rates_hz, starts, durations)]
    return {
        R.SYSTEM: L.build_system_region("poisson", timer_period_us, time_scale_factor,
                                        run_ticks,
                                        L.PACING_REAL_TIME if pacing is None else pacing,
                                        flags),
        R.POISSON_PARAMS: L.build_poisson_params(
            n, L.mars_kiss_seed(seed), keys=rules.neuron_keys(base_key, n, n_colour_bits),
            dt_ms=dt_ms,
            max_spikes_per_tick=rules.poisson_max_spikes_per_tick(
                max(list(rates_hz) + [max_rate or 0], default=0), dt_ms),
            set_rate_neuron_id_mask=set_rate_mask, first_source_id=first_source_id,
            n_colour_bits=n_colour_bits),
        R.RATES: 4 * (2 + 6) * n,
        R.EXPANDER: L.build_poisson_expander(sources),
        R.SPIKE_HISTORY: L.build_recording_header([record_space]),
        R.PROVENANCE: L.POISSON_PROVENANCE_SIZE,
        R.SDRAM_EDGE_PARAMS: L.build_poisson_sdram_edge(),
    }


def read_channel(conn, x, y, layout, header_region, channel):
    """The bytes recorded so far in one recording channel (SCP READ)."""
    from spinn_emu.protocol import regions as L
    hdr = layout.addresses[header_region]
    n = conn.read_word(x, y, hdr)
    chans = L.parse_recording_header(conn.read(x, y, hdr, 4 + 12 * n))
    ch = chans[channel]
    return conn.read(x, y, ch.data, ch.size) if ch.size else b""


def read_spikes(conn, x, y, layout, model, n_neurons):
    """[(tick, neuron ids)] from a lif / izk core's spike channel."""
    from spinn_emu.protocol import regions as L
    # the spike channel follows the matrix ones: izk has 3 unless u is recorded, which
    # population_regions never asks for
    nv = len(L.LIF_RECORDABLES)
    raw = read_channel(conn, x, y, layout, L.PopulationRegion.RECORDING, nv)
    return [(t, ids.tolist()) for t, ids in L.parse_spike_records(raw, n_neurons)]


def read_provenance(conn, x, y, layout, kind="neuron"):
    from spinn_emu.protocol import regions as L
    if kind == "neuron":
        addr = layout.addresses[L.PopulationRegion.PROVENANCE_DATA]
        return L.parse_provenance(conn.read(x, y, addr, L.NEURON_PROVENANCE_SIZE))
    addr = layout.addresses[L.PoissonRegion.PROVENANCE]
    return L.parse_provenance(conn.read(x, y, addr, L.POISSON_PROVENANCE_SIZE),
                              L.POISSON_PROVENANCE_FIELDS)
