"""Measure λ and A of a topography line by line, with the simulator's definitions.

Per line (levelled, steady part = the central 60 % of the scanned extent):

- λ: the sin²-tapered power spectrum's sub-bin peak at the fundamental
  (``wavelength_nm``), with the autocorrelation's first maximum
  (``wavelength_acf_nm``) beside it and choosing which spectral peak is the
  fundamental (see :mod:`._wavelength`). The simulator's λ is the mean slip
  spacing in the steady part; for ripples in steady state the two agree
  (tests/test_afm.py).
- A: half the mean ridge-to-trough corrugation, ridge by ridge, with fitted
  extrema (see :mod:`._amplitude`); ``amplitude_extreme_nm`` is half the
  highest ridge minus the lowest trough, the simulator's definition taken
  literally (more sensitive to noise). ``max_height_nm``: the mean ridge height
  above the line's levelled mean.
- rippled: the autocorrelation's first maximum reaches ``RIPPLE_ACF`` (0.5:
  the periodic part carries at least about half the variance of the line),
  the spectral and autocorrelation λ agree within ``RIPPLE_AGREE`` (10 %), the
  steady part holds at least three periods (lags searched up to a third of it)
  and at least two ridges and two troughs. An image is rippled when at least
  half its lines are.

Per image also the image observables of :mod:`rippljax.image_observables` (λ along the
fast axis from the 2-D spectrum's peak, the tapered RMS amplitude, the ripple
orientation, the adjacent-line correlation and the spectral peak's widths,
per image and per line), the definitions ``rippljax.raster`` reports for a
simulated image, computed here on the levelled image (JSON key
``image_observables``; every other key and number as before).

Per image: mean, standard deviation and standard error (std/√n) over the
rippled lines (all lines when the image is not rippled, where A falls back to
half the peak-to-valley of the lightly smoothed steady part). With a single
line the error is the within-line one: the standard error of the slope of
ridge position against ridge number for λ, of the fitted ridge and trough heights for A.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import arguments as arg
from ..image_observables import ImageObservables, observe_image
from ._amplitude import LOCATE_SMOOTH_PX, Extrema, fitted_extrema, gaussian_smooth
from ._errors import AfmFileError
from ._level import STEADY_TRIM, level, steady_columns
from ._topography import Topography
from ._wavelength import line_wavelength

MIN_STEADY_PX = 16
RIPPLE_ACF = 0.5
RIPPLE_AGREE = 0.1
#: the two ripple rules, as ``ripple_rule`` names them
PER_LINE, IMAGE_SPECTRUM = "per-line", "image spectrum"

METHOD = ("lambda: sin2-tapered power spectrum, sub-bin peak at the fundamental picked by the autocorrelation's "
          "first maximum; A: half the mean ridge-to-trough height, parabola-fitted extrema, per ripple; "
          "steady part: central 60 % of each line")


@dataclasses.dataclass(frozen=True)
class LineMeasurement:
    """One line: λ (nm) by the spectrum and by the autocorrelation, A (nm), extrema, the ripple decision."""

    wavelength_nm: float | None
    wavelength_acf_nm: float | None
    acf_peak: float
    amplitude_nm: float
    amplitude_extreme_nm: float | None
    max_height_nm: float | None
    rippled: bool
    extrema: Extrema | None
    wavelength_err_nm: float | None = None
    amplitude_err_nm: float | None = None


@dataclasses.dataclass(frozen=True)
class ImageMeasurement:
    """An image's λ and A (nm): means, spreads and standard errors over its lines, and the lines."""

    wavelength_nm: float | None
    wavelength_std_nm: float | None
    wavelength_err_nm: float | None
    wavelength_acf_nm: float | None
    amplitude_nm: float
    amplitude_std_nm: float | None
    amplitude_err_nm: float | None
    amplitude_extreme_nm: float | None
    max_height_nm: float | None
    rippled: bool
    n_lines: int
    n_rippled_lines: int
    error_basis: str
    pixel_nm: float
    line_length_nm: float
    steady_nm: tuple[float, float]
    lines: tuple[LineMeasurement, ...]
    levelled_nm: np.ndarray
    trim: float = STEADY_TRIM
    method: str = METHOD
    image_observables: ImageObservables | None = None
    ripple_rule: str = PER_LINE

    def summary(self) -> dict:
        """The JSON-ready fields (units in the keys)."""
        return {
            "wavelength_nm": self.wavelength_nm,
            "wavelength_err_nm": self.wavelength_err_nm,
            "wavelength_std_nm": self.wavelength_std_nm,
            "wavelength_acf_nm": self.wavelength_acf_nm,
            "amplitude_nm": self.amplitude_nm,
            "amplitude_err_nm": self.amplitude_err_nm,
            "amplitude_std_nm": self.amplitude_std_nm,
            "amplitude_extreme_nm": self.amplitude_extreme_nm,
            "max_height_nm": self.max_height_nm,
            "n_lines": self.n_lines,
            "n_rippled_lines": self.n_rippled_lines,
            "rippled": self.rippled,
            "ripple_rule": self.ripple_rule,
            "error_basis": self.error_basis,
            "pixel_nm": self.pixel_nm,
            "line_length_nm": self.line_length_nm,
            "steady_nm": list(self.steady_nm),
            "trim_fraction": self.trim,
            "method": self.method,
        } | ({} if self.image_observables is None else {"image_observables": self.image_observables.summary()})


