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


READOUT_P = 0.1
READOUT_WEIGHT = 0.25       # nA


def lsm_network(n=2000, inputs="poisson", rate_hz=50.0, live_out=False, seed=1,
                record=("spikes",), readouts=0, model="lif"):
    """The reservoir as a :class:`host_tools.network.Network` (Poisson inputs, or a
    live injector in their place), of ``model`` neurons (lif or izk), with
    ``readouts`` readout neurons."""
    if model not in ("lif", "izk"):
        raise ValueError(f"model {model!r}: lif or izk")
    from host_tools.network import Distribution, FixedProbability, Network, Population, Projection
    spec = reservoir_spec(n, rate_hz)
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
    if readouts:
        projs.append(Projection("exc", "readout", FixedProbability(READOUT_P), READOUT_WEIGHT,
                                delay=spec["delay_ms"], receptor="excitatory"))
    return Network(pops, projs, seed=seed).validate()
