"""IF_cond_exp (spinn_emu/core/kernels/lif_cond.py): the golden traces through the
kernel, the host words, many neurons on one core, the order of the inhibitory
negation (tests/golden/README.md §7), and the ``lif_cond`` neuron core on its regions
(alone and in a worker's batch)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spinn_emu import golden
from spinn_emu.core.aplx import kernel_class
from spinn_emu.core.app_core import KernelError
from spinn_emu.core.batch import CoreBatch
from spinn_emu.core.kernels import lif as LIF
from spinn_emu.core.kernels import lif_cond as C
from spinn_emu.core.kernels.fixed import mul_k, s1615
from spinn_emu.core.kernels.neuron_core import MODEL_LIF_COND, LifCondNeuronCore
from spinn_emu.protocol import regions as L
from spinn_emu.protocol.errors import ProtocolError
from host_tools.mapping import rules
from tests.spinn_emu.core.kernels import test_neuron_core as NC

GOLDEN = golden.DEFAULT_DIR / "lif_cond"
FILES = sorted(GOLDEN.glob("*.json"))
R = L.PopulationRegion
S = rules.Synapse

# record rows -> the golden series they are compared with
SERIES = {"v": C.REC_V, "isyn_exc": C.REC_ISYN_EXC, "isyn_inh": C.REC_ISYN_INH,
          "gsyn_exc": C.REC_EXC, "gsyn_inh": C.REC_INH, "i_exc": C.REC_I_EXC,
          "i_inh": C.REC_I_INH}


def _load(path):
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def _expected(case, name):
    out = case["outputs"]
    return out[name] if name in out else out["extra"][name]


def _drive(core, case, n_peak=1):
    """Tick a one-neuron core through the case: every SERIES and the spike ticks."""
    inp = case["inputs"]
    shifts = np.array([inp["shift_exc"], inp["shift_inh"]], np.uint32)
    syns = np.zeros(2 * n_peak, np.uint16)
    rec, spiked = core.new_record(), core.new_spiked()
    got = {k: [] for k in SERIES}
    spikes = []
    for t in range(case["n_ticks"]):
        syns[0], syns[n_peak] = inp["w_int_exc"][t], inp["w_int_inh"][t]
        if core.tick(syns, shifts, rec, spiked):
            spikes.append(t)
        for k, row in SERIES.items():
            got[k].append(int(rec[row, 0]))
    return got, spikes


# ----------------------------------------------------------------- golden traces

def test_the_golden_set_is_here():
    assert [f.name for f in FILES] == ["defaults_iofs1p0.json", "exc_shift5.json",
                                       "mixed_refrac5.json", "tausyn10_shift7_3.json"]
    assert all(_load(f)["model"] == golden.MODEL_LIF_COND for f in FILES)


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_golden_case_through_the_kernel(path):
    case = _load(path)
    core = C.lif_cond_initialise(case["host_param_words"], 1)
    got, spikes = _drive(core, case)
    for name in SERIES:
        assert got[name] == _expected(case, name), name
    assert spikes == case["outputs"]["spike_ticks"]
    consts = case["outputs"]["constants"]
    assert core.params[C.P_V_REV_E, 0] == consts["e_rev_E"]
    assert core.params[C.P_V_REV_I, 0] == consts["e_rev_I"]
    assert C.INPUT_SHIFT == consts["input_shift"]
    assert golden.run_case(case) == (None, case["n_ticks"])


def test_golden_check_names_a_wrong_current():
    """golden-check compares the kernel's own i_inh: a changed golden word is reported."""
    case = _load(GOLDEN / "mixed_refrac5.json")
    case["outputs"]["extra"]["i_inh"][40] += 1
    first, _ = golden.run_case(case)
    assert first == (f"tick 40 field extra.i_inh: got {case['outputs']['extra']['i_inh'][40] - 1}"
                     f" expected {case['outputs']['extra']['i_inh'][40]}")
    case = _load(GOLDEN / "mixed_refrac5.json")
    case["outputs"]["constants"]["e_rev_I"] += 1
    assert golden.run_case(case)[0].startswith("field constants.e_rev_I")


# ----------------------------------------------------------------- the negation

