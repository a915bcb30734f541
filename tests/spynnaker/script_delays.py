"""Unmodified sPyNNaker 7.4.1: delays above the ring buffer (delay extensions):
SpikeSourceArray -> IF_curr_exp through FromListConnector with 70-250 ms delays (a core of
256 neurons keeps at most 32 delay slots in its 2^14-entry ring buffer, so these need delay
stages)."""
import json

import pyNN.spiNNaker as sim

# 256 sources (one full core): sPyNNaker 7.4.1's host places a delayed row at
# (stage - 1) * max_atoms_per_core + source, while the delay extension and the master
# population table count rows per stage in the core's atoms; with fewer atoms than
# max_atoms_per_core (256) the delayed rows fall outside the block and are dropped
# (on a real board too). See docs/spynnaker.md.
SPIKE_TIMES = [[10], [12], [30]] + [[]] * 253
CONNECTIONS = [(0, 0, 5.0, 70.0), (1, 1, 5.0, 150.0), (2, 2, 5.0, 250.0), (0, 3, 5.0, 3.0)]

sim.setup(timestep=1.0)
src = sim.Population(256, sim.SpikeSourceArray(spike_times=SPIKE_TIMES), label="src")
pop = sim.Population(256, sim.IF_curr_exp(), label="pop")
sim.Projection(src, pop, sim.FromListConnector(CONNECTIONS), receptor_type="excitatory")
pop.record(["spikes"])
sim.run(400)
seg = pop.get_data().segments[0]
spikes = [[float(t) for t in st.magnitude] for st in seg.spiketrains]
# the ring-buffer shifts the host chose, for the test's independent kernel run
shifts = [int(x) for x in pop._vertex.get_ring_buffer_shifts()]
sim.end()
print("RESULT " + json.dumps({"shifts": shifts, "spikes": spikes}))
