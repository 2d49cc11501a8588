"""λ of one line: the autocorrelation's first maximum and the tapered power spectrum's peak.

- Autocorrelation: unbiased estimate (each lag divided by its overlap) of the
  mean-free steady segment, normalised to 1 at lag 0, at lags up to a third of
  the segment (at least three periods). λ_acf is its first local maximum after
  the first zero crossing that reaches half the highest value beyond that
  crossing (a bump train's side lobes, from the pile-pit-pile shape inside one
  bump, are lower and are skipped), refined by a parabola through three lags.
- Spectrum: the segment minus its tapered mean, times the sin² taper of the
  steady part (the simulator's ``steady_taper``), zero-padded 16-fold, |FFT|².
  λ_spectrum is 1/f of the highest local maximum within ±20 % of 1/λ_acf (the
  fundamental: for narrow bumps a harmonic can be the highest peak of the whole
  spectrum), refined by a parabola through the log power of three bins.
"""

from __future__ import annotations

import numpy as np

PAD = 16
ACF_HALF = 0.5
SPECTRUM_WINDOW = 0.2


def _parabola_offset(ym, y0, yp):
    """Offset in (-0.5, 0.5) bins of the vertex of the parabola through (-1, ym), (0, y0), (1, yp)."""
    denom = ym - 2.0 * y0 + yp
    if denom >= 0:  # not a maximum
        return 0.0
    return float(np.clip(0.5 * (ym - yp) / denom, -0.5, 0.5))


def autocorrelation(segment: np.ndarray, max_lag: int) -> np.ndarray:
    """Unbiased normalised autocorrelation r[0..max_lag] of a mean-free copy of ``segment``."""
    y = segment - segment.mean()
    n = y.size
    size = 1 << int(np.ceil(np.log2(2 * n)))
    spec = np.fft.rfft(y, size)
    raw = np.fft.irfft(spec * np.conj(spec), size)[: max_lag + 1]
    raw = raw / (n - np.arange(max_lag + 1))
    return raw / raw[0] if raw[0] > 0 else np.zeros_like(raw)


def acf_first_maximum(r: np.ndarray):
    """(lag in pixels with sub-pixel refinement, r at that lag), or (None, 0.0) without one."""
    below = np.flatnonzero(r <= 0)
    if below.size == 0:
        return None, 0.0
    k0 = int(below[0])
    if k0 + 2 >= r.size:
        return None, 0.0
    tail = r[k0:]
    best = float(tail.max())
    if best <= 0:
        return None, 0.0
    for k in range(k0 + 1, r.size - 1):
        if r[k] >= r[k - 1] and r[k] > r[k + 1] and r[k] >= ACF_HALF * best:
            return k + _parabola_offset(r[k - 1], r[k], r[k + 1]), float(r[k])
    return None, 0.0


def taper(n: int) -> np.ndarray:
    """sin²(π u) with u from 0 to 1 over the n points (zero at both ends), as ``rippljax.steady_taper``."""
    return np.sin(np.pi * np.linspace(0.0, 1.0, n)) ** 2


def tapered_spectrum(segment: np.ndarray, pixel_nm: float):
    """(frequency in 1/nm, power) of the sin²-tapered, 16-fold zero-padded segment."""
    w = taper(segment.size)
    y = (segment - np.sum(w * segment) / np.sum(w)) * w
    size = PAD * (1 << int(np.ceil(np.log2(segment.size))))
    power = np.abs(np.fft.rfft(y, size)) ** 2
    return np.fft.rfftfreq(size, d=pixel_nm), power


def spectral_peak(freq, power, f_near: float, window: float = SPECTRUM_WINDOW):
    """Frequency (1/nm) of the highest local maximum within f_near·(1 ± window), sub-bin; None if none."""
    lo, hi = np.searchsorted(freq, [f_near * (1 - window), f_near * (1 + window)])
    lo, hi = max(int(lo), 1), min(int(hi), freq.size - 1)
    best = None
    for k in range(lo, hi):
        if power[k] >= power[k - 1] and power[k] > power[k + 1] and (best is None or power[k] > power[best]):
            best = k
    if best is None or power[best] <= 0:
        return None
    logs = np.log(np.maximum(power[best - 1:best + 2], power[best] * 1e-30))
    return float(freq[best] + _parabola_offset(*logs) * (freq[1] - freq[0]))


def line_wavelength(segment: np.ndarray, pixel_nm: float):
    """(λ_spectrum nm or None, λ_acf nm or None, r at the ACF maximum) of one steady segment."""
    r = autocorrelation(segment, max(segment.size // 3, 3))
    lag, r_peak = acf_first_maximum(r)
    if lag is None:
        return None, None, r_peak
    lam_acf = lag * pixel_nm
    freq, power = tapered_spectrum(segment, pixel_nm)
    f = spectral_peak(freq, power, 1.0 / lam_acf)
    return (None if f is None or f <= 0 else 1.0 / f), lam_acf, r_peak