def _i_inh_ref(g_inh, v, e_rev_i):
    """§7 step 4 in plain integers: mulk(-G_i, E_rev_I - V) = floor(G_i*(V - E_rev_I)/2^15)."""
    return (-(g_inh >> 10) * (e_rev_i - v)) >> 15


def test_inhibition_negates_the_conductance_before_the_product():
    """One tick with an inexact product: i_inh is the floor of G_i*(V - E_rev_I), one LSB
    below -mulk(G_i, E_rev_I - V) (the ceiling)."""
    core = C.lif_cond_initialise(L.lif_cond_param_words([dict(tau_refrac=0.0)]), 1)
    v0, g = s1615(-65.0) - 1, 3 << 10                 # E_rev_I - V = -163839: inexact
    core.state[C.S_V, 0], core.state[C.S_ISYN_INH, 0] = v0, g
    e_rev_i = int(core.params[C.P_V_REV_I, 0])
    right = _i_inh_ref(g, v0, e_rev_i)
    wrong = -int(mul_k(np.int32(g >> 10), np.int32(e_rev_i - v0)))
    assert (right, wrong) == (14, 15)
    rec = core.new_record()
    core.tick(np.zeros(2, np.uint16), np.array([5, 5], np.uint32), rec, core.new_spiked())
    assert rec[C.REC_INH, 0] == 3 and rec[C.REC_ISYN_INH, 0] == g
    assert rec[C.REC_I_INH, 0] == right
    # and that current drives V: I = 0 - i_inh + 0
    p = core.params[:, 0]
    alpha = int(mul_k(np.int32(-right), p[C.P_R_MEMBRANE])) + int(p[C.P_V_REST])
    assert core.state[C.S_V, 0] == alpha - int(mul_k(p[C.P_EXP_TC], np.int32(alpha - v0)))
    alpha_w = int(mul_k(np.int32(-wrong), p[C.P_R_MEMBRANE])) + int(p[C.P_V_REST])
    assert core.state[C.S_V, 0] != alpha_w - int(mul_k(p[C.P_EXP_TC], np.int32(alpha_w - v0)))


def test_the_golden_inhibition_needs_the_negation_first():
    """On the golden g and V the two orders differ on hundreds of ticks (§7 step 4), and
    the kernel's i_inh is the negate-first one on all of them."""
    for name in ("mixed_refrac5.json", "tausyn10_shift7_3.json"):
        case = _load(GOLDEN / name)
        out = case["outputs"]
        e = out["constants"]["e_rev_I"]
        right = [_i_inh_ref(g, v, e) for g, v in zip(out["isyn_inh"], out["v"])]
        wrong = [-int(mul_k(np.int32(g >> 10), np.int32(e - v)))
                 for g, v in zip(out["isyn_inh"], out["v"])]
        assert right == out["extra"]["i_inh"]
        assert sum(a != b for a, b in zip(right, wrong)) >= 400, name
        got, _ = _drive(C.lif_cond_initialise(case["host_param_words"], 1), case)
        assert got["i_inh"] == right


def test_currents_are_computed_while_refractory():
    case = _load(GOLDEN / "mixed_refrac5.json")
    refr = case["outputs"]["extra"]["refract_timer"]
    assert any(r > 0 and i != 0 for r, i in zip(refr, case["outputs"]["extra"]["i_exc"]))
    got, _ = _drive(C.lif_cond_initialise(case["host_param_words"], 1), case)
    assert got["i_exc"] == case["outputs"]["extra"]["i_exc"]


# ----------------------------------------------------------------- host words

def test_host_words_reproduce_the_golden_words():
    for path in FILES:
        case = _load(path)
        assert C.lif_cond_host_words([case["params"]]) == case["host_param_words"]
        assert L.lif_cond_param_words([case["params"]]) == case["host_param_words"]
        assert len(case["host_param_words"]) == C.lif_cond_n_words(1) == \
            L.neuron_params_n_words(1, L.LIF_COND_WORDS_PER_NEURON)
    assert L.lif_cond_param_words([{}]) == C.lif_cond_host_words([L.LIF_COND_DEFAULTS])
    assert L.LIF_COND_DEFAULTS["e_rev_E"] == 0.0 and L.LIF_COND_DEFAULTS["e_rev_I"] == -70.0


