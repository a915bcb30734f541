"""IF_cond_exp: sPyNNaker's fixed-point LIF neuron with exponential conductance synapses.

Bit-exact with sPyNNaker 7.x (``neuron_model_lif_impl.h``, ``input_type_conductance.h``,
``threshold_type_static.h``, ``synapse_types_exponential_impl.h``, through
``neuron_impl_standard.h``); see ``tests/golden/README.md`` §7 (the per-tick order and
the integer semantics) and §2/§4 (the arithmetic and the LIF update it shares with
IF_curr_exp, :mod:`.lif`).

The synapse state ``g`` (``isyn``) is an exponential synapse in units of µS × 1024
(the conductance input type's weight scale). Each sub-step, with V the voltage at the
recording point:

* ``G = g >> 10`` (µS; what sPyNNaker records as gsyn);
* ``i_exc = G_e * (E_rev_E - V)`` and ``i_inh = (-G_i) * (E_rev_I - V)``, the negation
  applied **before** the product, as the C writes it (the reverse order is a ceiling,
  one LSB off); both are computed also while refractory;
* the LIF update of :mod:`.lif` with ``I = i_exc - i_inh + I_offset``.

Data layout (struct of arrays over the ``n`` neurons of one core):

``params``: ``int32[LIF_COND_N_PARAMS, n]`` (constant after initialisation)
    rows ``P_V_REST, P_R_MEMBRANE, P_EXP_TC, P_I_OFFSET, P_V_RESET, P_T_REFRACT,
    P_V_THRESH`` (the same rows as :mod:`.lif`), then ``P_V_REV_E, P_V_REV_I``
``syn``: ``uint32[4, n]``, see :mod:`.exp_synapse`
``state``: ``int32[LIF_COND_N_STATE, n]``
    rows ``S_V, S_REFRACT, S_ISYN_EXC, S_ISYN_INH`` (g, raw)
``rec``: ``int32[LIF_COND_N_REC, n]`` (written by :func:`lif_cond_tick`), at the
    recording point: ``REC_V``; ``REC_EXC, REC_INH``: gsyn = G (recorded);
    ``REC_ISYN_EXC, REC_ISYN_INH``: g; ``REC_I_EXC, REC_I_INH``: the currents
``spiked``: ``uint8[n]``: number of spikes of each neuron this tick

Host words (``neuron_impl_load_neuron_parameters``: one block per component), for n
neurons::

    [n_steps] + n * [V, V_rest, c_m, tau_m, I_offset, V_reset, T_refract_ms,
                     refract_timer_init, time_step]
              + n * [V_rev_E, V_rev_I]
              + n * [v_thresh]
              + n * [exc.tau, exc.init_input, inh.tau, inh.init_input, time_step]
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .exp_synapse import (
    N_SYN_ROWS, SYN_PARAM_WORDS, exp_synapse_init, exp_synapse_shape,
    exp_synapse_transfer,
)
from .fixed import mul_k, neg_k, s1615, sub_k
from .lif import (
    LIF_NEURON_WORDS, P_EXP_TC, P_I_OFFSET, P_R_MEMBRANE, P_T_REFRACT, P_V_REST,
    P_V_RESET, P_V_THRESH, S_ISYN_EXC, S_ISYN_INH, S_REFRACT, S_V, lif_neuron_init,
)

__all__ = [
    "P_V_REST", "P_R_MEMBRANE", "P_EXP_TC", "P_I_OFFSET", "P_V_RESET", "P_T_REFRACT",
    "P_V_THRESH", "P_V_REV_E", "P_V_REV_I", "LIF_COND_N_PARAMS",
    "S_V", "S_REFRACT", "S_ISYN_EXC", "S_ISYN_INH", "LIF_COND_N_STATE",
    "REC_V", "REC_EXC", "REC_INH", "REC_ISYN_EXC", "REC_ISYN_INH", "REC_I_EXC",
    "REC_I_INH", "LIF_COND_N_REC", "LIF_NEURON_WORDS", "INPUT_TYPE_WORDS", "INPUT_SHIFT",
    "LifCondCore", "lif_cond_n_words", "lif_cond_initialise", "lif_cond_tick",
    "lif_cond_host_words",
]

# params rows: the LIF rows 0..6, then input_type_t
P_V_REV_E = 7
P_V_REV_I = 8
LIF_COND_N_PARAMS = 9

LIF_COND_N_STATE = 4

# record rows
REC_V = 0
REC_EXC = 1             # gsyn_exc = G_e (recorded)
REC_INH = 2             # gsyn_inh = G_i (recorded)
REC_ISYN_EXC = 3        # g_e, raw synapse state
REC_ISYN_INH = 4        # g_i
REC_I_EXC = 5           # i_exc
REC_I_INH = 6           # i_inh
LIF_COND_N_REC = 7

#: words per neuron of ``input_type_params_t`` (conductance): V_rev_E, V_rev_I
INPUT_TYPE_WORDS = 2
#: ``input_type_get_input_value``: G = g >> 10 (weight scale 1024)
INPUT_SHIFT = 10


def lif_cond_n_words(n: int) -> int:
    """Number of 32-bit host words for ``n`` IF_cond_exp neurons (including n_steps)."""
    return 1 + n * (LIF_NEURON_WORDS + INPUT_TYPE_WORDS + 1 + SYN_PARAM_WORDS)


@njit(cache=True)
def _lif_cond_init(words, n, params, syn, state):
    n_steps = np.int64(words[0])
    base = lif_neuron_init(words, 1, n, n_steps, params, state)
    # input_type_initialise only copies V_rev_E, V_rev_I
    for i in range(n):
        params[P_V_REV_E, i] = np.int32(words[base + INPUT_TYPE_WORDS * i])
        params[P_V_REV_I, i] = np.int32(words[base + INPUT_TYPE_WORDS * i + 1])
    base += n * INPUT_TYPE_WORDS
    for i in range(n):
        params[P_V_THRESH, i] = np.int32(words[base + i])
    base += n
    exp_synapse_init(words, base, n, n_steps, syn, state[S_ISYN_EXC], state[S_ISYN_INH])
    return n_steps


@njit(cache=True)
def lif_cond_tick(params, syn, state, syns, rb_shifts, n_steps, rec, spiked):
    """One timer tick of an IF_cond_exp core (all ``n = state.shape[1]`` neurons).

    Order (golden README §7, steps 1-7):

    1. ring-buffer transfer of ``syns`` into g (as :func:`.lif.lif_tick`);
    2. per neuron, per sub-step: ``G = g >> 10``; on the first sub-step record V, G,
       g and the currents into ``rec``; ``i_exc = G_e*(E_rev_E - V)``,
       ``i_inh = (-G_i)*(E_rev_I - V)`` (every sub-step, also while refractory); if
       ``refract_timer <= 0`` the LIF update with ``I = i_exc - i_inh + I_offset``,
       else ``refract_timer -= 1``; threshold ``V >= v_thresh`` -> ``V = V_reset,
       refract_timer = T_refract``, ``spiked[i] += 1``; decay of both g.

    Allocation-free.  Returns the number of spikes emitted.
    """
    n = state.shape[1]
    g_exc = state[S_ISYN_EXC]
    g_inh = state[S_ISYN_INH]
    exp_synapse_transfer(syns, rb_shifts, syn, g_exc, g_inh, n)
    total = 0
    for i in range(n):
        count = 0
        for step in range(n_steps):
            v = np.int64(state[S_V, i])
            # input_type_get_input_value: arithmetic shift of the raw bits (§7 step 2)
            G_e = np.int32(np.int64(g_exc[i]) >> INPUT_SHIFT)
            G_i = np.int32(np.int64(g_inh[i]) >> INPUT_SHIFT)
            # input_type_convert_*_input_to_current (§7 step 4): -G_i before the product
            i_exc = mul_k(G_e, sub_k(params[P_V_REV_E, i], v))
            i_inh = mul_k(neg_k(G_i), sub_k(params[P_V_REV_I, i], v))
            if step == 0:
                rec[REC_V, i] = np.int32(v)
                rec[REC_EXC, i] = G_e
                rec[REC_INH, i] = G_i
                rec[REC_ISYN_EXC, i] = g_exc[i]
                rec[REC_ISYN_INH, i] = g_inh[i]
                rec[REC_I_EXC, i] = i_exc
                rec[REC_I_INH, i] = i_inh
            if state[S_REFRACT, i] <= 0:
                # I = total_exc - total_inh + external_bias(0) + I_offset + current(0)
                inp = np.int32(np.int64(i_exc) - np.int64(i_inh)
                               + np.int64(params[P_I_OFFSET, i]))
                alpha = np.int32(np.int64(mul_k(inp, params[P_R_MEMBRANE, i]))
                                 + np.int64(params[P_V_REST, i]))
                diff = np.int32(np.int64(alpha) - v)
                v = np.int64(np.int32(np.int64(alpha)
                                      - np.int64(mul_k(params[P_EXP_TC, i], diff))))
                state[S_V, i] = np.int32(v)
            else:
                state[S_REFRACT, i] = np.int32(np.int64(state[S_REFRACT, i]) - 1)
            if v >= np.int64(params[P_V_THRESH, i]):
                state[S_V, i] = params[P_V_RESET, i]
                state[S_REFRACT, i] = params[P_T_REFRACT, i]
                count += 1
            exp_synapse_shape(syn, g_exc, g_inh, i)
        spiked[i] = count
        total += count
    return total


@dataclass
class LifCondCore:
    """The arrays of one IF_cond_exp core (see the module docstring)."""

    n: int
    n_steps: int
    params: np.ndarray
    syn: np.ndarray
    state: np.ndarray

    def new_record(self) -> np.ndarray:
        return np.zeros((LIF_COND_N_REC, self.n), dtype=np.int32)

    def new_spiked(self) -> np.ndarray:
        return np.zeros(self.n, dtype=np.uint8)

    def tick(self, syns, rb_shifts, rec, spiked) -> int:
        return lif_cond_tick(self.params, self.syn, self.state, syns, rb_shifts,
                             self.n_steps, rec, spiked)


def lif_cond_initialise(host_words, n: int) -> LifCondCore:
    """Chip-side ``neuron_impl_load_neuron_parameters`` for ``n`` IF_cond_exp neurons.

    ``host_words``: the uint32 words of the neuron-parameters region in the layout of
    the module docstring (``lif_cond_n_words(n)`` of them). The LIF precompute is
    :func:`.lif.lif_neuron_init`'s; V_rev_E and V_rev_I are copied as they are.
    """
    words = np.asarray(host_words, dtype=np.int64).astype(np.uint32)
    need = lif_cond_n_words(n)
    if words.shape[0] < need:
        raise ValueError(f"IF_cond_exp: {words.shape[0]} words given, {need} needed for "
                         f"{n} neurons")
    if words[0] == 0:
        raise ValueError("IF_cond_exp: n_steps_per_timestep is 0")
    params = np.zeros((LIF_COND_N_PARAMS, n), dtype=np.int32)
    syn = np.zeros((N_SYN_ROWS, n), dtype=np.uint32)
    state = np.zeros((LIF_COND_N_STATE, n), dtype=np.int32)
    n_steps = _lif_cond_init(words, n, params, syn, state)
    return LifCondCore(n=n, n_steps=int(n_steps), params=params, syn=syn, state=state)


def lif_cond_host_words(neurons, n_steps: int = 1, dt_ms: float = 1.0) -> list[int]:
    """The host words sPyNNaker 7.x writes for a list of IF_cond_exp parameter dicts.

    Keys (PyNN names): those of :func:`.lif.lif_host_words` plus e_rev_E, e_rev_I
    (isyn_exc / isyn_inh are written as given, the initial raw g). For tests and
    tools; on the board the words arrive in SDRAM.
    """
    def w(x):
        return s1615(x) & 0xFFFFFFFF
    out = [n_steps]
    for p in neurons:
        out += [w(p["v"]), w(p["v_rest"]), w(p["cm"]), w(p["tau_m"]), w(p["i_offset"]),
                w(p["v_reset"]), w(p["tau_refrac"]), 0, w(dt_ms)]
    for p in neurons:
        out += [w(p["e_rev_E"]), w(p["e_rev_I"])]
    for p in neurons:
        out.append(w(p["v_thresh"]))
    for p in neurons:
        out += [w(p["tau_syn_E"]), w(p["isyn_exc"]), w(p["tau_syn_I"]), w(p["isyn_inh"]),
                w(dt_ms)]
    return out
