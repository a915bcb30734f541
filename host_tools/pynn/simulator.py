"""PyNN's simulator state for the board: the clock, segments and recorders PyNN's
common layer expects (``state``), and the :class:`~host_tools.pynn.session.Session`
that turns the script's populations and projections into a loaded board at the
first run (and again after reset() or a change of the network).
"""
import numpy as np
from pyNN import common

name = "spinn_emu"


class ID(int, common.IDMixin):
    def __init__(self, n):
        int.__init__(n)
        common.IDMixin.__init__(self)


class State(common.control.BaseState):
    """What PyNN's common layer reads (t, dt, min/max delay, segment_counter,
    recorders) and what this backend keeps: the populations and projections created
    since setup(), the board options and the session that runs them."""

    def __init__(self):
        super().__init__()
        self.mpi_rank = 0
        self.num_processes = 1
        self.dt = 1.0
        self.min_delay = self.max_delay = 1.0
        self.options = {}
        self.session = None
        self.populations = []
        self.projections = []
        self.id_counter = 0
        self.segment_counter = -1
        self.clear()

    # --- PyNN's hooks -------------------------------------------------------------
    def clear(self):
        """A new network (setup()): forget the old one and stop its application."""
        if self.session is not None:
            self.session.close()
            self.session = None
        self.recorders = set()
        self.populations = []
        self.projections = []
        self.id_counter = 0
        self.segment_counter = -1
        self.write_on_end = []
        self.reset()

    def reset(self):
        """Time 0, a new segment; the next run loads the network afresh, so every
        neuron starts from its initial values (sPyNNaker's reset)."""
        self.running = False
        self.t = 0.0
        self.t_start = 0.0
        self.segment_counter += 1
        if self.session is not None:
            self.session.reset()

    def run(self, simtime):
        self.run_until(self.t + simtime)

    def run_until(self, tstop):
        # whole steps from the step reached, so fractions of a step never accumulate
        ticks = int(round(tstop / self.dt)) - self.ticks_now()
        if ticks > 0:
            self._session().run(ticks)
        self.t = tstop if ticks >= 0 else self.t
        self.running = True

    # --- ours -------------------------------------------------------------------
    def ticks_now(self):
        return int(round(self.t / self.dt))

    def _session(self):
        from host_tools.pynn.session import Session
        if self.session is None:
            self.session = Session(self)
        return self.session

    def structure_changed(self):
        """A population, projection, parameter or recording changed: the board gets
        the network again at the next run (at time 0; later it needs reset())."""
        if self.session is not None:
            self.session.stale = True

    def next_id(self, n):
        ids = np.arange(self.id_counter, self.id_counter + n)
        self.id_counter += n
        return ids


state = State()
