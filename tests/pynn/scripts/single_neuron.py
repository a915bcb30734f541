"""One IF_curr_exp neuron driven by a SpikeSourceArray (deterministic).
``python single_neuron.py pyNN.nest`` or ``... host_tools.pynn``: the simulator is the
only difference (the script's import line); prints JSON."""
import importlib
import json
import sys

sim = importlib.import_module(sys.argv[1])
# grid-aligned spike times in NEST (its default is off-grid); the board ignores it
sim.setup(timestep=float(sys.argv[2]) if len(sys.argv) > 2 else 1.0, spike_precision="on_grid")
times = [10.0, 12.0, 14.0, 16.0, 60.0, 61.0, 62.0, 63.0, 64.0, 110.0, 111.0, 112.0, 113.0,
         114.0, 115.0, 116.0, 160.0, 162.0, 164.0, 166.0, 168.0, 170.0]
src = sim.Population(1, sim.SpikeSourceArray(spike_times=times), label="input")
cell = sim.Population(1, sim.IF_curr_exp(tau_m=10.0, tau_syn_E=2.0, tau_refrac=2.0,
                                         v_thresh=-55.0), label="cell")
sim.Projection(src, cell, sim.AllToAllConnector(), sim.StaticSynapse(weight=4.0, delay=1.0),
               receptor_type="excitatory")
cell.record(["spikes", "v"])
sim.run(200.0)
seg = cell.get_data().segments[0]
print(json.dumps({"spikes": [float(t) for t in seg.spiketrains[0].magnitude],
                  "v_max": float(seg.analogsignals[0].magnitude.max())}))
sim.end()
