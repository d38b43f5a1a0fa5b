"""Savitzky-Golay differentiation with the window and order chosen from the data.

``berth import`` derives a missing penetration rate Δ̇ (eq. 10 needs it) from the sampled
penetration Δ. A fixed window is wrong for some data: the bundled MuJoCo traces carry a
~2.5 kHz contact oscillation sampled at 10 kHz (4 samples a period), which an 11-sample window
averages away (R² of the derived rate −0.23), while a noisy export needs a wide window. So the
window and polynomial order are the ones that minimise an estimate of the derivative's
mean-square error, made from the data's own spectrum:

1. remove the least-squares line from Δ and take its orthonormal DCT-II (the even extension
   has no jump at the ends, so the spectrum does not leak as an FFT's would, and no taper
   hides the start of the trace, where the oscillation is largest);
2. white-noise floor: σ² = median of the squared coefficients over the top quarter of the
   band (0.75 to 1 × Nyquist) / 0.4549 (the median of χ²₁); a signal peak in that band does
   not move a median;
3. the signal spectrum S_k = c_k² − σ² (unbiased, not clipped) gives the signal's
   autocovariance R(m) = Σ S_k cos(ω_k m) / n, its cross-covariance with the derivative
   Σ S_k ω_k sin(ω_k m) / n and the derivative's variance V = Σ S_k ω_k² / n;
4. for each candidate filter g (the interior one and the one-sided edge filters of scipy's
   ``mode="interp"``) the error variance of Σ g_j Δ_{i+j} against Δ̇_i is the quadratic form of
   g with those covariances (clipped at 0) plus σ² Σ g_j²; the candidate's MSE is its average
   over the trace, edges included.

The estimated R² of the derived rate is 1 − MSE / V. Candidates: odd windows 3 to
min(101, n/4) samples, orders 1, 3, 5, 7 (an even order has the same centre derivative as the
odd order below it). The edge filters are built here from the fitted polynomial (scipy's
``savgol_coeffs(pos=...)`` loses precision at 101 samples, order 7; ``savgol_filter`` does not).

Measured on the bundled traces with the true rates removed: windows 7/5 (25 ms traces) and 9/7
(0.5 s), R² 0.983 to 0.995 against MuJoCo's own rates (the fixed 11/3: −0.17 to −0.23). With
seeded white noise of 1e-11 to 3e-10 m added to Δ (up to its oscillation's amplitude), 3 to 6
seeds each: the median loss against the best candidate in hindsight is 0.004 in R²; wherever the
measured R² is >= 0.9 the estimate is within 0.03 of it (121 cases); below, where noise
dominates, it scatters and can be optimistic (measured 0.83 to 0.89 were estimated 0.90 to
0.94 in 10 of 192 cases). Pure numerics: arrays in, a frozen dataclass out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ORDERS = (1, 3, 5, 7)
MAX_ORDER = max(ORDERS)  # the highest order compared, and the highest a map may give
MAX_WINDOW = 101  # samples: the widest window compared, and the widest a map may give
MIN_SAMPLES = 16  # below this the top quarter of the band is too few bins to measure noise
MEDIAN_CHI2_1 = 0.4549364231195724  # median of chi-squared with one degree of freedom
NOISE_BAND = 0.75  # share of the Nyquist frequency above which the spectrum is taken as noise
TRUSTED_R2 = 0.9  # a derivative with a lower estimated R² is not to be trusted (warned about)
LINE_TO_ROUNDING = 1e3  # residual from a line within this many ulps of the data: a line


@dataclass(frozen=True)
class Smoothness:
    """The chosen (or given) filter and what the data say about its accuracy (SI units)."""

    window: int  # samples, odd
    polyorder: int
    candidates: int  # filters compared (1 when the map fixed both)
    noise: float | None  # m (units of the signal), white-noise sigma of the samples
    rms_error: float | None  # units/s, estimated rms error of the derivative
    rate_rms: float | None  # units/s, estimated rms of the true derivative about its mean
    r2: float | None  # estimated R² of the derivative against the true one (None: no signal)


def candidates(n: int, window: int | None = None, polyorder: int | None = None
               ) -> list[tuple[int, int]]:
    """(window, order) pairs compared for n >= 3 samples, smallest window first; a given
    ``window`` (clipped to the longest odd window that fits) or ``polyorder`` is kept."""
    longest = n if n % 2 else n - 1
    if window is not None:
        windows = [min(window, longest)]
    else:
        shortest = 3 if polyorder is None else polyorder + 1 + polyorder % 2  # odd, > order
        top = min(MAX_WINDOW, n // 4, longest)
        windows = list(range(shortest, top + 1, 2)) or [min(shortest, longest)]
    if polyorder is not None:  # clipped like the window, to what the samples allow
        return [(w, min(polyorder, w - 1)) for w in windows]
    return [(w, o) for w in windows for o in ORDERS if o < w]


def _detrended(y: np.ndarray) -> np.ndarray:
    """y minus its least-squares line."""
    x = np.arange(y.size, dtype=np.float64)
    design = np.column_stack([np.ones(y.size), x - x.mean()])
    return y - design @ np.linalg.lstsq(design, y, rcond=None)[0]


def _spectrum(resid: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(signal spectrum S_k, frequencies ω_k in rad/sample, noise variance σ²) of a detrended
    signal."""
    from scipy.fft import dct

    n = resid.size
    x = np.arange(n, dtype=np.float64)
    power = dct(resid, type=2, norm="ortho") ** 2
    omega = np.pi * x / n
    sigma2 = float(np.median(power[omega >= NOISE_BAND * np.pi])) / MEDIAN_CHI2_1
    return power - sigma2, omega, sigma2


