"""The thesis reservoir as data (shared spec lsm.md §1, thesis Table 6.2).

N LIF neurons (PyNN IF_curr_exp defaults), 80 % excitatory; 10 input
sources connected with p_in = 0.3 sqrt(200) / sqrt(N) at 3 nA; p = 0.05
between every pair of reservoir sub-populations; excitatory weights
normal(2.828 / sqrt(N), sd sqrt(1/N)), inhibitory 4x the excitatory mean
(carried as magnitudes on the inhibitory synapse type); 1 ms delays.
Drawn weights are clipped at 0 so none changes sign (host_tools.mapping.synapses).

:func:`reservoir_spec` is the network as plain numbers (no project imports:
lsm_app/reference.py builds the same network in NEST and Brian2 from it);
:func:`lsm_network` turns it into a host_tools.network.Network.
With ``readouts`` the thesis' spiking readout neurons are added (2: one per motor),
each fed from the excitatory reservoir (p = READOUT_P at READOUT_WEIGHT nA; the thesis
gives no numbers for them: these make an untrained readout fire at tens of Hz). The
closed loop's *trained* readout is linear on the host (lsm_app.learning: least squares
gives weights of both signs, which Dale's principle forbids a spiking readout, as
thesis §6.5 notes)."""
import math

import numpy as np


def reservoir_spec(n=2000, rate_hz=50.0, mu_e=None, mu_i=None, input_scaling=True):
    """Sizes, probabilities and weights (nA) of the thesis reservoir of ``n`` neurons:
    ``projections`` are (pre, post, p, mean weight, weight sd, receptor 'exc'|'inh').
    The stability knobs: the mean E and I weights (default 2.828 / sqrt(N) and 4 x
    that) and the input scaling (p_in = 0.3 sqrt(200 / N); without it 0.3)."""
    ne = int(0.8 * n)
    we = 2.828 / math.sqrt(n) if mu_e is None else float(mu_e)
    wi = 4.0 * we if mu_i is None else float(mu_i)
    sd = math.sqrt(1.0 / n)
    p_in = 0.3 * math.sqrt(200) / math.sqrt(n) if input_scaling else 0.3
    projections = [("inp", "exc", p_in, 3.0, 0.0, "exc"), ("inp", "inh", p_in, 3.0, 0.0, "exc")]
    for pre, w, receptor in (("exc", we, "exc"), ("inh", wi, "inh")):
        for post in ("exc", "inh"):
            projections.append((pre, post, 0.05, w, sd, receptor))
    return dict(sizes={"inp": 10, "exc": ne, "inh": n - ne}, input_rate_hz=rate_hz,
                projections=projections, delay_ms=1.0, dt_ms=1.0)


READOUT_P = 0.1
READOUT_WEIGHT = 0.25       # nA


def balanced_connections(n, mu_e, mu_i, sd, seed, p=0.05, f=0.8):
    """Explicit reservoir connections whose every column sums to zero (lsm.md §2: each
    neuron's inputs cancel when all fire equally): E and I connections drawn with
    probability p, E weights normal(mu_e, sd) clipped at 0, I magnitudes drawn the same
    way around mu_i and then scaled per post neuron so that they sum to its E input (a
    neuron without I input keeps no E input either). Returns {(pre, post): rows of
    (pre id, post id, weight, delay)}."""
    rng = np.random.default_rng(seed + 7919)
    ne = int(f * n)
    sizes = {"exc": ne, "inh": n - ne}
    out = {}
    drawn = {}
    for pre in ("exc", "inh"):
        for post in ("exc", "inh"):
            m = rng.random((sizes[pre], sizes[post])) < p
            i, j = np.nonzero(m)
            w = np.maximum(rng.normal(mu_e if pre == "exc" else mu_i, sd, len(i)), 0.0)
            drawn[pre, post] = (i, j, w)
    for post in ("exc", "inh"):
        ie, je, we = drawn["exc", post]
        ii, ji, wi = drawn["inh", post]
        e_sum = np.bincount(je, we, sizes[post])
        i_sum = np.bincount(ji, wi, sizes[post])
        scale = np.divide(e_sum, i_sum, out=np.zeros_like(e_sum), where=i_sum > 0)
        keep_e = i_sum[je] > 0
        out["exc", post] = np.stack([ie[keep_e], je[keep_e], we[keep_e],
                                     np.ones(int(keep_e.sum()))], 1)
        out["inh", post] = np.stack([ii, ji, wi * scale[ji], np.ones(len(ii))], 1)
    return out


def lsm_network(n=2000, inputs="poisson", rate_hz=50.0, live_out=False, seed=1,
                record=("spikes",), readouts=0, model="lif", mu_e=None, mu_i=None,
                input_scaling=True, balanced=False):
    """The reservoir as a :class:`host_tools.network.Network` (Poisson inputs, or a
    live injector in their place), of ``model`` neurons (lif or izk), with
    ``readouts`` readout neurons; the stability knobs of :func:`reservoir_spec`, and
    ``balanced`` columns (:func:`balanced_connections`, as explicit connection lists)."""
    if model not in ("lif", "izk"):
        raise ValueError(f"model {model!r}: lif or izk")
    from host_tools.network import (Distribution, FixedProbability, FromList, Network,
                                    Population, Projection)
    spec = reservoir_spec(n, rate_hz, mu_e, mu_i, input_scaling)
    sizes = spec["sizes"]
    rec = {v: "all" for v in record}
    pops = [Population("exc", model, sizes["exc"], record=dict(rec), live_output=live_out),
            Population("inh", model, sizes["inh"], record=dict(rec), live_output=live_out)]
    if readouts:
        pops.append(Population("readout", model, readouts, record=dict(rec),
                               live_output=live_out))
    if inputs == "poisson":
        pops.insert(0, Population("inp", "poisson", sizes["inp"], rate=rate_hz))
    else:
        pops.insert(0, Population("inp", "injector", sizes["inp"]))
    projs = [Projection(pre, post, FixedProbability(p),
                        Distribution("normal", {"mu": w, "sigma": sd}) if sd else w,
                        delay=spec["delay_ms"],
                        receptor="excitatory" if r == "exc" else "inhibitory")
             for pre, post, p, w, sd, r in spec["projections"]]
    if balanced:
        (_, _, _, mu_e_, sd_, _), = [q for q in spec["projections"] if q[:2] == ("exc", "exc")]
        mu_i_ = [q for q in spec["projections"] if q[:2] == ("inh", "exc")][0][3]
        rows = balanced_connections(n, mu_e_, mu_i_, sd_, seed)
        projs = [q for q in projs if q.pre == "inp"] + [
            Projection(pre, post, FromList(rows[pre, post]), 0.0, delay=spec["delay_ms"],
                       receptor="excitatory" if pre == "exc" else "inhibitory")
            for pre in ("exc", "inh") for post in ("exc", "inh")]
    if readouts:
        projs.append(Projection("exc", "readout", FixedProbability(READOUT_P), READOUT_WEIGHT,
                                delay=spec["delay_ms"], receptor="excitatory"))
    return Network(pops, projs, seed=seed).validate()
