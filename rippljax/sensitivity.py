"""Sensitivity: elasticities d ln λ / d ln p and d ln A / d ln p of the smooth observables, batched.

One forward-mode Jacobian (``jax.jacfwd``, five tangents) per line, ``vmap``-ed
over the sweep points in chunks. The exact symmetries of the dimensionless
form (DESIGN.md section 2) fix several of them: ε(λ, N) = 0, ε(A, N) = 1,
ε(·, N0) + ε(·, k) = 0 and ε(·, N) + ε(·, N0) + ε(·, v) = 0 (for A the last
is also 0: (N, N0, v) → c·(N, N0, v) changes nothing).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .line_observables import observables
from .model.scene import Scene
from .simulation import simulate
from .solvers.trackers import SmoothTracker, layout_for
from .sweeps import SWEEPABLE, point_parameters


class Elasticities(NamedTuple):
    """d ln(observable) / d ln(parameter) at each sweep point.

    params: the grid (as :class:`rippljax.SweepResult.params`); names: the
    parameters, in the order of the last axis; wavelength, amplitude: arrays
    of shape grid + (5,) for the smooth wavelength and smooth amplitude;
    values: the two smooth observables (nm), shape grid + (2,).
    """

    params: dict
    names: tuple
    wavelength: np.ndarray
    amplitude: np.ndarray
    values: np.ndarray


def _log_observables(log_p, base: Scene, solver, layout):
    p = {name: jnp.exp(value) for name, value in zip(SWEEPABLE, log_p)}
    obs = observables(simulate(base.replace(**p), solver, layout=layout))
    return jnp.stack([jnp.log(obs.smooth_wavelength_nm), jnp.log(obs.smooth_amplitude_nm)])


def elasticities(
    scene: Scene,
    axes,
    *,
    solver=None,
    scale_N0_with_N: bool = False,
    chunk_size: int = 16,
) -> Elasticities:
    """Elasticities of the smooth λ and A with respect to N, N0, k, v, σ over a sweep grid.

    All points share the scene's line length; σ-sweeps keep the array sizes of
    the first point (the grid stretches with σ, as under ``jax.grad``).
    """
    solver = SmoothTracker() if solver is None else solver
    params = point_parameters(scene, axes, scale_N0_with_N=scale_N0_with_N)
    shape = params["sigma_nm"].shape
    L_over_sigma = params["length_um"].ravel() * 1e3 / params["sigma_nm"].ravel()
    layout = layout_for(float(L_over_sigma.max()), solver)
    dtype = jnp.zeros(()).dtype
    log_p = np.log(np.stack([params[name].ravel() for name in SWEEPABLE], axis=1))

    def with_value(x):
        y = _log_observables(x, scene, solver, layout)
        return y, y

    # one forward pass gives both the Jacobian and the value (has_aux)
    batched = jax.jit(jax.vmap(jax.jacfwd(with_value, has_aux=True)))
    values, jac = [], []
    n = log_p.shape[0]
    chunk = min(chunk_size, n)
    for start in range(0, n, chunk):
        part = log_p[start:start + chunk]
        padded = np.concatenate([part, np.repeat(part[-1:], chunk - len(part), axis=0)])
        J, v = jax.device_get(batched(jnp.asarray(padded, dtype)))
        values.append(np.asarray(v, np.float64)[: len(part)])
        jac.append(np.asarray(J, np.float64)[: len(part)])
    values = np.exp(np.concatenate(values))
    jac = np.concatenate(jac)
    return Elasticities(
        params=params,
        names=SWEEPABLE,
        wavelength=jac[:, 0, :].reshape(shape + (len(SWEEPABLE),)),
        amplitude=jac[:, 1, :].reshape(shape + (len(SWEEPABLE),)),
        values=values.reshape(shape + (2,)),
    )
