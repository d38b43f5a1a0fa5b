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
   g with those covariances plus σ² Σ g_j²; the candidate's MSE is its average over the trace.

The estimated R² of the derived rate is 1 − MSE / V. Candidates: odd windows 3 to
min(101, n/4) samples, orders 1, 3, 5, 7 (an even order has the same centre derivative as the
odd order below it). Measured on the bundled traces, with the true rates removed: R² 0.979 to
0.995 (the fixed 11/3: −0.17 to −0.23); with seeded white noise of 1e-10 m added to Δ (a
quarter of its oscillation), the choice stays within 0.05 of the best candidate's R².
Pure numerics: arrays in, a frozen dataclass out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ORDERS = (1, 3, 5, 7)
MAX_WINDOW = 101  # samples
MIN_SAMPLES = 16  # below this the top quarter of the band is too few bins to measure noise
MEDIAN_CHI2_1 = 0.4549364231195724  # median of chi-squared with one degree of freedom
NOISE_BAND = 0.75  # share of the Nyquist frequency above which the spectrum is taken as noise
TRUSTED_R2 = 0.9  # a derivative with a lower estimated R² is not to be trusted (warned about)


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


def _spectrum(y: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(signal spectrum S_k, frequencies ω_k in rad/sample, noise variance σ²) of y."""
    from scipy.fft import dct

    n = y.size
    x = np.arange(n, dtype=np.float64)
    design = np.column_stack([np.ones(n), x - x.mean()])
    resid = y - design @ np.linalg.lstsq(design, y, rcond=None)[0]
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
    noise cannot be measured and the (smallest) candidate is returned without figures."""
    y = np.asarray(y, dtype=np.float64)
    n = y.size
    cands = candidates(n, window, polyorder)
    if n < MIN_SAMPLES:
        w, o = cands[0]
        return Smoothness(w, o, len(cands), None, None, None, None)
    scale = float(np.max(np.abs(y - y.mean()))) or 1.0  # keeps the sums well inside float range
    spec, omega, sigma2 = _spectrum(y / scale)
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
