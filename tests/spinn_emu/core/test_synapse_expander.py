"""The synapse expander against sPyNNaker 7.4.1's golden cases (tests/golden/expander),
its arithmetic (README §2-§3 there) and malformed connection-builder regions."""
import copy
import json
from pathlib import Path
from statistics import NormalDist

import numpy as np
import pytest

from spinn_emu.core.kernels import fixed as F
from spinn_emu.core.kernels import synapse_expander as X
from spinn_emu.protocol.errors import ProtocolError

# tests/spinn_emu/core -> tests = parents[2]
GOLDEN = Path(__file__).resolve().parents[2] / "golden" / "expander"
FILES = sorted(GOLDEN.glob("*.json"))
ONE = 1 << 15


def _load(name):
    with open(GOLDEN / name, encoding="utf-8") as f:
        return json.load(f)


def _region_words(name="fixprob_const.json"):
    return list(_load(name)["inputs"]["connection_builder_region_words"])


# ---------------------------------------------------------------- golden cases

def test_golden_set_is_there():
    assert (GOLDEN / "README.md").is_file()
    assert len(FILES) == 9, [f.name for f in FILES]
    for f in FILES:
        assert _load(f.name)["model"] == "synapse_expander"


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_golden_case(path):
    case = _load(path.name)
    first, n = X.run_golden_case(case)
    assert first is None, f"{path.name}: {first}"
    if "inputs" in case:
        assert n == case["inputs"]["synaptic_matrix_region_n_words"] > 0
    else:
        assert n == 9          # the delay core's delay_params


def test_delay_extension_case_agrees_with_the_post_core():
    delay = _load("delay_extension_pre_delayed.json")
    post = _load("fixprob_delay_extension.json")
    assert X.run_golden_case(delay, post_case=post) == (None, 9)
    dp = X.parse_delay_params(
        next(r for r in delay["regions"] if r["label"] == "delay_params")["words"])
    assert (dp.n_atoms, dp.n_delay_stages, dp.n_delay_in_a_stage) == (20, 2, 256)
    # a delay core with one stage less disagrees with the post core's matrix
    bad = copy.deepcopy(delay)
    next(r for r in bad["regions"] if r["label"] == "delay_params")["words"][5] = 1
    first, _ = X.run_golden_case(bad, post_case=post)
    assert first is not None and "max_stage" in first
    # against a post core without delayed rows
    first, _ = X.run_golden_case(delay, post_case=_load("fixprob_const.json"))
    assert first == "post case: no edge with a delayed matrix"


def test_the_comparison_bites():
    case = _load("all_to_all_uniform_w_normal_clipped_d_coreseed_var102.json")
    bad = copy.deepcopy(case)
    bad["outputs"]["synaptic_matrix_words"][487] ^= 0x10000
    first, _ = X.run_golden_case(bad)
    assert first.startswith("synaptic_matrix_words[487]: got 0x1a290456 expected 0x1a280456")
    bad = copy.deepcopy(case)
    bad["outputs"]["core_rng_after"][0] ^= 1
    assert X.run_golden_case(bad)[0].startswith("outputs.core_rng_after")
    bad = copy.deepcopy(case)
    bad["inputs"]["connection_builder_region_words"][15] ^= 1     # another core seed
    bad["inputs"].pop("core_rng_seed")
    assert X.run_golden_case(bad)[0].startswith("synaptic_matrix_words[")


