"""PyNN's Recorder over what the session extracted from the board after each run
step: spikes as (cell id, time) arrays, v / gsyn as one sample per tick (then every
``sampling_interval``). Times: a spike in tick t is at t x dt ms, the sample of tick
t also at t x dt, as sPyNNaker reports them."""
import numpy as np
from pyNN import recording

from host_tools.pynn import simulator

#: what the board records, per cell type's model (host_tools.network.RECORDABLES)
BOARD_RECORDABLES = {"lif": ("spikes", "v"), "lif_cond": ("spikes", "v", "gsyn_exc", "gsyn_inh"),
                     "izk": ("spikes", "v"), "poisson": ("spikes",), "array": ("spikes",),
                     "injector": ()}


class Recorder(recording.Recorder):
    _simulator = simulator

    def _record(self, variable, new_ids, sampling_interval=None):
        model = self.population._model
        if variable.name not in BOARD_RECORDABLES[model]:
            raise NotImplementedError(
                f"recording {variable.name} of {type(self.population.celltype).__name__} is not "
                f"supported on the board (it records "
                f"{', '.join(BOARD_RECORDABLES[model]) or 'nothing'} of it)")
        if sampling_interval is not None:
            dt = simulator.state.dt
            if abs(sampling_interval / dt - round(sampling_interval / dt)) > 1e-9:
                raise ValueError(f"sampling_interval {sampling_interval} ms is not a multiple "
                                 f"of the time step {dt} ms")
            self.sampling_interval = sampling_interval
        simulator.state.structure_changed()

    def _session(self):
        return simulator.state.session

    def _indices(self, ids):
        return np.asarray(self.population.id_to_index(np.asarray(sorted(ids), dtype=int)),
                          np.int64).reshape(-1)

    def _get_spiketimes(self, ids, clear=False):
        s = self._session()
        ids = sorted(int(i) for i in ids)
        if s is None or not ids:
            return np.zeros(0, int), np.zeros(0)
        idx, times = s.spikes(self.population)
        want = self._indices(ids)
        keep = np.isin(idx, want)
        cells = np.asarray(self.population.all_cells, dtype=int)
        return cells[idx[keep]], np.asarray(times[keep], np.float64)

    def _get_all_signals(self, variable, ids, clear=False):
        s = self._session()
        ids = sorted(int(i) for i in ids)
        if s is None or not ids:
            return np.zeros((0, len(ids))), None
        rec_idx, vals = s.signals(self.population, variable.name)
        if not vals.size:
            return np.zeros((0, len(ids))), None
        cols = np.searchsorted(rec_idx, self._indices(ids))
        step = max(1, int(round(self.sampling_interval / simulator.state.dt)))
        return vals[::step][:, cols], None

    def _local_count(self, variable, filter_ids=None):
        ids = sorted(int(i) for i in self.filter_recorded(variable, filter_ids))
        counts = {i: 0 for i in ids}
        if ids and self._session() is not None:
            cells, _ = self._get_spiketimes(ids)
            u, c = np.unique(cells, return_counts=True)
            counts.update({int(a): int(b) for a, b in zip(u, c)})
        return counts

    def _clear_simulator(self):
        s = self._session()
        if s is not None:
            s.clear_data(self.population)

    def _reset(self):
        pass
