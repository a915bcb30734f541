"""Live input and output for closed loops, in the spirit of sPyNNaker's
``external_devices``: a :class:`SpikeInjector` population receives spikes sent by
the host while the board runs, :func:`activate_live_output_for` streams a
population's spikes to the host, and a :class:`LiveSpikesConnection` sends and
receives them by population label and neuron index (callbacks as sPyNNaker's
SpynnakerLiveSpikesConnection). All of it is host_tools.live over UDP: EIEIO to
the injectors' reverse IP tags, EIEIO from the live packet gatherer's IP tag.

Networks with live populations run in real time by default (``setup(realtime=False)``
runs them as fast as the board goes).
"""
import threading

from pyNN.standardmodels import StandardCellType, build_translations

from host_tools.pynn import simulator


class SpikeInjector(StandardCellType):
    """Spikes sent by the host while the board runs (sPyNNaker's SpikeInjector):
    ``port`` is the UDP port of its reverse IP tag (default: one chosen from 12345)."""
    default_parameters = {}
    default_initial_values = {}
    recordable = []
    receptor_types = ()
    units = {}
    translations = build_translations()

    def __init__(self, port=None, **parameters):
        super().__init__(**parameters)
        self.port = port


def activate_live_output_for(population, **_ignored):
    """Send ``population``'s spikes to the host as they happen (sPyNNaker's
    ``activate_live_output_for``; its host / port / tag arguments are the live
    connection's business here)."""
    pop = getattr(population, "grandparent", population)
    pop._live_output = True
    simulator.state.structure_changed()


class LiveSpikesConnection:
    """Send spikes to SpikeInjector populations and receive the spikes of live output
    populations while ``sim.run`` runs, by PyNN label. Create it before the run that
    needs it; it binds to the network at that run's load."""

    def __init__(self, receive_labels=None, send_labels=None, **_ignored):
        self.receive_labels = list(receive_labels or [])
        self.send_labels = list(send_labels or [])
        self._receive = {}
        self._start = {}
        self._live = None
        self._host_label = {}
        self._pyNN_label = {}
        simulator.state.options.setdefault("live_connections", []).append(self)

    # --- callbacks (sPyNNaker's names) --------------------------------------------
    def add_receive_callback(self, label, callback):
        """``callback(label, time_ms, [neuron ids])`` for every batch of spikes."""
        self._receive.setdefault(label, []).append(callback)

    def add_start_resume_callback(self, label, callback):
        """``callback(label, connection)`` in a thread of its own as each run starts."""
        self._start.setdefault(label, []).append(callback)

    add_start_callback = add_start_resume_callback

    # --- sending --------------------------------------------------------------------
    def send_spike(self, label, neuron_id, send_full_keys=False):
        self.send_spikes(label, [neuron_id])

    def send_spikes(self, label, neuron_ids, send_full_keys=False):
        if self._live is None:
            raise RuntimeError("the live connection is bound at the first run: send spikes "
                               "from a start callback or while sim.run runs")
        self._live.send(self._host_label[label], list(neuron_ids))

    def set_rates(self, label, rates):
        """Poisson population ``label``: {source id: Hz} now (while running)."""
        pop = self._population(label)
        new = pop._parameters["rate"].copy()
        for i, r in dict(rates).items():
            new[int(i)] = float(r)
        pop.set(rate=new)

    # --- bound by the session ----------------------------------------------------------
    def _population(self, label):
        for pop in simulator.state.populations:
            if pop.label == label:
                return pop
        raise KeyError(f"no population labelled {label!r}")

    def _attach(self, session, live):
        self._live = live
        self._host_label = {pop.label: lab for pop, lab in session.labels.items()}
        self._pyNN_label = {lab: pop.label for pop, lab in session.labels.items()}
        dt = session.state.dt

        def dispatch(batch):
            by = {}
            for host_label, neuron, tick in batch:
                by.setdefault((self._pyNN_label.get(host_label), tick), []).append(neuron)
            for (label, tick), ids in sorted(by.items(), key=lambda kv: kv[0][1]):
                for cb in self._receive.get(label, ()):
                    cb(label, tick * dt, ids)
        if self._receive:
            live.on_spikes(dispatch)

    def _run_starting(self):
        for label, cbs in self._start.items():
            for cb in cbs:
                threading.Thread(target=cb, args=(label, self), daemon=True).start()

    def close(self):
        pass
