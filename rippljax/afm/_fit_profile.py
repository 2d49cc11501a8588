"""``rippljax fit-profile`` on a measured image: the phase-free line statistics measured here, the fit in
:mod:`fitting.profile`.

This module only measures: :func:`profile_data` turns a levelled, measured image
(:class:`~._measure.ImageMeasurement`) into the per-line statistics the fit
compares (λ and the height distribution at fixed heights over whole periods of
the steady part, and the pixel noise), as a :class:`fitting.profile.ProfileData`
of plain arrays. :func:`fit_profile` hands them to
:func:`fitting.profile.fit_profile_data`, which owns the model (the simulator),
the optimiser, the errors and the identifiability (docs/sections/afm.md).
"""

from __future__ import annotations

import math

import numpy as np

from fitting.models import canonical_fixes
from fitting.profile import PARAMETERS, QUANTILES, ProfileData, canonical, fit_profile_data
from fitting.result import FitResult

from ._level import steady_columns
from ._measure import ImageMeasurement

#: the result of :func:`fit_profile`: the fitting layer's one result type
ProfileFit = FitResult

__all__ = ["PARAMETERS", "QUANTILES", "ProfileData", "ProfileFit", "canonical", "fit_profile", "profile_data",
           "whole_periods"]


def fit_profile(m: ImageMeasurement, *, v_um_s: float, fix: dict | None = None, pileup: str = "1d",
                degree: int = 1, max_iter: int = 15, solver=None, source: str = "") -> FitResult:
    """Fit the simulator to the rippled lines of ``m`` (levelled with polynomial ``degree``).

    The statistics are :func:`profile_data`; the fit is :func:`fitting.profile.fit_profile_data`.
    ValueError (one line) for an image without ripples or bad parameters.
    """
    fixed = canonical_fixes(fix, canonical)
    if not m.rippled or m.wavelength_nm is None:
        raise ValueError(f"{source or 'profile'}: no ripples detected ({m.n_rippled_lines}/{m.n_lines} lines "
                         "rippled); fit-profile fits the simulator to rippled lines")
    return fit_profile_data(profile_data(m, degree), v_um_s=v_um_s, fix=fixed, pileup=pileup, max_iter=max_iter,
                            solver=solver, source=source)


def profile_data(m: ImageMeasurement, degree: int) -> ProfileData:
    """The statistics the fit compares, from a measured (levelled) image."""
    n_px = m.levelled_nm.shape[1]
    steady = steady_columns(n_px, m.trim)
    window = whole_periods(m.steady_nm, m.wavelength_nm)
    x = np.arange(n_px) * m.pixel_nm
    inside = (x >= window[0] - 1e-9) & (x <= window[1] + 1e-9)
    rows = [i for i, line in enumerate(m.lines) if line.rippled]
    levels = np.quantile(m.levelled_nm[np.ix_(rows, np.flatnonzero(inside))], QUANTILES)
    stats, upper = [], []
    for i in rows:
        y = m.levelled_nm[i, inside]
        cdf = np.mean(y[None, :] <= levels[:, None], axis=1)
        stats.append(np.concatenate([[m.lines[i].wavelength_nm], cdf]))
        upper.append(_upper_band(m.levelled_nm[i, steady]))
    # pixel noise: the median of every line's normalised upper-band periodogram together, / ln 2
    noise_var = float(np.median(np.concatenate(upper)) / np.log(2.0)) if upper else 0.0
    amps = [m.lines[i].amplitude_nm for i in rows]
    median_row = rows[int(np.argsort(amps)[len(amps) // 2])]
    return ProfileData(
        stats=np.asarray(stats), noise_nm=math.sqrt(max(noise_var, 0.0)), levels_nm=levels, line_length_nm=m.line_length_nm,
        pixel_nm=m.pixel_nm, trim=m.trim, degree=degree, wavelength_nm=float(m.wavelength_nm),
        amplitude_nm=float(m.amplitude_nm), wavelength_err_nm=m.wavelength_err_nm,
        single_line_lambda_err_nm=m.lines[rows[0]].wavelength_err_nm if len(rows) == 1 else None,
        median_line=np.asarray(m.levelled_nm[median_row], float), window_nm=window,
    )


def _upper_band(y):
    """sin²-tapered periodogram of y over 0.25–0.5 cycles/pixel divided by the taper's Σw² (white noise:
    exponential values of mean σ²), as in :func:`._amplitude.pixel_noise_var`."""
    w = np.sin(np.pi * np.linspace(0.0, 1.0, y.size)) ** 2
    power = np.abs(np.fft.rfft((y - np.sum(w * y) / np.sum(w)) * w)) ** 2
    return power[int(np.ceil(0.5 * (power.size - 1))):] / np.sum(w * w)


def whole_periods(steady_nm, wavelength_nm):
    """The centred sub-window of the steady part holding a whole number of wavelengths (nm, nm).

    Heights sampled over whole periods have a distribution that does not depend on where the ripples sit in
    the window; over a window with a fraction of a period left over it does (a few per cent for bumps,
    where the steady part holds about five)."""
    lo, hi = steady_nm
    n = max(1, int(math.floor((hi - lo) / wavelength_nm)))
    c = 0.5 * (lo + hi)
    return (c - 0.5 * n * wavelength_nm, c + 0.5 * n * wavelength_nm)