def test_words_builder_round_trip():
    rng = np.random.default_rng(5)
    ps = [dict(v=float(rng.uniform(-70, -55)), i_offset=float(rng.uniform(0, 1)),
               e_rev_E=float(rng.uniform(-5, 5)), e_rev_I=float(rng.uniform(-80, -60)),
               v_thresh=-50.0 + i, tau_syn_E=2.0 + i, tau_refrac=float(i))
          for i in range(5)]
    raw = L.build_lif_cond_params(ps, 2, 0.5)
    assert len(raw) == 4 * (1 + 17 * 5)
    words = L.parse_neuron_params(raw, 5, L.LIF_COND_WORDS_PER_NEURON)
    assert words.tolist() == [w & 0xFFFFFFFF for w in
                              C.lif_cond_host_words([{**L.LIF_COND_DEFAULTS, **p} for p in ps],
                                                    2, 0.5)]
    core = C.lif_cond_initialise(words, 5)
    assert core.n_steps == 2
    for i, p in enumerate(ps):
        assert core.state[C.S_V, i] == s1615(p["v"])
        assert core.params[C.P_V_REV_E, i] == s1615(p["e_rev_E"])
        assert core.params[C.P_V_REV_I, i] == s1615(p["e_rev_I"])
        assert core.params[C.P_V_THRESH, i] == s1615(p["v_thresh"])
        assert core.params[C.P_I_OFFSET, i] == s1615(p["i_offset"])
    # the LIF part is IF_curr_exp's precompute, neuron for neuron
    lif = LIF.lif_initialise(LIF.lif_host_words([{**L.LIF_DEFAULTS, **p} for p in ps], 2, 0.5), 5)
    assert np.array_equal(core.params[:LIF.LIF_N_PARAMS], lif.params)
    assert np.array_equal(core.syn, lif.syn) and np.array_equal(core.state, lif.state)
    with pytest.raises(ProtocolError, match=r"86 words, 69 expected for 4 neurons \(1 \+ 17"):
        L.parse_neuron_params(raw, 4, L.LIF_COND_WORDS_PER_NEURON)
    with pytest.raises(ValueError, match="needed for 6 neurons"):
        C.lif_cond_initialise(words, 6)


# ----------------------------------------------------------------- many neurons

@pytest.mark.parametrize("n_steps", [1, 2])
def test_many_neurons_equal_one_neuron_cores(n_steps):
    """13 different neurons on one core (n_peak 16), random exc/inh drive: every tick the
    same state and records as 13 one-neuron cores."""
    n, n_peak, ticks = 13, 16, 300
    rng = np.random.default_rng(n_steps)
    ps = [{**L.LIF_COND_DEFAULTS, "i_offset": float(rng.uniform(0, 1.2)),
           "tau_m": float(rng.choice([10.0, 15.0, 20.0])), "cm": float(rng.choice([0.25, 1.0])),
           "tau_refrac": float(rng.choice([0.1, 2.0, 5.0])), "v": float(rng.uniform(-70, -55)),
           "e_rev_I": float(rng.choice([-70.0, -80.0])), "tau_syn_I": float(rng.choice([5, 10]))}
          for _ in range(n)]
    many = C.lif_cond_initialise(C.lif_cond_host_words(ps, n_steps), n)
    ones = [C.lif_cond_initialise(C.lif_cond_host_words([p], n_steps), 1) for p in ps]
    shifts = np.array([5, 4], np.uint32)
    syns = np.zeros(2 * n_peak, np.uint16)
    one_syns = np.zeros(2, np.uint16)
    rec, spk = many.new_record(), many.new_spiked()
    one_rec, one_spk = ones[0].new_record(), ones[0].new_spiked()
    w = (rng.random((ticks, 2, n)) < 0.3) * rng.integers(1, 30000, (ticks, 2, n))
    w[rng.random((ticks, 2, n)) < 0.01] = 0xFFFF
    n_spikes = 0
    for t in range(ticks):
        syns[:n], syns[n_peak:n_peak + n] = w[t, 0], w[t, 1]
        total = many.tick(syns, shifts, rec, spk)
        assert not syns.any()
        assert total == int(spk.sum())
        n_spikes += total
        for i, one in enumerate(ones):
            one_syns[:] = w[t, 0, i], w[t, 1, i]
            one.tick(one_syns, shifts, one_rec, one_spk)
            assert np.array_equal(one.state[:, 0], many.state[:, i]), (t, i)
            assert np.array_equal(one_rec[:, 0], rec[:, i]), (t, i)
            assert one_spk[0] == spk[i], (t, i)
    assert n_spikes > 50


