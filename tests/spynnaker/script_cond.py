"""Unmodified sPyNNaker 7.4.1: SpikeSourceArray -> IF_cond_exp (the model most
sPyNNaker examples use), excitatory and inhibitory conductances, spikes, v and gsyn
recorded; prints one JSON line."""
import json

import numpy
import pyNN.spiNNaker as sim

SPIKE_TIMES = [[5, 6, 7, 8, 40, 41, 42, 43, 44], [20, 60]]
EXC = [(0, 0, 0.05, 1.0), (0, 1, 0.02, 1.0)]
INH = [(1, 0, 0.1, 1.0), (1, 1, 0.1, 2.0)]

sim.setup(timestep=1.0)
src = sim.Population(2, sim.SpikeSourceArray(spike_times=SPIKE_TIMES), label="src")
pop = sim.Population(3, sim.IF_cond_exp(i_offset=[0.0, 0.0, 1.0]), label="cond")
sim.Projection(src, pop, sim.FromListConnector(EXC), receptor_type="excitatory")
sim.Projection(src, pop, sim.FromListConnector(INH), receptor_type="inhibitory")
pop.record(["spikes", "v", "gsyn_exc", "gsyn_inh"])
sim.run(100)
seg = pop.get_data().segments[0]
spikes = [[float(t) for t in st.magnitude] for st in seg.spiketrains]
v = numpy.asarray(seg.filter(name="v")[0].magnitude)
ge = numpy.asarray(seg.filter(name="gsyn_exc")[0].magnitude)
shifts = [int(x) for x in pop._vertex.get_ring_buffer_shifts()]
sim.end()
print("RESULT " + json.dumps({"shifts": shifts, "spikes": spikes, "v": v.tolist(),
                              "gsyn_exc": ge.tolist()}))
