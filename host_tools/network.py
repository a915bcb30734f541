"""What a user asks the board to run: populations, projections, recording and live
I/O, as plain values (no machine, no keys, no cores). The TOML reader
(:mod:`host_tools.netfile`), the LSM app and the PyNN backend build these; the
mapping pipeline (:mod:`host_tools.mapping`) turns them into cores and tables.

Units are PyNN's: ms, mV, nA, nF, Hz. Models:

* ``lif`` -- IF_curr_exp (sPyNNaker's LIF with exponential current synapses);
* ``izk`` -- Izhikevich with exponential current synapses (IZK_curr_exp);
* ``lif_cond`` -- IF_cond_exp (LIF with exponential conductance synapses; weights in
  µS, recorded gsyn in µS);
* ``poisson`` -- SpikeSourcePoisson, a rate per source (changeable while running);
* ``array`` -- SpikeSourceArray, a list of spike times per source;
* ``injector`` -- a live spike injector (SpikeInjector): the host or any UDP
  client sends its spikes while the board runs.

A parameter is a number (every neuron), a sequence of ``size`` numbers (one per
neuron) or a :class:`Distribution` (drawn with the network's seed).
"""
from dataclasses import dataclass, field

import numpy as np

MODELS = ("lif", "izk", "lif_cond", "poisson", "array", "injector")
NEURON_MODELS = ("lif", "izk", "lif_cond")
SOURCE_MODELS = ("poisson", "array", "injector")
RECORDABLES = {"lif": ("spikes", "v", "gsyn_exc", "gsyn_inh"),
               "izk": ("spikes", "v", "gsyn_exc", "gsyn_inh"),
               "lif_cond": ("spikes", "v", "gsyn_exc", "gsyn_inh"),
               "poisson": ("spikes",), "array": (), "injector": ()}
#: PyNN's defaults (IF_curr_exp, Izhikevich + exponential synapses), as sPyNNaker uses them
DEFAULTS = {
    "lif": dict(cm=1.0, tau_m=20.0, tau_refrac=0.1, tau_syn_E=5.0, tau_syn_I=5.0,
                v_rest=-65.0, v_reset=-65.0, v_thresh=-50.0, i_offset=0.0),
    "izk": dict(a=0.02, b=0.2, c=-65.0, d=2.0, tau_syn_E=5.0, tau_syn_I=5.0, i_offset=0.0),
    "lif_cond": dict(cm=1.0, tau_m=20.0, tau_refrac=0.1, tau_syn_E=5.0, tau_syn_I=5.0,
                     v_rest=-65.0, v_reset=-65.0, v_thresh=-50.0, i_offset=0.0,
                     e_rev_E=0.0, e_rev_I=-70.0),
}
INITIAL = {"lif": dict(v=-65.0), "izk": dict(v=-70.0, u=-14.0), "lif_cond": dict(v=-65.0)}
#: what a weight is multiplied by on its way into the ring buffer: the conductance
#: input type's weight scale (sPyNNaker ``input_type_conductance``; golden README §7)
WEIGHT_SCALE = {"lif_cond": 1024.0}
RECEPTORS = ("excitatory", "inhibitory")
#: the shortest time step (sPyNNaker runs 0.1 ms steps with a time-scale factor of 10)
MIN_TIMESTEP_MS = 0.1


class NetworkError(ValueError):
    """A network description that cannot be mapped; the message names the field."""


# --- values -----------------------------------------------------------------------

@dataclass(frozen=True)
class Distribution:
    """Random values drawn with the network's seed: ``uniform(low, high)``,
    ``normal(mu, sigma)``, ``normal_clipped(mu, sigma, low, high)`` (redrawn until
    inside, as PyNN's), ``exponential(beta)``."""
    name: str
    params: dict

    NAMES = {"uniform": ("low", "high"), "normal": ("mu", "sigma"),
             "normal_clipped": ("mu", "sigma", "low", "high"), "exponential": ("beta",)}

    def __post_init__(self):
        need = self.NAMES.get(self.name)
        if need is None:
            raise NetworkError(f"unknown distribution {self.name!r} (known: "
                               f"{', '.join(self.NAMES)})")
        missing = [k for k in need if k not in self.params]
        extra = [k for k in self.params if k not in need]
        if missing or extra:
            raise NetworkError(f"distribution {self.name} takes {', '.join(need)}"
                               + (f"; missing {', '.join(missing)}" if missing else "")
                               + (f"; unknown {', '.join(extra)}" if extra else ""))

    def sample(self, rng, n):
        p = self.params
        if self.name == "uniform":
            return rng.uniform(p["low"], p["high"], n)
        if self.name == "normal":
            return rng.normal(p["mu"], p["sigma"], n)
        if self.name == "exponential":
            return rng.exponential(p["beta"], n)
        out = rng.normal(p["mu"], p["sigma"], n)
        bad = (out < p["low"]) | (out > p["high"])
        for _ in range(1000):
            if not bad.any():
                break
            out[bad] = rng.normal(p["mu"], p["sigma"], int(bad.sum()))
            bad = (out < p["low"]) | (out > p["high"])
        if bad.any():
            raise NetworkError(f"normal_clipped({p}): no values inside [low, high]")
        return out


