"""Observables of a simulated line (docs/model.md section 5), hard and smooth.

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

from . import arguments as arg
from .simulation import Simulation
from .model.steady import in_steady_part, steady_taper


class Observables(NamedTuple):
    """The observables of one line (fields are arrays; batched by ``vmap`` like any pytree).

    wavelength_nm: λ, the mean spacing of the slips landing in the steady part
    (NaN without ripples); amplitude_nm: A, half the peak-to-valley height of
    the steady part; max_height_nm: its maximum; n_slips: slips on the whole
    line; rippled: at least two slips land in the steady part; Gamma: Γ;
    smooth_wavelength_nm, smooth_amplitude_nm: the differentiable surrogates;
    lateral_force_max_nN: the largest F_L = k(vt − x0) while the support is in
    the steady part (None unless the scene records the lateral force).
    """

    wavelength_nm: jax.Array
    amplitude_nm: jax.Array
    max_height_nm: jax.Array
    n_slips: jax.Array
    rippled: jax.Array
    Gamma: jax.Array
    smooth_wavelength_nm: jax.Array
    smooth_amplitude_nm: jax.Array
    lateral_force_max_nN: jax.Array | None = None


@arg.accepts("rippljax.observables", sim=arg.Instance(("rippljax.simulation:Simulation",)))
def observables(sim: Simulation) -> Observables:
    """λ, A, max height, slip count, ``rippled`` and Γ of one line, and their smooth surrogates (jit/vmap/grad)."""
    scene = sim.scene
    sigma = scene.sigma_nm
    L = scene.length_over_sigma
    length_nm = scene.length_um * 1e3
    x, h = sim.x_nm, sim.height_nm
    steady = in_steady_part(x, length_nm)
    top = jnp.max(jnp.where(steady, h, -jnp.inf))
    bottom = jnp.min(jnp.where(steady, h, jnp.inf))

    # the slips: landing points in order, the log's unused slots past `count`
    landing, count = sim.slips.landing, sim.slips.count
    logged = jnp.arange(landing.shape[0]) < count
    in_steady = logged & in_steady_part(landing, L)
    steady_count = jnp.sum(in_steady)
    first = landing[jnp.argmax(in_steady)]
    last = landing[landing.shape[0] - 1 - jnp.argmax(in_steady[::-1])]
    rippled = steady_count >= 2
    spacing = (last - first) / jnp.maximum(steady_count - 1, 1)
    wavelength = jnp.where(rippled, spacing * sigma, jnp.nan)

    # each slip's spacing from the one before (the first from the line's start), tapered
    # by where it landed, so a slip entering or leaving the steady part changes λ continuously
    w = jnp.where(logged, steady_taper(landing, L), 0.0)
    previous = jnp.concatenate([jnp.zeros(1, landing.dtype), landing[:-1]])
    taper_sum = jnp.sum(w)
    has_taper = taper_sum > 0
    smooth_wavelength = jnp.where(
        has_taper, jnp.sum(w * (landing - previous)) / jnp.where(has_taper, taper_sum, 1.0) * sigma, jnp.nan
    )
    wx = steady_taper(x, length_nm)
    mean = jnp.sum(wx * h) / jnp.sum(wx)
    variance = jnp.sum(wx * (h - mean) ** 2) / jnp.sum(wx)
    # sqrt has an infinite slope at 0 (a flat line); keep the gradient finite there
    smooth_amplitude = jnp.sqrt(2.0 * jnp.maximum(variance, 1e-30))

    force_max = None
    if sim.lateral_force_nN is not None:
        force_max = jnp.max(jnp.where(in_steady_part(sim.support_nm, length_nm), sim.lateral_force_nN, -jnp.inf))
    return Observables(
        wavelength_nm=wavelength,
        amplitude_nm=0.5 * (top - bottom),
        max_height_nm=top,
        n_slips=count,
        rippled=rippled,
        Gamma=jnp.asarray(scene.Gamma),
        smooth_wavelength_nm=smooth_wavelength,
        smooth_amplitude_nm=smooth_amplitude,
        lateral_force_max_nN=force_max,
    )