def test_words_not_written_keep_their_value_and_rngs_are_returned():
    case = _load("fixprob_delay_extension.json")
    region = X.parse_connection_builder_region(case["inputs"]["connection_builder_region_words"])
    n = case["inputs"]["synaptic_matrix_region_n_words"]
    m = np.full(n, 0x12345678, dtype=np.uint32)
    res = X.expand_synaptic_matrix(region, m)
    written = set(case["outputs"]["words_written_indices"])
    untouched = [i for i in range(n) if i not in written]
    assert untouched and all(m[i] == 0x12345678 for i in untouched)
    assert list(res.core_rng_after) == case["outputs"]["core_rng_after"]
    assert list(res.population_rng_after) == list(region.config.population_rng)
    assert res.n_synapses == case["outputs"]["n_synapses"] and res.n_dropped == 0
    # the region's own seeds are not consumed: a second run gives the same matrix
    m2 = np.full(n, 0x12345678, dtype=np.uint32)
    X.expand_synaptic_matrix(region, m2)
    assert np.array_equal(m, m2)


def test_parse_header_and_edge():
    region = X.parse_connection_builder_region(_region_words())
    c = region.config
    assert (c.synaptic_matrix_region, c.n_in_edges, c.post_slice_count) == (6, 1, 30)
    assert c.timestep_per_delay == ONE and c.weight_scales == (4096 << 32, 32768 << 32)
    (e,) = region.edges
    assert (e.connector_type, e.weight_type, e.delay_type) == (2, 0, 0)
    assert e.connector_params == (1, 429496730) and e.offsets == (22, 31, 43, 45, 46)
    assert region.key_atom_map_offset == 47


# ---------------------------------------------------------------- arithmetic

def test_ulr_mul_k_is_gccs_rounding_not_a_floor():
    rng = np.random.default_rng(3)
    for r, k in zip(rng.integers(0, 2**32, 3000).tolist(),
                    rng.integers(-2**20, 2**20, 3000).tolist()):
        assert X.ulr_mul_k(r, k) == ((r >> 1) * k + 2**14) >> 31
    # README §3: GCC and clang (floor(r*k / 2^32)) differ on these
    for r, k, gcc, clang in ((3762537369, 114362, 100184, 100185),
                             (1462932671, 88343, 30090, 30091)):
        assert (r * k) >> 32 == clang
        assert X.ulr_mul_k(r, k) == gcc
    assert X.ulr_mul_k(0xFFFFFFFF, ONE) == ONE - 1
    assert X.ulr_mul_k(0x80000000, 2 * ONE) == ONE
    assert X.ulr_mul_k(0, 12345) == 0


def test_mul_ulk_rounds_half_up():
    assert X.mul_ulk(1, 1 << 31) == 1          # exactly half an LSB: up
    assert X.mul_ulk(1, (1 << 31) - 1) == 0
    assert X.mul_ulk(3 << 31, 1 << 32) == 3 << 31      # x 1.0
    rng = np.random.default_rng(4)
    for a, b in zip(rng.integers(0, 2**49, 2000).tolist(),
                    rng.integers(0, 2**63, 2000).tolist()):
        assert int(X.mul_ulk(a, b)) == ((a * b + 2**31) >> 32) % 2**64


