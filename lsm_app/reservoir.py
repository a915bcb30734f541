"""The thesis reservoir as data (shared spec lsm.md §1, thesis Table 6.2).

N LIF neurons (PyNN IF_curr_exp defaults), 80 % excitatory; 10 input
sources connected with p_in = 0.3 sqrt(200) / sqrt(N) at 3 nA; p = 0.05
between every pair of reservoir sub-populations; excitatory weights
normal(2.828 / sqrt(N), sd sqrt(1/N)), inhibitory 4x the excitatory mean
(carried as magnitudes on the inhibitory synapse type); 1 ms delays.
Weights are clipped at 0 so none changes sign (host_tools.simple_net).

:func:`reservoir_spec` is the network as plain numbers (no project imports:
lsm_app/reference.py builds the same network in NEST and Brian2 from it);
:func:`lsm_network` turns it into host_tools.simple_net populations.
The readout, encoding and closed loop come with the lsm_app issue."""
import math


def reservoir_spec(n=2000, rate_hz=50.0):
    """Sizes, probabilities and weights (nA) of the thesis reservoir of ``n`` neurons:
    ``projections`` are (pre, post, p, mean weight, weight sd, receptor 'exc'|'inh')."""
    ne = int(0.8 * n)
    we, wi = 2.828 / math.sqrt(n), 11.312 / math.sqrt(n)
    sd = math.sqrt(1.0 / n)
    p_in = 0.3 * math.sqrt(200) / math.sqrt(n)
    projections = [("inp", "exc", p_in, 3.0, 0.0, "exc"), ("inp", "inh", p_in, 3.0, 0.0, "exc")]
    for pre, w, receptor in (("exc", we, "exc"), ("inh", wi, "inh")):
        for post in ("exc", "inh"):
            projections.append((pre, post, 0.05, w, sd, receptor))
    return dict(sizes={"inp": 10, "exc": ne, "inh": n - ne}, input_rate_hz=rate_hz,
                projections=projections, delay_ms=1.0, dt_ms=1.0)


def lsm_network(n=2000, inputs="poisson", rate_hz=50.0, live_out=False):
    from host_tools import simple_net as sn
    spec = reservoir_spec(n, rate_hz)
    sizes = spec["sizes"]
    pops = [sn.Population("exc", "lif", sizes["exc"], live_out=live_out),
            sn.Population("inh", "lif", sizes["inh"], live_out=live_out)]
    if inputs == "poisson":
        pops.insert(0, sn.Population("inp", "poisson", sizes["inp"], rate_hz=rate_hz))
    else:
        pops.insert(0, sn.Population("inp", "injector", sizes["inp"]))
    projs = [sn.Projection(pre, post, p, w, sd, sn.EXC if r == "exc" else sn.INH)
             for pre, post, p, w, sd, r in spec["projections"]]
    return pops, projs
