"""The thesis reservoir (shared spec lsm.md §1, thesis Table 6.2) as a PyNN script.

Runs on the emulated board as it stands; for NEST change the import line to
``import pyNN.nest as sim`` (nothing else: tests/pynn/test_backend.py does exactly that).

    python examples/lsm_pynn.py [--n 2000] [--ms 1000] [--rate 50] [--seed 1]

10 Poisson inputs (p_in = 0.3 sqrt(200 / N), 3 nA), N IF_curr_exp neurons (80 %
excitatory), p = 0.05 between every pair of sub-populations, excitatory weights
normal(2.828 / sqrt(N), sd sqrt(1 / N)), inhibitory 4 x that mean, drawn normal and
redrawn until they keep their sign (PyNN's normal_clipped), 1 ms delays, 1 ms steps.
Prints one JSON line: the mean rates and the spike counts.
"""
import argparse
import json
import math
import time

import host_tools.pynn as sim
from pyNN.random import NumpyRNG, RandomDistribution

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--n", type=int, default=2000, help="reservoir neurons (default 2000)")
ap.add_argument("--ms", type=float, default=1000.0, help="biological ms to run (1000)")
ap.add_argument("--rate", type=float, default=50.0, help="input rate, Hz (50)")
ap.add_argument("--seed", type=int, default=1, help="connectivity seed (1)")
args = ap.parse_args()

n = args.n
n_exc = int(0.8 * n)
w_exc = 2.828 / math.sqrt(n)
w_inh = 4.0 * w_exc
sd = math.sqrt(1.0 / n)
p_in = 0.3 * math.sqrt(200.0) / math.sqrt(n)
rng = NumpyRNG(seed=args.seed)

t0 = time.monotonic()
sim.setup(timestep=1.0, min_delay=1.0)
inp = sim.Population(10, sim.SpikeSourcePoisson(rate=args.rate), label="inp")
exc = sim.Population(n_exc, sim.IF_curr_exp(), label="exc")
inh = sim.Population(n - n_exc, sim.IF_curr_exp(), label="inh")
for post in (exc, inh):
    sim.Projection(inp, post, sim.FixedProbabilityConnector(p_in, rng=rng),
                   sim.StaticSynapse(weight=3.0, delay=1.0), receptor_type="excitatory")
    sim.Projection(exc, post, sim.FixedProbabilityConnector(0.05, rng=rng),
                   sim.StaticSynapse(weight=RandomDistribution(
                       "normal_clipped", mu=w_exc, sigma=sd, low=0.0, high=1e9, rng=rng),
                       delay=1.0), receptor_type="excitatory")
    sim.Projection(inh, post, sim.FixedProbabilityConnector(0.05, rng=rng),
                   sim.StaticSynapse(weight=RandomDistribution(
                       "normal_clipped", mu=-w_inh, sigma=sd, low=-1e9, high=0.0, rng=rng),
                       delay=1.0), receptor_type="inhibitory")
exc.record("spikes")
inh.record("spikes")
built = time.monotonic() - t0
sim.run(args.ms)
ran = time.monotonic() - t0 - built
out = {"simulator": sim.__name__, "n": n, "ms": args.ms,
       "exc_rate_hz": exc.mean_spike_count() * 1000.0 / args.ms,
       "inh_rate_hz": inh.mean_spike_count() * 1000.0 / args.ms,
       "exc_spikes": int(sum(exc.get_spike_counts().values())),
       "inh_spikes": int(sum(inh.get_spike_counts().values())),
       "build_s": round(built, 2), "run_s": round(ran, 2)}
sim.end()
print(json.dumps(out))
