"""Every golden trace through the chip kernels, bit-exactly (the same code path as
``spinn_emu golden-check``), plus checks that the comparison really bites."""
import copy
import json
import os
from pathlib import Path

import numpy as np
import pytest

from spinn_emu import golden
from spinn_emu.core.kernels import fixed as F
from spinn_emu.core.kernels import izk as Z
from spinn_emu.core.kernels import lif as L
from spinn_emu.core.kernels import poisson as P

# the project's own copy, tests/golden (tests/spinn_emu/core/kernels -> tests = parents[3])
GOLDEN = (Path(__file__).resolve().parents[3] / "golden").resolve()
FILES = sorted(GOLDEN.rglob("*.json")) if GOLDEN.is_dir() else []
MODELS = ("IF_curr_exp", "IF_cond_exp", "IZK_curr_exp", "SpikeSourcePoisson")


def _load(rel):
    with open(GOLDEN / rel, encoding="utf-8") as f:
        return json.load(f)


def _cases(model):
    out = []
    for f in FILES:
        with open(f, encoding="utf-8") as fh:
            d = json.load(fh)
        if d.get("model") == model:
            out.append((f, d))
    return out


# ----------------------------------------------------- the set is really there

def test_golden_set_is_in_the_repository_and_not_empty():
    """A missing or emptied golden set must fail, never pass by running nothing."""
    assert GOLDEN == golden.DEFAULT_DIR
    assert (GOLDEN / "README.md").is_file(), f"golden README missing under {GOLDEN}"
    assert len(FILES) >= 21, f"only {len(FILES)} golden cases under {GOLDEN}"
    for model in MODELS:
        assert _cases(model), f"no golden case for {model} under {GOLDEN}"


def test_golden_check_defaults_to_the_repository_set(capsys):
    assert golden.main([]) == 0
    out = capsys.readouterr().out.splitlines()
    assert sum(line.startswith("PASS ") for line in out) == len(FILES)


def test_golden_check_refuses_an_empty_set(tmp_path, capsys):
    (tmp_path / "lif").mkdir()
    assert golden.main([str(tmp_path)]) == 2
    assert "no *.json golden files found" in capsys.readouterr().out


# ----------------------------------------------------------------- all cases

@pytest.mark.parametrize("path", FILES, ids=[golden.case_name(f, GOLDEN) for f in FILES])
def test_golden_case_bit_exact(path):
    with open(path, encoding="utf-8") as f:
        case = json.load(f)
    first, n_ticks = golden.run_case(case)
    assert first is None, f"{path.name}: {first}"
    if case["model"] == golden.MODEL_EXPANDER:
        assert n_ticks > 0                          # words checked
    else:
        assert n_ticks == case["n_ticks"]


