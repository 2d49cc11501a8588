"""Observables of a height image: λ along the fast axis, A, the ripple orientation and their order.

One implementation for simulated images (:func:`rippljax.raster`: JAX arrays,
differentiable, ``jit``-able) and measured ones (``rippljax measure``, on the
levelled image: NumPy arrays, float64): the functions here take either and
compute with the matching array library, the same expressions.

An image is ``height`` (n_rows, n_cols): row m is scan line m (y = m·Δy),
columns run along the fast-scan axis (pixel p). Definitions:

- Steady part: the columns of each row in the central 60 % of its extent
  (:func:`rippljax.model.steady.steady_columns`, as ``rippljax measure`` and
  docs/model.md section 5), every row. Each row's steady segment detrended
  (offset and tilt by least squares, ``rippljax measure``'s default line
  levelling, so that a levelled image is left as it is and a simulated one is
  levelled the same way), minus its tapered mean, the taper sin²(πu), u from
  0 to 1 over the segment (the taper of ``rippljax measure``'s spectrum and of
  the simulator's smooth observables).
- ``amplitude_nm``: √2 × the tapered RMS height over the image,
  √(2 · mean over rows of each row's tapered variance): A for sinusoidal
  ripples, the image's version of ``smooth_amplitude_nm``
  (``row_amplitude_nm``: each row's).
- ``adjacent_correlation``: the order along the slow axis, the mean over
  adjacent rows of their tapered correlation coefficient
  Σw·y_m·y_{m+1} / √(Σw·y_m² · Σw·y_{m+1}²): 1 when every line carries the same
  ripples in the same place, about 0 for unrelated lines (``row_correlation``:
  each row with the one before, NaN for the first). Rows of a real image are
  also correlated by the tip's width: for lines of independent ripples imaged
  along their axes with a transverse Gaussian of half-width σ the expected
  value is about exp(−Δy²/(4σ²)).
- 2-D spectrum: the tapered rows, times a sin² taper across the rows (at
  (m + ½)/n_rows, never zero), zero-padded 4-fold along each axis (less for images of more than
  :data:`MAX_SPECTRUM` bins), |FFT2|².
  Its peak is the highest power at fast-axis frequencies of at least two
  cycles per segment, refined to sub-bin by a parabola through the log power
  along each axis.
- No ripples: the peak, and with it λ, the orientation and the widths, is NaN (null in JSON) when
  the image has no spectral peak worth the name: the tapered RMS height is below a noise floor
  (:data:`NOISE_FLOOR` float roundings of the image's largest height, steady part or not: a
  constant image, or one whose steady relief is rounding), the peak's power is less than :data:`PROMINENCE` · ln M times the mean
  power over the searched frequencies (M = n_rows · n/2 independent bins: the largest of M bins
  of noise is about ln M times their mean), or the relief is confined to a few columns of a
  mostly flat image (the participation ratio (Σe)²/(n·Σe²) of the columns' energies e below
  :data:`MIN_COVERAGE`: 2/3 for ripples across the image, 1/n for one rippled column).
- ``wavelength_nm``: 1/f_x of the peak, the ripple period along the fast axis
  (the lines' λ); ``row_wavelength_nm``: each row's own, the sub-bin peak of
  its tapered 16-fold zero-padded power spectrum (as ``rippljax measure``'s)
  within ±20 % of the image's f_x (NaN for every row when the image has no ripples).
- ``orientation_deg``: −atan2(f_y, f_x) of the peak, the angle of the ridges
  against the slow axis: 0 for ridges across the scan lines, positive when a
  ridge moves to +x as the line number grows (a ridge line x = x0 + y·tanθ).
- ``peak_width_fast``, ``peak_width_slow``: the RMS spread of the power about
  the peak along f_x and along f_y, within ±half the peak's f_x around it,
  relative to f_x: the spectral peak's width, the inverse of the ripples'
  coherence in periods. The tapers set a floor: an ideal pattern over n_x
  periods and n_y lines has about 0.3/n_x and 0.3·λ/(n_y·Δy); the box bounds them (a flat
  spectrum across it gives 0.5/√3 = 0.29).

Smooth in the heights: ``amplitude_nm``, ``adjacent_correlation`` and the
widths; the peak-based λ and orientation are smooth while the peak stays in
its bin (their sub-bin parabola moves continuously within it).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import arguments as arg
from .model.limits import PIXEL_NM_RANGE
from .model.steady import STEADY_START, steady_columns

STEADY_TRIM = STEADY_START
#: zero padding of the 2-D spectrum along each axis, and of each row's 1-D spectrum (as rippljax measure's)
PAD_2D = 4
PAD_ROW = 16
#: the row's peak is searched within ±this fraction of the image's fast-axis frequency
ROW_WINDOW = 0.2
#: the 2-D peak's width is measured within ±this fraction of its f_x around it
WIDTH_BOX = 0.5
#: lowest fast-axis frequency searched for the peak: cycles per steady segment
MIN_CYCLES = 2.0
#: ripples are measured only above this many float roundings (eps) of the image's largest height
NOISE_FLOOR = 1e3
#: the spectral peak must exceed this multiple of ln M times the mean power over the searched
#: frequencies, M the image's independent spectral bins (n_rows · n/2): the largest of M bins of
#: noise is about ln M times their mean
PROMINENCE = 3.0
#: the relief must spread over the columns: the participation ratio (Σe)²/(n Σe²) of the columns'
#: energies e (2/3 for a sinusoid across the image, 1/n for one rippled column) at least this
MIN_COVERAGE = 0.02
#: most bins of a padded spectrum (2-D, or all rows' 1-D ones together): the padding halves until it fits
#: (a 4096 x 4096 measured image would otherwise ask for 2 GB)
MAX_SPECTRUM = 1 << 23


class ImageObservables(NamedTuple):
    """The image observables (see the module notes); arrays, per row where named ``row_``."""

    wavelength_nm: object
    amplitude_nm: object
    orientation_deg: object
    adjacent_correlation: object
    peak_width_fast: object
    peak_width_slow: object
    row_wavelength_nm: object
    row_amplitude_nm: object
    row_correlation: object

    def summary(self, *, rows: bool = True) -> dict:
        """JSON-ready values (per-row lists with ``rows``); non-finite values as None."""
        out = {}
        for name, value in self._asdict().items():
            if name.startswith("row_"):
                if rows:
                    out[name] = [_number(v) for v in np.asarray(value, dtype=float).ravel()]
            else:
                out[name] = _number(value)
        return out


def _number(value):
    value = float(np.asarray(value, dtype=float))
    return value if np.isfinite(value) else None


def _xp(array):
    return np if isinstance(array, np.ndarray) else jnp


def _positive(xp, total):
    """``total``, or NaN where it is not positive (a flat image: no peak), without a division warning."""
    return xp.where(total > 0, total, np.nan)


def _has_peak(xp, heights, y, var, peak, search, band, dtype):
    """Whether the image has ripples to measure: relief above the noise floor, a spectral peak standing out
    of the spectrum as no peak of noise would, and relief spread over the columns, not confined to a few."""
    eps = float(np.finfo(dtype).eps)
    above_floor = xp.mean(var) > (NOISE_FLOOR * eps * xp.max(xp.abs(heights))) ** 2
    mean_power = xp.sum(xp.where(band[None, :], search, 0.0)) / (search.shape[0] * xp.sum(band))
    independent = max(y.shape[0] * y.shape[1] / 2.0, 2.0)
    prominent = peak > PROMINENCE * math.log(independent) * mean_power
    column = xp.sum(y * y, axis=0)
    spread = xp.sum(column) ** 2 / xp.maximum(column.size * xp.sum(column * column), np.finfo(dtype).tiny)
    return above_floor & prominent & (spread >= MIN_COVERAGE) & (peak > 0)


def _pow2(n: int) -> int:
    return 1 << int(np.ceil(np.log2(max(n, 1))))


def _vertex(xp, ym, y0, yp):
    """Offset in [−½, ½] bins of the vertex of the parabola through (−1, ym), (0, y0), (1, yp) (0: not a maximum)."""
    den = ym - 2.0 * y0 + yp
    ok = den < 0
    return xp.where(ok, xp.clip(0.5 * (ym - yp) / xp.where(ok, den, -1.0), -0.5, 0.5), 0.0)


def taper(xp, n: int, dtype):
    """sin²(πu), u from 0 to 1 over n points: the steady part's taper (as ``rippljax measure``'s)."""
    return xp.sin(np.pi * xp.linspace(0.0, 1.0, n, dtype=dtype)) ** 2


@arg.accepts(
    "rippljax.observe_image", height=arg.Image(),
    pixel_nm=arg.Number(*PIXEL_NM_RANGE, unit="nm"), line_spacing_nm=arg.Number(*PIXEL_NM_RANGE, unit="nm", optional=True),
    trim=arg.Number(0.0, 0.5, hi_open=True),
)
def observe_image(height, pixel_nm, line_spacing_nm=None, *, trim: float = STEADY_TRIM) -> ImageObservables:
    """The image observables of ``height`` (n_rows, n_cols) in nm (see the module notes).

    pixel_nm: the spacing along the rows (the fast axis); line_spacing_nm: the
    spacing of the rows (None: unknown; the orientation and the slow width are
    then NaN). NumPy in, NumPy out (float64); JAX in, JAX out (differentiable).
    """
    xp = _xp(height)
    h = xp.asarray(height)
    if h.ndim != 2:
        raise ValueError(f"height: expected an image (n_rows, n_cols), got shape {h.shape}")
    dtype = h.dtype if xp is jnp else np.float64
    h = h.astype(dtype)
    n_rows = h.shape[0]
    steady = steady_columns(h.shape[1], trim)
    seg = h[:, steady]
    n = seg.shape[1]
    if n < 8:
        raise ValueError(f"height: {n} columns in the steady part, too few for the image observables (need 8)")
    # each row detrended over its steady part (offset and tilt, least squares: rippljax measure's default
    # line levelling, so a levelled image is left as it is), then its tapered mean removed
    t = xp.arange(n, dtype=dtype) - 0.5 * (n - 1)
    seg = seg - xp.mean(seg, axis=1)[:, None]
    seg = seg - (xp.sum(seg * t, axis=1) / xp.sum(t * t))[:, None] * t[None, :]
    w = taper(xp, n, dtype)
    sw = xp.sum(w)
    y = seg - (xp.sum(seg * w, axis=1) / sw)[:, None]
    var = xp.sum(w * y * y, axis=1) / sw
    row_amplitude = xp.sqrt(2.0 * xp.maximum(var, 1e-30))
    amplitude = xp.sqrt(2.0 * xp.maximum(xp.mean(var), 1e-30))
    if n_rows > 1:
        cross = xp.sum(w * y[1:] * y[:-1], axis=1)
        corr = cross / xp.sqrt(xp.maximum(var[1:] * var[:-1], 1e-60) * sw * sw)
        row_corr = xp.concatenate([xp.full((1,), np.nan, dtype), corr])
        adjacent = xp.mean(corr)
    else:
        row_corr = xp.full((1,), np.nan, dtype)
        adjacent = xp.asarray(np.nan, dtype)

    # the 2-D spectrum and its peak (the padding reduced for very large images: at most MAX_SPECTRUM bins)
    pad = PAD_2D
    while pad > 1 and (pad * _pow2(n)) * (pad * _pow2(n_rows) if n_rows > 1 else 1) > MAX_SPECTRUM:
        pad //= 2
    nx = pad * _pow2(n)
    ny = pad * _pow2(n_rows) if n_rows > 1 else 1
    wy = xp.sin(np.pi * (xp.arange(n_rows, dtype=dtype) + 0.5) / n_rows) ** 2
    spec = xp.fft.rfft(y * w[None, :] * wy[:, None], n=nx, axis=1)
    if ny > 1:
        spec = xp.fft.fft(spec, n=ny, axis=0)
    power = xp.real(spec * xp.conj(spec)).astype(dtype)
    fx = xp.arange(nx // 2 + 1, dtype=dtype) / (nx * pixel_nm)
    fmin = MIN_CYCLES / (n * pixel_nm)
    search = xp.where((fx >= fmin)[None, :], power, -1.0)
    flat_index = xp.argmax(search.reshape(-1))
    iy, ix = flat_index // power.shape[1], flat_index % power.shape[1]
    ix = xp.clip(ix, 1, power.shape[1] - 2)
    log = xp.log(xp.maximum(power, 1e-300 if dtype == np.float64 else 1e-37))
    dfx = 1.0 / (nx * pixel_nm)
    fx0 = fx[ix] + _vertex(xp, log[iy, ix - 1], log[iy, ix], log[iy, ix + 1]) * dfx
    fx0 = xp.where(_has_peak(xp, h, y, var, power[iy, ix], search, fx >= fmin, dtype), fx0, np.nan)
    if ny > 1 and line_spacing_nm is not None:
        dfy = 1.0 / (ny * line_spacing_nm)
        ky = xp.where(iy < ny // 2 + ny % 2, iy, iy - ny)  # signed bin index
        fy0 = (ky + _vertex(xp, log[(iy - 1) % ny, ix], log[iy, ix], log[(iy + 1) % ny, ix])) * dfy
        orientation = -xp.degrees(xp.arctan2(fy0, fx0))
        fy = xp.fft.fftfreq(ny, d=line_spacing_nm).astype(dtype)
        box = (xp.abs(fx[None, :] - fx0) <= WIDTH_BOX * fx0) & (xp.abs(fy[:, None] - fy0) <= WIDTH_BOX * fx0)
        pw = xp.where(box, power, 0.0)
        total = _positive(xp, xp.sum(pw))
        mx = xp.sum(pw * fx[None, :]) / total
        my = xp.sum(pw * fy[:, None]) / total
        width_fast = xp.sqrt(xp.maximum(xp.sum(pw * (fx[None, :] - mx) ** 2) / total, 0.0)) / fx0
        width_slow = xp.sqrt(xp.maximum(xp.sum(pw * (fy[:, None] - my) ** 2) / total, 0.0)) / fx0
    else:
        orientation = width_slow = xp.asarray(np.nan, dtype)
        p1 = power[0]
        box = xp.abs(fx - fx0) <= WIDTH_BOX * fx0
        pw = xp.where(box, p1, 0.0)
        total = _positive(xp, xp.sum(pw))
        mx = xp.sum(pw * fx) / total
        width_fast = xp.sqrt(xp.maximum(xp.sum(pw * (fx - mx) ** 2) / total, 0.0)) / fx0

    # each row's own λ: its 1-D spectrum's peak near the image's
    pad = PAD_ROW
    while pad > 1 and n_rows * pad * _pow2(n) > MAX_SPECTRUM:
        pad //= 2
    nr = pad * _pow2(n)
    row_power = xp.abs(xp.fft.rfft(y * w[None, :], n=nr, axis=1)) ** 2
    fr = xp.arange(nr // 2 + 1, dtype=dtype) / (nr * pixel_nm)
    near = (fr >= fx0 * (1 - ROW_WINDOW)) & (fr <= fx0 * (1 + ROW_WINDOW))
    k = xp.clip(xp.argmax(xp.where(near[None, :], row_power, -1.0), axis=1), 1, nr // 2 - 1)
    rlog = xp.log(xp.maximum(row_power, 1e-300 if dtype == np.float64 else 1e-37))
    take = (lambda a, i: xp.take_along_axis(a, i[:, None], axis=1)[:, 0])
    fk = fr[k] + _vertex(xp, take(rlog, k - 1), take(rlog, k), take(rlog, k + 1)) / (nr * pixel_nm)
    fk = xp.where(xp.isnan(fx0), np.nan, fk)  # no image peak: no window to look in, no row λ either
    return ImageObservables(
        wavelength_nm=1.0 / fx0, amplitude_nm=amplitude, orientation_deg=orientation,
        adjacent_correlation=adjacent, peak_width_fast=width_fast, peak_width_slow=width_slow,
        row_wavelength_nm=1.0 / fk, row_amplitude_nm=row_amplitude, row_correlation=row_corr,
    )


#: :func:`observe_image` under ``jax.jit`` (``trim`` static; one compile per image shape).
jit_observe_image = jax.jit(observe_image, static_argnames=("trim",))
