"""Unmodified sPyNNaker 7.4.1: SpikeSourcePoisson -> IF_curr_exp through
FixedProbabilityConnector (generated on chip by the synapse expander), spikes recorded.
The same script runs on NEST (``PYNN_SIMULATOR=pyNN.nest``) for the rate comparison of
tests/spynnaker/test_spynnaker.py; it prints one JSON line with the spike counts."""
import importlib
import json
import os
import sys

# pyNN.spiNNaker, or PYNN_SIMULATOR (pyNN.nest) for the same script on NEST
sim = importlib.import_module(os.environ.get("PYNN_SIMULATOR", "pyNN.spiNNaker"))

# many sources, a driven regime: the mean rate barely depends on the random network
# (NEST, 8 networks: 32.7 Hz, sd 0.19), so the comparison with NEST is a sharp one
N_SRC, N_POST, RATE, P_CONN, W, T_MS = 1000, 200, 20.0, 0.1, 0.1, 2000

sim.setup(timestep=1.0)
src = sim.Population(N_SRC, sim.SpikeSourcePoisson(rate=RATE), label="poisson")
pop = sim.Population(N_POST, sim.IF_curr_exp(), label="pop")
# initial V drawn on chip by the neuron expander
pop.initialize(v=sim.RandomDistribution("uniform", (-65.0, -55.0)))
sim.Projection(src, pop, sim.FixedProbabilityConnector(P_CONN),
               sim.StaticSynapse(weight=W, delay=1.0), receptor_type="excitatory")
pop.record("spikes")
pop[0:5].record("v")
src.record("spikes")
sim.run(T_MS)
seg = pop.get_data(["spikes", "v"]).segments[0]
v0 = [float(x) for x in seg.filter(name="v")[0].magnitude[0]]
src_seg = src.get_data("spikes").segments[0]
counts = [len(st) for st in seg.spiketrains]
src_counts = [len(st) for st in src_seg.spiketrains]
sim.end()
print("RESULT " + json.dumps({"counts": counts, "src_counts": src_counts, "t_ms": T_MS, "v0": v0}))
sys.exit(0)
