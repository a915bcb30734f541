"""The board side of a PyNN script, over UDP only (host_tools' pipeline, as
``spinn_host run`` uses it):

* the board: ``setup(board=HOST)``, or a private emulator started at the first run
  and kept until the Python process exits (one boot per process, however many
  setup() / end() cycles a script makes);
* :func:`build_network` -- the script's populations and projections as a
  :class:`host_tools.network.Network` (connections as PyNN's own connectors drew
  them, parameters as PyNN evaluated them);
* :class:`Session` -- map and load at the first run (and after reset() or a change),
  run in steps the recording channels hold (FEC's "run in chunks"), extract every
  step's records after it, send Poisson rate changes before a run resumes.
"""
import atexit
import contextlib
import sys
import time

import numpy as np

from host_tools import application as app
from host_tools import controller as ctl
from host_tools import network as nw
from host_tools.pynn import cells

APP_ID = 31
IDLE = 15
#: the recording channels hold this many steps at least (the first run's length, within
#: these bounds): longer runs go in steps of that many, each step's records read after it
MIN_MAPPED_TICKS = 1000
MAX_MAPPED_TICKS = 5000
POISSON_RECORD_SPACE = 1 << 20        # host_tools.loader.poisson_regions' default

_private = {}                         # the private emulator: {"stack", "host"}


def _progress(text):
    if _verbose[0]:
        print(f"host_tools.pynn: {text}", file=sys.stderr, flush=True)


_verbose = [False]


def private_board():
    """The address of this process's private emulator (started on first use)."""
    if "host" not in _private:
        from host_tools.board import private_emulator
        stack = contextlib.ExitStack()
        host = stack.enter_context(private_emulator(progress=_progress))
        _private.update(stack=stack, host=host)
        atexit.register(stop_private_board)
    return _private["host"]


def stop_private_board():
    stack = _private.pop("stack", None)
    _private.pop("host", None)
    if stack is not None:
        stack.close()


# --- the script's network as the board's ----------------------------------------------

def segments_of(cells_):
    """[(Population, parent indices)] of a Population, PopulationView or Assembly, in
    its own index order."""
    from pyNN import common
    if isinstance(cells_, common.Assembly):
        return [seg for p in cells_.populations for seg in segments_of(p)]
    if isinstance(cells_, common.PopulationView):
        return [(cells_.grandparent,
                 np.asarray(cells_.index_in_grandparent(np.arange(cells_.size)), np.int64))]
    return [(cells_, np.arange(cells_.size, dtype=np.int64))]


def _split(segs, idx):
    """idx (into the concatenation of ``segs``) -> (segment number, parent index)."""
    bounds = np.cumsum([0] + [len(s[1]) for s in segs])
    k = np.searchsorted(bounds, idx, side="right") - 1
    parent = np.empty(len(idx), np.int64)
    for s, (_, where) in enumerate(segs):
        m = k == s
        parent[m] = where[idx[m] - bounds[s]]
    return k, parent


