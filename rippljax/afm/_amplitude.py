"""A of one line: half the corrugation, averaged ripple by ripple, with fitted extrema.

Pixel noise biases a plain peak-to-valley upwards (it is the extreme of noisy
samples), and smoothing strong enough to suppress that noise also flattens
narrow features (a bump's pit is about σ wide, which can be a few pixels).
So each ridge and each trough is located on a lightly smoothed copy (Gaussian,
``LOCATE_SMOOTH_PX`` = 1 pixel, used only to locate) and its height is the
vertex of a least-squares parabola through the *raw* pixels around it, over
the contiguous pixels within ``FIT_FRACTION`` (30 %) of the
height of that extremum above (below) the line's median: noise averages out
over those pixels and a fitted vertex is not an extreme of noisy samples. The
window is at least 3 pixels and at most ±λ/4 wide. The vertex c0 − c1²/(4c2)
still carries a first-order noise bias Var(c1)/(4|c2|), which is removed with
Var(c1) from the line's pixel noise (estimated from the upper half of its
power spectrum, see ``pixel_noise_var``). Its accuracy on the simulator's
lines is measured by benchmarks/afm_accuracy.py.

Ridges are the local maxima of the smoothed line kept greedily from the
highest, at least λ/2 apart, and at least half as high (above the line's
median) as the median ridge; troughs likewise. A per line is half the
difference between the mean ridge height and the mean trough height over the
extrema in the steady part; for regular ripples this equals the simulator's
half peak-to-valley of the steady part (where every ripple has the same
height), and it is what an analyst averaging ripple by ripple reports.
"""

from __future__ import annotations

import dataclasses

import numpy as np

LOCATE_SMOOTH_PX = 1.0
FIT_FRACTION = 0.3


def gaussian_smooth(y: np.ndarray, sigma_px: float) -> np.ndarray:
    """``y`` convolved with a normalised Gaussian of ``sigma_px`` pixels (ends reflected)."""
    half = max(int(np.ceil(4 * sigma_px)), 1)
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma_px) ** 2)
    k /= k.sum()
    padded = np.pad(y, half, mode="reflect")
    return np.convolve(padded, k, mode="valid")


def _extrema(ys: np.ndarray, min_sep: int, lo: int, hi: int):
    """Indices in [lo, hi) of the smoothed line's maxima, greedy from the highest, ``min_sep`` apart."""
    k = np.arange(max(lo, 1), min(hi, ys.size - 1))
    cand = k[(ys[k] >= ys[k - 1]) & (ys[k] > ys[k + 1])]
    cand = cand[np.argsort(-ys[cand], kind="stable")]
    taken = []
    for c in cand:
        if all(abs(c - t) >= min_sep for t in taken):
            taken.append(int(c))
    taken = np.array(sorted(taken), dtype=int)
    if taken.size:
        base = np.median(ys[lo:hi])
        taken = taken[ys[taken] - base >= 0.5 * (np.median(ys[taken]) - base)]
    return taken


def pixel_noise_var(y: np.ndarray) -> float:
    """Variance (nm²) of white pixel noise in ``y``: the median of its sin²-tapered periodogram over the
    upper half of the band (0.25 to 0.5 cycles per pixel), where ripples carry little power, divided by
    ln 2 (the median of an exponential variate) and by the taper's Σw²."""
    if y.size < 16:
        return 0.0
    w = np.sin(np.pi * np.linspace(0.0, 1.0, y.size)) ** 2
    power = np.abs(np.fft.rfft((y - np.sum(w * y) / np.sum(w)) * w)) ** 2
    upper = power[int(np.ceil(0.5 * (power.size - 1))):]
    return float(np.median(upper) / (np.log(2.0) * np.sum(w * w)))


def _vertex(y, ys, i, base, max_half, noise_var):
    """Vertex height and position (pixels) of a parabola through the raw pixels around maximum ``i``."""
    level = ys[i] - FIT_FRACTION * (ys[i] - base)
    a = i
    while a > 0 and i - a < max_half and ys[a - 1] >= level:
        a -= 1
    b = i
    while b < y.size - 1 and b - i < max_half and ys[b + 1] >= level:
        b += 1
    a, b = min(a, max(i - 1, 0)), max(b, min(i + 1, y.size - 1))
    t = np.arange(a, b + 1, dtype=float) - i
    design = np.column_stack([np.ones_like(t), t, t * t])
    c0, c1, c2 = np.linalg.lstsq(design, y[a:b + 1], rcond=None)[0]
    if c2 < 0:
        t_star = -c1 / (2 * c2)
        if t[0] <= t_star <= t[-1]:
            # the vertex c0 - c1²/(4 c2) is biased upwards by the noise in c1, by Var(c1)/(4|c2|):
            # remove that first-order bias, Var(c1) from the line's pixel noise
            var_c1 = noise_var * float(np.linalg.inv(design.T @ design)[1, 1])
            return float(c0 - (c1 * c1 - var_c1) / (4 * c2)), i + float(t_star)
    return float(c0), float(i)


@dataclasses.dataclass(frozen=True)
class Extrema:
    """Fitted ridges and troughs of one line: positions in pixels, heights in nm."""

    ridge_px: np.ndarray
    ridge_nm: np.ndarray
    trough_px: np.ndarray
    trough_nm: np.ndarray


def fitted_extrema(y: np.ndarray, wavelength_px: float, steady: slice) -> Extrema:
    """Ridges and troughs of the levelled line ``y`` whose positions lie in ``steady``."""
    ys = gaussian_smooth(y, LOCATE_SMOOTH_PX)
    lo, hi = steady.start, steady.stop
    min_sep = max(int(round(0.5 * wavelength_px)), 1)
    max_half = max(int(np.floor(0.25 * wavelength_px)), 1)
    ridges = _extrema(ys, min_sep, lo, hi)
    troughs = _extrema(-ys, min_sep, lo, hi)
    if ridges.size == 0 or troughs.size == 0:
        empty = np.zeros(0)
        return Extrema(empty, empty, empty, empty)
    base = float(np.median(ys[lo:hi]))
    noise_var = pixel_noise_var(y[lo:hi])
    r = [_vertex(y, ys, i, base, max_half, noise_var) for i in ridges]
    t = [_vertex(-y, -ys, i, -base, max_half, noise_var) for i in troughs]
    return Extrema(
        ridge_px=np.array([p for _, p in r]), ridge_nm=np.array([h for h, _ in r]),
        trough_px=np.array([p for _, p in t]), trough_nm=-np.array([h for h, _ in t]),
    )