def test_rescale_weight():
    scale = 4096 << 32
    assert X.rescale_weight(ONE // 2, scale) == 2048    # README: 0.5 -> 2048
    assert X.rescale_weight(-ONE // 2, scale) == 2048   # |w|
    assert X.rescale_weight(1, 16384 << 32) == 1        # 0.5 rounds up
    assert X.rescale_weight(1, 16383 << 32) == 0        # 0.49997 down
    assert X.rescale_weight(2 * ONE, 32768 << 32) == 0  # 65536 wraps to 16 bits
    assert X.rescale_weight(3277, 16384 << 32) == 1639  # 0.1000061 * 16384 = 1638.5
    # a fractional scale: 0.3 * 100.5 = 30.149... -> 30
    assert X.rescale_weight(9830, (100 << 32) | (1 << 31)) == 30


def test_rescale_delay():
    assert X.rescale_delay(2 * ONE, ONE) == 2
    assert X.rescale_delay(ONE + ONE // 2, ONE) == 1        # truncates
    assert X.rescale_delay(-ONE, ONE) == 1                  # negative -> 1
    assert X.rescale_delay(0, ONE) == 0
    assert X.rescale_delay(ONE // 10 * 3, 10 * ONE) == 2    # 0.29998 ms at 0.1 ms
    assert X.rescale_delay(ONE * 3 // 2, 10 * ONE) == 15
    assert X.rescale_delay(-1, ONE) == 1                    # floor(-2^-15) < 0


def test_get_delay_edge_cases():
    assert X.get_delay(0, 1, 16) == (1, 0)           # d < 1 -> 1
    assert X.get_delay(16, 1, 16) == (16, 0)         # encoded as field 0
    assert X.get_delay(17, 3, 16) == (1, 1)
    assert X.get_delay(256, 3, 256) == (256, 0)
    assert X.get_delay(257, 3, 256) == (1, 1)
    assert X.get_delay(1000, 3, 256) == (256, 2)     # clamped to the last stage
    assert X.get_delay(100, 1, 64) == (64, 0)        # clamped with one stage: d = 0 first
    assert X.get_delay(25, 1, 10) == (6, 0)          # ... then 0xFFFFFFFF % 10 + 1
    assert X.get_delay(0x10001, 3, 256) == (1, 0)    # the delay is a uint16


def test_delay_row_index_uses_less_than():
    # pre 10 with 10 per core stays on core 0 (local index 10)
    assert X.delay_row_index(10, 1, 10, 3, 30) == 10
    assert X.delay_row_index(11, 1, 10, 3, 30) == 21
    assert X.delay_row_index(5, 2, 20, 3, 20) == 25          # (s-1)*n_pre + pre
    assert X.delay_row_index(21, 2, 10, 3, 25) == 46          # a short last core


def test_build_static_word():
    # fixprob_const: weight 2048, delay 2 with 1 delay bit -> field 0, post 1
    assert X.build_static_word(2048, 2, 0, 1, 1, 5, 1) == 0x08000001
    w = X.build_static_word(0xFFFF, 5, 1, 300, 1, 8, 4)
    assert w == (0xFFFF << 16) | (5 << 9) | (1 << 8) | (300 & 0xFF)


def test_norminv_at_a_few_points():
    assert F.norminv_urt(0) == 0
    assert F.norminv_urt(0x80000000) == -7 * ONE
    assert F.norminv_urt(0x40000000) == 22101 == -F.norminv_urt(0xC0000000)
    assert F.norminv_urt(0x7FFFFFFF) == 136628                # 4.16956
    assert F.norminv_urt(0x10000000) == 5154
    nd = NormalDist()
    for top in (1, 100, 4096, 16384, 30000, -20000):
        p = (top + 32768) / 65536
        assert abs(F.norminv_urt((top << 16) & 0xFFFFFFFF) / ONE - nd.inv_cdf(p)) < 2e-3


def test_param_generators():
    seed = np.array([1, 2, 3, 4], dtype=np.uint32)
    p = np.array([3 * ONE, 0, 0, 0], dtype=np.int64)
    assert X.param_generate(X.PARAM_CONSTANT, p, seed) == (3 * ONE, 0)
    assert list(seed) == [1, 2, 3, 4]                # a constant draws nothing
    p = np.array([ONE, 2 * ONE, 0, 0], dtype=np.int64)
    for _ in range(200):
        v, st = X.param_generate(X.PARAM_UNIFORM, p, seed)
        assert st == 0 and ONE <= v < 2 * ONE
    # clipped to a range it never reaches: rt_error after 1000 draws
    p = np.array([0, ONE, 50 * ONE, 60 * ONE], dtype=np.int64)
    seed = np.array([1, 2, 3, 4], dtype=np.uint32)
    ref = seed.copy()
    v, st = X.param_generate(X.PARAM_NORMAL_CLIPPED, p, seed)
    assert st == X.ERR_MAX_REDRAWS
    from spinn_emu.core.kernels.poisson import kiss64_next
    for _ in range(X.MAX_REDRAWS):
        kiss64_next(ref)
    assert list(seed) == list(ref)
    v, st = X.param_generate(X.PARAM_NORMAL_CLIPPED_TO_BOUNDARY, p, seed)
    assert (v, st) == (50 * ONE, 0)
    v, st = X.param_generate(X.PARAM_EXPONENTIAL, np.array([2 * ONE, 0, 0, 0]), seed)
    assert st == 0 and v >= 0


# ---------------------------------------------------------------- synthetic regions

def _region(connector=2, conn_params=(1, 0xFFFFFFFF), weight=(0, (ONE,)),
            delay=(0, (ONE,)), pre=(0, 9), post=(0, 9), matrix=None, n_edges=1):
    m = matrix or [0, X.INVALID, 10, 0, 0, 1, 5, 1, 16, 4, pre[1] + 1, pre[1] + 1]
    words = [6, 5, 14, X.INVALID, n_edges, 0, post[1] + 1, 0, 2, ONE,
             1, 2, 3, 4, 5, 6, 7, 8, 0, 16, 0, 16]
    edge = [pre[0], pre[1], post[0], post[1], 0, 0, connector, weight[0], delay[0]]
    return words + (edge + m + list(conn_params) + list(weight[1]) + list(delay[1])) * n_edges


def _matrix(n=400):
    return np.full(n, 0xA5A5A5A5, dtype=np.uint32)


def test_all_to_all_rows_and_self_connections():
    m = _matrix()
    res = X.expand_synaptic_matrix(_region(connector=1, conn_params=(0,)), m)
    assert res.n_synapses == 90 and res.core_rng_after == (5, 6, 7, 8)   # no draws
    for pre in range(10):
        row = m[pre * 13:(pre + 1) * 13]
        assert list(row[:3]) == [0, 9, 0]
        posts = [int(w) & 31 for w in row[3:12]]
        assert posts == [p for p in range(10) if p != pre]
        assert all(int(w) >> 16 == 16 for w in row[3:12])      # 1.0 * 16.0
        assert row[12] == 0xA5A5A5A5                             # space left untouched


def test_full_rows_drop_or_stop():
    # fixed_probability (p = 1 - 2^-32) drops what does not fit in 5 words
    mat = [0, X.INVALID, 5, 0, 0, 1, 5, 1, 16, 4, 10, 10]
    m = _matrix()
    res = X.expand_synaptic_matrix(_region(matrix=mat), m)
    assert res.n_dropped > 0 and res.n_synapses + res.n_dropped <= 100
    # all_to_all cannot drop: rt_error(RTE_ABORT)
    with pytest.raises(X.ExpanderError) as ei:
        X.expand_synaptic_matrix(_region(connector=1, conn_params=(1,), matrix=mat), _matrix())
    assert ei.value.rt_code == X.RTE_ABORT and "full" in str(ei.value)


def test_fixed_number_pre_with_replacement_and_one_to_one():
    m = _matrix()
    res = X.expand_synaptic_matrix(_region(connector=4, conn_params=(1, 1, 3)), m)
    assert res.n_synapses == 30
    m = _matrix()
    res = X.expand_synaptic_matrix(_region(connector=0, conn_params=()), m)
    assert res.n_synapses == 10
    for pre in range(10):
        assert m[pre * 13 + 1] == 1 and int(m[pre * 13 + 3]) & 31 == pre


def test_unverified_connectors_run():
    for connector in (3, 5):
        for repl in (0, 1):
            res = X.expand_synaptic_matrix(
                _region(connector=connector, conn_params=(1, repl, 4)), _matrix())
            assert res.n_synapses > 0
            assert res.population_rng_after != (1, 2, 3, 4)   # population_rng drawn


def test_endless_self_connection_draw_is_an_error():
    with pytest.raises(X.ExpanderError, match="loop forever"):
        X.expand_synaptic_matrix(
            _region(connector=4, conn_params=(0, 1, 1), pre=(3, 3), post=(0, 9)), _matrix())


# ---------------------------------------------------------------- malformed regions

def test_truncated_region_is_a_clear_error():
    words = _region_words("fixprob_delay_extension.json")
    end = X.parse_connection_builder_region(words).key_atom_map_offset
    for n in range(end):
        with pytest.raises(ProtocolError, match="truncated"):
            X.parse_connection_builder_region(words[:n])
    X.parse_connection_builder_region(words[:end])     # the key map is not needed


@pytest.mark.parametrize("word,value,match", [
    (28, 42, "unknown connector id 42"),
    (28, 7, r"connector 7 \(all_but_me\) is not supported"),
    (28, 6, r"connector 6 \(kernel\) is not supported"),
    (27, 1, r"matrix generator 1 \(stdp\) is not supported"),
    (27, 9, "unknown matrix generator id 9"),
    (29, 7, "unknown weight parameter generator id 7"),
    (30, 1000, "unknown delay parameter generator id 1000"),
    (26, 2, "synapse type 2 has no weight scale"),
    (23, 2**24, "neuron id beyond"),
    (39, 0, "divide by 0"),
    (6, 0, "post_slice_count is 0"),
    (4, 2, "truncated: edge 1's config"),
    (8, 10**6, "truncated: the weight scales"),
])
def test_bad_words_are_clear_errors(word, value, match):
    words = _region_words()
    words[word] = value
    with pytest.raises(ProtocolError, match=match):
        X.parse_connection_builder_region(words)


def test_not_words():
    with pytest.raises(ProtocolError, match="not a u32"):
        X.parse_connection_builder_region([1, 2, -1])
    with pytest.raises(ProtocolError, match="not a sequence"):
        X.parse_connection_builder_region([1, None])


def test_matrix_overrun_and_rows_outside_are_errors():
    words = _region_words()
    with pytest.raises(X.ExpanderError, match="overruns the 100-word"):
        X.expand_synaptic_matrix(words, _matrix(100))
    # pre 0..39 but 20 rows of 17 words: rows of pre >= 20 would lie beyond 344 words
    words[23] = 39
    m = _matrix(344)
    with pytest.raises(X.ExpanderError, match="outside the 344-word"):
        X.expand_synaptic_matrix(words, m)
    with pytest.raises(TypeError):
        X.expand_synaptic_matrix(_region_words(), np.zeros(344, dtype=np.int64))


def test_fuzzed_regions_never_crash():
    base = _region_words("fixed_number_pre_uniform_d.json")
    rng = np.random.default_rng(7)
    kinds = {ProtocolError: 0, X.ExpanderError: 0, None: 0}
    for _ in range(400):
        words = list(base)
        for _ in range(int(rng.integers(1, 4))):
            i = int(rng.integers(0, len(words)))
            words[i] = int(rng.integers(0, 2**32)) if rng.random() < 0.5 \
                else int(rng.integers(0, 64))
        words = words[:int(rng.integers(len(words) - 3, len(words) + 1))]
        try:
            X.expand_synaptic_matrix(words, _matrix(424))
            kinds[None] += 1
        except (ProtocolError, X.ExpanderError) as exc:
            kinds[type(exc)] += 1
    assert all(kinds.values()), kinds


def test_expand_on_core_takes_region_bytes():
    case = _load("fixprob_const.json")
    raw = np.array(case["inputs"]["connection_builder_region_words"] + [0, 0], "<u4")
    words = np.frombuffer(raw.tobytes(), dtype="<u4")           # as read from SDRAM
    m = np.frombuffer(_matrix(344).astype("<u4").tobytes(), "<u4").copy()
    res = X.expand_on_core(words, m)
    assert str(res) == "65 synapses written, 0 dropped (row full)"
    assert m.tolist() == case["outputs"]["synaptic_matrix_words"]
