"""Unmodified sPyNNaker 7.4.1: SpikeSourceArray -> Izhikevich (IZK_curr_exp), spikes and
v recorded; prints one JSON line."""
import json

import numpy
import pyNN.spiNNaker as sim

SPIKE_TIMES = [[5, 6, 7, 8, 9, 10, 50, 51, 52]]
CONNECTIONS = [(0, 0, 8.0, 1.0), (0, 1, 4.0, 2.0)]
I_OFFSET = [0.0, 0.0, 10.0]

sim.setup(timestep=1.0)
src = sim.Population(1, sim.SpikeSourceArray(spike_times=SPIKE_TIMES), label="src")
pop = sim.Population(3, sim.Izhikevich(i_offset=I_OFFSET), label="izk")
sim.Projection(src, pop, sim.FromListConnector(CONNECTIONS), receptor_type="excitatory")
pop.record(["spikes", "v"])
sim.run(100)
seg = pop.get_data().segments[0]
spikes = [[float(t) for t in st.magnitude] for st in seg.spiketrains]
v = numpy.asarray(seg.filter(name="v")[0].magnitude)
# the ring-buffer shifts the host chose, for the test's independent kernel run
shifts = [int(x) for x in pop._vertex.get_ring_buffer_shifts()]
sim.end()
print("RESULT " + json.dumps({"shifts": shifts, "spikes": spikes, "v": v.tolist()}))
