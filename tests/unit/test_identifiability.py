"""The covariance of the identifiability analysis (berthcli/fit/identifiability.py)."""

import numpy as np

from berthcli.fit.statistics import covariance


def test_a_direction_the_data_do_not_see_has_a_huge_variance():
    """F = J^T J with the second parameter unseen: its variance must be huge, not the zero a
    pseudo-inverse reports (which made a flat parameter look pinned to 0.1 %)."""
    jac = np.array([[1.0, 0.0], [2.0, 0.0], [0.5, 0.0]])
    cov = covariance(jac.T @ jac)
    assert abs(cov[0, 0] - 1.0 / 5.25) < 1e-15
    assert cov[1, 1] > 1e12


def test_a_regular_fisher_matrix_is_inverted():
    rng = np.random.default_rng(3)
    jac = rng.standard_normal((50, 4))
    fim = jac.T @ jac
    np.testing.assert_allclose(covariance(fim) @ fim, np.eye(4), atol=1e-12)
    cov = covariance(fim)
    assert np.array_equal(cov, cov.T)