def values(v, n, rng, what="value"):
    """``v`` (number, sequence of ``n`` or :class:`Distribution`) as ``n`` floats."""
    if isinstance(v, Distribution):
        return v.sample(rng, n).astype(np.float64)
    a = np.asarray(v, dtype=np.float64)
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape != (n,):
        raise NetworkError(f"{what}: {a.size} values for {n}")
    return a.copy()


# --- connectors -------------------------------------------------------------------
# Each gives (pre index, post index) int64 arrays for populations of n_pre and n_post;
# ``same`` says pre and post are one population (for allow_self).

@dataclass(frozen=True)
class AllToAll:
    allow_self: bool = True

    def per_post(self, n_pre, n_post):
        """The expected connections onto one post neuron (the mapper's SDRAM estimate)."""
        return n_pre

    def connect(self, n_pre, n_post, rng, same):
        i, j = np.divmod(np.arange(n_pre * n_post, dtype=np.int64), n_post)
        return _drop_self(i, j, same and not self.allow_self)


@dataclass(frozen=True)
class OneToOne:
    def per_post(self, n_pre, n_post):
        return 1

    def connect(self, n_pre, n_post, rng, same):
        if n_pre != n_post:
            raise NetworkError(f"one_to_one needs equal sizes, not {n_pre} and {n_post}")
        i = np.arange(n_pre, dtype=np.int64)
        return i, i.copy()


@dataclass(frozen=True)
class FixedProbability:
    p: float
    allow_self: bool = True

    def per_post(self, n_pre, n_post):
        return self.p * n_pre

    def __post_init__(self):
        if not 0.0 <= self.p <= 1.0:
            raise NetworkError(f"fixed_probability: p = {self.p} is not in [0, 1]")

    def connect(self, n_pre, n_post, rng, same):
        # row by row keeps memory at one row's worth for large populations
        ii, jj = [], []
        for a in range(0, n_pre, 1024):
            b = min(n_pre, a + 1024)
            i, j = np.nonzero(rng.random((b - a, n_post)) < self.p)
            ii.append(i + a)
            jj.append(j)
        i = np.concatenate(ii).astype(np.int64) if ii else np.zeros(0, np.int64)
        j = np.concatenate(jj).astype(np.int64) if jj else np.zeros(0, np.int64)
        return _drop_self(i, j, same and not self.allow_self)


@dataclass(frozen=True)
class FixedNumberPre:
    """Each post neuron gets ``n`` distinct pre neurons (with_replacement=False)."""
    n: int
    allow_self: bool = True
    with_replacement: bool = False

    def per_post(self, n_pre, n_post):
        return self.n

    def connect(self, n_pre, n_post, rng, same):
        j, i = _fixed_number(self.n, n_post, n_pre, rng, same and not self.allow_self,
                             self.with_replacement, "fixed_number_pre")
        order = np.lexsort((j, i))
        return i[order], j[order]


@dataclass(frozen=True)
class FixedNumberPost:
    """Each pre neuron connects to ``n`` distinct post neurons."""
    n: int
    allow_self: bool = True
    with_replacement: bool = False

    def per_post(self, n_pre, n_post):
        return self.n * n_pre / max(n_post, 1)

    def connect(self, n_pre, n_post, rng, same):
        return _fixed_number(self.n, n_pre, n_post, rng, same and not self.allow_self,
                             self.with_replacement, "fixed_number_post")


