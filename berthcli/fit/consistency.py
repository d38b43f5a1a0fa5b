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

Pure numerics; the importer turns the figures into messages (berthcli/io/importer.py).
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
