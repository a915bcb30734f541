"""Unmodified sPyNNaker 7.4.1: two run() calls in sequence continue one simulation
(SpikeSourceArray spikes in both halves); prints one JSON line."""
import json

import pyNN.spiNNaker as sim

SPIKE_TIMES = [[10, 60, 130], [20, 140]]
CONNECTIONS = [(0, 0, 5.0, 1.0), (1, 1, 5.0, 1.0)]

sim.setup(timestep=1.0)
src = sim.Population(2, sim.SpikeSourceArray(spike_times=SPIKE_TIMES), label="src")
pop = sim.Population(4, sim.IF_curr_exp(), label="pop")
sim.Projection(src, pop, sim.FromListConnector(CONNECTIONS), receptor_type="excitatory")
pop.record("spikes")
sim.run(100)
t1 = sim.get_current_time()
sim.run(100)
t2 = sim.get_current_time()
seg = pop.get_data("spikes").segments[0]
spikes = [[float(t) for t in st.magnitude] for st in seg.spiketrains]
# the ring-buffer shifts the host chose, for the test's independent kernel run
shifts = [int(x) for x in pop._vertex.get_ring_buffer_shifts()]
sim.end()
print("RESULT " + json.dumps({"shifts": shifts, "spikes": spikes, "t": [t1, t2]}))
