"""The thesis reservoir as data (shared/spec/lsm.md §1, thesis Table 6.2).

N LIF neurons (PyNN IF_curr_exp defaults), 80 % excitatory; 10 input
sources connected with p_in = 0.3 sqrt(200) / sqrt(N) at 3 nA; p = 0.05
between every pair of reservoir sub-populations; excitatory weights
normal(2.828 / sqrt(N), sd sqrt(1/N)), inhibitory 4x the excitatory mean
(carried as magnitudes on the inhibitory synapse type); 1 ms delays.
Weights are clipped at 0 so none changes sign (host_tools.simple_net).
The readout, encoding and closed loop come with the lsm_app issue."""
import math

from host_tools import simple_net as sn


def lsm_network(n=2000, inputs="poisson", rate_hz=50.0, live_out=False):
    ne = int(0.8 * n)
    we, wi = 2.828 / math.sqrt(n), 11.312 / math.sqrt(n)
    sd = math.sqrt(1.0 / n)
    p_in = 0.3 * math.sqrt(200) / math.sqrt(n)
    pops = [sn.Population("exc", "lif", ne, live_out=live_out),
            sn.Population("inh", "lif", n - ne, live_out=live_out)]
    if inputs == "poisson":
        pops.insert(0, sn.Population("inp", "poisson", 10, rate_hz=rate_hz))
    else:
        pops.insert(0, sn.Population("inp", "injector", 10))
    projs = [sn.Projection("inp", "exc", p_in, 3.0), sn.Projection("inp", "inh", p_in, 3.0)]
    for pre, w, receptor in (("exc", we, sn.EXC), ("inh", wi, sn.INH)):
        for post in ("exc", "inh"):
            projs.append(sn.Projection(pre, post, 0.05, w, sd, receptor))
    return pops, projs
