"""The smooth observables against the hard ones, as measured numbers (rippljax/_observables.py docstring).

- ``smooth_wavelength_nm``: the slip spacings weighted by a sin² taper of the landing position;
  "both agree to the spread of the spacings". Measured on the default 10 µm line (float32):
  |smooth λ / λ − 1| ≤ 2e-6 at Γ 0.6, 0.9, 1.2, 1.5, which is the float32 rounding of the landing
  positions (steady ripples have equal spacings: their spread is ≤ 1.3e-5 λ here).
- ``smooth_amplitude_nm``: √2 × the tapered RMS of h, "equal to the amplitude for a sinusoid".
  Real profiles are not sinusoids: smooth A / A = 1.0001 (Γ 0.6), 1.0039 (0.9), 0.8789 (1.2),
  0.5466 (1.5, bumps) — pinned here to ±1e-4.

Independently of the package's reductions, λ, the tapered λ and both amplitudes are recomputed
here in NumPy from the line's own trajectory (landing points: the tip's forward jumps) and profile.
"""

import jax
import numpy as np
import pytest

import rippljax as rj

SIGMA, L_OVER_SIGMA, LENGTH_NM = 50.0, 200.0, 10_000.0
#: Γ -> smooth A / A, measured (±1e-4)
AMPLITUDE_RATIO = {0.6: 1.00007, 0.9: 1.00392, 1.2: 0.87888, 1.5: 0.54658}


def sin2_taper(u):
    """sin²(π u) on (0, 1), zero outside (written out here, not the package's steady_taper)."""
    return np.where((u > 0) & (u < 1), np.sin(np.pi * np.clip(u, 0.0, 1.0)) ** 2, 0.0)


@pytest.mark.parametrize("Gamma", sorted(AMPLITUDE_RATIO))
def test_smooth_against_hard_observables(Gamma):
    with jax.enable_x64(False):  # the measured ratios are the float32 default's
        sim = rj.simulate(rj.make_scene(N0_J_s=Gamma * 1e-12, trajectory=True))
        obs = rj.observables(sim)
    assert bool(obs.rippled)
    # landing points from the trajectory: a slip is a forward jump of the tip far beyond one support step
    tip = np.asarray(sim.tip_nm, float) / SIGMA
    slips = np.nonzero(np.diff(tip) > 0.5)[0]
    landings = tip[slips + 1]
    assert len(landings) == int(obs.n_slips)
    steady = landings[(landings >= 0.2 * L_OVER_SIGMA) & (landings <= 0.8 * L_OVER_SIGMA)]
    hard_lam = SIGMA * (steady[-1] - steady[0]) / (len(steady) - 1)
    w = sin2_taper((landings[1:] - 0.2 * L_OVER_SIGMA) / (0.6 * L_OVER_SIGMA))
    smooth_lam = SIGMA * np.sum(w * np.diff(landings)) / np.sum(w)
    spread = SIGMA * np.std(np.diff(steady))
    assert float(obs.wavelength_nm) == pytest.approx(hard_lam, rel=1e-6)
    assert float(obs.smooth_wavelength_nm) == pytest.approx(smooth_lam, rel=1e-6)
    # "agree to the spread of the spacings": here both are at float32 rounding of the landings
    lam, slam = float(obs.wavelength_nm), float(obs.smooth_wavelength_nm)
    assert abs(slam - lam) <= max(spread, 1e-5 * lam), (slam, lam, spread)
    assert abs(slam / lam - 1) <= 1e-5
    # amplitudes from the profile
    x, h = np.asarray(sim.x_nm, float), np.asarray(sim.height_nm, float)
    part = (x >= 0.2 * LENGTH_NM) & (x <= 0.8 * LENGTH_NM)
    hard_amp = 0.5 * (h[part].max() - h[part].min())
    wx = sin2_taper((x - 0.2 * LENGTH_NM) / (0.6 * LENGTH_NM))
    mean = np.sum(wx * h) / np.sum(wx)
    smooth_amp = np.sqrt(2 * np.sum(wx * (h - mean) ** 2) / np.sum(wx))
    assert float(obs.amplitude_nm) == pytest.approx(hard_amp, rel=1e-6)
    assert float(obs.smooth_amplitude_nm) == pytest.approx(smooth_amp, rel=1e-6)
    ratio = float(obs.smooth_amplitude_nm) / float(obs.amplitude_nm)
    assert abs(ratio - AMPLITUDE_RATIO[Gamma]) <= 1e-4, f"smooth A / A = {ratio:.5f} at Γ {Gamma}"

