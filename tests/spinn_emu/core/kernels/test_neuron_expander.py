"""The neuron expander writes what sPyNNaker's host would have written (constant
parameters), from the builder region sPyNNaker 7.4.1 writes."""
import numpy as np
import pytest

from spinn_emu.core.app_core import KernelError
from spinn_emu.core.kernels.neuron_expander import (
    WRITER_INT32, WRITER_S1615, WRITER_U032, WRITER_UINT32, _Words, convert_accum,
    expand_recording, expand_structs)
from spinn_emu.protocol.fixed_encoding import s1615
from spinn_emu.protocol.regions.neuron import lif_param_words

REPEAT = 0xFFFFFFFF


def struct_words(fields, values, n_repeats=REPEAT):
    """One builder struct of 32-bit fields, each a single constant for all repeats."""
    head = [4 * len(fields), n_repeats, 0, len(fields)]
    for writer in fields:
        head += [writer, 1, REPEAT, 0]
    head[2] = 4 * len(head)
    return head + [s1615(v) & 0xFFFFFFFF for v in values]


def lif_builder(n):
    """The five structs of IF_curr_exp (n_steps; LIF; input none; threshold; synapses)."""
    p = dict(v=-65.0, v_rest=-65.0, cm=1.0, tau_m=20.0, i_offset=0.0, v_reset=-65.0,
             tau_refrac=0.1, v_thresh=-50.0, tau_syn_E=5.0, tau_syn_I=5.0)
    w = struct_words([WRITER_UINT32], [1], n_repeats=1)
    w += struct_words([WRITER_S1615] * 7 + [WRITER_INT32, WRITER_S1615],
                      [p["v"], p["v_rest"], p["cm"], p["tau_m"], p["i_offset"], p["v_reset"],
                       p["tau_refrac"], 0, 1.0])
    w += struct_words([WRITER_S1615], [p["v_thresh"]])
    w += struct_words([WRITER_S1615] * 5, [p["tau_syn_E"], 0, p["tau_syn_I"], 0, 1.0])
    return w, p


def test_constant_lif_parameters_equal_the_host_words():
    n = 20
    w, p = lif_builder(n)
    got = expand_structs(_Words(np.array(w, np.uint32)), 4, n)
    want = lif_param_words([dict(p, isyn_exc=0.0, isyn_inh=0.0)] * n)
    assert [int(x) for x in got] == [x & 0xFFFFFFFF for x in want]


def test_writer_conversions_truncate_like_c():
    assert convert_accum(s1615(1.0), WRITER_UINT32) == 1
    assert convert_accum(s1615(2.9), WRITER_UINT32) == 2
    assert convert_accum(s1615(-2.9) & 0xFFFFFFFF, WRITER_INT32) == (-2) & 0xFFFFFFFF
    assert convert_accum(s1615(0.5), WRITER_U032) == 0x80000000
    assert convert_accum(s1615(-65.0), WRITER_S1615) == s1615(-65.0) & 0xFFFFFFFF


def test_recording_all_and_none():
    n = 5
    rec = [2, 1,
           1, 4, REPEAT, 1, 0x7FFFFFFF | 0x80000000,      # v: all, every tick
           0, 4, 0, 0,                                     # gsyn_exc: off
           0, 4, 0, 0,                                     # gsyn_inh: off
           1, REPEAT, 1, 0x7FFFFFFF | 0x80000000]          # spikes: all
    rec[0] = 3
    got = expand_recording(_Words(np.array(rec, np.uint32)), n)
    iw = 3                                                 # ceil(5 / 2) words of uint16
    assert list(got[:2]) == [3, 1]
    assert list(got[2:5]) == [1, n, 4]
    assert list(got[5:5 + iw].view(np.uint16)) == [0, 1, 2, 3, 4, 5]
    assert list(got[5 + iw:8 + iw]) == [0, 0, 4]


def test_recording_a_subset():
    n = 6
    rec = [1, 1, 1, 4, 2, 3, 1, 2 | 0x80000000, 3,         # v: neurons 1, 2 of 6
           0, 0, 0]                                        # spikes: off
    got = expand_recording(_Words(np.array(rec, np.uint32)), n)
    assert list(got[2:5]) == [1, 2, 4]
    assert list(got[5:8].view(np.uint16)) == [2, 0, 1, 2, 2, 2]


def test_a_truncated_region_is_a_clear_error():
    w, _ = lif_builder(4)
    with pytest.raises(KernelError, match="ends after"):
        expand_structs(_Words(np.array(w[:-3], np.uint32)), 4, 4)


def test_random_parameters_draw_from_the_core_rng_in_neuron_order():
    """uniform(-70, -60) for V of 3 neurons: the synapse expander's generator, the core
    RNG, one draw per neuron in order."""
    from spinn_emu.core.kernels.synapse_expander import param_generate
    w = [4, REPEAT, 32, 1, WRITER_S1615, 1, REPEAT, 1, s1615(-70.0) & 0xFFFFFFFF,
         s1615(-60.0) & 0xFFFFFFFF]
    seed = np.array([1, 2, 3, 4], np.uint32)
    got = expand_structs(_Words(np.array(w, np.uint32)), 1, 3, seed.copy())
    ref_seed = seed.copy()
    p = np.array([s1615(-70.0), s1615(-60.0)], np.int64)
    want = [int(param_generate(1, p, ref_seed)[0]) & 0xFFFFFFFF for _ in range(3)]
    assert [int(x) for x in got] == want
    assert len(set(want)) == 3
    assert all(s1615(-70.0) <= np.int32(np.uint32(x)) <= s1615(-60.0) for x in want)


def test_a_clipped_distribution_that_never_fits_is_an_error():
    w = [4, REPEAT, 32, 1, WRITER_S1615, 1, REPEAT, 3] + [
        s1615(v) & 0xFFFFFFFF for v in (0.0, 0.001, 50.0, 60.0)]   # N(0, 0.001) in [50, 60]
    with pytest.raises(KernelError, match="1000 draws"):
        expand_structs(_Words(np.array(w, np.uint32)), 1, 2)
