"""Observables of a simulated line (DESIGN.md section 5), hard and smooth.

Steady part: the line [0, L] without its first and last 20 %. Hard
observables are what an analyst reads off the profile; the smooth ones are
their differentiable stand-ins for gradients:

- ``wavelength_nm``: mean spacing of the slips (landing points) in the steady
  part. ``smooth_wavelength_nm``: the same spacings weighted by a sin² taper of
  the landing position, so a slip entering or leaving the steady part changes
  it continuously. Both agree to the spread of the spacings.
- ``amplitude_nm``: half the peak-to-valley height in the steady part;
  ``max_height_nm`` its maximum. ``smooth_amplitude_nm``: √2 × the sin²-tapered
  RMS of h about its tapered mean, equal to the amplitude for a sinusoid (the
  tests measure the ratio on real profiles).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .simulation import Simulation
from .model.steady import steady_taper


class Observables(NamedTuple):
    wavelength_nm: jax.Array
    amplitude_nm: jax.Array
    max_height_nm: jax.Array
    n_slips: jax.Array
    rippled: jax.Array
    Gamma: jax.Array
    smooth_wavelength_nm: jax.Array
    smooth_amplitude_nm: jax.Array


def observables(sim: Simulation) -> Observables:
    """λ, A, max height, slip count, ``rippled`` and Γ of one line (jit/vmap/grad friendly)."""
    scene, slips = sim.scene, sim.slips
    sigma = scene.sigma_nm
    length_nm = scene.length_um * 1e3
    x, h = sim.x_nm, sim.height_nm
    steady = (x >= 0.2 * length_nm) & (x <= 0.8 * length_nm)
    top = jnp.max(jnp.where(steady, h, -jnp.inf))
    bottom = jnp.min(jnp.where(steady, h, jnp.inf))

    rippled = slips.steady_count >= 2
    spacing = (slips.steady_last - slips.steady_first) / jnp.maximum(slips.steady_count - 1, 1)
    wavelength = jnp.where(rippled, spacing * sigma, jnp.nan)

    has_taper = slips.taper_sum > 0
    smooth_wavelength = jnp.where(
        has_taper, slips.taper_spacing_sum / jnp.where(has_taper, slips.taper_sum, 1.0) * sigma, jnp.nan
    )
    w = steady_taper(x, length_nm)
    mean = jnp.sum(w * h) / jnp.sum(w)
    variance = jnp.sum(w * (h - mean) ** 2) / jnp.sum(w)
    # sqrt has an infinite slope at 0 (a flat line); keep the gradient finite there
    smooth_amplitude = jnp.sqrt(2.0 * jnp.maximum(variance, 1e-30))
    return Observables(
        wavelength_nm=wavelength,
        amplitude_nm=0.5 * (top - bottom),
        max_height_nm=top,
        n_slips=slips.n_slips,
        rippled=rippled,
        Gamma=jnp.asarray(scene.Gamma),
        smooth_wavelength_nm=smooth_wavelength,
        smooth_amplitude_nm=smooth_amplitude,
    )