def _filters(w: int, o: int) -> np.ndarray:
    """Rows q = 0..w//2: the weights over window samples 0..w-1 giving the derivative at sample
    q of the order-o least-squares polynomial (row w//2 is the centre filter, the rows above it
    the one-sided edge filters of ``savgol_filter(mode="interp")``), per sample step."""
    h = w // 2
    u = (np.arange(w) - h) / max(h, 1)  # in [-1, 1]: a well-conditioned Vandermonde matrix
    fit = np.linalg.pinv(np.vander(u, o + 1, increasing=True))  # polynomial coefficients
    powers = np.arange(o + 1)
    at = u[: h + 1, None] ** np.maximum(powers - 1, 0) * powers  # d/du of u^p at rows q
    return at @ fit / max(h, 1)


def estimate(y: np.ndarray, window: int | None = None, polyorder: int | None = None,
             dt: float = 1.0) -> Smoothness:
    """The Savitzky-Golay (window, order) of least estimated derivative MSE for samples y at
    step dt; a given ``window`` / ``polyorder`` is kept. Needs >= 3 samples; below 16 the
    noise cannot be measured and the (smallest) candidate is returned without figures. Samples
    on a straight line to rounding (a constant penetration) give R² 1: the slope is exact."""
    y = np.asarray(y, dtype=np.float64)
    n = y.size
    cands = candidates(n, window, polyorder)
    if n < MIN_SAMPLES:
        w, o = cands[0]
        return Smoothness(w, o, len(cands), None, None, None, None)
    resid = _detrended(y)
    scale = float(np.max(np.abs(resid)))
    if scale <= LINE_TO_ROUNDING * np.finfo(np.float64).eps * float(np.max(np.abs(y))):
        w, o = cands[0]  # a straight line to rounding: every candidate's derivative is exact
        return Smoothness(w, o, len(cands), 0.0, 0.0, 0.0, 1.0)
    spec, omega, sigma2 = _spectrum(resid / scale)  # scaled: sums well inside float range
    lags = np.arange(max(w for w, _ in cands))
    acov = np.cos(np.outer(lags, omega)) @ spec / n
    xcov = np.sin(np.outer(lags, omega)) @ (spec * omega) / n
    var_d = float(spec @ omega**2) / n
    best: tuple[float, int, int] | None = None
    for w, o in cands:
        h = w // 2
        g = _filters(w, o)
        pos = np.arange(w)
        toeplitz = acov[np.abs(pos[:, None] - pos[None, :])]
        shift = pos[None, :] - pos[: h + 1, None]  # sample a relative to the evaluated one q
        cross = np.sign(shift) * xcov[np.abs(shift)]
        signal = np.sum((g @ toeplitz) * g, axis=1) - 2.0 * np.sum(g * cross, axis=1) + var_d
        per_sample = np.maximum(signal, 0.0) + sigma2 * np.sum(g * g, axis=1)
        mse = float((n - 2 * h) * per_sample[h] + 2.0 * per_sample[:h].sum()) / n
        if best is None or mse < best[0]:
            best = (mse, w, o)
    assert best is not None
    mse, w, o = best
    per_s = scale / dt
    r2 = 1.0 - mse / var_d if var_d > 0.0 else None
    return Smoothness(
        window=w, polyorder=o, candidates=len(cands), noise=math.sqrt(sigma2) * scale,
        rms_error=math.sqrt(mse) * per_s,
        rate_rms=math.sqrt(var_d) * per_s if var_d > 0.0 else 0.0, r2=r2,
    )


def derivative(y: np.ndarray, dt: float, window: int, polyorder: int) -> np.ndarray:
    """dy/dt by Savitzky-Golay (scipy ``savgol_filter``, ``deriv=1``, ``mode="interp"``)."""
    from scipy.signal import savgol_filter

    return savgol_filter(np.asarray(y, dtype=np.float64), window, polyorder, deriv=1, delta=dt,
                         mode="interp")