# ----------------------------------------------------------------- allocation-free

_ALLOC = r"""
import numpy as np
from numba import njit
from numba.core.runtime import rtsys
from spinn_emu.core.kernels import lif_cond as C
from spinn_emu.protocol import regions as L

@njit
def drive(params, syn, state, syns, sh, rec, sp, k):
    for t in range(k):
        syns[0] = 3000
        syns[1] = 2000
        C.lif_cond_tick(params, syn, state, syns, sh, 1, rec, sp)

c = C.lif_cond_initialise(L.lif_cond_param_words([dict(i_offset=1.0)]), 1)
args = (c.params, c.syn, c.state, np.zeros(2, np.uint16), np.array([5, 5], np.uint32),
        c.new_record(), c.new_spiked())
drive(*args, 1)
s0 = rtsys.get_allocation_stats()
drive(*args, 500)
s1 = rtsys.get_allocation_stats()
print(s1.alloc - s0.alloc, len(args), s0.alloc)
"""


def test_tick_does_not_allocate():
    env = dict(os.environ, NUMBA_NRT_STATS="1")
    root = Path(__file__).resolve().parents[4]
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(root), env.get("PYTHONPATH")]))
    res = subprocess.run([sys.executable, "-c", _ALLOC], env=env, capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    n_alloc, n_args, before = map(int, res.stdout.split())
    assert before > 0, "NRT statistics were not enabled"
    assert n_alloc <= n_args


# ----------------------------------------------------------------- the lif_cond core

def test_the_kernel_is_registered():
    assert kernel_class("lif_cond") is LifCondNeuronCore
    assert LifCondNeuronCore.model_id == MODEL_LIF_COND
    assert LifCondNeuronCore.recordables == ("v", "gsyn_exc", "gsyn_inh")


def test_core_matches_the_kernel_and_records_the_conductance():
    neurons = [dict(i_offset=1.0), dict(i_offset=0.3, tau_refrac=2.0)]
    src = rules.SynapticSource(NC.SRC, NC.MASK, rows=[[S(0, 4000, 1, 1), S(1, 9000, 2, 0)]])
    k, core, lay = NC.make(NC.network(neurons, [src], model="lif_cond", rates=NC.ALL),
                           model="lif_cond")
    assert core.iobuf[0].startswith("lif_cond: 2 neurons (peak 256)")
    ref = C.lif_cond_initialise(L.lif_cond_param_words(neurons), 2)
    syns = np.zeros(4, np.uint16)                    # [type * 2 + neuron], n_peak 2
    rec, spk = ref.new_record(), ref.new_spiked()
    shifts = np.array([5, 5], np.uint32)
    v, ge, gi, spikes = [], [], [], []
    for t in range(60):
        syns[:] = 0
        if t in (11, 31):
            syns[2] = 4000                           # inh of neuron 0, delay 1
        if t in (12, 32):
            syns[1] = 9000                           # exc of neuron 1, delay 2
        ref.tick(syns, shifts, rec, spk)
        NC.step(k, t, [(NC.SRC | (t & 15),)] if t in (10, 30) else ())
        assert np.array_equal(k.neurons.state, ref.state), t
        assert np.array_equal(k.rec, rec), t
        v.append(rec[C.REC_V].copy())
        ge.append(rec[C.REC_EXC].copy())
        gi.append(rec[C.REC_INH].copy())
        if spk.any():
            spikes.append((t, list(np.nonzero(spk)[0])))
    assert spikes and any(x[1] for x in ge) and any(x[0] for x in gi)
    for i, want in enumerate((v, ge, gi)):           # gsyn channels hold G = g >> 10
        assert np.array_equal(L.parse_matrix_records(NC.channel(core, lay, i)[1], 2)[1],
                              np.array(want))
    got = [(t, list(ids)) for t, ids in L.parse_spike_records(NC.channel(core, lay, 3)[1], 2)]
    assert got == spikes


def test_core_refuses_if_curr_exp_words():
    core, _ = NC.load(NC.network([{}, {}], model="lif_cond",
                                 regions={R.NEURON_PARAMS: L.build_lif_params([{}, {}])}))
    with pytest.raises(KernelError, match=r"31 words, 35 expected for 2 neurons \(1 \+ 17"):
        LifCondNeuronCore(core).initialise()


@pytest.mark.parametrize("rel", ["mixed_refrac5.json", "tausyn10_shift7_3.json"])
def test_golden_drive_through_rows_and_ring_buffer(rel):
    """As test_neuron_core's test of the same name: each golden ring-buffer value is one
    synapse of its own source neuron; the recorded v, gsyn and spikes equal the golden."""
    case = _load(GOLDEN / rel)
    n = int(case["n_ticks"])
    inp = case["inputs"]
    w_exc, w_inh = inp["w_int_exc"][:n], inp["w_int_inh"][:n]
    rows = ([[S(0, w, 1, 0)] if w else [] for w in w_exc]
            + [[S(0, w, 1, 1)] if w else [] for w in w_inh])
    src = rules.SynapticSource(NC.SRC, NC.MASK, rows=rows)
    k, core, lay = NC.make(NC.network([case["params"]], [src], model="lif_cond",
                                      rates=NC.ALL, shifts=(inp["shift_exc"], inp["shift_inh"])),
                           model="lif_cond")

    def keys_for(t):            # the spikes that fill slot t, sent in tick t - 1
        return [NC.SRC | ((i * n + t) << 4) | ((t - 1) & 15)
                for i, w in enumerate((w_exc, w_inh)) if t < n and w[t]]

    first = np.array(keys_for(0), np.uint32)
    k.receive(-1, first, np.zeros(first.size, np.uint32), np.zeros(first.size, np.uint8))
    for t in range(n):
        NC.step(k, t, [(key,) for key in keys_for(t + 1)])
    for i, name in enumerate(("v", "gsyn_exc", "gsyn_inh")):
        times, vals = L.parse_matrix_records(NC.channel(core, lay, i)[1], 1)
        assert list(times) == list(range(n))
        assert vals[:, 0].tolist() == case["outputs"][name], name
    spikes = L.parse_spike_records(NC.channel(core, lay, 3)[1], 1)
    assert [t for t, _ in spikes] == case["outputs"]["spike_ticks"]


def test_batch_runs_a_lif_cond_core_as_the_core_alone():
    """In a worker's batch the core goes through the same neuron_core_tick dispatch."""
    from tests.spinn_emu.core.test_batch import Slot, _deliveries
    n = 20
    ps = [dict(i_offset=0.5 + 0.03 * i, tau_refrac=2.0) for i in range(n)]
    own = rules.SynapticSource(NC.KEY, NC.MASK, rows=[
        [S((i + 1) % n, 3000, 1, 0), S((i + 3) % n, 6000, 2, 1)] for i in range(n)])
    regs = NC.network(ps, [own], model="lif_cond", rates=NC.ALL)
    k1, core1, lay1 = NC.make(regs, model="lif_cond")
    k2, core2, lay2 = NC.make(regs, model="lif_cond")
    b = CoreBatch([Slot(k2, 1)], [0])
    chips = np.array([0], np.int64)
    sent1, sent2 = [], []
    for t in range(200):
        sent1.append(NC.step(k1, t).tolist())
        b.tick(t)
        m = int(b.start[-1])
        keys = b.out_keys[:m]
        rows, blocks = _deliveries(keys, b.out_payloads[:m], b.out_flags[:m], lambda _: 1 << 1)
        b.receive(t, rows, blocks, chips)
        sent2.append(keys.tolist())
    assert sent1 == sent2 and sum(map(len, sent1)) > 50
    assert np.array_equal(k1.neurons.state, k2.neurons.state)
    for i in range(4):
        assert NC.channel(core1, lay1, i) == NC.channel(core2, lay2, i)
