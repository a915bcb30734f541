"""IZK_curr_exp: sPyNNaker's fixed-point Izhikevich neuron, exponential current synapses.

Bit-exact with what the chip runs: sPyNNaker 7.x ``neuron_model_izh_impl.h`` compiled by
an optimising GCC, which re-associates the non-saturating fixed-point products
(``tests/golden/README.md`` §3).  The one difference from the C source order is

    beta = ((b*V - U) * (a*h)) * 0.5k        (the C reads (h*(b*V - U))*a * 0.5k)

with ``a*h`` shared with the U update.  The golden ``outputs`` (not
``outputs_c_source_order``) are the target.

Data layout (struct of arrays over the ``n`` neurons of one core):

``params``: ``int32[IZK_N_PARAMS, n]``
    rows ``P_A, P_B, P_C, P_D, P_I_OFFSET, P_RESET_H, P_V_THRESH``
``syn``: ``uint32[4, n]``, see :mod:`.exp_synapse`
``state``: ``int32[IZK_N_STATE, n]``
    rows ``S_V, S_U, S_THIS_H, S_ISYN_EXC, S_ISYN_INH``
``rec``: ``int32[IZK_N_REC, n]``
    rows ``REC_V, REC_EXC, REC_INH, REC_U`` at the recording point
``spiked``: ``uint8[n]`` spikes this tick

Host words, for n neurons::

    [n_steps] + n * [A, B, C, D, V, U, I_offset, time_step, next_h]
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
from .fixed import kdivui, mul_k, s1615

# params rows
P_A = 0
P_B = 1
P_C = 2
P_D = 3
P_I_OFFSET = 4
P_RESET_H = 5
P_V_THRESH = 6
IZK_N_PARAMS = 7

# state rows
S_V = 0
S_U = 1
S_THIS_H = 2
S_ISYN_EXC = 3
S_ISYN_INH = 4
IZK_N_STATE = 5

# record rows
REC_V = 0
REC_EXC = 1
REC_INH = 2
REC_U = 3
IZK_N_REC = 4

#: words per neuron of ``neuron_params_t`` (Izhikevich)
IZK_NEURON_WORDS = 9

#: 140.0k, 5.0k (exact literals)
K_140 = 140 << 15
K_5 = 5 << 15
#: MAGIC_MULTIPLIER = 0.040008544921875k = 1311 raw
MAGIC_MULTIPLIER = 1311
#: SIMPLE_TQ_OFFSET = 1.85k, truncated by GCC to 60620 raw
SIMPLE_TQ_OFFSET = 60620


def izk_n_words(n: int) -> int:
    """Number of 32-bit host words for ``n`` Izhikevich neurons (including n_steps)."""
    return 1 + n * (IZK_NEURON_WORDS + 1 + SYN_PARAM_WORDS)


@njit(cache=True)
def _izk_init(words, n, params, syn, state):
    n_steps = np.int64(words[0])
    base = 1
    for i in range(n):
        w = base + i * IZK_NEURON_WORDS
        params[P_A, i] = np.int32(words[w + 0])
        params[P_B, i] = np.int32(words[w + 1])
        params[P_C, i] = np.int32(words[w + 2])
        params[P_D, i] = np.int32(words[w + 3])
        state[S_V, i] = np.int32(words[w + 4])
        state[S_U, i] = np.int32(words[w + 5])
        params[P_I_OFFSET, i] = np.int32(words[w + 6])
        time_step = np.int32(words[w + 7])
        state[S_THIS_H, i] = np.int32(words[w + 8])
        params[P_RESET_H, i] = kdivui(time_step, n_steps)
    base += n * IZK_NEURON_WORDS
    for i in range(n):
        params[P_V_THRESH, i] = np.int32(words[base + i])
    base += n
    exp_synapse_init(words, base, n, n_steps, syn, state[S_ISYN_EXC], state[S_ISYN_INH])
    return n_steps


@njit(cache=True)
def _w(x):
    """wrap to int32, return as int64 for further arithmetic."""
    return np.int64(np.int32(x))


@njit(cache=True)
def _m(a, b):
    """accum multiply (floor, wrap), returned as int64."""
    return np.int64(mul_k(a, b))


@njit(cache=True)
def izk_tick(params, syn, state, syns, rb_shifts, n_steps, rec, spiked):
    """One timer tick of an IZK_curr_exp core (all ``n = state.shape[1]`` neurons).

    Order: ring-buffer transfer; per neuron and sub-step: record (first
    sub-step) V, isyn_exc, isyn_inh, U; RK2 midpoint update with
    ``h = this_h`` then ``this_h = reset_h``; threshold ``V >= v_thresh``
    -> ``V = c, U += d, this_h = reset_h * 1.85k``; exponential decay.

    Allocation-free.  Returns the number of spikes emitted.
    """
    n = state.shape[1]
    isyn_exc = state[S_ISYN_EXC]
    isyn_inh = state[S_ISYN_INH]
    exp_synapse_transfer(syns, rb_shifts, syn, isyn_exc, isyn_inh, n)
    total = 0
    for i in range(n):
        a = np.int64(params[P_A, i])
        b = np.int64(params[P_B, i])
        count = 0
        for step in range(n_steps):
            v = np.int64(state[S_V, i])
            u = np.int64(state[S_U, i])
            h = np.int64(state[S_THIS_H, i])
            exc = np.int64(isyn_exc[i])
            inh = np.int64(isyn_inh[i])
            if step == 0:
                rec[REC_V, i] = np.int32(v)
                rec[REC_EXC, i] = np.int32(exc)
                rec[REC_INH, i] = np.int32(inh)
                rec[REC_U, i] = np.int32(u)
            inp = _w(exc - inh + np.int64(params[P_I_OFFSET, i]))
            # rk2_kernel_midpoint, GCC-reassociated product order
            pre_alph = _w(K_140 + inp - u)
            alpha = _w(pre_alph + _m(_w(K_5 + _m(MAGIC_MULTIPLIER, v)), v))
            eta = _w(v + (_m(h, alpha) >> 1))
            a_h = _m(a, h)
            beta = _m(_w(_m(b, v) - u), a_h) >> 1
            v_new = _w(v + _m(h, _w(pre_alph - beta
                                     + _m(_w(K_5 + _m(MAGIC_MULTIPLIER, eta)), eta))))
            u_new = _w(u + _m(a_h, _w(-u - beta + _m(b, eta))))
            state[S_THIS_H, i] = params[P_RESET_H, i]
            if v_new >= np.int64(params[P_V_THRESH, i]):
                v_new = np.int64(params[P_C, i])
                u_new = _w(u_new + np.int64(params[P_D, i]))
                state[S_THIS_H, i] = mul_k(params[P_RESET_H, i], SIMPLE_TQ_OFFSET)
                count += 1
            state[S_V, i] = np.int32(v_new)
            state[S_U, i] = np.int32(u_new)
            exp_synapse_shape(syn, isyn_exc, isyn_inh, i)
        spiked[i] = count
        total += count
    return total


@dataclass
class IzkCore:
    """The arrays of one IZK_curr_exp core (see the module docstring)."""

    n: int
    n_steps: int
    params: np.ndarray
    syn: np.ndarray
    state: np.ndarray

    def new_record(self) -> np.ndarray:
        return np.zeros((IZK_N_REC, self.n), dtype=np.int32)

    def new_spiked(self) -> np.ndarray:
        return np.zeros(self.n, dtype=np.uint8)

    def tick(self, syns, rb_shifts, rec, spiked) -> int:
        return izk_tick(self.params, self.syn, self.state, syns, rb_shifts,
                        self.n_steps, rec, spiked)


def izk_initialise(host_words, n: int) -> IzkCore:
    """Chip-side ``neuron_impl_load_neuron_parameters`` for ``n`` Izhikevich neurons.

    reset_h = kdivui(time_step, n_steps); this_h starts at the host's next_h.
    """
    words = np.asarray(host_words, dtype=np.int64).astype(np.uint32)
    need = izk_n_words(n)
    if words.shape[0] < need:
        raise ValueError(f"IZK: {words.shape[0]} words given, {need} needed for {n} neurons")
    if words[0] == 0:
        raise ValueError("IZK: n_steps_per_timestep is 0")
    params = np.zeros((IZK_N_PARAMS, n), dtype=np.int32)
    syn = np.zeros((N_SYN_ROWS, n), dtype=np.uint32)
    state = np.zeros((IZK_N_STATE, n), dtype=np.int32)
    n_steps = _izk_init(words, n, params, syn, state)
    return IzkCore(n=n, n_steps=int(n_steps), params=params, syn=syn, state=state)


def izk_host_words(neurons, n_steps: int = 1, dt_ms: float = 1.0) -> list[int]:
    """The host words sPyNNaker 7.x writes for a list of IZK_curr_exp parameter dicts.

    Keys: a, b, c, d, v, u, i_offset, v_thresh (30 for IZK_curr_exp), tau_syn_E,
    isyn_exc, tau_syn_I, isyn_inh.  next_h is written as dt.
    """
    def w(x):
        return s1615(x) & 0xFFFFFFFF
    out = [n_steps]
    for p in neurons:
        out += [w(p["a"]), w(p["b"]), w(p["c"]), w(p["d"]), w(p["v"]), w(p["u"]),
                w(p["i_offset"]), w(dt_ms), w(dt_ms)]
    for p in neurons:
        out.append(w(p.get("v_thresh", 30.0)))
    for p in neurons:
        out += [w(p["tau_syn_E"]), w(p["isyn_exc"]), w(p["tau_syn_I"]), w(p["isyn_inh"]),
                w(dt_ms)]
    return out
