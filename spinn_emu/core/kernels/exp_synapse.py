"""The exponential synapse type shared by IF_curr_exp and IZK_curr_exp.

sPyNNaker ``synapse_types_exponential_impl.h`` + ``exp_synapse_utils.h``:
two synapse types (0 = excitatory, 1 = inhibitory), each with

* ``decay = expulr(-kdivk(ts, tau))``                      (u0.32)
* ``init  = decay_s1615_to_u032(kdivk(tau, ts), 1.0ulr - decay)``  (u0.32)
* ``isyn`` (s16.15), which starts at the host's ``init_input``.

Layout used by the kernels (struct of arrays over the n neurons of a core):

* ``syn``: ``uint32[4, n]`` rows :data:`SYN_DECAY_EXC`, :data:`SYN_INIT_EXC`,
  :data:`SYN_DECAY_INH`, :data:`SYN_INIT_INH`;
* the two ``isyn`` rows live in the model's ``state`` array.

The ring-buffer slot consumed at the start of a tick is a ``uint16`` array
laid out as on the chip (``neuron.c: neuron_transfer``): ``syns[type *
n_peak + neuron]`` with ``n_peak = len(syns) // 2`` (a power of two >= n on
the real chip; any value >= n works here).  The transfer zeroes the slot.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .fixed import decay_s1615, decay_s1615_to_u032, expulr, kdivk, kdivui, neg_k, ULR_ONE

SYN_DECAY_EXC = 0
SYN_INIT_EXC = 1
SYN_DECAY_INH = 2
SYN_INIT_INH = 3
N_SYN_ROWS = 4

#: number of host words per neuron in ``synapse_types_params_t``:
#: exc.tau, exc.init_input, inh.tau, inh.init_input, time_step_ms
SYN_PARAM_WORDS = 5


@njit(cache=True)
def exp_decay_and_init(tau, time_step, n_steps):
    """``decay_and_init``: (decay, init) as uint32 u0.32 words for one type."""
    ts = kdivui(time_step, n_steps)
    decay = expulr(neg_k(kdivk(ts, tau)))
    inv_decay = np.uint32(np.int64(ULR_ONE) - np.int64(decay))
    init = decay_s1615_to_u032(kdivk(tau, ts), inv_decay)
    return decay, init


@njit(cache=True)
def exp_synapse_init(words, base, n, n_steps, syn, isyn_exc, isyn_inh):
    """Read ``n`` ``synapse_types_params_t`` structs starting at ``words[base]``.

    Fills ``syn`` and the two ``isyn`` rows.  Returns the index after them.
    """
    for i in range(n):
        w = base + i * SYN_PARAM_WORDS
        exc_tau = np.int32(words[w + 0])
        exc_init = np.int32(words[w + 1])
        inh_tau = np.int32(words[w + 2])
        inh_init = np.int32(words[w + 3])
        time_step = np.int32(words[w + 4])
        d, k = exp_decay_and_init(exc_tau, time_step, n_steps)
        syn[SYN_DECAY_EXC, i] = d
        syn[SYN_INIT_EXC, i] = k
        d, k = exp_decay_and_init(inh_tau, time_step, n_steps)
        syn[SYN_DECAY_INH, i] = d
        syn[SYN_INIT_INH, i] = k
        isyn_exc[i] = exc_init
        isyn_inh[i] = inh_init
    return base + n * SYN_PARAM_WORDS


@njit(cache=True)
def exp_synapse_transfer(syns, rb_shifts, syn, isyn_exc, isyn_inh, n):
    """``neuron_transfer``: add this tick's ring-buffer slot into isyn, zero it.

    For each type and neuron with a non-zero slot value ``w``:
    ``input = int32(w) << shift[type]`` and ``isyn += decay_s1615(input, init)``.
    """
    n_peak = syns.shape[0] // 2
    sh_exc = np.int64(rb_shifts[0])
    sh_inh = np.int64(rb_shifts[1])
    for i in range(n_peak):
        w = np.int64(syns[i])
        if w > 0 and i < n:
            inp = np.int32(w << sh_exc)
            isyn_exc[i] = np.int32(np.int64(isyn_exc[i])
                                   + np.int64(decay_s1615(inp, syn[SYN_INIT_EXC, i])))
        syns[i] = 0
    for i in range(n_peak):
        w = np.int64(syns[n_peak + i])
        if w > 0 and i < n:
            inp = np.int32(w << sh_inh)
            isyn_inh[i] = np.int32(np.int64(isyn_inh[i])
                                   + np.int64(decay_s1615(inp, syn[SYN_INIT_INH, i])))
        syns[n_peak + i] = 0


@njit(cache=True)
def exp_synapse_shape(syn, isyn_exc, isyn_inh, i):
    """``exp_shaping`` of neuron i, both types: ``isyn = decay_s1615(isyn, decay)``."""
    isyn_exc[i] = decay_s1615(isyn_exc[i], syn[SYN_DECAY_EXC, i])
    isyn_inh[i] = decay_s1615(isyn_inh[i], syn[SYN_DECAY_INH, i])
