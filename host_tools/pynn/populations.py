"""Population, PopulationView and Assembly on the board. Parameters and initial
values live on the host as PyNN evaluated them (one value per neuron); the session
hands them to the mapping at the next load. A Poisson rate set on a loaded
population goes to the board as a live rate change instead (before the next run
resumes, or at once while one runs)."""
import numpy as np
from pyNN import common, errors
from pyNN.parameters import ParameterSpace, simplify
from pyNN.standardmodels import StandardCellType

from host_tools.pynn import cells, simulator
from host_tools.pynn.recording import Recorder


class Assembly(common.Assembly):
    _simulator = simulator


def _sequences(values, n, what):
    """An object array of n PyNN Sequences (spike times), checked as sPyNNaker does."""
    from pyNN.parameters import Sequence
    vals = list(values) if isinstance(values, (list, tuple, np.ndarray)) else [values] * n
    out = np.empty(n, dtype=object)
    for i, v in enumerate(vals):
        seq = v if isinstance(v, Sequence) else Sequence(v)
        t = np.asarray(seq.value, np.float64)
        if t.size and (np.any(np.diff(t) < 0) or t[0] < 0):
            raise errors.InvalidParameterValueError(
                f"{what}: spike times must be in increasing order and >= 0 (source {i})")
        out[i] = seq
    return out


def _native(pop, names, mask=None):
    out = {}
    for name in names:
        value = pop._parameters[name]
        if mask is not None and isinstance(value, np.ndarray):
            value = value[mask]
        out[name] = simplify(value)
    return out


def _get_parameters(view, parent, mask, *names):
    ct = view.celltype
    if any(n in ct.computed_parameters() for n in names):
        native = ct.get_native_names()
    else:
        native = ct.get_native_names(*names)
    ps = ParameterSpace(_native(parent, native, mask), shape=(view.size,))
    return ct.reverse_translate(ps)


def _set_parameters(parent, mask, parameter_space):
    """Store evaluated native values into ``parent`` (all neurons or ``mask``)."""
    n = parent.size
    parameter_space.shape = (n if mask is None else len(np.arange(n)[mask]),)
    parameter_space.evaluate(simplify=False)
    rates_only = set(parameter_space.keys()) == {"rate"} and parent._model == "poisson"
    for name, value in parameter_space.items():
        cur = parent._parameters[name].copy()
        k = parameter_space.shape[0]
        try:
            if name == "spike_times":
                value = _sequences(value, k, "spike_times")
            else:
                value = np.broadcast_to(np.asarray(value, np.float64), (k,))
        except (TypeError, ValueError):
            raise errors.InvalidParameterValueError(
                f"{name} should not be of type {type(value)}") from None
        if mask is None:
            cur[:] = value
        else:
            cur[mask] = value
        parent._parameters[name] = cur
    session = simulator.state.session
    if rates_only and session is not None and not session.stale and parent in session.labels:
        session.set_rates(parent, parent._parameters["rate"])
    else:
        simulator.state.structure_changed()


def _set_initial(parent, mask, variable, initial_values):
    if variable not in parent._initial:
        return
    v = np.asarray(initial_values.evaluate(simplify=False), np.float64)
    if mask is None:
        parent._initial[variable] = np.broadcast_to(v, (parent.size,)).copy()
    else:
        parent._initial[variable][mask] = v
    if parent._model in ("lif", "lif_cond") and variable != "v" and np.any(v != 0):
        raise errors.InvalidParameterValueError(
            f"initial {variable} must be 0 on the board (only v is set at load)")
    simulator.state.structure_changed()


class PopulationView(common.PopulationView):
    _assembly_class = Assembly
    _simulator = simulator

    def _get_parameters(self, *names):
        return _get_parameters(self, self.grandparent, self.mask_in_grandparent(), *names)

    def mask_in_grandparent(self):
        return np.asarray(self.index_in_grandparent(np.arange(self.size)), np.int64)

    def _set_parameters(self, parameter_space):
        _set_parameters(self.grandparent, self.mask_in_grandparent(), parameter_space)

    def _set_initial_value_array(self, variable, initial_values):
        initial_values.shape = (self.size,)
        _set_initial(self.grandparent, self.mask_in_grandparent(), variable, initial_values)

    def _get_view(self, selector, label=None):
        return PopulationView(self, selector, label)


class Population(common.Population):
    __doc__ = common.Population.__doc__
    _simulator = simulator
    _recorder_class = Recorder
    _assembly_class = Assembly

    def _create_cells(self):
        ct = self.celltype
        if not isinstance(ct, StandardCellType):
            raise errors.InvalidModelError(
                f"{type(ct).__name__}: the board runs only its standard cell types "
                f"({', '.join(cells.SUPPORTED)})")
        cells.check_supported(ct)
        self._model = cells.MODEL_OF[type(ct).__name__]
        ids = simulator.state.next_id(self.size)
        self.all_cells = np.array([simulator.ID(i) for i in ids], dtype=simulator.ID)
        self._mask_local = np.ones(self.size, bool)
        ps = ct.native_parameters
        ps.shape = (self.size,)
        ps.evaluate(simplify=False)
        self._parameters = ps.as_dict()
        for name, value in list(self._parameters.items()):
            if name == "spike_times":
                self._parameters[name] = _sequences(value, self.size, "spike_times")
            else:
                self._parameters[name] = np.broadcast_to(
                    np.asarray(value, np.float64), (self.size,)).copy()
        self._initial = {k: np.zeros(self.size) for k in ct.default_initial_values
                         if k in ("v", "u")}
        for c in self.all_cells:
            c.parent = self
        simulator.state.populations.append(self)
        simulator.state.structure_changed()

    def _set_initial_value_array(self, variable, initial_values):
        _set_initial(self, None, variable, initial_values)

    def _get_view(self, selector, label=None):
        return PopulationView(self, selector, label)

    def _get_parameters(self, *names):
        return _get_parameters(self, self, None, *names)

    def _get_native_parameters(self, *names):
        return ParameterSpace(_native(self, names), shape=(self.size,))

    def _set_parameters(self, parameter_space):
        _set_parameters(self, None, parameter_space)
