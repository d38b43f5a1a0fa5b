"""The fit report of a calibration, as lmfit gives one: χ², degrees of freedom, reduced χ², AIC,
BIC, each parameter's standard error and the strong correlations, at the optimum found.

Everything comes from the residuals r of the objective the calibration minimised last (the
swarm's, or the long polish's) and their Jacobian in search coordinates, one compiled batch of
P + 1 runs (forward differences, stepping into the bounds). The noise model, stated: the
weighted residuals of all channels are Gaussian with one unknown variance s² (the objective's
channel weights make them comparable), serially correlated in time as an AR(1) process with
each channel's lag-1 autocorrelation ρ_c at the optimum, so its n samples are worth
n_eff = n (1 − ρ)/(1 + ρ) independent ones (at least 1). With z = r √(n_eff/n):

    χ² = Σ z², N = Σ n_eff, ν = N − P, reduced χ² = s² = χ²/ν,
    AIC = N ln(χ²/N) + 2P, BIC = N ln(χ²/N) + P ln N (lmfit's definitions, on N),
    covariance = s² (JᵀJ)⁻¹ in search coordinates, mapped to physical units.

Models calibrated on the same traces, channels and normalisation can be compared by AIC and BIC
(lower is better). Dense samples of smooth residuals carry little independent information
(ρ near 1), so N is often small and ν can be ≤ 0: then no reduced χ² or standard errors are
given. ``berth identify`` goes further (profiles, multiple starts).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from berthcli.fit.space import Space

FD_STEP = 1e-3  # forward-difference step in search coordinates (the long polish's too)
STRONG = 0.9  # |correlation| reported
EIGEN_FLOOR = 1e-15  # of the largest eigenvalue of JᵀJ: below it a direction is unseen
NOISE_MODEL = ("weighted residuals Gaussian with one unknown variance, AR(1)-correlated in time "
               "per channel (n_eff = n (1 - rho)/(1 + rho))")

# rows of search coordinates (b, P) -> residual blocks, each (b, samples, channels)
Blocks = Callable[[np.ndarray], list[np.ndarray]]


@dataclass(frozen=True)
class FitStatistics:
    """χ², degrees of freedom, information criteria, standard errors and strong correlations."""

    names: tuple[str, ...]
    units: tuple[str, ...]
    values: np.ndarray  # physical units
    init: np.ndarray  # the scenario's (or --params') values, where the search is centred
    stderr: np.ndarray  # physical units; nan where undefined (nu <= 0)
    chi2: float  # of the effective residuals z
    ndata: int  # residuals that carry data
    n_eff: float
    nfree: float
    redchi: float | None
    aic: float
    bic: float
    correlations: tuple[tuple[str, str, float], ...]  # |r| > STRONG, strongest first

    def as_dict(self) -> dict:
        """The ``[calibration.statistics]`` record and the ``--json`` object."""
        def number(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        return {
            "noise_model": NOISE_MODEL,
            "chi2": self.chi2, "ndata": self.ndata, "n_eff": self.n_eff, "nfree": self.nfree,
            "redchi": self.redchi, "aic": self.aic, "bic": self.bic,
            "parameters": {
                name: {"value": float(v), "stderr": number(se), "init": float(i), "unit": unit}
                for name, unit, v, se, i in zip(self.names, self.units, self.values,
                                                self.stderr, self.init, strict=True)
            },
            "correlations": [[a, b, r] for a, b, r in self.correlations],
        }  # fmt: skip

    def record(self) -> dict:
        """:meth:`as_dict` without its undefined entries (TOML has no null)."""
        out = {k: v for k, v in self.as_dict().items() if v is not None}
        out["parameters"] = {name: {k: v for k, v in entry.items() if v is not None}
                             for name, entry in out["parameters"].items()}
        return out


def effective_counts(block: np.ndarray) -> np.ndarray:
    """n_eff per channel of one residual block (samples, channels): AR(1) with the channel's
    lag-1 autocorrelation, ρ clipped to [0, 0.999]."""
    n = block.shape[0]
    c = block - block.mean(axis=0)
    denom = (c**2).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.where(denom > 0, (c[1:] * c[:-1]).sum(axis=0) / denom, 0.0)
    rho = np.clip(rho, 0.0, 0.999)
    return np.clip(n * (1.0 - rho) / (1.0 + rho), 1.0, n)


def forward_rows(x: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows ``x`` and ``x`` + each step (one batch of P + 1) of a forward-difference
    Jacobian, and the steps: :data:`FD_STEP`, backwards where forwards leaves the bounds."""
    step = np.where(x + FD_STEP <= upper, FD_STEP, -FD_STEP)
    return np.vstack([x, x + np.diag(step)]), step


