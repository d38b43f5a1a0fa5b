"""What physics allows in an imported trace: a rate must be the slope of its position.

A unit slip (t in ms read as s, a velocity in mm/s read as m/s) multiplies a rate against the
slope of its position by a factor such as 1000 while every number stays finite, so
``berth import`` measures that factor on each pair (chaser_x, chaser_vx) ... (pen_sx,
pen_rate_sx). Integration rather than differentiation: x(t) is fitted as a + ρ ∫v dt (the
integral by the trapezoid rule, a and ρ by least squares), which noise in x does not bias and
noise in v barely moves. The factor F = 1/ρ says how many times the rate is the slope of the
position (1 for consistent data). A pair is judged only when the fit explains at least 90 % of
the position's variance over at least 10 samples: a position that does not resolve its motion
(a body at rest, a column rounded to a few digits) says nothing about units.

The balances that need the bodies' masses or a contact law, for every command where a trace
meets a scenario or a parameter file: :func:`momentum_drift` (contact and arm forces are
internal, so the total momentum of the three bodies keeps still: 2e-9 on the bundled traces),
:func:`force_balance` (the target is touched only by the clamps along x: m2 Δv2x = ∫(fn_sx −
fn_dx) dt, fitted as a rate pair is) and :func:`law_check` (a force against k·δ + c·δ̇).

Pure numerics; the importer and berthcli/io/physics.py turn the figures into messages.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

JUDGED_R2 = 0.9  # a pair's fit must explain this share of the position's variance
JUDGED_SAMPLES = 10  # ... over at least this many samples (two parameters fit 2 or 3 exactly)


@dataclass(frozen=True)
class RateCheck:
    """How a rate column compares with the slope of its position column."""

    rate: str
    position: str
    factor: float  # rate / slope of position; nan when the pair cannot be fitted
    r2: float  # share of the position's variance the scaled integral of the rate explains
    cov: float  # Σ (x − x̄)(V − V̄): the pooled ratio's numerator
    var: float  # Σ (V − V̄)²: its denominator
    samples: int

    @property
    def judged(self) -> bool:
        return bool(self.samples >= JUDGED_SAMPLES and self.r2 >= JUDGED_R2
                    and np.isfinite(self.factor) and self.factor > 0.0)


def rate_check(t: np.ndarray, position: np.ndarray, rate: np.ndarray, names: tuple[str, str]
               ) -> RateCheck:
    """Fit position = a + ρ ∫rate dt; F = 1/ρ. ``names`` = (position column, rate column)."""
    from scipy.integrate import cumulative_trapezoid

    x = np.asarray(position, dtype=np.float64)
    integral = cumulative_trapezoid(np.asarray(rate, dtype=np.float64), t, initial=0.0)
    xc = x - x.mean()
    vc = integral - integral.mean()
    var = float(vc @ vc)
    cov = float(xc @ vc)
    spread = float(xc @ xc)
    if not (var > 0.0 and spread > 0.0 and np.isfinite(var) and np.isfinite(spread)):
        return RateCheck(names[1], names[0], float("nan"), 0.0, 0.0, 0.0, x.size)
    rho = cov / var
    r2 = 1.0 - float(np.sum((xc - rho * vc) ** 2)) / spread
    factor = 1.0 / rho if rho != 0.0 else float("nan")
    return RateCheck(names[1], names[0], factor, r2, cov, var, x.size)


def pooled_factor(checks: list[RateCheck]) -> float:
    """The least-squares factor over the judged pairs together (the ratio of the summed
    cross-products), the robust figure for a slip every pair shares, such as the time unit."""
    judged = [c for c in checks if c.judged]
    var = sum(c.var for c in judged)
    cov = sum(c.cov for c in judged)
    return var / cov if cov > 0.0 else float("nan")


def times(factor: float) -> str:
    """1000 -> '1000×', 0.001 -> '1/1000 of': how many times one figure is another."""
    return f"{factor:.4g}×" if factor >= 1.0 else f"1/{1.0 / factor:.4g} of"


def contact_span(t: np.ndarray, forces: np.ndarray, floor: float) -> tuple[float, int] | None:
    """(t of the last − t of the first sample with a normal force above ``floor`` N, how many
    samples are above it); None when no sample is."""
    above = (np.asarray(forces) > floor).any(axis=1)
    if not above.any():
        return None
    idx = np.flatnonzero(above)
    return float(t[idx[-1]] - t[idx[0]]), int(idx.size)


# --------------------------------------------------------------------------------------------
# balances that need the bodies' masses or a contact law (the scenario's, a parameter file's)
# --------------------------------------------------------------------------------------------
MOMENTUM_REFUSE = 0.10  # a total momentum drifting by this share: the masses are not the trace's
MOMENTUM_WARN = 0.01  # ... by this share: warned (a centre-of-mass offset drifts a few 0.1 %)
LAW_REFUSE = 1.5  # the forces this many times off k·δ + c·δ̇ (either way), beyond 3 std errors
LAW_SIGMAS = 3.0
CONTACT_FLOOR = 0.01  # share of a clamp's peak normal force above which a sample is in contact


def momentum_drift(velocities: np.ndarray, masses: tuple[float, float, float]) -> float:
    """How far the total momentum P(t) = Σ m_b v_b(t) of the three bodies moves: max over t and
    axes of |P(t) − P(t0)| over max over t and axes of |P(t)|. Contact and arm forces are
    internal, so a trace's own masses give rounding (about 1e-9 on the bundled traces).

    ``velocities``: (n, 9), chaser, target, ee; x y z each. The denominator is at least a tenth
    of the bodies' summed |m_b v_b|, so that a trace whose total momentum is zero (its centre of
    mass at rest) is not judged by the rounding of that zero. NaN when nothing moves.
    """
    v = np.asarray(velocities, dtype=np.float64).reshape(-1, 3, 3)
    m = np.asarray(masses, dtype=np.float64)
    each = m[None, :, None] * v  # (n, body, axis)
    total = each.sum(axis=1)
    scale = max(float(np.abs(total).max()), 0.1 * float(np.abs(each).sum(axis=1).max()))
    if not scale > 0.0:
        return float("nan")
    return float(np.abs(total - total[0]).max()) / scale


def force_balance(t: np.ndarray, target_vx: np.ndarray, net_force: np.ndarray,
                  target_mass: float) -> RateCheck:
    """The target's x momentum against the impulse of the clamps, the only bodies that touch it
    along their normal x: m2 (v2x(t) − v2x(t0)) = ∫(fn_sx − fn_dx) dt. Fitted as
    :func:`rate_check` fits a position against its rate; ``factor`` is how many times the net
    clamp force is the target's rate of change of momentum (1 for consistent data; 1/1000 for
    forces in kN read as N). Judged as a rate pair is (R² >= 0.9 over >= 10 samples)."""
    momentum = float(target_mass) * np.asarray(target_vx, dtype=np.float64)
    return rate_check(t, momentum, net_force, ("target momentum", "fn_sx - fn_dx"))


@dataclass(frozen=True)
class LawCheck:
    """The trace's normal force of one clamp against k·δ + c·δ̇ of a given contact law on its
    own penetrations: F ≈ s (k δ + c δ̇), s by least squares over the contact samples."""

    clamp: str
    scale: float  # s; nan when not measurable
    stderr: float  # standard error of s
    samples: int  # contact samples used

    @property
    def judged(self) -> bool:
        return bool(self.samples >= JUDGED_SAMPLES and np.isfinite(self.scale)
                    and self.scale > 0.0 and np.isfinite(self.stderr))

    @property
    def refused(self) -> bool:
        """Off 1 by more than the fit's own error (3 standard errors) and by more than 1.5×
        either way: not this contact law, or a unit slip of the force or the penetration."""
        if not self.judged:
            return False
        off = abs(self.scale - 1.0)
        return bool(off > LAW_SIGMAS * self.stderr
                    and max(self.scale, 1.0 / self.scale) > LAW_REFUSE)


def law_check(clamp: str, force: np.ndarray, pen: np.ndarray, pen_rate: np.ndarray, k: float,
              c: float, floor: float = CONTACT_FLOOR) -> LawCheck:
    """:class:`LawCheck` over the samples with F above ``floor`` × the clamp's peak force and
    δ > 0 (fit-contact's selection): s = Σ F g / Σ g² with g = k δ + c δ̇, its standard error
    from the residuals (n − 1 degrees of freedom)."""
    f = np.asarray(force, dtype=np.float64)
    g = k * np.asarray(pen, dtype=np.float64) + c * np.asarray(pen_rate, dtype=np.float64)
    peak = float(f.max()) if f.size else 0.0
    use = (f > floor * peak) & (np.asarray(pen) > 0.0) if peak > 0.0 else np.zeros(f.size, bool)
    n = int(use.sum())
    gg = float(g[use] @ g[use]) if n else 0.0
    if n < 2 or not gg > 0.0:
        return LawCheck(clamp, float("nan"), float("nan"), n)
    s = float(f[use] @ g[use]) / gg
    residual = f[use] - s * g[use]
    stderr = float(np.sqrt(float(residual @ residual) / (n - 1) / gg))
    return LawCheck(clamp, s, stderr, n)
