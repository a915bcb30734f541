"""An unmodified sPyNNaker 7.4.1 script (run by tests/spynnaker/test_spynnaker.py in the
sPyNNaker venv): SpikeSourceArray -> IF_curr_exp through FromListConnector, spikes and V
recorded. Prints one JSON line with the results."""
import json

import numpy
import pyNN.spiNNaker as sim

SPIKE_TIMES = [[10, 20], [15], [30], [], [40]]
CONNECTIONS = [(0, 0, 5.0, 1.0), (1, 1, 5.0, 2.0), (2, 2, 5.0, 1.0), (4, 3, 2.0, 3.0)]

sim.setup(timestep=1.0)
src = sim.Population(5, sim.SpikeSourceArray(spike_times=SPIKE_TIMES), label="src")
pop = sim.Population(20, sim.IF_curr_exp(), label="pop")
sim.Projection(src, pop, sim.FromListConnector(CONNECTIONS), receptor_type="excitatory")
pop.record(["spikes", "v"])
sim.run(100)
block = pop.get_data()
seg = block.segments[0]
spikes = [[float(t) for t in st.magnitude] for st in seg.spiketrains]
v = numpy.asarray(seg.filter(name="v")[0].magnitude)
# the ring-buffer shifts the host chose, for the test's independent kernel run
shifts = [int(x) for x in pop._vertex.get_ring_buffer_shifts()]
sim.end()
print("RESULT " + json.dumps({"shifts": shifts, "spikes": spikes, "v": v.tolist()}))
