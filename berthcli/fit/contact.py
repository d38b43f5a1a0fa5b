"""Clamp contact stiffness and damping from a trace (paper Section 5, eqs. 10–12).

The multibody run gives, per clamp j in {sx, dx}, the normal force F_n, the penetration Δ and
its rate Δ̇. The paper relates them by a Kelvin-Voigt law, eq. (10),

    F_n = k Δ + c Δ̇,

fixes the damping as a share of the stiffness, eq. (11), c = α k, and solves eq. (10) for k at
every sample, eq. (12),

    k_t = F_n / (Δ + α Δ̇).

:func:`ratio_fit` does exactly that and reports the median of k_t (robust to the samples where
Δ + αΔ̇ is small and the ratio blows up) with its mean, spread and the force-fit R².
:func:`least_squares_fit` goes beyond the paper: it fits k and c of eq. (10) jointly by linear
least squares with no fixed α, which stays well-posed near first contact and separation, where
Δ + αΔ̇ → 0 makes the per-sample ratio unstable; its implied α = c/k can be compared with the
fixed one.

Pure numerics: arrays in, frozen dataclasses out, no file I/O. Bad input raises
:class:`~berthcli.errors.BerthError` naming ``where`` (the trace) and the clamp. SI throughout:
N, m, m/s, N/m, N·s/m, s.

Sample selection, per clamp ("in contact"):

- **force floor**: F_n > ``force_floor`` × the clamp's peak F_n (default 1 %). Below it the
  clamp is open or only grazing, and F_n is mostly noise.
- **penetration**: Δ > 0. A sample with a force but no overlap contradicts the contact law
  (the canonical trace has Δ ≥ 0 in contact, docs/formats.md); a zero ``pen`` column would otherwise
  give k_t = F/(αΔ̇), orders of magnitude off.
- **denominator floor** (ratio fit only): |Δ + αΔ̇| > ``denominator_floor`` × the median of
  |Δ + αΔ̇| over the samples that passed the first two tests (default 1e-3). It drops the
  samples where eq. (12) divides by (nearly) zero; the median over those samples (not over the
  whole trace) keeps the floor meaningful when the clamp is open for most of the trace.

Each rejected sample is counted once, under the first of these tests it fails. The
least-squares fit uses every sample that passes the first two (it has no denominator).

What physics allows of the result (:func:`refusal`, :func:`warnings`): eq. (10) with k <= 0 or
c < 0 is no spring-damper, and a force fit with R² below -1 (residuals more than twice the
force's own variance) describes nothing; ``berth fit-contact`` refuses either in one line that
says why, before printing or writing anything (exit 1: the trace is valid, the fit fails).
A unit slip of the forces is not judged here but where the trace meets the scenario
(berthcli/io/physics.py: the target's force balance under the scenario's masses); the fitted k
against the scenario's Table 5 k (:func:`against_reference`) is information only, since the
trace's contact law need not be the paper's.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from berthcli.errors import BerthError

CLAMPS = ("sx", "dx")
DEFAULT_FORCE_FLOOR = 0.01  # share of the clamp's peak normal force
DEFAULT_DENOMINATOR_FLOOR = 1e-3  # share of the clamp's median |Δ + αΔ̇| in contact
MAX_CONDITION = 1e12  # least squares: columns (Δ, Δ̇) closer to collinear than this are refused


@dataclass(frozen=True)
class RatioFit:
    """Eq. (11)-(12) with a fixed α: k = median of k_t over the used samples, c = α k."""

    alpha: float  # s, fixed
    k: float  # N/m, median of k_t (the value used)
    c: float  # N s/m, alpha * k (eq. 11)
    k_mean: float  # N/m
    k_q25: float  # N/m, first quartile of k_t
    k_q75: float  # N/m, third quartile
    k_min: float  # N/m
    k_max: float  # N/m
    n_used: int
    n_below_force: int  # rejected: F_n at or below the force floor
    n_no_penetration: int  # rejected: F_n above the floor but Δ <= 0
    n_below_denominator: int  # rejected: |Δ + αΔ̇| at or below the denominator floor
    r2_force: float | None  # R² of kΔ + cΔ̇ against F_n over the used samples (None: F constant)
    force_floor: float  # N, absolute
    denominator_floor: float  # m, absolute
    used: np.ndarray  # bool mask over the samples
    k_samples: np.ndarray  # N/m, k_t at the used samples (eq. 12)

    @property
    def k_iqr(self) -> float:
        """Interquartile range of k_t, N/m."""
        return self.k_q75 - self.k_q25

    @property
    def n_rejected(self) -> int:
        return self.n_below_force + self.n_no_penetration + self.n_below_denominator


@dataclass(frozen=True)
class LeastSquaresFit:
    """Eq. (10) fitted jointly, no fixed α: min over (k, c) of Σ (kΔ + cΔ̇ − F_n)²."""

    k: float  # N/m
    c: float  # N s/m
    alpha: float  # s, implied c/k
    n_used: int
    n_below_force: int
    n_no_penetration: int
    r2_force: float | None
    used: np.ndarray  # bool mask over the samples

    @property
    def n_rejected(self) -> int:
        return self.n_below_force + self.n_no_penetration


@dataclass(frozen=True)
class ClampFit:
    """Both fits of one clamp; ``lsq`` is None unless the least-squares fit was asked for."""

    clamp: str
    ratio: RatioFit
    lsq: LeastSquaresFit | None
    force: np.ndarray  # N, the input arrays, kept for plots
    pen: np.ndarray  # m
    pen_rate: np.ndarray  # m/s

    @property
    def k(self) -> float:
        """The stiffness to use: least squares when fitted, else the ratio median."""
        return self.lsq.k if self.lsq is not None else self.ratio.k

    @property
    def c(self) -> float:
        return self.lsq.c if self.lsq is not None else self.ratio.c


@dataclass(frozen=True)
class ContactFit:
    """The contact fit of both clamps (docs/validation.md)."""

    clamps: dict[str, ClampFit]
    alpha_fixed: float  # s, the α of the ratio fit
    force_floor: float  # share of peak
    denominator_floor: float  # share of median |Δ + αΔ̇|

    @property
    def fit_alpha(self) -> bool:
        return all(f.lsq is not None for f in self.clamps.values())

    @property
    def alpha(self) -> float:
        """The one α of the parameter file (docs/cli.md).

        The fixed α for the ratio fit; with the least-squares fit, the mean of the clamps'
        implied α (each clamp's own c/k is in its ``c``; ``alpha`` is then informative only).
        """
        if not self.fit_alpha:
            return self.alpha_fixed
        return float(np.mean([f.lsq.alpha for f in self.clamps.values()]))  # type: ignore[union-attr]

    def parameters(self) -> dict[str, float]:
        """The ``[contact]`` section of a parameter file: k_sx, c_sx, k_dx, c_dx, alpha."""
        out: dict[str, float] = {}
        for clamp in CLAMPS:
            out[f"k_{clamp}"] = float(self.clamps[clamp].k)
            out[f"c_{clamp}"] = float(self.clamps[clamp].c)
        out["alpha"] = float(self.alpha)
        return out


# --------------------------------------------------------------------------------------------
# fits
# --------------------------------------------------------------------------------------------
def r_squared(measured: np.ndarray, predicted: np.ndarray) -> float | None:
    """R² = 1 − RSS/TSS (:func:`berthcli.fit.metrics.r2`); None where it is undefined."""
    from berthcli.fit.metrics import r2

    measured = np.asarray(measured, dtype=np.float64)
    if measured.size < 2:
        return None
    value = float(r2(measured, np.asarray(predicted, dtype=np.float64)))
    return None if math.isnan(value) else value


def _check_alpha(alpha: float) -> None:
    if not math.isfinite(alpha) or alpha < 0.0:
        raise BerthError(f"alpha: must be a finite number >= 0 s, got {alpha:g}")


def _contact(
    force: np.ndarray, pen: np.ndarray, share: float, where: str, clamp: str
) -> tuple[np.ndarray, np.ndarray, float]:
    """Masks (F_n above the force floor, and Δ > 0 too) and the absolute floor (N).

    Refuses a clamp whose force is zero at every sample.
    """
    peak = float(np.max(force)) if force.size else 0.0
    if not peak > 0.0:
        raise BerthError(
            f"{where}: clamp {clamp}: normal force fn_{clamp} is zero at every sample "
            "(the clamp never touches); nothing to fit"
        )
    floor = share * peak
    above = force > floor
    return above, above & (pen > 0.0), floor


def _no_contact(where: str, clamp: str, n: int, reasons: list[str]) -> BerthError:
    return BerthError(
        f"{where}: clamp {clamp}: no contact samples (of {n}: {', '.join(reasons)})"
    )


def ratio_fit(
    force: np.ndarray,
    pen: np.ndarray,
    pen_rate: np.ndarray,
    alpha: float,
    *,
    force_floor: float = DEFAULT_FORCE_FLOOR,
    denominator_floor: float = DEFAULT_DENOMINATOR_FLOOR,
    where: str = "trace",
    clamp: str = "sx",
) -> RatioFit:
    """The paper's fit: k_t = F_n / (Δ + αΔ̇) per sample (eq. 12), k = median, c = α k (eq. 11).

    The median is the robust central value: near first contact and separation Δ + αΔ̇ → 0 and a
    few k_t are wild even after the denominator floor; the mean is reported beside it. The
    force-fit R² compares F̂ = kΔ + cΔ̇ (eq. 10) with F_n over the used samples.
    """
    force, pen, pen_rate = _as_arrays(force, pen, pen_rate, where, clamp)
    _check_alpha(alpha)
    above, touching, f_floor = _contact(force, pen, force_floor, where, clamp)
    denom = pen + alpha * pen_rate
    scale = float(np.median(np.abs(denom[touching]))) if touching.any() else 0.0
    d_floor = denominator_floor * scale
    used = touching & (np.abs(denom) > d_floor)
    n_below_force = int(np.count_nonzero(~above))
    n_no_penetration = int(np.count_nonzero(above & ~touching))
    n_below_denominator = int(np.count_nonzero(touching & ~used))
    n_used = int(np.count_nonzero(used))
    if n_used == 0:
        raise _no_contact(where, clamp, force.size, [
            f"{n_below_force} with fn_{clamp} <= {force_floor:g} x peak",
            f"{n_no_penetration} with pen_{clamp} <= 0",
            f"{n_below_denominator} with |pen + alpha pen_rate| <= {denominator_floor:g} x median",
        ])  # fmt: skip
    with np.errstate(over="ignore", invalid="ignore"):  # k_t may overflow: see not_a_fit
        k_t = force[used] / denom[used]
        k = float(np.median(k_t))
        c = alpha * k
        q25, q75 = (float(v) for v in np.percentile(k_t, [25.0, 75.0]))
        k_mean = float(np.mean(k_t))
        r2 = r_squared(force[used], k * pen[used] + c * pen_rate[used])
    return RatioFit(
        alpha=float(alpha),
        k=k,
        c=c,
        k_mean=k_mean,
        k_q25=q25,
        k_q75=q75,
        k_min=float(np.min(k_t)),
        k_max=float(np.max(k_t)),
        n_used=n_used,
        n_below_force=n_below_force,
        n_no_penetration=n_no_penetration,
        n_below_denominator=n_below_denominator,
        r2_force=r2,
        force_floor=f_floor,
        denominator_floor=d_floor,
        used=used,
        k_samples=k_t,
    )


def least_squares_fit(
    force: np.ndarray,
    pen: np.ndarray,
    pen_rate: np.ndarray,
    *,
    force_floor: float = DEFAULT_FORCE_FLOOR,
    where: str = "trace",
    clamp: str = "sx",
) -> LeastSquaresFit:
    """Eq. (10) with k and c both free: linear least squares of F_n on (Δ, Δ̇), no intercept.

    Uses every sample above the force floor with Δ > 0 (there is no denominator to guard). The
    columns are scaled to unit norm before the solve (Δ ~ 1e-6 m and Δ̇ ~ 1e-5 m/s differ by
    orders of magnitude); nearly collinear columns (condition number above 1e12, e.g. a clamp at
    rest with Δ̇ = 0) are refused, since k and c are then not separable. The implied α = c/k.
    """
    force, pen, pen_rate = _as_arrays(force, pen, pen_rate, where, clamp)
    above, used, _ = _contact(force, pen, force_floor, where, clamp)
    n_used = int(np.count_nonzero(used))
    n_below_force = int(np.count_nonzero(~above))
    n_no_penetration = int(np.count_nonzero(above & ~used))
    if n_used == 0:
        raise _no_contact(where, clamp, force.size, [
            f"{n_below_force} with fn_{clamp} <= {force_floor:g} x peak",
            f"{n_no_penetration} with pen_{clamp} <= 0",
        ])  # fmt: skip
    if n_used < 2:
        raise BerthError(
            f"{where}: clamp {clamp}: --fit-alpha needs at least 2 contact samples, got {n_used}"
        )
    design = np.column_stack([pen[used], pen_rate[used]])
    norms = np.linalg.norm(design, axis=0)
    if not (norms > 0.0).all():
        column = f"pen_{clamp}" if norms[0] == 0.0 else f"pen_rate_{clamp}"
        raise BerthError(
            f"{where}: clamp {clamp}: --fit-alpha cannot separate k and c: {column} is zero at "
            "every contact sample"
        )
    scaled = design / norms
    sol, _, rank, sv = np.linalg.lstsq(scaled, force[used], rcond=None)
    if rank < 2 or sv[0] > MAX_CONDITION * sv[-1]:
        raise BerthError(
            f"{where}: clamp {clamp}: --fit-alpha cannot separate k and c: pen_{clamp} and "
            f"pen_rate_{clamp} are proportional over the contact samples"
        )
    k, c = (float(v) for v in sol / norms)
    return LeastSquaresFit(
        k=k,
        c=c,
        alpha=c / k if k != 0.0 else float("nan"),
        n_used=n_used,
        n_below_force=n_below_force,
        n_no_penetration=n_no_penetration,
        r2_force=r_squared(force[used], k * pen[used] + c * pen_rate[used]),
        used=used,
    )


def fit_contact(
    forces: np.ndarray,
    pens: np.ndarray,
    pen_rates: np.ndarray,
    alpha: float,
    *,
    fit_alpha: bool = False,
    force_floor: float = DEFAULT_FORCE_FLOOR,
    denominator_floor: float = DEFAULT_DENOMINATOR_FLOOR,
    where: str = "trace",
) -> ContactFit:
    """Fit both clamps (eq. 10-12). Arrays of shape (n, 2), columns sx, dx (as
    :meth:`berthcli.io.traces.Trace.normal_forces` and friends return them).

    The ratio fit with the fixed ``alpha`` is always done; with ``fit_alpha`` the least-squares
    fit of eq. (10) is done beside it and becomes the result's k and c.
    """
    if not (0.0 <= force_floor < 1.0):
        raise BerthError(f"force floor: must be in [0, 1) of the peak force, got {force_floor:g}")
    if not (0.0 <= denominator_floor < 1.0):
        raise BerthError(f"denominator floor: must be in [0, 1), got {denominator_floor:g}")
    _check_alpha(alpha)
    arrays = [np.asarray(a, dtype=np.float64) for a in (forces, pens, pen_rates)]
    for a in arrays:
        if a.ndim != 2 or a.shape[1] != len(CLAMPS):
            raise BerthError(f"{where}: expected (n, 2) clamp arrays (sx, dx), got {a.shape}")
    clamps: dict[str, ClampFit] = {}
    for j, clamp in enumerate(CLAMPS):
        f, d, r = (a[:, j] for a in arrays)
        ratio = ratio_fit(
            f, d, r, alpha, force_floor=force_floor, denominator_floor=denominator_floor,
            where=where, clamp=clamp,
        )  # fmt: skip
        lsq = None
        if fit_alpha:
            lsq = least_squares_fit(f, d, r, force_floor=force_floor, where=where, clamp=clamp)
        clamps[clamp] = ClampFit(clamp, ratio, lsq, f, d, r)
    return ContactFit(clamps, float(alpha), force_floor, denominator_floor)


MIN_FIT_SAMPLES = 3  # contact samples per clamp below which a fit of k (and c) is not a fit


def not_a_fit(fit: ContactFit) -> list[str]:
    """Why each clamp's fit, which passed :func:`refusal`, is still not a fit (empty when both
    are): fewer than 3 contact samples, or a force-fit R² below 0 (eq. (10) with the fitted k
    and c explains F_n worse than its mean does), or a non-finite alpha. ``berth fit-contact``
    warns and refuses ``--out`` then."""
    problems = []
    for clamp, cf in fit.clamps.items():
        q = cf.lsq if cf.lsq is not None else cf.ratio
        if q.n_used < MIN_FIT_SAMPLES:
            problems.append(f"clamp {clamp}: fitted from {q.n_used} contact sample(s), fewer "
                            f"than {MIN_FIT_SAMPLES}")
        elif q.r2_force is not None and q.r2_force < 0.0:
            problems.append(f"clamp {clamp}: R² of the force fit is {q.r2_force:.3g}, below 0 "
                            f"(eq. 10 explains fn_{clamp} worse than its mean)")
    if not problems and not math.isfinite(fit.alpha):
        problems.append(f"alpha = {fit.alpha} is not finite")
    return problems


def _as_arrays(
    force: np.ndarray, pen: np.ndarray, pen_rate: np.ndarray, where: str, clamp: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    out = tuple(np.asarray(a, dtype=np.float64) for a in (force, pen, pen_rate))
    n = out[0].shape
    if len(n) != 1 or any(a.shape != n for a in out):
        shapes = ", ".join(str(a.shape) for a in out)
        raise BerthError(f"{where}: clamp {clamp}: force, pen, pen_rate shapes differ: {shapes}")
    names = (f"fn_{clamp}", f"pen_{clamp}", f"pen_rate_{clamp}")
    for name, a in zip(names, out, strict=True):
        if not np.isfinite(a).all():
            raise BerthError(f"{where}: clamp {clamp}: {name} holds a value that is not finite")
    return out  # type: ignore[return-value]


# --------------------------------------------------------------------------------------------
# what physics allows of a fit
# --------------------------------------------------------------------------------------------
R2_FLOOR = -1.0  # a force fit with R² below this (RSS > 2 × the force's own variance) is refused


def _fits(fit: ContactFit) -> list[tuple[str, str, float, float, float | None]]:
    """(clamp, method, k, c, R²) of every fit the report shows: the result first."""
    rows = []
    for clamp in CLAMPS:
        cf = fit.clamps[clamp]
        q, r = cf.lsq, cf.ratio
        if q is not None:
            rows.append((clamp, "least-squares fit of eq. (10)", q.k, q.c, q.r2_force))
        rows.append((clamp, "ratio fit of eq. (12)", r.k, r.c, r.r2_force))
    return rows


def _rate_origin(clamp: str, derived: Mapping[str, Any]) -> str:
    """How the trace's pen_rate of ``clamp`` was made, from the importer's meta record."""
    d = derived.get(f"pen_rate_{clamp}")
    if not d:
        return f"pen_rate_{clamp} is the trace's own"
    r2 = d.get("r2_estimate")
    r2_text = "" if r2 is None else f", estimated R² {r2:.2f}"
    return (f"pen_rate_{clamp} was derived from {d.get('from', f'pen_{clamp}')} by Savitzky-Golay "
            f"(window {d.get('window_samples')}, order {d.get('polyorder')}{r2_text}; trace meta)")


def refusal(fit: ContactFit, derived: Mapping[str, Any], where: str = "trace") -> str | None:
    """Why the fit is no contact law, in one line, or None when it is one.

    Eq. (10) with k <= 0 or c < 0 makes the clamp push harder the further it opens (or the
    faster it separates): not a spring-damper. A value that is not finite, or a force fit with
    R² below -1, describes nothing. ``derived`` is the trace meta's ``derived`` record, used to
    say whether the penetration rates are measured or were derived at import.
    """
    for clamp, method, k, c, r2 in _fits(fit):
        origin = _rate_origin(clamp, derived)
        if not (math.isfinite(k) and math.isfinite(c)):
            return (f"{where}: the {method} of clamp {clamp} gives k = {k:.4g} N/m, c = {c:.4g} "
                    f"N s/m: not finite")
        if k <= 0.0:
            return (f"{where}: k_{clamp} = {k:.4g} N/m <= 0 from the {method}: the normal force "
                    f"does not rise with the penetration; is pen_{clamp} positive in contact?")
        if c < 0.0:
            fix = ("import with a measured rate, or use the ratio fit without --fit-alpha"
                   if f"pen_rate_{clamp}" in derived
                   else "use the ratio fit without --fit-alpha (c = alpha k, eq. 11)")
            return (f"{where}: c_{clamp} = {c:.4g} N s/m < 0 from the {method}: the normal force "
                    f"does not rise with the penetration rate; {origin} — {fix}")
        if r2 is not None and r2 < R2_FLOOR:
            return (f"{where}: clamp {clamp}: the {method} has a force R² of {r2:.3g} (< "
                    f"{R2_FLOOR:g}): k Δ + c Δ̇ misses fn_{clamp} by more than its own spread, "
                    f"so k and c describe nothing; {origin}")
    return None


def warnings(fit: ContactFit, derived: Mapping[str, Any]) -> list[str]:
    """Warnings on a fit that passed :func:`refusal`: a least-squares c resting on a derived
    rate whose estimated R² is below 0.9 (or unknown)."""
    from berthcli.signals.derivative import TRUSTED_R2

    out = []
    for clamp in CLAMPS:
        cf = fit.clamps[clamp]
        d = derived.get(f"pen_rate_{clamp}")
        r2 = d.get("r2_estimate") if d else None
        if cf.lsq is not None and d and (r2 is None or r2 < TRUSTED_R2):
            out.append(f"c_{clamp} = {cf.lsq.c:.4g} N s/m rests on {_rate_origin(clamp, derived)}:"
                       " treat it as uncertain")
    return out


def against_reference(fit: ContactFit, reference: Mapping[str, float]) -> dict[str, float]:
    """k of each clamp over the reference's (the scenario's [contact], the paper's Table 5):
    information for the report, not a check."""
    return {clamp: fit.clamps[clamp].k / reference[f"k_{clamp}"] for clamp in CLAMPS}