def _sem(values):
    return float(np.std(values, ddof=1) / np.sqrt(len(values))) if len(values) > 1 else None


def _std(values):
    return float(np.std(values, ddof=1)) if len(values) > 1 else None


def _slope_err(positions):
    """Standard error of the slope of ridge position against ridge number (the mean spacing)."""
    if positions.size < 3:
        return None
    _, cov = np.polyfit(np.arange(positions.size), positions, 1, cov=True)
    return float(np.sqrt(cov[0, 0]))


def measure_line(y: np.ndarray, pixel_nm: float, steady: slice) -> LineMeasurement:
    """Measure one levelled line (heights nm, spacing ``pixel_nm``); ``steady``: its steady columns."""
    segment = y[steady]
    lam, lam_acf, r_peak = line_wavelength(segment, pixel_nm)
    extrema = None
    if lam is not None:
        extrema = fitted_extrema(y, lam / pixel_nm, steady)
    enough = extrema is not None and extrema.ridge_nm.size >= 2 and extrema.trough_nm.size >= 2
    agree = lam is not None and abs(lam / lam_acf - 1.0) <= RIPPLE_AGREE
    rippled = bool(r_peak >= RIPPLE_ACF and agree and enough)
    if not rippled:
        smooth = gaussian_smooth(y, LOCATE_SMOOTH_PX)[steady]
        return LineMeasurement(None, lam_acf, r_peak, float(0.5 * (smooth.max() - smooth.min())), None,
                               float(smooth.max()), False, extrema)
    ridges, troughs = extrema.ridge_nm, extrema.trough_nm
    lam_err = _slope_err(extrema.ridge_px * pixel_nm)
    amp_err = 0.5 * float(np.sqrt(np.var(ridges, ddof=1) / ridges.size + np.var(troughs, ddof=1) / troughs.size))
    return LineMeasurement(
        wavelength_nm=float(lam), wavelength_acf_nm=float(lam_acf), acf_peak=r_peak,
        amplitude_nm=float(0.5 * (ridges.mean() - troughs.mean())),
        amplitude_extreme_nm=float(0.5 * (ridges.max() - troughs.min())),
        max_height_nm=float(ridges.mean()), rippled=True, extrema=extrema,
        wavelength_err_nm=lam_err, amplitude_err_nm=amp_err,
    )


def _mean(values):
    return float(np.mean(values)) if len(values) else None


@arg.accepts("rippljax.afm.measure_image", topo=arg.Instance(("rippljax.afm._topography:Topography",)),
             axis=arg.Choice(("x", "y")), degree=arg.Whole(0, 9, optional=True), plane=arg.Flag(),
             trim=arg.Number(0.0, 0.5, hi_open=True))
