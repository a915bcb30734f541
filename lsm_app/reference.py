"""The thesis reservoir in NEST 3.10 and Brian2 2.9, built as the board runs it, for
``make bench`` (never imported by the board or the tests).

Same network as :func:`lsm_app.reservoir.reservoir_spec`: 10 Poisson inputs at
50 Hz, 1600 + 400 current-based LIF neurons with exponential synapses (PyNN
IF_curr_exp defaults: tau_m 20 ms, C_m 1 nF, tau_syn 5 ms, tau_refrac 0.1 ms,
V_rest = V_reset = -65 mV, V_thresh -50 mV), fixed-probability connections
drawn with numpy from ``seed`` (weights normal, clipped at 0, inhibitory ones
on the inhibitory synapse), 1 ms delays, dt 1 ms. Floating point, not the
board's s16.15: the spikes differ, the work (sizes, synapses, rates) is the
same, and each run reports its mean rate to show it.

    python -m lsm_app.reference nest --threads 2 --seconds 2 --seed 1
    python -m lsm_app.reference brian2 --target cython|cpp_standalone ...

prints one JSON line: build_s, run_s (wall, the simulation only), rate_hz
(mean over the reservoir), n_synapses. Needs the bench venv (make bench).
"""
import argparse
import json
import sys
import tempfile
import time

import numpy as np

from lsm_app.reservoir import reservoir_spec

LIF = dict(tau_m=20.0, cm_nf=1.0, tau_syn=5.0, tau_refrac=0.1, v_rest=-65.0, v_reset=-65.0,
           v_thresh=-50.0)


def connections(n, seed):
    """[(pre, post, i, j, |w| nA, receptor)] of every projection, drawn with numpy."""
    spec = reservoir_spec(n)
    sizes = spec["sizes"]
    rng = np.random.default_rng(seed)
    out = []
    for pre, post, p, w, sd, receptor in spec["projections"]:
        mask = rng.random((sizes[pre], sizes[post])) < p
        i, j = np.nonzero(mask)
        ww = np.clip(w + sd * rng.standard_normal(len(i)), 0.0, None)
        out.append((pre, post, i, j, ww, receptor))
    return spec, out


def run_nest(n, seconds, seed, threads):
    import nest
    try:
        nest.verbosity = nest.VerbosityLevel.ERROR
    except AttributeError:
        nest.set_verbosity("M_ERROR")
    nest.ResetKernel()
    nest.SetKernelStatus({"resolution": 1.0, "local_num_threads": threads, "rng_seed": seed})
    t0 = time.perf_counter()
    spec, conns = connections(n, seed)
    sizes = spec["sizes"]
    params = dict(C_m=1000.0 * LIF["cm_nf"], tau_m=LIF["tau_m"], tau_syn_ex=LIF["tau_syn"],
                  tau_syn_in=LIF["tau_syn"], t_ref=LIF["tau_refrac"], E_L=LIF["v_rest"],
                  V_reset=LIF["v_reset"], V_th=LIF["v_thresh"], I_e=0.0, V_m=LIF["v_rest"])
    pops = {"inp": nest.Create("poisson_generator", sizes["inp"],
                               params={"rate": spec["input_rate_hz"]}),
            "exc": nest.Create("iaf_psc_exp", sizes["exc"], params=params),
            "inh": nest.Create("iaf_psc_exp", sizes["inh"], params=params)}
    rec = nest.Create("spike_recorder")
    nest.Connect(pops["exc"] + pops["inh"], rec)
    n_syn = 0
    for pre, post, i, j, w, receptor in conns:
        sign = -1.0 if receptor == "inh" else 1.0
        a, b = pops[pre], pops[post]
        nest.Connect(np.array(a.tolist())[i], np.array(b.tolist())[j], "one_to_one",
                     {"weight": sign * 1000.0 * w, "delay": np.full(len(i), spec["delay_ms"])})
        n_syn += len(i)
    nest.Prepare()
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    nest.Run(1000.0 * seconds)
    run = time.perf_counter() - t1
    nest.Cleanup()
    n_spikes = rec.get("n_events")
    return dict(build_s=build, run_s=run, n_synapses=n_syn,
                rate_hz=n_spikes / (sizes["exc"] + sizes["inh"]) / seconds)


def run_brian2(n, seconds, seed, target):
    import brian2 as b2
    b2.start_scope()
    out_dir = None
    if target == "cpp_standalone":
        out_dir = tempfile.mkdtemp(prefix="brian2-lsm-")
        b2.set_device("cpp_standalone", directory=out_dir, build_on_run=False)
    else:
        b2.prefs.codegen.target = target
    b2.defaultclock.dt = 1.0 * b2.ms
    t0 = time.perf_counter()
    spec, conns = connections(n, seed)
    sizes = spec["sizes"]
    ms, mV, nA, nF = b2.ms, b2.mV, b2.nA, b2.nF
    ns = dict(tau_m=LIF["tau_m"] * ms, c_m=LIF["cm_nf"] * nF, tau_s=LIF["tau_syn"] * ms,
              v_rest=LIF["v_rest"] * mV, v_reset=LIF["v_reset"] * mV,
              v_th=LIF["v_thresh"] * mV)
    eqs = """dv/dt = (v_rest - v) / tau_m + (ie - ii) / c_m : volt (unless refractory)
             die/dt = -ie / tau_s : amp
             dii/dt = -ii / tau_s : amp"""
    res = b2.NeuronGroup(sizes["exc"] + sizes["inh"], eqs, threshold="v >= v_th",
                         reset="v = v_reset", refractory=LIF["tau_refrac"] * ms,
                         method="exact", namespace=ns)
    res.v = LIF["v_rest"] * mV
    groups = {"inp": b2.PoissonGroup(sizes["inp"], spec["input_rate_hz"] * b2.Hz),
              "exc": res[:sizes["exc"]], "inh": res[sizes["exc"]:]}
    syns, n_syn = [], 0
    for k, (pre, post, i, j, w, receptor) in enumerate(conns):
        var = "ii" if receptor == "inh" else "ie"
        s = b2.Synapses(groups[pre], groups[post], "w : amp", on_pre=f"{var}_post += w",
                        delay=spec["delay_ms"] * ms, name=f"proj{k}")
        s.connect(i=i, j=j)
        s.w = w * nA
        syns.append(s)
        n_syn += len(i)
    mon = b2.SpikeMonitor(res)
    net = b2.Network(res, groups["inp"], *syns, mon)
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    net.run(seconds * b2.second)
    if target == "cpp_standalone":
        b2.device.build(directory=out_dir, compile=True, run=True)
        total = time.perf_counter() - t1
        run = float(b2.device._last_run_time)
        build += total - run
    else:
        run = time.perf_counter() - t1
    n_spikes = int(mon.num_spikes)
    return dict(build_s=build, run_s=run, n_synapses=n_syn,
                rate_hz=n_spikes / (sizes["exc"] + sizes["inh"]) / seconds)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m lsm_app.reference", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("simulator", choices=("nest", "brian2"))
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=1, help="NEST threads")
    ap.add_argument("--target", default="cython", choices=("cython", "numpy", "cpp_standalone"),
                    help="Brian2 code generation target")
    args = ap.parse_args(argv)
    if args.simulator == "nest":
        r = run_nest(args.n, args.seconds, args.seed, args.threads)
    else:
        r = run_brian2(args.n, args.seconds, args.seed, args.target)
    print(json.dumps(r), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