@dataclass(frozen=True)
class FromList:
    """Explicit connections: rows of (pre, post) or (pre, post, weight, delay)."""
    conns: tuple

    def per_post(self, n_pre, n_post):
        return len(self.conns) / max(n_post, 1)

    def connect(self, n_pre, n_post, rng, same):
        a = np.asarray(self.conns, dtype=np.float64).reshape(len(self.conns), -1)
        if a.size and a.shape[1] not in (2, 4):
            raise NetworkError("from_list: each connection is [pre, post] or "
                               "[pre, post, weight, delay]")
        i, j = (a[:, 0].astype(np.int64), a[:, 1].astype(np.int64)) if a.size else (
            np.zeros(0, np.int64), np.zeros(0, np.int64))
        if a.size and (i.min() < 0 or i.max() >= n_pre or j.min() < 0 or j.max() >= n_post):
            raise NetworkError(f"from_list: an index is outside the populations "
                               f"({n_pre} pre, {n_post} post)")
        return i, j

    def weights_delays(self):
        a = np.asarray(self.conns, dtype=np.float64).reshape(len(self.conns), -1)
        return (a[:, 2], a[:, 3]) if a.size and a.shape[1] == 4 else (None, None)


@dataclass(frozen=True, eq=False)
class FromArrays:
    """Explicit connections as arrays: pre and post indices, weight magnitudes and
    delays (ms), one entry per synapse (what host_tools.pynn builds from PyNN's own
    connectors)."""
    pre: np.ndarray
    post: np.ndarray
    weights: np.ndarray
    delays: np.ndarray

    def per_post(self, n_pre, n_post):
        return len(self.pre) / max(n_post, 1)

    def connect(self, n_pre, n_post, rng, same):
        i = np.asarray(self.pre, np.int64)
        j = np.asarray(self.post, np.int64)
        if i.size and (i.min() < 0 or i.max() >= n_pre or j.min() < 0 or j.max() >= n_post):
            raise NetworkError(f"from_arrays: an index is outside the populations "
                               f"({n_pre} pre, {n_post} post)")
        return i, j

    def weights_delays(self):
        return (np.asarray(self.weights, np.float64), np.asarray(self.delays, np.float64))


def _drop_self(i, j, drop):
    if drop:
        keep = i != j
        return i[keep], j[keep]
    return i, j