def fit_statistics(blocks: Blocks, space: Space, x: np.ndarray,
                   init: np.ndarray) -> FitStatistics:
    """The fit report at search coordinates ``x`` (see the module docstring); ``init``:
    the starting values, physical units."""
    p = x.size
    rows, step = forward_rows(x, space.upper)
    z_rows, ndata, n_eff = [], 0, 0.0
    for block in blocks(rows):
        r0 = block[0]
        jac = (block[1:] - r0) / step[:, None, None]  # (P, samples, channels)
        # a channel carries data when its residual or its sensitivity is not identically 0
        live = np.any(r0 != 0, axis=0) | np.any(jac != 0, axis=(0, 1))
        counts = effective_counts(r0[:, live])
        scale = np.sqrt(counts / r0.shape[0])
        z_rows.append(np.concatenate([(r0[:, live] * scale).ravel()[None],
                                      (jac[:, :, live] * scale).reshape(p, -1)]))
        ndata += int(r0[:, live].size)
        n_eff += float(counts.sum())
    z = np.concatenate(z_rows, axis=1)
    resid, jac = z[0], z[1:].T  # (m,), (m, P)
    chi2 = float(resid @ resid)
    nfree = n_eff - p
    logl = n_eff * math.log(max(chi2, 1e-300) / n_eff)
    redchi = chi2 / nfree if nfree > 0 else None
    stderr = np.full(p, np.nan)
    strong: list[tuple[str, str, float]] = []
    if redchi is not None:
        cov = redchi * covariance(jac.T @ jac)
        se_x = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        stderr = se_x * np.abs(_derivative(space, x))
        with np.errstate(invalid="ignore", divide="ignore"):
            corr = cov / np.outer(se_x, se_x)
        names = space.names
        strong = sorted(((names[i], names[j], float(corr[i, j])) for i in range(p)
                         for j in range(i + 1, p)
                         if np.isfinite(corr[i, j]) and abs(corr[i, j]) > STRONG),
                        key=lambda item: -abs(item[2]))
    return FitStatistics(
        names=space.names, units=space.units, values=space.values(x),
        init=np.asarray(init, dtype=np.float64), stderr=stderr, chi2=chi2, ndata=ndata,
        n_eff=n_eff, nfree=nfree, redchi=redchi, aic=logl + 2 * p,
        bic=logl + p * math.log(n_eff), correlations=tuple(strong),
    )  # fmt: skip


def covariance(fim: np.ndarray) -> np.ndarray:
    """F⁻¹ through its eigen-decomposition, eigenvalues floored at 1e-15 of the largest: a
    direction the data do not see gets a huge variance, never the zero a pseudo-inverse gives
    it; symmetric by construction."""
    eig, vec = np.linalg.eigh(0.5 * (fim + fim.T))
    top = float(eig[-1]) if eig[-1] > 0 else 1.0
    lam = np.maximum(eig, EIGEN_FLOOR * top)
    cov = (vec / lam) @ vec.T
    return 0.5 * (cov + cov.T)


def _derivative(space: Space, x: np.ndarray) -> np.ndarray:
    """d(physical value)/d(search coordinate) of each parameter at ``x``."""
    h = 1e-6
    return (space.values(x + h) - space.values(x - h)) / (2 * h)
