"""Synapses: the connections of each projection, the ring-buffer shifts, and per
post slice its master population table and synaptic matrix -- all numpy, no
Python per synapse.

* :func:`connections` -- (pre, post, weight nA, delay ticks) of one projection;
* :func:`ring_buffer_shifts` -- sPyNNaker's zero-delay-variance bound per post
  population and synapse type (chip-and-kernels §3.5): the sum over its
  projections of (spikes per tick of a source) x (largest weight) x (largest
  fan-in of a post neuron);
* :func:`synaptic_block` -- the rows of one (pre slice, post slice) pair:
  ``[0, n_fixed, 0, words..., 0 padding]`` per pre neuron (synapse_row.h), each
  word ``weight << 16 | delay << 9 | type << 8 | post index``;
* :func:`synaptic_data` -- a post slice's POPULATION_TABLE and SYNAPTIC_MATRIX.
"""
import numpy as np

from spinn_emu.protocol import regions as L
from host_tools.mapping import rules
from host_tools.network import (WEIGHT_SCALE, Distribution, FromArrays, FromList,
                               NetworkError, values)

MAX_DELAY_TICKS = 16             # the ring buffer's delay slots (no delay extensions)
LOG_N_NEURONS, LOG_N_TYPES, LOG_MAX_DELAY = 8, 1, 4
EXC, INH = 0, 1


def connections(network, proj, rng):
    """(i, j, w, d) arrays of ``proj``: pre and post indices, weight magnitudes (nA)
    and delays in ticks. Draws the connector, then the weights, then the delays."""
    pre, post = network.population(proj.pre), network.population(proj.post)
    i, j = proj.connector.connect(pre.size, post.size, rng, pre is post)
    n = len(i)
    w = d = None
    if isinstance(proj.connector, (FromList, FromArrays)):
        w, d = proj.connector.weights_delays()
    if w is None:
        w = values(proj.weight, n, rng, f"projection {proj.name}: weight")
        if isinstance(proj.weight, Distribution):
            w = np.clip(w, 0.0, None)          # a drawn weight never changes sign
    if d is None:
        d = values(proj.delay, n, rng, f"projection {proj.name}: delay")
    if n and w.min() < 0:
        raise NetworkError(f"projection {proj.name}: negative weight {w.min():g}; give "
                           "magnitudes and receptor = \"inhibitory\"")
    ticks = np.rint(d / network.timestep_ms).astype(np.int64)
    if n and (ticks.min() < 1 or ticks.max() > MAX_DELAY_TICKS):
        bad = d[(ticks < 1) | (ticks > MAX_DELAY_TICKS)][0]
        raise NetworkError(f"projection {proj.name}: delay {bad:g} ms is outside 1..."
                           f"{MAX_DELAY_TICKS} ms; longer delays need delay extension "
                           "cores, which the board does not emulate yet")
    return i, j, w, ticks


def spikes_per_tick(pop, dt_ms=1.0):
    """The most spikes one source of ``pop`` sends in a tick (the shift rule's rate)."""
    if pop.model == "poisson":
        rate = pop.rate
        top = (max(rate.params.get("high", rate.params.get("mu", 0.0)), 0.0)
               if isinstance(rate, Distribution) else float(np.max(rate)))
        top = max(top, pop.max_rate or 0.0)
        return rules.poisson_max_spikes_per_tick(top, dt_ms)
    return 1


def ring_buffer_shifts(network, conns):
    """{post label: (exc shift, inh shift)}; ``conns``: {projection index: (i, j, w, d)}."""
    bound = {p.label: [0.0, 0.0] for p in network.populations}
    for k, pr in enumerate(network.projections):
        i, j, w, d = conns[k]
        if not len(w):
            continue
        post = network.population(pr.post)
        fan_in = int(np.bincount(j, minlength=post.size).max())
        t = INH if pr.receptor == "inhibitory" else EXC
        bound[pr.post][t] += (spikes_per_tick(network.population(pr.pre), network.timestep_ms)
                              * w.max() * fan_in
                              * WEIGHT_SCALE.get(post.model, 1.0))
    return {lab: tuple(rules.ring_buffer_shift(b) for b in v) for lab, v in bound.items()}


def weights_to_int(w, shift):
    """``rint(|w| * 2**(15 - shift))`` as u16 (synapse_dynamics_static; numpy half-even),
    saturated at 0xFFFF (the shift rule keeps real weights below it)."""
    return np.minimum(np.rint(np.abs(w) * 2.0 ** (15 - shift)), 0xFFFF).astype(np.uint32)


def synaptic_block(pre, post, w_int, delay, syn_type, n_pre):
    """Rows of one (pre slice, post slice) pair: local pre / post indices -> (row
    length, uint32 words of shape (n_pre, row_length + 3))."""
    counts = np.bincount(pre, minlength=n_pre)
    rl = max(1, int(counts.max()) if len(counts) else 1)
    if rl > L.POP_TABLE_MAX_ROW_LENGTH:
        raise NetworkError(f"a source neuron has {rl} synapses on one core; a row holds "
                           f"at most {L.POP_TABLE_MAX_ROW_LENGTH}")
    order = np.lexsort((post, pre))
    pre_s = pre[order]
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    pos = np.arange(len(pre_s)) - starts[pre_s]
    words = np.zeros((n_pre, rl + L.SYNAPSE_ROW_HEADER_WORDS), np.uint32)
    words[:, 1] = counts
    words[pre_s, L.SYNAPSE_ROW_HEADER_WORDS + pos] = L.fixed_synapse_words(
        w_int[order], delay[order], syn_type[order], post[order], LOG_N_NEURONS, LOG_N_TYPES)
    return rl, words


def synaptic_data(blocks):
    """``blocks``: [(key, mask, n_colour_bits, n_pre, row_length, words)] of one post
    slice -> (POPULATION_TABLE bytes, SYNAPTIC_MATRIX bytes)."""
    entries, address_list, parts = [], [], []
    offset = 0
    for key, mask, colour, n_pre, rl, words in sorted(blocks, key=lambda b: b[0]):
        entries.append(L.PopTableEntry(key=key, mask=mask, start=len(address_list), count=1,
                                       n_colour_bits=colour, n_neurons=n_pre,
                                       n_words=L.bit_field_words(n_pre)))
        address_list.append(L.AddressListEntry(offset, rl))
        flat = words.reshape(-1)
        pad = (-flat.size) % (L.ADDRESS_SCALE // 4)
        parts.append(flat)
        if pad:
            parts.append(np.zeros(pad, np.uint32))
        offset += 4 * (flat.size + pad)
    matrix = np.concatenate(parts).astype("<u4").tobytes() if parts else b""
    return L.build_pop_table(entries, address_list), matrix
