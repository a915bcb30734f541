"""100 IF_curr_exp neurons driven by 200 Poisson sources (random), with recurrent
inhibition. ``python poisson_network.py pyNN.nest`` or ``... host_tools.pynn``; prints
JSON with the mean rate."""
import importlib
import json
import sys

sim = importlib.import_module(sys.argv[1])
from pyNN.random import NumpyRNG      # noqa: E402

sim.setup(timestep=1.0, spike_precision="on_grid")
rng = NumpyRNG(seed=4242)
t_stop = 4000.0
noise = sim.Population(200, sim.SpikeSourcePoisson(rate=20.0), label="noise")
cells = sim.Population(100, sim.IF_curr_exp(tau_m=20.0, tau_refrac=2.0), label="cells")
sim.Projection(noise, cells, sim.FixedProbabilityConnector(0.1, rng=rng),
               sim.StaticSynapse(weight=1.0, delay=1.0), receptor_type="excitatory")
sim.Projection(cells, cells, sim.FixedProbabilityConnector(0.1, rng=rng),
               sim.StaticSynapse(weight=-0.5, delay=2.0), receptor_type="inhibitory")
cells.record("spikes")
sim.run(t_stop)
rate = cells.mean_spike_count() * 1000.0 / t_stop
print(json.dumps({"rate_hz": rate}))
sim.end()
