"""Which calibrated arm parameters the traces actually pin down (docs/cli.md, berth identify).

At the optimum of the calibration objective on the given traces (the parameter file's values,
re-polished by least squares on exactly these traces, so the analysis sits at *their* optimum),
three kinds of evidence, all in log-parameters θ = ln p (a parameter at 0, on the paper model's
lower bound, is analysed at a floor of 1e-6 of its upper bound and flagged):

1. **Local sensitivity (Fisher information).** Noise model, stated: the misfit e = LPM −
   reference of channel c (9 positions, 9 velocities, per trace) is Gaussian with the variance
   it has at the optimum, σ_c² = mean_t e², and serially correlated as an AR(1) process with the
   lag-1 autocorrelation ρ_c of those residuals, i.e. worth n_eff = n (1 − ρ)/(1 + ρ)
   independent samples. Weighted residuals r = e / (σ_c √(n / n_eff)) then give χ² = Σ r²,
   the Jacobian J = ∂r/∂θ (central differences, Δθ = 1e-3, the batch kernel), the Fisher
   information F = JᵀJ, the covariance F⁻¹, the standard error of ln p (≈ the relative standard
   error of p), the correlation matrix and the condition number of F; the eigenvector of the
   smallest eigenvalue is the flattest direction.
2. **Profiles.** Each parameter fixed at ½ and 2 × its optimum (clipped to its bounds), the
   others re-fitted by least squares: Δχ² above the optimum. A side with Δχ² < 3.84 (the 95 %
   point of χ²₁) is flat: the data cannot tell a factor of two on that side.
3. **Multi-start spread.** Least squares from the optimum and from scrambled Sobol points of the
   log-bounds box; among the optima within Δχ² < 3.84 of the best, each parameter's spread
   max/min.

A parameter is **identified** when it is not on a bound, its standard error of ln p is below
0.1 (±10 % at one sigma), neither profile side is flat, and the equivalent optima agree within a
factor 1.25. Each verdict carries its evidence.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from berthcli.fit.calibrate import BOUND_TOL, Case, case_states
from berthcli.fit.space import Space
from berthcli.fit.statistics import covariance, effective_counts

CHI2_95 = 3.841458820694124  # 95 % point of chi-squared with one degree of freedom
SE_LIMIT = 0.1  # standard error of ln p: +-10 % at one sigma
SPREAD_LIMIT = 1.25  # max / min of a parameter over equivalent optima
STEP = 1e-3  # finite-difference step in ln p
UNBOUNDED_SE = 5.0  # a standard error of ln p beyond this is reported as no interval at all
ZERO_FLOOR = 1e-6  # of the upper bound: where a parameter at 0 is analysed in log coordinates
PROFILE_FACTORS = (0.5, 2.0)
NOISE_MODEL = ("misfit per channel Gaussian with its variance at the optimum, AR(1)-correlated "
               "in time with its lag-1 autocorrelation (n_eff = n (1 - rho)/(1 + rho))")


@dataclass
class Objective:
    """Weighted residuals of log-parameters over the cases, evaluated in batches."""

    cases: list[Case]
    base: np.ndarray
    space: Space
    tol: tuple[float, float, float]
    scale: list[np.ndarray] | None = None  # per case (18,): 1 / (sigma sqrt(n / n_eff))

    def errors(self, theta: np.ndarray) -> list[np.ndarray]:
        """Model − reference, (b, n, 18) per case, for log-parameter rows ``theta`` (b, P)."""
        theta = np.atleast_2d(theta)
        params = np.repeat(self.base[None, :], theta.shape[0], axis=0)
        params[:, self.space.columns] = np.exp(theta)
        out = []
        for case in self.cases:
            states, status = case_states(case, params, self.space, self.tol)
            err = states - case.reference
            err[status != 0] = 1e3  # an abandoned run: far from any optimum
            out.append(err)
        return out

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        """(b, m) weighted residuals (the noise model's scale; set by :meth:`calibrate_noise`)."""
        assert self.scale is not None
        parts = [(e * s).reshape(e.shape[0], -1) for e, s in
                 zip(self.errors(theta), self.scale, strict=True)]
        return np.concatenate(parts, axis=1)

    def calibrate_noise(self, theta: np.ndarray) -> dict[str, Any]:
        """σ_c and n_eff per channel from the residuals at ``theta`` (the optimum)."""
        self.scale, neff = [], []
        for e in self.errors(theta):
            e = e[0]
            n = e.shape[0]
            sigma = np.sqrt((e**2).mean(axis=0))
            n_eff = effective_counts(e)
            with np.errstate(divide="ignore"):
                s = np.where(sigma > 0, 1.0 / (sigma * np.sqrt(n / n_eff)), 0.0)
            self.scale.append(s)
            neff.append(n_eff)
        return {"n_eff_min": float(min(x.min() for x in neff)),
                "n_eff_median": float(np.median(np.concatenate(neff)))}

    def chi2(self, theta: np.ndarray) -> np.ndarray:
        return (self.residuals(theta) ** 2).sum(axis=1)

    def jacobian(self, theta: np.ndarray, free: np.ndarray | None = None) -> np.ndarray:
        """Central differences of the residuals, one batch of 2 × (free parameters) runs."""
        idx = np.arange(theta.size) if free is None else np.nonzero(free)[0]
        rows = np.repeat(theta[None, :], 2 * idx.size, axis=0)
        for k, j in enumerate(idx):
            rows[2 * k, j] += STEP
            rows[2 * k + 1, j] -= STEP
        r = self.residuals(rows)
        return ((r[0::2] - r[1::2]) / (2 * STEP)).T

    def fit(self, theta0: np.ndarray, lower: np.ndarray, upper: np.ndarray,
            free: np.ndarray | None = None, max_nfev: int = 60) -> np.ndarray:
        """Least squares of χ² over the ``free`` log-parameters (the others held)."""
        from scipy.optimize import least_squares

        free = np.ones(theta0.size, dtype=bool) if free is None else free
        if not free.any():
            return theta0.copy()
        fixed = theta0.copy()

        def full(z: np.ndarray) -> np.ndarray:
            t = fixed.copy()
            t[free] = z
            return t

        z0 = np.clip(theta0[free], lower[free], upper[free])
        res = least_squares(lambda z: self.residuals(full(z)[None])[0], z0,
                            jac=lambda z: self.jacobian(full(z), free),
                            bounds=(lower[free], upper[free]), method="trf", x_scale="jac",
                            max_nfev=max_nfev)
        return full(res.x)


def _sobol(d: int, n: int, seed: int) -> np.ndarray:
    """n scrambled Sobol points in [0, 1)^d, seeded."""
    import inspect
    import warnings

    from scipy.stats import qmc

    key = "rng" if "rng" in inspect.signature(qmc.Sobol.__init__).parameters else "seed"
    with warnings.catch_warnings():  # the balance warning for n not a power of 2
        warnings.simplefilter("ignore", UserWarning)
        return qmc.Sobol(d, **{key: np.random.default_rng(seed)}).random(n) if n else \
            np.empty((0, d))


def _fisher(obj: Objective, theta: np.ndarray) -> np.ndarray:
    """F = JᵀJ of the weighted residuals at ``theta``."""
    jac = obj.jacobian(theta)
    return jac.T @ jac


def _bounds(space: Space) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = space.value_bounds()
    floor = ZERO_FLOOR * hi
    return np.log(np.maximum(lo, floor)), np.log(hi)


def analyse(cases: list[Case], base: np.ndarray, space: Space, values: np.ndarray,
            tol: tuple[float, float, float], starts: int = 6, seed: int = 0,
            progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The three kinds of evidence and a verdict per parameter (see the module docstring).

    ``values``: the parameters (physical units, the space's order) to start from;
    ``progress(message)`` is told each step."""
    say = progress or (lambda message: None)
    lower, upper = _bounds(space)
    obj = Objective(cases, base, space, tol)
    floor = ZERO_FLOOR * space.value_bounds()[1]
    theta0 = np.clip(np.log(np.maximum(np.asarray(values, dtype=np.float64), floor)),
                     lower, upper)
    # noise model at the start, the optimum of these traces, then the noise model there
    obj.calibrate_noise(theta0[None])
    say("re-fitting the optimum on these traces")
    theta = obj.fit(theta0, lower, upper, max_nfev=300)
    noise = obj.calibrate_noise(theta[None])
    chi2_min = float(obj.chi2(theta[None])[0])

    # 2. profiles (about the polished optimum)
    names = space.names
    found: list[tuple[float, np.ndarray]] = [(chi2_min, theta)]
    profiles = []
    for i in range(theta.size):
        say(f"profile of {names[i]} ({i + 1}/{theta.size})")
        profiles.append(_profile(obj, theta, i, lower, upper, chi2_min, found))

    # 3. multi-start (the polished optimum and Sobol points of the log-bounds box)
    points = [theta] + [lower + u * (upper - lower)
                        for u in _sobol(theta.size, max(0, starts - 1), seed)]
    optima = []
    for k, p in enumerate(points):
        say(f"least squares from start {k + 1}/{len(points)}")
        optima.append(obj.fit(p, lower, upper, max_nfev=40))
    chi = obj.chi2(np.array(optima))
    found += list(zip(chi.tolist(), optima, strict=True))
    # a profile or a start that found a lower chi2 than the polish: that is the optimum
    moved = min(c for c, _ in found) < chi2_min - 1e-9 * max(1.0, chi2_min)
    chi2_min, theta = min(found, key=lambda item: item[0])
    for sides in profiles:
        for side in sides.values():
            side["delta_chi2"] = side.pop("chi2") - chi2_min
    equivalent = np.array([o for c, o in found[:1] + list(zip(chi.tolist(), optima,
                                                               strict=True))
                           if c - chi2_min < CHI2_95] or [theta])

    # 1. Fisher information, at the optimum finally found
    say("Fisher information at the optimum")
    fim = _fisher(obj, theta)
    eig, vec = np.linalg.eigh(fim)
    # None: F is singular (a direction the traces do not see at all)
    cond = float(eig[-1] / eig[0]) if eig[0] > 0 else None
    cov = covariance(fim)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    corr = np.where(np.isfinite(corr), corr, 0.0)

    parameters = [
        _verdict(name, space.units[i], theta[i], (lower[i], upper[i]), se[i], profiles[i],
                 equivalent[:, i])
        for i, name in enumerate(names)
    ]
    weakest = vec[:, 0]
    return {
        "noise_model": NOISE_MODEL,
        "coordinates": "ln p; a parameter at 0 is analysed at 1e-6 x its upper bound",
        "chi2_min": chi2_min,
        "chi2_start": float(obj.chi2(theta0[None])[0]),
        "start": {n: float(v) for n, v in zip(names, np.exp(theta0), strict=True)},
        "optimum_moved_by_profile_or_start": bool(moved),
        "residuals": int(sum(np.prod(c.reference.shape) for c in cases)),
        **noise,
        "condition_number": cond,
        "flattest_direction": {n: float(w) for n, w in zip(names, weakest, strict=True)
                               if abs(w) >= 0.1},
        "starts": len(points),
        "equivalent_optima": int(equivalent.shape[0]),
        "parameters": parameters,
        "correlation": [[float(x) for x in row] for row in corr],
        "names": list(names),
    }


def _profile(obj: Objective, theta: np.ndarray, i: int, lower: np.ndarray, upper: np.ndarray,
             chi2_min: float, found: list[tuple[float, np.ndarray]]) -> dict[str, Any]:
    """Parameter i's profile: chi2 with it moved by each of PROFILE_FACTORS and the others
    refitted; each refit is appended to ``found`` (it may be a better optimum)."""
    sides: dict[str, Any] = {}
    for f in PROFILE_FACTORS:
        t = theta.copy()
        t[i] = np.clip(theta[i] + math.log(f), lower[i], upper[i])
        clipped = not math.isclose(t[i], theta[i] + math.log(f), abs_tol=1e-12)
        if t[i] == theta[i]:
            sides[f"x{f:g}"] = {"chi2": chi2_min, "at_bound": True}
            continue
        free = np.ones(theta.size, dtype=bool)
        free[i] = False
        refit = obj.fit(t, lower, upper, free, max_nfev=15)
        sides[f"x{f:g}"] = {"chi2": float(obj.chi2(refit[None])[0]), "at_bound": clipped}
        found.append((sides[f"x{f:g}"]["chi2"], refit))
    return sides


def _verdict(name: str, unit: str, theta: float, bounds: tuple[float, float], se: float,
             profile: dict[str, Any], equivalent: np.ndarray) -> dict[str, Any]:
    """One parameter's evidence (ln p at the optimum, its bounds, standard error, profile and
    the equivalent optima's values) and whether it is identified, with the reasons if not."""
    lo, hi = bounds
    reasons = []
    on_bound = min(theta - lo, hi - theta) <= BOUND_TOL * (hi - lo)
    if on_bound:
        reasons.append("on a bound")
    if not se < SE_LIMIT:
        reasons.append(f"standard error of ln p {se:.3g} >= {SE_LIMIT:g}")
    flat = [k for k, s in profile.items() if s["delta_chi2"] < CHI2_95]
    if flat:
        reasons.append(f"flat profile ({', '.join(flat)}: delta chi2 < {CHI2_95:.2f})")
    spread = float(math.exp(equivalent.max() - equivalent.min()))
    if not spread < SPREAD_LIMIT:
        reasons.append(f"equivalent optima spread x{spread:.3g}")
    value = float(np.exp(theta))
    return {
        "name": name, "unit": unit, "value": float(value),
        "identified": not reasons, "reasons": reasons, "on_bound": bool(on_bound),
        "se_log": float(se),
        "ci95": ([float(value * math.exp(-1.96 * se)), float(value * math.exp(1.96 * se))]
                 if se < UNBOUNDED_SE else None),
        "profile": profile,
        "multistart": {"min": float(math.exp(equivalent.min())),
                       "max": float(math.exp(equivalent.max())), "spread": spread},
    }
