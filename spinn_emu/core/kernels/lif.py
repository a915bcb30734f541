"""IF_curr_exp: sPyNNaker's fixed-point LIF neuron with exponential current synapses.

Bit-exact with sPyNNaker 7.x (``neuron_model_lif_impl.h``, ``neuron_impl_standard.h``,
``threshold_type_static.h``, ``synapse_types_exponential_impl.h``); see
``shared/spec/chip-and-kernels.md`` §3 and ``tests/golden/README.md`` §4.

Data layout (struct of arrays over the ``n`` neurons of one core):

``params``: ``int32[LIF_N_PARAMS, n]`` (constant after initialisation)
    rows ``P_V_REST, P_R_MEMBRANE, P_EXP_TC, P_I_OFFSET, P_V_RESET,
    P_T_REFRACT, P_V_THRESH``
``syn``: ``uint32[4, n]``, see :mod:`.exp_synapse`
``state``: ``int32[LIF_N_STATE, n]``
    rows ``S_V, S_REFRACT, S_ISYN_EXC, S_ISYN_INH``
``rec``: ``int32[LIF_N_REC, n]`` (written by :func:`lif_tick`)
    rows ``REC_V, REC_EXC, REC_INH``: V, isyn_exc, isyn_inh at the recording point
``spiked``: ``uint8[n]``: number of spikes of each neuron this tick (0/1 when
    n_steps_per_timestep == 1)

Host words (``neuron_impl_load_neuron_parameters``), for n neurons::

    [n_steps] + n * [V, V_rest, c_m, tau_m, I_offset, V_reset, T_refract_ms,
                     refract_timer_init, time_step]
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
from .fixed import expk, kdivk, kdivui, mul_k, neg_k, s1615

# params rows
P_V_REST = 0
P_R_MEMBRANE = 1
P_EXP_TC = 2
P_I_OFFSET = 3
P_V_RESET = 4
P_T_REFRACT = 5
P_V_THRESH = 6
LIF_N_PARAMS = 7

# state rows
S_V = 0
S_REFRACT = 1
S_ISYN_EXC = 2
S_ISYN_INH = 3
LIF_N_STATE = 4

# record rows
REC_V = 0
REC_EXC = 1
REC_INH = 2
LIF_N_REC = 3

#: words per neuron of ``neuron_params_t`` (LIF)
LIF_NEURON_WORDS = 9


def lif_n_words(n: int) -> int:
    """Number of 32-bit host words for ``n`` LIF neurons (including n_steps)."""
    return 1 + n * (LIF_NEURON_WORDS + 1 + SYN_PARAM_WORDS)


@njit(cache=True)
def lif_ceil_accum(x):
    """``lif_ceil_accum``: integer part, plus one if there is any fraction."""
    v = np.int64(np.int32(x))
    integer = v >> 15
    if (v & 0x7FFF) > 0:
        return np.int32(integer + 1)
    return np.int32(integer)


@njit(cache=True)
def lif_neuron_init(words, base, n, n_steps, params, state):
    """Read ``n`` LIF ``neuron_params_t`` from ``words[base]`` (``neuron_model_initialise``).

    Fills the ``P_*`` rows up to ``P_T_REFRACT`` and ``S_V``/``S_REFRACT``; returns the
    index after them.  Shared with IF_cond_exp (:mod:`.lif_cond`).
    """
    for i in range(n):
        w = base + i * LIF_NEURON_WORDS
        v_init = np.int32(words[w + 0])
        v_rest = np.int32(words[w + 1])
        c_m = np.int32(words[w + 2])
        tau_m = np.int32(words[w + 3])
        i_offset = np.int32(words[w + 4])
        v_reset = np.int32(words[w + 5])
        t_refract_ms = np.int32(words[w + 6])
        refract_init = np.int32(words[w + 7])
        time_step = np.int32(words[w + 8])
        ts = kdivui(time_step, n_steps)
        state[S_V, i] = v_init
        params[P_V_REST, i] = v_rest
        params[P_R_MEMBRANE, i] = kdivk(tau_m, c_m)
        params[P_EXP_TC, i] = expk(neg_k(kdivk(ts, tau_m)))
        params[P_I_OFFSET, i] = i_offset
        state[S_REFRACT, i] = refract_init
        params[P_V_RESET, i] = v_reset
        params[P_T_REFRACT, i] = lif_ceil_accum(kdivk(t_refract_ms, ts))
    return base + n * LIF_NEURON_WORDS


@njit(cache=True)
def _lif_init(words, n, params, syn, state):
    n_steps = np.int64(words[0])
    base = lif_neuron_init(words, 1, n, n_steps, params, state)
    for i in range(n):
        params[P_V_THRESH, i] = np.int32(words[base + i])
    base += n
    exp_synapse_init(words, base, n, n_steps, syn, state[S_ISYN_EXC], state[S_ISYN_INH])
    return n_steps


@njit(cache=True)
def lif_tick(params, syn, state, syns, rb_shifts, n_steps, rec, spiked):
    """One timer tick of an IF_curr_exp core (all ``n = state.shape[1]`` neurons).

    Order (chip-and-kernels §3.4, golden README §4):

    1. ring-buffer transfer of ``syns`` (uint16, ``[type * n_peak + neuron]``,
       zeroed afterwards) with the per-type left shifts ``rb_shifts`` (uint32[2]);
    2. per sub-step (``n_steps``), per neuron (the C goes per neuron, per sub-step:
       the same, as no neuron's update reads another's): on the first sub-step
       record V, isyn_exc, isyn_inh into ``rec``; if ``refract_timer <= 0`` the
       closed-form update ``alpha = I*R + V_rest; V = alpha - exp_TC*(alpha - V)``
       with ``I = exc - inh + I_offset``, else ``refract_timer -= 1``; threshold
       ``V >= v_thresh`` -> ``V = V_reset, refract_timer = T_refract`` and
       ``spiked[i] += 1``; exponential decay of both isyn.

    Allocation-free.  Returns the number of spikes emitted.
    """
    n = state.shape[1]
    isyn_exc = state[S_ISYN_EXC]
    isyn_inh = state[S_ISYN_INH]
    exp_synapse_transfer(syns, rb_shifts, syn, isyn_exc, isyn_inh, n)
    # sub-step by sub-step over all neurons (each neuron's sub-steps still in order, and
    # no neuron's update reads another's): the usual single sub-step is one plain loop
    for i in range(n):
        spiked[i] = 0
    total = 0
    for step in range(n_steps):
        first = step == 0
        for i in range(n):
            v = np.int64(state[S_V, i])
            exc = np.int64(isyn_exc[i])
            inh = np.int64(isyn_inh[i])
            if first:
                rec[REC_V, i] = np.int32(v)
                rec[REC_EXC, i] = np.int32(exc)
                rec[REC_INH, i] = np.int32(inh)
            refract = np.int64(state[S_REFRACT, i])
            # I = total_exc - total_inh + external_bias(0) + I_offset + current(0)
            inp = np.int32(exc - inh + np.int64(params[P_I_OFFSET, i]))
            alpha = np.int32(np.int64(mul_k(inp, params[P_R_MEMBRANE, i]))
                             + np.int64(params[P_V_REST, i]))
            diff = np.int32(np.int64(alpha) - v)
            v_new = np.int64(np.int32(np.int64(alpha)
                                      - np.int64(mul_k(params[P_EXP_TC, i], diff))))
            active = refract <= 0           # (selects, not branches)
            v = v_new if active else v
            refract = refract if active else refract - 1
            spike = v >= np.int64(params[P_V_THRESH, i])
            v = np.int64(params[P_V_RESET, i]) if spike else v
            refract = np.int64(params[P_T_REFRACT, i]) if spike else refract
            spiked[i] += spike
            total += spike
            state[S_V, i] = np.int32(v)
            state[S_REFRACT, i] = np.int32(refract)
            exp_synapse_shape(syn, isyn_exc, isyn_inh, i)
    return total


@dataclass
class LifCore:
    """The arrays of one IF_curr_exp core (see the module docstring)."""

    n: int
    n_steps: int
    params: np.ndarray
    syn: np.ndarray
    state: np.ndarray

    def new_record(self) -> np.ndarray:
        return np.zeros((LIF_N_REC, self.n), dtype=np.int32)

    def new_spiked(self) -> np.ndarray:
        return np.zeros(self.n, dtype=np.uint8)

    def tick(self, syns, rb_shifts, rec, spiked) -> int:
        return lif_tick(self.params, self.syn, self.state, syns, rb_shifts,
                        self.n_steps, rec, spiked)


def lif_initialise(host_words, n: int) -> LifCore:
    """Chip-side ``neuron_impl_load_neuron_parameters`` for ``n`` LIF neurons.

    ``host_words``: the uint32 words of the neuron-parameters region in the
    layout given in the module docstring (``lif_n_words(n)`` of them).
    Computes R = kdivk(tau_m, c_m), exp_TC = expk(-kdivk(ts, tau_m)),
    T_refract = ceil(kdivk(tau_refrac, ts)) and the synapse decay/init.
    """
    words = np.asarray(host_words, dtype=np.int64).astype(np.uint32)
    need = lif_n_words(n)
    if words.shape[0] < need:
        raise ValueError(f"LIF: {words.shape[0]} words given, {need} needed for {n} neurons")
    if words[0] == 0:
        raise ValueError("LIF: n_steps_per_timestep is 0")
    params = np.zeros((LIF_N_PARAMS, n), dtype=np.int32)
    syn = np.zeros((N_SYN_ROWS, n), dtype=np.uint32)
    state = np.zeros((LIF_N_STATE, n), dtype=np.int32)
    n_steps = _lif_init(words, n, params, syn, state)
    return LifCore(n=n, n_steps=int(n_steps), params=params, syn=syn, state=state)


def lif_host_words(neurons, n_steps: int = 1, dt_ms: float = 1.0) -> list[int]:
    """The host words sPyNNaker 7.x writes for a list of IF_curr_exp parameter dicts.

    Keys (PyNN names): v, v_rest, cm, tau_m, i_offset, v_reset, tau_refrac,
    v_thresh, tau_syn_E, isyn_exc, tau_syn_I, isyn_inh.  For tests and tools;
    on the board the words arrive in SDRAM.
    """
    def w(x):
        return s1615(x) & 0xFFFFFFFF
    out = [n_steps]
    for p in neurons:
        out += [w(p["v"]), w(p["v_rest"]), w(p["cm"]), w(p["tau_m"]), w(p["i_offset"]),
                w(p["v_reset"]), w(p["tau_refrac"]), 0, w(dt_ms)]
    for p in neurons:
        out.append(w(p["v_thresh"]))
    for p in neurons:
        out += [w(p["tau_syn_E"]), w(p["isyn_exc"]), w(p["tau_syn_I"]), w(p["isyn_inh"]),
                w(dt_ms)]
    return out
