"""Unmodified sPyNNaker 7.4.1: run(100), reset(), run(100): the second segment repeats
the first (time back at 0, neuron state and the SpikeSourceArray rewound)."""
import json
import pyNN.spiNNaker as sim
sim.setup(timestep=1.0)
src = sim.Population(2, sim.SpikeSourceArray(spike_times=[[10, 60], [20]]), label="src")
pop = sim.Population(4, sim.IF_curr_exp(), label="pop")
sim.Projection(src, pop, sim.FromListConnector([(0, 0, 5.0, 1.0), (1, 1, 5.0, 1.0)]), receptor_type="excitatory")
pop.record("spikes")
sim.run(100)
a = [[float(t) for t in st.magnitude] for st in pop.get_data("spikes").segments[0].spiketrains]
sim.reset()
sim.run(100)
b = [[float(t) for t in st.magnitude] for st in pop.get_data("spikes").segments[1].spiketrains]
sim.end()
print("RESULT " + json.dumps({"a": a, "b": b}))