def measure_image(topo: Topography, *, axis: str = "x", degree: int | None = 1, plane: bool = False,
                  trim: float = STEADY_TRIM) -> ImageMeasurement:
    """Level ``topo`` (lines along ``axis``) and measure every line; see the module notes."""
    topo = topo.along(axis)
    steady = steady_columns(topo.n_pixels, trim)
    if steady.stop - steady.start < MIN_STEADY_PX:
        raise AfmFileError(topo.source, f"lines of {topo.n_pixels} pixels along {axis} leave "
                                        f"{steady.stop - steady.start} in the steady part, too few to measure "
                                        f"(need {MIN_STEADY_PX})")
    levelled = level(topo.height_nm, degree=degree, plane=plane, trim=trim)
    lines = tuple(measure_line(row, topo.pixel_nm, steady) for row in levelled)
    good = [m for m in lines if m.rippled]
    rippled = 2 * len(good) >= len(lines)
    used = good if rippled else list(lines)
    lam = [m.wavelength_nm for m in good] if rippled else []
    amp = [m.amplitude_nm for m in used]
    if len(used) > 1:
        basis = f"standard error over {len(used)} lines (std/sqrt(n))"
        lam_err, amp_err = _sem(lam), _sem(amp)
    else:
        basis = ("one line: standard error of the slope of ridge position vs ridge number (lambda) "
                 "and of the fitted ridge/trough heights (A)")
        lam_err, amp_err = used[0].wavelength_err_nm, used[0].amplitude_err_nm
    extreme = [m.amplitude_extreme_nm for m in used if m.amplitude_extreme_nm is not None]
    measured = ImageMeasurement(
        wavelength_nm=_mean(lam), wavelength_std_nm=_std(lam) if rippled else None,
        wavelength_err_nm=lam_err if rippled else None,
        wavelength_acf_nm=_mean([m.wavelength_acf_nm for m in good]) if rippled else None,
        amplitude_nm=float(np.mean(amp)), amplitude_std_nm=_std(amp), amplitude_err_nm=amp_err,
        amplitude_extreme_nm=_mean(extreme), max_height_nm=_mean([m.max_height_nm for m in used]),
        rippled=bool(rippled), n_lines=len(lines), n_rippled_lines=len(good), error_basis=basis,
        pixel_nm=topo.pixel_nm, line_length_nm=(topo.n_pixels - 1) * topo.pixel_nm,
        steady_nm=(steady.start * topo.pixel_nm, (steady.stop - 1) * topo.pixel_nm),
        lines=lines, levelled_nm=levelled, trim=trim,
        image_observables=observe_image(levelled, topo.pixel_nm, topo.line_spacing_nm, trim=trim),
    )
    return measured if rippled or len(lines) < 2 else by_image_spectrum(measured)


@arg.accepts("rippljax.afm.by_image_spectrum", measured=arg.Instance(("rippljax.afm._measure:ImageMeasurement",)))
def by_image_spectrum(measured: ImageMeasurement) -> ImageMeasurement:
    """``measured`` decided by the image rule (see the module notes): rippled when the image's 2-D spectrum
    has a peak, λ and A then the image observables', with spreads and standard errors over the rows.

    Without a peak the image is not rippled and its amplitude stays the per-line fallback.
    """
    if measured.n_lines < 2:
        raise ValueError(f"measured: the image rule needs an image of several lines, got {measured.n_lines}")
    obs = measured.image_observables
    lam = float(np.asarray(obs.wavelength_nm, dtype=float))
    if not np.isfinite(lam):
        return dataclasses.replace(measured, rippled=False, wavelength_nm=None, wavelength_std_nm=None,
                                   wavelength_err_nm=None, wavelength_acf_nm=None, ripple_rule=IMAGE_SPECTRUM)
    row_lam = np.asarray(obs.row_wavelength_nm, dtype=float)
    row_lam = row_lam[np.isfinite(row_lam)]
    row_amp = np.asarray(obs.row_amplitude_nm, dtype=float)
    return dataclasses.replace(
        measured, rippled=True, ripple_rule=IMAGE_SPECTRUM,
        wavelength_nm=lam, wavelength_std_nm=_std(row_lam), wavelength_err_nm=_sem(row_lam), wavelength_acf_nm=None,
        amplitude_nm=float(np.asarray(obs.amplitude_nm, dtype=float)), amplitude_std_nm=_std(row_amp),
        amplitude_err_nm=_sem(row_amp),
        error_basis=(f"image observables: lambda from the 2-D spectrum's peak, A sqrt(2) x the tapered RMS height; "
                     f"standard errors over {len(row_amp)} rows' own values (std/sqrt(n))"),
    )
