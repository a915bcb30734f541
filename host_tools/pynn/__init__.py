"""PyNN 0.13 on the emulated SpiNNaker board: ``import host_tools.pynn as sim``.

A script written for pyNN.nest runs by changing its import line. What runs:
IF_curr_exp, IF_cond_exp, Izhikevich (with sPyNNaker's exponential synapses),
SpikeSourcePoisson, SpikeSourceArray; every PyNN connector (PyNN's own code draws
the connections); StaticSynapse; spikes, v, gsyn_exc / gsyn_inh recorded and
returned as neo Blocks by PyNN's own recorder. Live I/O: :mod:`.external_devices`.
docs/pynn.md says what each call does on the board and what is not supported.

``setup()`` takes PyNN's timestep (0.1 to 1.0 ms; sPyNNaker's time-scale factor
1 / timestep keeps a real-time tick at 1 ms of wall clock), min_delay, max_delay,
and ours: ``board=HOST`` (a booted or unbooted board; without it a private emulator
starts at the first run and lives until the process exits), ``realtime`` (default:
as fast as the board goes, real time when the network has live I/O),
``time_scale_factor``, ``seed`` (the Poisson sources' seed, default 1: the same script
gives the same spikes) and ``verbose``. Other simulators' extra arguments (threads,
t_flush, verbosity, ...) are accepted and ignored.
"""
from pyNN import errors, random, space                            # noqa: F401
from pyNN.common.control import DEFAULT_MAX_DELAY, DEFAULT_MIN_DELAY, DEFAULT_TIMESTEP
from pyNN.connectors import *                                     # noqa: F401,F403
from pyNN.network import Network                                  # noqa: F401
from pyNN.random import GSLRNG, NumpyRNG, RandomDistribution      # noqa: F401
from pyNN.recording import *                                      # noqa: F401,F403
from pyNN.recording import get_io
from pyNN.space import Space                                      # noqa: F401
from pyNN.standardmodels import StandardCellType
from pyNN import common

from host_tools.pynn import external_devices                      # noqa: F401
from host_tools.pynn import simulator
from host_tools.pynn.cells import (IF_cond_exp, IF_curr_exp, Izhikevich,  # noqa: F401
                                   SpikeSourceArray, SpikeSourcePoisson, UNSUPPORTED,
                                   unsupported)
from host_tools.pynn.populations import Assembly, Population, PopulationView  # noqa: F401
from host_tools.pynn.projections import Projection, StaticSynapse  # noqa: F401
from host_tools.mapping.synapses import MAX_DELAY_TICKS
from host_tools.network import MIN_TIMESTEP_MS

#: PyNN's other cell types, synapse types and current sources: each raises
#: NotImplementedError naming itself when used
for _name in UNSUPPORTED:
    globals()[_name] = unsupported(_name)
for _name in ("TsodyksMarkramSynapse", "STDPMechanism", "SimpleStochasticSynapse",
              "MultiQuantalSynapse", "ElectricalSynapse", "SpikePairRule",
              "AdditiveWeightDependence", "MultiplicativeWeightDependence"):
    globals()[_name] = unsupported(_name, "its synapses are StaticSynapse")
for _name in ("DCSource", "ACSource", "StepCurrentSource", "NoisyCurrentSource"):
    globals()[_name] = unsupported(_name, "current sources are not emulated (use i_offset)")
del _name
SpikeInjector = external_devices.SpikeInjector


def setup(timestep=DEFAULT_TIMESTEP, min_delay=DEFAULT_MIN_DELAY, **extra_params):
    """Start a new network (PyNN's setup); see the module docstring for ours."""
    max_delay = extra_params.get("max_delay", DEFAULT_MAX_DELAY)
    common.setup(timestep, min_delay, **extra_params)
    dt_us = timestep * 1000.0
    if not MIN_TIMESTEP_MS <= timestep <= 1.0 or abs(dt_us - round(dt_us)) > 1e-6:
        raise NotImplementedError(
            f"timestep {timestep} ms: the board runs time steps of {MIN_TIMESTEP_MS} to 1.0 ms "
            "(a whole number of µs)")
    st = simulator.state
    st.clear()
    st.dt = float(timestep)
    st.min_delay = st.dt if min_delay == "auto" else float(min_delay)
    st.min_delay_auto = min_delay == "auto"
    top = MAX_DELAY_TICKS * st.dt
    st.max_delay = top if max_delay == "auto" else float(max_delay)
    if st.max_delay > top + 1e-9:
        raise NotImplementedError(
            f"max_delay {st.max_delay:g} ms: the board's synapses delay by at most "
            f"{MAX_DELAY_TICKS} time steps ({top:g} ms)")
    st.options = {k: extra_params[k] for k in ("board", "realtime", "time_scale_factor",
                                               "verbose", "seed") if k in extra_params}
    return rank()


def end(compatible_output=True):
    """Write what record(..., filename) asked for, stop the application on the board
    (a private emulator stays up until the process exits)."""
    st = simulator.state
    for population, variables, filename in st.write_on_end:
        io = get_io(filename)
        population.write_data(io, variables)
    st.write_on_end = []
    st.clear()


run, run_until = common.build_run(simulator)
run_for = run
reset = common.build_reset(simulator)
initialize = common.initialize
get_current_time, get_time_step, get_min_delay, get_max_delay, num_processes, rank = \
    common.build_state_queries(simulator)

create = common.build_create(Population)
connect = common.build_connect(Projection, FixedProbabilityConnector, StaticSynapse)  # noqa: F405
record = common.build_record(simulator)


def record_v(source, filename):
    return record(["v"], source, filename)


def record_gsyn(source, filename):
    return record(["gsyn_exc", "gsyn_inh"], source, filename)


def list_standard_models():
    """The standard cell types the board runs."""
    return [obj.__name__ for obj in globals().values()
            if isinstance(obj, type) and issubclass(obj, StandardCellType)
            and obj.__module__.startswith("host_tools.pynn")]


def native_cell_type(name):
    raise NotImplementedError(f"native cell type {name!r}: the board runs only its standard "
                              "cell types (list_standard_models())")


def native_synapse_type(name):
    raise NotImplementedError(f"native synapse type {name!r}: the board runs StaticSynapse")


def activate_live_output_for(population, **kwargs):
    return external_devices.activate_live_output_for(population, **kwargs)