def build_network(state):
    """(Network, {Population: label}, [(Projection, host projection index, mask)])."""
    net = nw.Network(seed=int(state.options.get("seed", 1)), timestep_ms=state.dt)
    labels = {}
    for k, pop in enumerate(state.populations):
        labels[pop] = lab = f"p{k}"
        net.populations.append(population_of(pop, lab))
    parts = []
    for prj in state.projections:
        pre_segs, post_segs = segments_of(prj.pre), segments_of(prj.post)
        a, pre_idx = _split(pre_segs, prj._pre)
        b, post_idx = _split(post_segs, prj._post)
        code = a * len(post_segs) + b
        for c in np.unique(code):
            m = code == c
            pre_pop, post_pop = pre_segs[c // len(post_segs)][0], post_segs[c % len(post_segs)][0]
            parts.append((prj, len(net.projections), m))
            net.projections.append(nw.Projection(
                labels[pre_pop], labels[post_pop],
                nw.FromArrays(pre_idx[m], post_idx[m], np.abs(prj._weight[m]),
                              prj._delay[m]),
                receptor=prj.receptor_type, label=f"{prj.label or 'projection'}#{len(parts)}"))
    return net, labels, parts


def population_of(pop, label):
    """One PyNN Population as the board's."""
    model = cells.MODEL_OF[type(pop.celltype).__name__]
    p = pop._parameters
    out = nw.Population(label, model, pop.size)
    if model in nw.NEURON_MODELS:
        out.params = {k: np.asarray(p[k], np.float64) for k in nw.DEFAULTS[model]}
        out.initial = {k: np.asarray(v, np.float64) for k, v in pop._initial.items()
                       if k in nw.INITIAL[model]}
    elif model == "poisson":
        out.rate = np.asarray(p["rate"], np.float64)
        out.start = np.asarray(p["start"], np.float64)
        dur = np.asarray(p["duration"], np.float64)
        out.duration = np.where(dur >= 1e9, np.inf, dur)
        out.live_rates = True                 # changeable between runs and while running
        out.max_rate = float(max(out.rate.max(initial=0.0), 1.0))
    elif model == "array":
        out.spike_times = [list(map(float, s.value)) for s in p["spike_times"]]
    elif model == "injector":
        out.port = pop.celltype.port
    rec = pop.recorder.recorded
    for var, ids in rec.items():
        if not ids or var.name == "spikes" and model == "array":
            continue                          # an array's spikes are its schedule
        out.record[var.name] = sorted(int(i) for i in pop.id_to_index(np.array(sorted(ids))))
    out.live_output = bool(getattr(pop, "_live_output", False))
    return out


# --- the session ---------------------------------------------------------------------

class Session:
    """One network on the board: loaded at the first run, stepped, read back."""

    def __init__(self, state):
        self.state = state
        opts = state.options
        _verbose[0] = bool(opts.get("verbose"))
        self.host = opts.get("board") or private_board()
        from host_tools.boot import boot
        from host_tools.transport import ScpConnection
        boot(self.host, progress=_progress)
        self.conn = ScpConnection(self.host)
        self.mapping = None
        self.stale = True
        self.data = {}                        # Population -> recorded data of the segment
        self.live = None
        self.rate_changes = {}                # Population -> {source: Hz} before the next run

    # --- lifecycle ---------------------------------------------------------------
    def close(self):
        self._stop()
        self.conn.close()

    def _stop(self):
        if self.live is not None:
            self.live.close()
            self.live = None
        if self.mapping is not None:
            with contextlib.suppress(Exception):
                ctl.stop_application(self.conn, APP_ID)
            self.mapping = None

    def reset(self):
        self._stop()
        self.stale = True
        self.data = {}
        self.rate_changes = {}

    def _load(self, ticks):
        from host_tools.machine import discover, discover_machine
        from host_tools.mapping import map_network
        from spinn_emu.protocol import regions as L
        from spinn_emu.protocol.regions.system import FLAG_RECORDING_PER_RUN
        self._stop()
        st = self.state
        net, self.labels, self.parts = build_network(st)
        delays = [p._delay.min() for p in st.projections if len(p)]
        if getattr(st, "min_delay_auto", False) and delays:
            st.min_delay = float(np.rint(min(delays) / st.dt) * st.dt)   # as NEST finds it
        self.network = net
        t0 = time.monotonic()
        machine = discover_machine(self.conn)
        infos = discover(self.conn)
        opts = st.options
        live = any(p.model == "injector" or p.live_output for p in net.populations)
        realtime = opts.get("realtime", live)
        tsf = opts.get("time_scale_factor") or max(1, int(round(1.0 / st.dt)))
        self.mapped_ticks = min(max(ticks, MIN_MAPPED_TICKS), MAX_MAPPED_TICKS)
        try:
            m = map_network(net, machine, run_ticks=self.mapped_ticks,
                            pacing=L.PACING_REAL_TIME if realtime else L.PACING_FAST,
                            time_scale_factor=tsf, flags=FLAG_RECORDING_PER_RUN,
                            router_entries={c: i.largest_rtr_block for c, i in infos.items()},
                            sdram={c: i.largest_sdram_block for c, i in infos.items()},
                            busy_cores={c: [p for p, s in enumerate(i.core_states)
                                            if p and s != IDLE] for c, i in infos.items()})
        except nw.NetworkError as e:
            raise nw.NetworkError(f"the board cannot run this network: {e}") from None
        self.n_cores = app.load(self.conn, m, APP_ID, _progress)
        self.mapping = m
        self.stepper = app.Stepper(self.conn, m, APP_ID)
        self.chunk = self._chunk_ticks(m)
        if any(p.model == "injector" or p.live_output or p.live_rates
               for p in net.populations):
            from host_tools.live import LiveConnection
            self.live = LiveConnection(self.host, m, conn=self.conn)
            for lc in opts.get("live_connections", ()):
                lc._attach(self, self.live)
        self.loaded_rates = {pop: np.array(pop._parameters["rate"], np.float64)
                             for pop, lab in self.labels.items()
                             if net.population(lab).model == "poisson"}
        self.stale = False
        _progress(f"loaded {self.n_cores} cores in {time.monotonic() - t0:.1f} s")

    def _chunk_ticks(self, m):
        """The most ticks one step may run before its records must be read: the mapped
        run holds every channel; a Poisson core's spike history holds 1 MB."""
        from host_tools.mapping import rules
        from spinn_emu.protocol.regions import bit_field_words
        cap = self.mapped_ticks
        for s in m.slices:
            if s.pop.model == "poisson" and "spikes" in s.pop.record:
                top = rules.poisson_max_spikes_per_tick(float(np.max(s.pop.rate)),
                                                        self.state.dt)
                per_tick = 4 * (2 + top * bit_field_words(s.n))
                cap = min(cap, POISSON_RECORD_SPACE // per_tick)
        return max(1, cap)

    # --- running -----------------------------------------------------------------
    def run(self, ticks):
        st = self.state
        if self.stale:
            if st.ticks_now() != 0:
                raise NotImplementedError(
                    "the network changed after it was loaded (a new population, "
                    "projection, parameter or recording): on the board that needs "
                    "sim.reset() before the next run (only SpikeSourcePoisson rates change "
                    "between runs)")
            self._load(ticks)
        self._send_rate_changes()
        for lc in st.options.get("live_connections", ()):
            lc._run_starting()
        left = ticks
        self.in_run = True
        try:
            self._run_steps(left)
        finally:
            self.in_run = False

    in_run = False

    def _run_steps(self, left):
        while left > 0:
            n = min(left, self.chunk)
            t0 = self.stepper.now
            self.stepper.step(n)
            self._extract(t0, t0 + n)
            left -= n

    def _send_rate_changes(self):
        for pop, changes in self.rate_changes.items():
            if changes and self.live is not None:
                self.live.set_rates(self.labels[pop], changes)
        self.rate_changes = {}

    def set_rates(self, pop, rates):
        """New rates (Hz, one per source) of a loaded Poisson population: sent before
        the next run resumes (or now, while it runs)."""
        new = np.array(rates, np.float64)
        old = self.loaded_rates[pop]
        changed = {int(i): float(new[i]) for i in np.flatnonzero(old != new)}
        self.rate_changes.setdefault(pop, {}).update(changed)
        self.loaded_rates[pop] = new
        if self.in_run:
            self._send_rate_changes()

    def _extract(self, t0, t1):
        m = self.mapping
        for pop, lab in self.labels.items():
            hp = self.network.population(lab)
            d = self.data.setdefault(pop, {"spikes": [], "signals": {}})
            if hp.model == "array" and pop.recorder.recorded.get(_spikes_var(pop)):
                d["spikes"].append(_array_spikes(hp, t0, t1, self.state.dt))
            elif "spikes" in hp.record:
                d["spikes"].append(app.spikes(self.conn, m, lab))
            for var in ("v", "gsyn_exc", "gsyn_inh"):
                if var in hp.record:
                    d["signals"].setdefault(var, []).append(app.matrix(self.conn, m, lab, var))

    def loaded_values(self, prj, name):
        """``prj``'s weights or delays as the board holds them: delays in whole steps;
        weights rounded to the ring buffer's fixed point with their post population's
        shift (host_tools.mapping.synapses.weights_to_int), signs as given."""
        from host_tools.mapping.synapses import EXC, INH, weights_to_int
        dt = self.state.dt
        if name == "delay":
            return np.rint(prj._delay / dt) * dt
        out = prj._weight.copy()
        for p, k, m in self.parts:
            if p is not prj:
                continue
            hp = self.network.projections[k]
            scale = nw.WEIGHT_SCALE.get(self.network.population(hp.post).model, 1.0)
            shift = self.mapping.shifts[hp.post][INH if hp.receptor == "inhibitory" else EXC]
            w = prj._weight[m]
            out[m] = np.sign(w) * weights_to_int(np.abs(w) * scale, shift) * 2.0 ** (
                shift - 15) / scale
        return out

    def clear_data(self, pop):
        self.data.pop(pop, None)

    # --- what the recorder reads ------------------------------------------------------
    def spikes(self, pop):
        """(indices, times ms) of ``pop``'s recorded spikes this segment."""
        rows = self.data.get(pop, {}).get("spikes", [])
        a = np.concatenate(rows) if rows else np.zeros((0, 2), np.int64)
        return a[:, 0], a[:, 1] * self.state.dt

    def signals(self, pop, var):
        """(indices, values (sample, neuron)) of ``var`` this segment, every tick."""
        chunks = self.data.get(pop, {}).get("signals", {}).get(var, [])
        if not chunks:
            return np.zeros(0, np.int64), np.zeros((0, 0))
        ids = chunks[0][1]
        return ids, np.concatenate([c[2] for c in chunks], 0)


def _spikes_var(pop):
    for v in pop.recorder.recorded:
        if v.name == "spikes":
            return v
    return None


def _array_spikes(hp, t0, t1, dt):
    """A SpikeSourceArray's spikes in ticks [t0, t1): its schedule (sent in tick
    round(t / dt), host_tools.mapping.regions)."""
    rows = [(i, int(round(t / dt))) for i, ts in enumerate(hp.spike_times) for t in ts]
    a = np.array([r for r in rows if t0 <= r[1] < t1], np.int64).reshape(-1, 2)
    return a