def _fixed_number(n, n_from, n_to, rng, no_self, replace, what):
    """For each of n_from, n distinct (or not) of n_to -> (from idx, to idx), sorted.
    Without replacement each row takes the n smallest of as many uniform draws as
    there are candidates (a uniform random n-subset), a block of rows at a time."""
    avail = n_to - (1 if no_self else 0)
    if n < 0 or (not replace and n > avail):
        raise NetworkError(f"{what}: n = {n} but only {avail} neurons to choose from")
    f = np.repeat(np.arange(n_from, dtype=np.int64), n)
    t = np.empty((n_from, n), np.int64)
    rows = max(1, (1 << 22) // max(avail, 1))           # ~32 MB of draws per block
    for a in range(0, n_from, rows):
        b = min(n_from, a + rows)
        if replace:
            c = rng.integers(0, avail, (b - a, n))
        elif n == 0:
            c = np.zeros((b - a, 0), np.int64)
        else:
            c = np.argpartition(rng.random((b - a, avail)), n - 1, axis=1)[:, :n]
        if no_self:
            c = c + (c >= np.arange(a, b)[:, None])   # skip the neuron itself
        t[a:b] = np.sort(c, axis=1)
    return f, t.reshape(-1)


CONNECTORS = {"all_to_all": AllToAll, "one_to_one": OneToOne,
              "fixed_probability": FixedProbability, "fixed_number_pre": FixedNumberPre,
              "fixed_number_post": FixedNumberPost, "from_list": FromList}


# --- the network ------------------------------------------------------------------

@dataclass
class Population:
    label: str
    model: str
    size: int
    params: dict = field(default_factory=dict)       # lif / izk, PyNN names
    initial: dict = field(default_factory=dict)      # v (and u for izk)
    rate: object = 0.0                               # poisson, Hz
    start: object = 0.0                              # poisson: ms before it starts
    duration: object = None                          # poisson: ms it lasts (None: forever)
    spike_times: list = None                         # array: one list of ms per source
    record: dict = field(default_factory=dict)       # variable -> "all" or neuron ids
    live_output: bool = False                        # its spikes go to the live gatherer
    port: int = None                                 # injector: UDP port (reverse IP tag)
    incoming_spike_buffer_size: int = 256            # lif / izk: sPyNNaker's, per core
    live_rates: bool = False                         # poisson: rates changeable while running
    max_rate: float = None                           # poisson: the top rate (Hz) live changes
                                                     # may set (the ring-buffer shift bound)

    def recorded(self, var):
        """Neuron ids recorded for ``var`` (sorted), or an empty array."""
        sel = self.record.get(var)
        if sel is None:
            return np.zeros(0, np.int64)
        if isinstance(sel, str) and sel == "all":
            return np.arange(self.size, dtype=np.int64)
        return np.unique(np.asarray(sel, dtype=np.int64))


@dataclass
class Projection:
    pre: str
    post: str
    connector: object
    weight: object = 0.0        # nA, magnitude (inhibitory: the receptor gives the sign)
    delay: object = 1.0         # ms
    receptor: str = "excitatory"
    label: str = None

    @property
    def name(self):
        return self.label or f"{self.pre}->{self.post}"


@dataclass
class Network:
    populations: list = field(default_factory=list)
    projections: list = field(default_factory=list)
    seed: int = 1
    timestep_ms: float = 1.0

    def population(self, label):
        for p in self.populations:
            if p.label == label:
                return p
        raise KeyError(label)

    def validate(self):
        """Raise NetworkError naming the first problem found; returns self."""
        dt_us = self.timestep_ms * 1000.0
        if not (MIN_TIMESTEP_MS <= self.timestep_ms <= 1.0) or abs(dt_us - round(dt_us)) > 1e-6:
            raise NetworkError(f"timestep_ms = {self.timestep_ms}: the board's kernels run "
                               f"at a whole number of µs from {MIN_TIMESTEP_MS} to 1.0 ms")
        seen = set()
        for k, p in enumerate(self.populations):
            where = f"population[{k}] ({p.label})"
            if not p.label or p.label in seen:
                raise NetworkError(f"{where}: label must be unique and non-empty")
            seen.add(p.label)
            if p.model not in MODELS:
                raise NetworkError(f"{where}: model {p.model!r} is not one of "
                                   f"{', '.join(MODELS)}")
            if not isinstance(p.size, int) or p.size < 1:
                raise NetworkError(f"{where}: size must be a positive integer")
            if p.model in NEURON_MODELS:
                unknown = set(p.params) - set(DEFAULTS[p.model])
                if unknown:
                    raise NetworkError(f"{where}: unknown parameter {sorted(unknown)[0]!r} "
                                       f"for {p.model} (known: "
                                       f"{', '.join(DEFAULTS[p.model])})")
                bad_init = set(p.initial) - set(INITIAL[p.model])
                if bad_init:
                    raise NetworkError(f"{where}: initial {sorted(bad_init)[0]!r} is not a "
                                       f"state variable of {p.model}")
            for var in p.record:
                if var not in RECORDABLES[p.model]:
                    raise NetworkError(f"{where}: record: {var!r} cannot be recorded from "
                                       f"{p.model} (can: {', '.join(RECORDABLES[p.model]) or 'nothing'})")
                ids = p.recorded(var)
                if ids.size and (ids[0] < 0 or ids[-1] >= p.size):
                    raise NetworkError(f"{where}: record: {var}: neuron id outside 0..{p.size - 1}")
            if p.model == "array":
                if (not isinstance(p.spike_times, (list, tuple))
                        or len(p.spike_times) != p.size):
                    raise NetworkError(f"{where}: spike_times needs one list per source "
                                       f"({p.size})")
                for i, ts in enumerate(p.spike_times):
                    if not isinstance(ts, (list, tuple)) or not all(
                            isinstance(t, (int, float)) and not isinstance(t, bool)
                            and t >= 0 for t in ts):
                        raise NetworkError(f"{where}: spike_times[{i}] must be a list of "
                                           "times >= 0 (ms)")
            if not isinstance(p.incoming_spike_buffer_size, int) or not (
                    1 <= p.incoming_spike_buffer_size <= 1 << 16):
                raise NetworkError(f"{where}: incoming_spike_buffer_size must be 1..65536")
            if (p.live_rates or p.max_rate is not None) and p.model != "poisson":
                raise NetworkError(f"{where}: live_rates / max_rate are for poisson populations")
            if p.model == "injector" and p.port is not None and not 1 <= p.port <= 65535:
                raise NetworkError(f"{where}: port {p.port} is not a UDP port")
        for k, pr in enumerate(self.projections):
            where = f"projection[{k}] ({pr.name})"
            for end in ("pre", "post"):
                if getattr(pr, end) not in seen:
                    raise NetworkError(f"{where}: {end} {getattr(pr, end)!r} is not a population")
            if self.population(pr.post).model not in NEURON_MODELS:
                raise NetworkError(f"{where}: post {pr.post!r} is a source; only lif and izk "
                                   "populations receive synapses")
            if pr.receptor not in RECEPTORS:
                raise NetworkError(f"{where}: receptor {pr.receptor!r} is not excitatory or "
                                   "inhibitory")
        return self
