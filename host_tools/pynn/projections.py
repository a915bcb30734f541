"""Projections on the board: PyNN's own connectors draw the connections (so the same
script and seed give the same connectivity as with pyNN.nest); they are kept on the
host as arrays (pre index, post index, weight, delay in PyNN's units, weights signed
as PyNN's common layer checks them) and written as synaptic matrices at the next
load. get() / save() report the values as given until the network is loaded and
then as loaded: weights after the chip's fixed-point rounding with the ring-buffer
shift of their post population, delays in whole time steps (as sPyNNaker does)."""
import numpy as np
from pyNN import common, errors
from pyNN.space import Space
from pyNN.standardmodels import build_translations, synapses

from host_tools.pynn import simulator
from host_tools.mapping.synapses import MAX_DELAY_TICKS


class StaticSynapse(synapses.StaticSynapse):
    __doc__ = synapses.StaticSynapse.__doc__
    translations = build_translations(("weight", "weight"), ("delay", "delay"))

    def _get_minimum_delay(self):
        return simulator.state.min_delay


class Connection(common.Connection):
    """One connection of a projection, its weight and delay readable and settable."""

    def __init__(self, projection, k):
        self.projection = projection
        self.k = k

    presynaptic_index = property(lambda self: int(self.projection._pre[self.k]))
    postsynaptic_index = property(lambda self: int(self.projection._post[self.k]))

    def _get(self, name):
        return float(self.projection._values(name)[self.k])

    def _set(self, name, value):
        self.projection._set_one(name, self.k, value)

    weight = property(lambda self: self._get("weight"), lambda self, v: self._set("weight", v))
    delay = property(lambda self: self._get("delay"), lambda self, v: self._set("delay", v))

    def as_tuple(self, *names):
        return tuple(getattr(self, n) for n in names)


class Projection(common.Projection):
    __doc__ = common.Projection.__doc__
    _simulator = simulator
    _static_synapse_class = StaticSynapse

    def __init__(self, presynaptic_population, postsynaptic_population, connector,
                 synapse_type=None, source=None, receptor_type=None, space=Space(),
                 label=None):
        common.Projection.__init__(self, presynaptic_population, postsynaptic_population,
                                   connector, synapse_type, source, receptor_type, space,
                                   label)
        if type(self.synapse_type).__name__ != "StaticSynapse":
            raise NotImplementedError(
                f"{type(self.synapse_type).__name__}: the board runs static synapses only "
                "(StaticSynapse)")
        if source not in (None, "spike"):
            raise NotImplementedError(f"source {source!r}: the board's synapses take spikes")
        self._parts = []
        connector.connect(self)
        parts = self._parts
        self._pre = np.concatenate([p[0] for p in parts]) if parts else np.zeros(0, np.int64)
        self._post = np.concatenate([p[1] for p in parts]) if parts else np.zeros(0, np.int64)
        self._weight = np.concatenate([p[2] for p in parts]) if parts else np.zeros(0)
        self._delay = np.concatenate([p[3] for p in parts]) if parts else np.zeros(0)
        del self._parts
        self._check_delays(self._delay)
        simulator.state.projections.append(self)
        simulator.state.structure_changed()

    def __len__(self):
        return len(self._pre)

    def __getitem__(self, i):
        if not -len(self) <= i < len(self):
            raise IndexError(i)
        return Connection(self, i % len(self))

    @property
    def connections(self):
        return (Connection(self, k) for k in range(len(self)))

    def _check_delays(self, d):
        dt = simulator.state.dt
        if d.size:
            ticks = np.rint(d / dt)
            if ticks.min() < 1 or ticks.max() > MAX_DELAY_TICKS:
                bad = d[(ticks < 1) | (ticks > MAX_DELAY_TICKS)][0]
                raise errors.ConnectionError(
                    f"delay {bad:g} ms: the board's synapses take delays of 1 to "
                    f"{MAX_DELAY_TICKS} time steps ({dt:g} to {MAX_DELAY_TICKS * dt:g} ms); "
                    "delay extensions are not emulated for host_tools networks")

    def _convergent_connect(self, presynaptic_indices, postsynaptic_index,
                            location_selector=None, **connection_parameters):
        if location_selector is not None:
            raise NotImplementedError("the board's neurons are point neurons")
        pre = np.asarray(presynaptic_indices, np.int64).reshape(-1)
        n = len(pre)
        w = np.broadcast_to(np.asarray(connection_parameters.get("weight", 0.0), float), (n,))
        d = np.broadcast_to(np.asarray(connection_parameters.get(
            "delay", simulator.state.min_delay), float), (n,))
        self._parts.append((pre, np.full(n, int(postsynaptic_index), np.int64), w.copy(),
                            d.copy()))

    # --- values ---------------------------------------------------------------
    def _values(self, name):
        """weights or delays: as given, or as loaded once the network is on the board."""
        raw = self._weight if name == "weight" else self._delay
        session = simulator.state.session
        if session is None or session.stale or session.mapping is None:
            return raw
        return session.loaded_values(self, name)

    def _set_one(self, name, k, value):
        arr = self._weight if name == "weight" else self._delay
        arr[k] = value
        if name == "delay":
            self._check_delays(arr[k:k + 1])
        simulator.state.structure_changed()

    def _set_attributes(self, parameter_space):
        parameter_space.evaluate()
        for name, value in parameter_space.items():
            value = np.asarray(value, float)
            new = value[self._pre, self._post] if value.ndim == 2 else np.broadcast_to(
                value, self._pre.shape)
            if name == "weight":
                self._weight = new.astype(float).copy()
            elif name == "delay":
                self._check_delays(new)
                self._delay = new.astype(float).copy()
            else:
                raise errors.NonExistentParameterError(name, type(self.synapse_type).__name__,
                                                       ["weight", "delay"])
        simulator.state.structure_changed()

    def _get_attributes_as_list(self, names):
        cols = []
        for name in names:
            if name == "presynaptic_index":
                cols.append(self._pre)
            elif name == "postsynaptic_index":
                cols.append(self._post)
            elif name in ("weight", "delay"):
                cols.append(self._values(name))
            else:
                raise errors.NonExistentParameterError(name, "StaticSynapse",
                                                       ["weight", "delay"])
        return list(zip(*[np.asarray(c).tolist() for c in cols])) if cols else []

    def _get_attributes_as_arrays(self, names, multiple_synapses="sum"):
        op = common.Projection.MULTI_SYNAPSE_OPERATIONS[multiple_synapses]
        out = []
        for name in names:
            name = name[:-1] if name in ("weights", "delays") else name
            vals = self._values(name)
            arr = np.full((self.pre.size, self.post.size), np.nan)
            code = self._pre * self.post.size + self._post
            if len(np.unique(code)) == len(code):
                arr[self._pre, self._post] = vals
            else:                                  # several synapses on one pair
                for i, j, v in zip(self._pre, self._post, vals):
                    arr[i, j] = v if np.isnan(arr[i, j]) else op(arr[i, j], v)
            out.append(arr)
        return out