def test_golden_check_main(capsys):
    assert golden.main([str(GOLDEN)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert sum(line.startswith("PASS ") for line in out) == len(FILES)
    assert "PASS lif/iofs_1p0 (1000 ticks)" in out
    assert out[-1] == f"golden-check: all {len(FILES)} cases passed bit-exactly"


def test_golden_check_errors(tmp_path, capsys):
    assert golden.main([str(tmp_path / "nope")]) == 2
    assert "no such directory" in capsys.readouterr().out
    (tmp_path / "bad.json").write_text("{not json")
    assert golden.main([str(tmp_path)]) == 2
    assert "bad JSON" in capsys.readouterr().out
    (tmp_path / "bad.json").write_text(json.dumps({"model": "HH_cond_exp"}))
    assert golden.main([str(tmp_path)]) == 2
    assert "unknown model" in capsys.readouterr().out


# ------------------------------------------------ modified inputs must fail

def test_modified_lif_input_changes_result(capsys, tmp_path):
    case = _load("lif/syn_shift3.json")
    bad = copy.deepcopy(case)
    bad["inputs"]["w_int_exc"][200] += 1
    first, _ = golden.run_case(bad)
    assert first is not None and first.startswith("tick 200 field isyn_exc")
    bad = copy.deepcopy(case)
    bad["host_param_words"][4] += 1            # tau_m one LSB off
    first, _ = golden.run_case(bad)
    assert first.startswith("field constants.r_membrane")
    # and through main(): FAIL line and exit status 1
    (tmp_path / "lif").mkdir()
    (tmp_path / "lif" / "x.json").write_text(json.dumps(bad))
    assert golden.main([str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "FAIL lif/x: field constants.r_membrane: got 655361 expected 655360" in out


def test_izk_source_order_is_not_the_chip_result():
    """The C-source-order variant must not match: the GCC re-association matters."""
    case = _load("izk/rs_i10.json")
    bad = copy.deepcopy(case)
    bad["outputs"] = bad["outputs_c_source_order"]
    first, _ = golden.run_case(bad)
    assert first is not None
    tick = case["variants_differ"]["first_v_divergence_tick"]
    assert first.startswith((f"tick {tick - 1} ", f"tick {tick} "))


def test_modified_poisson_seed_changes_result():
    case = _load("poisson/rate_30hz.json")
    bad = copy.deepcopy(case)
    bad["inputs"]["host_global_words"][10] ^= 1
    bad["inputs"].pop("numpy_seed")
    first, _ = golden.run_case(bad)
    assert first is not None and "seed" in first


# ------------------------------------------ many neurons on one core (chip use)

def _pack_words(cases, neuron_words):
    """Combine single-neuron host words into one core's region (n_steps first)."""
    words = [1]
    for part, width in (("neuron", neuron_words), ("thresh", 1), ("syn", 5)):
        for c in cases:
            w = c["host_param_words"]
            if part == "neuron":
                words += w[1:1 + width]
            elif part == "thresh":
                words += w[1 + neuron_words:2 + neuron_words]
            else:
                words += w[2 + neuron_words:7 + neuron_words]
    return words


def _run_core(model, cases, n_peak):
    mod, init, nw = (L, L.lif_initialise, L.LIF_NEURON_WORDS) if model == "lif" else \
        (Z, Z.izk_initialise, Z.IZK_NEURON_WORDS)
    n = len(cases)
    core = init(_pack_words(cases, nw), n)
    shifts = np.array([cases[0]["inputs"]["shift_exc"], cases[0]["inputs"]["shift_inh"]],
                      dtype=np.uint32)
    syns = np.zeros(2 * n_peak, dtype=np.uint16)
    rec = core.new_record()
    spiked = core.new_spiked()
    n_ticks = cases[0]["n_ticks"]
    v = np.zeros((n, n_ticks), dtype=np.int64)
    spikes = [[] for _ in range(n)]
    for t in range(n_ticks):
        for i, c in enumerate(cases):
            syns[i] = c["inputs"]["w_int_exc"][t]
            syns[n_peak + i] = c["inputs"]["w_int_inh"][t]
        core.tick(syns, shifts, rec, spiked)
        assert not syns.any()                     # the transfer consumed the slot
        v[:, t] = rec[mod.REC_V]
        for i in np.flatnonzero(spiked):
            spikes[i].append(t)
    for i, c in enumerate(cases):
        assert v[i].tolist() == c["outputs"]["v"], f"neuron {i} ({c['case']})"
        assert spikes[i] == c["outputs"]["spike_ticks"], f"neuron {i} ({c['case']})"


@pytest.mark.parametrize("model,name", [("lif", L), ("izk", Z)])
def test_many_neurons_per_core_match_golden(model, name):
    cases = [d for _, d in _cases("IF_curr_exp" if model == "lif" else "IZK_curr_exp")]
    groups = {}
    for d in cases:
        groups.setdefault((d["inputs"]["shift_exc"], d["inputs"]["shift_inh"]), []).append(d)
    for group in groups.values():
        # replicate to a few dozen neurons, padded ring-buffer block (n_peak > n)
        core_cases = (group * 40)[:37]
        _run_core(model, core_cases, n_peak=64)


# ----------------------------------------------------------- host encoding

def test_host_encoders_reproduce_golden_words():
    for _, d in _cases("IF_curr_exp"):
        assert L.lif_host_words([d["params"]]) == d["host_param_words"], d["case"]
    for _, d in _cases("IZK_curr_exp"):
        assert Z.izk_host_words([d["params"]]) == d["host_param_words"], d["case"]
    for _, d in _cases("SpikeSourcePoisson"):
        inp = d["inputs"]
        assert [F.u3232(r) for r in inp["rates_hz"]] == inp["rate_words_u3232"]
        assert P.create_mars_kiss_seed(inp["numpy_seed"]) == inp["kiss_seed_xyzc"]
        gw = inp["host_global_words"]
        assert gw[2] == F.u032(0.001) and gw[3] == F.u1616(1.0)
        assert gw[4] == F.s1615(0.01) and gw[5] == F.s1615(10.0)
        assert gw[10:14] == inp["kiss_seed_xyzc"]
        assert inp["duration_u3232"] == P.DURATION_FOREVER_U3232


# ----------------------------------------------------------- Poisson extras

GLOBAL = [1, 0, 4294967, 65536, 328, 327680, 0, 3, 4, 4, 1, 2, 3, 4]


def test_poisson_start_duration_window():
    forever = P.DURATION_FOREVER_U3232
    srcs = [[(F.u3232(300.0), F.u3232(10.0), F.u3232(5.0))],      # fast, ticks 10..14
            [(F.u3232(20000.0), 0, forever)],                     # faster
            [(F.u3232(1.0), F.u3232(3.0), forever)]]              # slow
    core = P.poisson_initialise(GLOBAL, srcs)
    assert core.src[P.R_START].tolist() == [10, 0, 3]
    assert core.src[P.R_END].tolist() == [15, P.END_OF_TIME, P.END_OF_TIME]
    c = core.new_counts()
    before = core.seed.copy()
    core.tick(0, c)
    # source 0 inactive, source 1 one draw, source 2 inactive
    ref = before.copy()
    P.kiss64_next(ref)
    assert core.seed.tolist() == ref.tolist()
    assert c[0] == 0 and c[2] == 0 and c[1] > 0


def test_poisson_rate_schedule_and_live_change():
    srcs = [[(F.u3232(0.0), 0, F.u3232(2.0)), (F.u3232(20000.0), F.u3232(2.0), F.u3232(3.0))],
            [(F.u3232(0.0), 0, P.DURATION_FOREVER_U3232)],
            [(F.u3232(0.0), 0, P.DURATION_FOREVER_U3232)]]
    glob = list(GLOBAL)
    glob[1] = 0xFF                               # set-rate neuron-id mask
    core = P.poisson_initialise(glob, srcs)
    assert core.src[P.R_NEXT, 0] == 2
    c = core.new_counts()
    totals = []
    for t in range(6):
        core.tick(t, c)
        totals.append(int(c[0]))
    assert totals[:2] == [0, 0] and all(x > 0 for x in totals[2:5]) and totals[5] == 0
    # live change: key & mask - first id selects the source; payload is s16.15 Hz
    assert core.live_rate(1, F.s1615(20000.0))
    assert not core.live_rate(7, F.s1615(1.0))
    assert core.src[P.R_IS_FAST, 1] == 1 and core.src[P.R_SQRT_LAMBDA, 1] == 146542
    core.tick(6, c)
    assert c[1] > 0


def test_rate_per_tick_examples():
    spt = 4294967
    assert P.poisson_rate_per_tick(F.u3232(20000.0), spt) == 655359
    assert P.poisson_rate_per_tick(F.u3232(5.0), spt) == 163
    assert P.poisson_rate_per_tick(F.u3232(10.0), spt) < 328       # 10 Hz is still "slow"


# ----------------------------------------------------------- allocation-free

_ALLOC_SCRIPT = r"""
import numpy as np
from numba import njit
from numba.core.runtime import rtsys
from spinn_emu.core.kernels import fixed as F, izk as Z, lif as L, poisson as P

@njit
def drive(params, syn, state, syns, sh, rec, sp, src, glob, seed, a, b, c, d, e,
          counts, izp, izs, izst, izrec, k):
    for t in range(k):
        syns[0] = 300
        L.lif_tick(params, syn, state, syns, sh, 1, rec, sp)
        syns[0] = 300
        Z.izk_tick(izp, izs, izst, syns, sh, 1, izrec, sp)
        P.poisson_tick(t, src, glob, seed, a, b, c, d, e, counts)

lc = L.lif_initialise(L.lif_host_words([dict(
    v=-65, v_rest=-65, cm=1, tau_m=20, i_offset=0.5, v_reset=-65, tau_refrac=2,
    v_thresh=-50, tau_syn_E=5, isyn_exc=0, tau_syn_I=5, isyn_inh=0)]), 1)
zc = Z.izk_initialise(Z.izk_host_words([dict(
    a=0.02, b=0.2, c=-65, d=2, v=-70, u=-14, i_offset=5, tau_syn_E=5, isyn_exc=0,
    tau_syn_I=5, isyn_inh=0)]), 1)
pc = P.poisson_initialise(GLOBAL, [[(F.u3232(r), 0, P.DURATION_FOREVER_U3232)]
                                   for r in (2.0, 300.0, 20000.0)])
args = (lc.params, lc.syn, lc.state, np.zeros(2, np.uint16), np.array([3, 3], np.uint32),
        lc.new_record(), lc.new_spiked(), pc.src, pc.glob, pc.seed, pc.sched_first,
        pc.sched_rate, pc.sched_start, pc.sched_end, pc.sched_next, pc.new_counts(),
        zc.params, zc.syn, zc.state, zc.new_record())
drive(*args, 1)
s0 = rtsys.get_allocation_stats()
drive(*args, 500)
s1 = rtsys.get_allocation_stats()
print(s1.alloc - s0.alloc, len(args), s0.alloc)
"""


def test_tick_functions_do_not_allocate():
    """500 ticks of LIF + IZK + Poisson inside one compiled loop: the only NRT
    allocations are the boxing of the call's array arguments."""
    import subprocess
    import sys
    env = dict(os.environ, NUMBA_NRT_STATS="1")
    root = Path(__file__).resolve().parents[4]
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(root), env.get("PYTHONPATH")]))
    script = f"GLOBAL = {GLOBAL!r}\n" + _ALLOC_SCRIPT
    res = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    n_alloc, n_args, before = map(int, res.stdout.split())
    assert before > 0, "NRT statistics were not enabled"
    assert n_alloc <= n_args
