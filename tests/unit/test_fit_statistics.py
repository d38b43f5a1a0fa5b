"""The calibration's fit report (berthcli/fit/statistics.py) against closed forms."""

import math

import numpy as np
import pytest

from berthcli.fit.space import Space
from berthcli.fit.statistics import effective_counts, fit_statistics
from berthcli.models.params import Parameter

T = np.linspace(0.0, 1.0, 400)


def line_space(log: bool = False) -> Space:
    """Two parameters named as the paper's (their units come from the declarations)."""
    return Space("paper", (Parameter("k_RX", 1.0, 1e-3 if log else -10.0, 10.0, True, log),
                           Parameter("c_RX", 1.0, 1e-3 if log else -10.0, 10.0, True, log)),
                 np.array([0, 1]))


def line_blocks(space: Space, data: np.ndarray):
    """Residuals of the straight line a + b t against ``data``: one block, one channel."""
    def blocks(rows: np.ndarray) -> list[np.ndarray]:
        a, b = space.values(rows).T
        return [(a[:, None] + b[:, None] * T[None, :] - data[None, :])[:, :, None]]
    return blocks


def test_a_straight_line_gets_the_ordinary_least_squares_errors_and_criteria():
    """White residuals (here alternating in sign, so rho <= 0 and n_eff = n exactly): the
    standard errors are s sqrt(diag((XᵀX)⁻¹)) with s² = RSS / (n − 2), and AIC and BIC are
    lmfit's n ln(RSS/n) + 2P and + P ln n."""
    rng = np.random.default_rng(1)
    noise = 0.05 * np.abs(rng.standard_normal(T.size)) * (-1.0) ** np.arange(T.size)
    data = 0.3 + 1.7 * T + noise
    design = np.column_stack([np.ones_like(T), T])
    coef, rss, *_ = np.linalg.lstsq(design, data, rcond=None)
    space = line_space()
    stats = fit_statistics(line_blocks(space, data), space, coef, np.array([1.0, 1.0]))
    n = T.size
    assert stats.n_eff == n and stats.nfree == n - 2 and stats.ndata == n
    assert math.isclose(stats.chi2, float(rss[0]), rel_tol=1e-9)
    s2 = float(rss[0]) / (n - 2)
    assert math.isclose(stats.redchi, s2, rel_tol=1e-9)
    expected = np.sqrt(s2 * np.diag(np.linalg.inv(design.T @ design)))
    np.testing.assert_allclose(stats.stderr, expected, rtol=1e-5)
    assert math.isclose(stats.aic, n * math.log(rss[0] / n) + 4, rel_tol=1e-9)
    assert math.isclose(stats.bic, n * math.log(rss[0] / n) + 2 * math.log(n), rel_tol=1e-9)
    # intercept and slope of a line on [0, 1] correlate at -sqrt(3)/2 = -0.866: below 0.9
    assert stats.correlations == ()


def test_log_coordinates_give_the_same_errors_in_physical_units():
    """Searching log10 p instead of p changes the coordinates, not the standard error of p
    (to first order: the map's derivative at the optimum)."""
    rng = np.random.default_rng(2)
    noise = 0.02 * np.abs(rng.standard_normal(T.size)) * (-1.0) ** np.arange(T.size)
    data = 0.5 + 2.0 * T + noise
    coef = np.linalg.lstsq(np.column_stack([np.ones_like(T), T]), data, rcond=None)[0]
    linear, log = line_space(), line_space(log=True)
    a = fit_statistics(line_blocks(linear, data), linear, coef, coef)
    b = fit_statistics(line_blocks(log, data), log, np.log10(coef), coef)
    np.testing.assert_allclose(b.stderr, a.stderr, rtol=2e-3)


def test_correlated_residuals_count_as_fewer_data():
    """An AR(1) residual with rho = 0.9 over many samples is worth n (1 − rho)/(1 + rho)."""
    rng = np.random.default_rng(3)
    n, rho = 200_000, 0.9
    e = np.empty(n)
    e[0] = 0.0
    shocks = rng.standard_normal(n)
    for i in range(1, n):
        e[i] = rho * e[i - 1] + shocks[i]
    counts = effective_counts(e[:, None])
    assert counts[0] == pytest.approx(n * (1 - rho) / (1 + rho), rel=0.03)


def test_two_parameters_that_trade_off_are_reported_as_correlated():
    """a + b (t + 10): over t in [0, 1] the two columns are nearly parallel, so the estimates
    correlate at about -0.9996; the pair is reported, the undefined case is not raised."""
    rng = np.random.default_rng(4)
    noise = 0.01 * np.abs(rng.standard_normal(T.size)) * (-1.0) ** np.arange(T.size)
    data = 1.0 + 0.5 * (T + 10.0) + noise
    space = line_space()

    def blocks(rows: np.ndarray) -> list[np.ndarray]:
        a, b = space.values(rows).T
        return [(a[:, None] + b[:, None] * (T[None, :] + 10.0) - data[None, :])[:, :, None]]

    design = np.column_stack([np.ones_like(T), T + 10.0])
    coef = np.linalg.lstsq(design, data, rcond=None)[0]
    stats = fit_statistics(blocks, space, coef, coef)
    cov = np.linalg.inv(design.T @ design)
    expected = cov[0, 1] / math.sqrt(cov[0, 0] * cov[1, 1])
    assert len(stats.correlations) == 1
    name_a, name_b, r = stats.correlations[0]
    assert (name_a, name_b) == ("k_RX", "c_RX")
    assert r == pytest.approx(expected, rel=1e-4) and r < -0.99


def test_fewer_effective_data_than_parameters_give_no_errors():
    """A residual that is one smooth bump, 0 at both ends (rho near 1, so n_eff near 1), with two
    parameters: nu < 0, no reduced chi-square and no standard errors, but the criteria."""
    coef = np.array([0.3, 1.2])
    data = coef[0] + coef[1] * T - np.sin(np.pi * T) ** 2
    space = line_space()
    stats = fit_statistics(line_blocks(space, data), space, coef, coef)
    assert stats.n_eff < 1.1 and stats.nfree < 0 and stats.redchi is None
    assert np.isnan(stats.stderr).all() and "stderr" not in stats.record()["parameters"]["k_RX"]
    assert math.isfinite(stats.aic) and math.isfinite(stats.bic)
