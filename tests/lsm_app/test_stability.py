"""Reservoir stability (lsm.md §2): spectra of J against the predicted radius, and the
thesis' Fig. 6.13 verdicts measured on the board (a 40 ms stimulus, N = 200)."""
import pytest

from lsm_app import stability as S


@pytest.mark.parametrize("label, mu_e, mu_i", S.FIG_6_13)
def test_the_spectral_radius_is_the_sparse_prediction(label, mu_e, mu_i):
    j = S.weight_matrix(200, mu_e, mu_i)
    r = S.spectral_radius(j)
    assert abs(r - S.sparse_radius(200, mu_e, mu_i)) <= 0.15 * r
    # Rajan and Abbott's dense formula (lsm.md) underestimates this sparse network
    assert S.rajan_abbott_radius(200, mu_e, mu_i) < r


def test_the_verdict_reads_the_last_spike():
    assert S.verdict([10.0, 95.0]) == (True, 95.0)
    assert S.verdict([10.0, 101.0]) == (False, 101.0)
    assert S.verdict([]) == (True, None)
