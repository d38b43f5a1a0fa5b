"""Goodness of fit: R² per channel (paper Section 4, "r") and the calibration objective.

The metrics and the objective are described in docs/validation.md.

Channels are the columns of the LPM state along a trace: 9 displacements (chaser, target, ee;
x y z) then 9 velocities. Pure functions over arrays.
"""

from __future__ import annotations

import numpy as np

N_CHANNELS = 18
POSITIONS = slice(0, 9)
VELOCITIES = slice(9, 18)
NORMALISE = ("none", "variance", "group")
CHANNELS = ("all", "positions")
# A channel whose variance is below this fraction of its mean square is constant to rounding
# (e.g. the target's x velocity, which eq. (7) keeps constant): R² is undefined there.
ZERO_VARIANCE = 1e-24


def r2(reference: np.ndarray, model: np.ndarray) -> np.ndarray:
    """R² = 1 - RSS/TSS per column (paper Section 4); NaN where the reference has no variance.

    NaN means undefined (reported as null / "—"), never a fake 1 or a division error.
    """
    reference = np.asarray(reference, dtype=np.float64)
    model = np.asarray(model, dtype=np.float64)
    if reference.ndim == 1:
        return r2(reference[:, None], model[:, None])[0]
    rss = ((reference - model) ** 2).sum(axis=0)
    centred = reference - reference.mean(axis=0)
    tss = (centred**2).sum(axis=0)
    scale = (reference**2).sum(axis=0)
    defined = tss > ZERO_VARIANCE * scale
    out = np.full(reference.shape[1], np.nan)
    out[defined] = 1.0 - rss[defined] / tss[defined]
    return out


def mean_defined(values: np.ndarray) -> float | None:
    """Mean of the defined (non-NaN) values, or None when there are none."""
    values = np.asarray(values, dtype=np.float64)
    ok = ~np.isnan(values)
    return float(values[ok].mean()) if ok.any() else None


def objective_weights(reference: np.ndarray, normalise: str, channels: str) -> np.ndarray:
    """Per-channel weights w so that cost = sum_c w_c * mean_t (model_c - reference_c)^2.

    - ``none``: the paper's plain MSE over the channels (velocities ~1e-3 m/s then swamp
      positions ~1e-5 m);
    - ``variance``: MSE_c / var_c averaged over channels, the mean of 1 - R² (channels without
      variance are left out);
    - ``group``: positions over their mean variance, velocities over theirs, the two groups
      weighing alike and channels within a group by absolute error.

    ``channels = "positions"`` keeps the 9 displacement channels only.
    """
    if normalise not in NORMALISE:
        raise ValueError(f"normalise must be one of {NORMALISE}")
    if channels not in CHANNELS:
        raise ValueError(f"channels must be one of {CHANNELS}")
    reference = np.asarray(reference, dtype=np.float64)
    var = reference.var(axis=0)
    scale = (reference**2).mean(axis=0)
    used = np.ones(N_CHANNELS, dtype=bool)
    if channels == "positions":
        used[VELOCITIES] = False
    w = np.zeros(N_CHANNELS)
    if normalise == "none":
        w[used] = 1.0 / used.sum()
    elif normalise == "variance":
        ok = used & (var > ZERO_VARIANCE * scale)
        w[ok] = 1.0 / (ok.sum() * var[ok])
    else:
        groups = [POSITIONS] if channels == "positions" else [POSITIONS, VELOCITIES]
        for g in groups:
            idx = np.arange(N_CHANNELS)[g]
            w[idx] = 1.0 / (len(groups) * var[idx].sum())
    return w


def weighted_cost(model: np.ndarray, reference: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """sum_c w_c mean_t (model - reference)^2; ``model`` may carry leading batch axes."""
    err = (np.asarray(model) - reference) ** 2
    return err.mean(axis=-2) @ weights


# --------------------------------------------------------------------------------------------
# Deformation coordinates: what the LPM exists to capture, not the rigid drift of the whole
# --------------------------------------------------------------------------------------------
DEFORMATION_NAMES = tuple(f"{part} {axis}" for part in ("arm deflection", "grasp motion")
                          for axis in "xyz")
MIN_RANGE = 1e-6  # m: a deformation channel whose reference range is smaller is shown, not scored


def deformation(states: np.ndarray) -> np.ndarray:
    """Arm deflection q3 - q1 (end-effector relative to chaser) and grasp motion q2 - q3
    (target relative to end-effector), x y z each: (..., n, 6) from trace channels (..., n, 18)
    (displacements of chaser, target, ee, then velocities)."""
    q1, q2, q3 = states[..., 0:3], states[..., 3:6], states[..., 6:9]
    return np.concatenate([q3 - q1, q2 - q3], axis=-1)


def nrmse(reference: np.ndarray, model: np.ndarray) -> np.ndarray:
    """RMS error over the reference's range (max - min), per column; NaN where the range is
    zero."""
    reference = np.asarray(reference, dtype=np.float64)
    err = np.sqrt(((np.asarray(model, dtype=np.float64) - reference) ** 2).mean(axis=0))
    span = np.ptp(reference, axis=0)
    out = np.full(reference.shape[1], np.nan)
    ok = span > 0
    out[ok] = err[ok] / span[ok]
    return out


def deformation_scores(reference: np.ndarray, model: np.ndarray) -> dict[str, np.ndarray]:
    """R², NRMSE and reference range (m) of the 6 deformation channels of two runs' trace
    channels, and which are scored (range at least :data:`MIN_RANGE`)."""
    ref, lpm = deformation(reference), deformation(model)
    span = np.ptp(ref, axis=0)
    return {"r2": r2(ref, lpm), "nrmse": nrmse(ref, lpm), "range": span,
            "scored": span >= MIN_RANGE}
