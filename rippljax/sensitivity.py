"""Sensitivity: elasticities d ln λ / d ln p and d ln A / d ln p of the smooth observables, batched.

By the dimensionless form (docs/model.md section 2) λ = σ·f(Γ, L/σ) and
A = (Nσ/v)·g(Γ, L/σ) with Γ = N0/(kσv), so each line needs only the two-column
Jacobian of (ln f, ln g) with respect to (ln Γ, ln L/σ): one forward-mode
``jax.jacfwd`` per distinct line, run by the batch driver (points sharing Γ
and L/σ share it). The five elasticities follow exactly:

    ε(λ, N) = 0,   ε(λ, N0) = f_Γ,  ε(λ, k) = ε(λ, v) = −f_Γ,  ε(λ, σ) = 1 − f_Γ − f_L,
    ε(A, N) = 1,   ε(A, N0) = g_Γ,  ε(A, k) = −g_Γ,  ε(A, v) = −1 − g_Γ,  ε(A, σ) = 1 − g_Γ − g_L,

with f_Γ = ∂ln f/∂ln Γ and f_L = ∂ln f/∂ln(L/σ) (likewise g), the line length L
held fixed. So ε(·, N0) + ε(·, k) = 0 and ε(·, N) + ε(·, N0) + ε(·, v) = 0 hold
by construction; they are the symmetries the solver itself obeys (tested
against a direct Jacobian through the physical parameters). A scene with a
viscoplastic τ adds the key vτ/σ and a third column f_τ = ∂ln f/∂ln(vτ/σ):
ε(·, τ) = f_τ, ε(·, v) gains +f_τ and ε(·, σ) gains −f_τ (so the second
symmetry becomes one of (N, N0, v, 1/τ)).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import arguments as arg
from .batch import run_lines
from .line_observables import observables
from .model import groups
from .model.scene import SCENE, Scene
from .simulation import simulate
from .sweeps import SWEEPABLE, TAU, dimensionless_keys, point_parameters


class Elasticities(NamedTuple):
    """d ln(observable) / d ln(parameter) at each sweep point.

    params: the grid (as :class:`rippljax.SweepResult.params`); names: the
    parameters, in the order of the last axis (N, N0, k, v, σ, and τ when the
    scene has one); wavelength, amplitude: arrays of shape grid + (len(names),)
    for the smooth wavelength and smooth amplitude;
    values: the two smooth observables (nm), shape grid + (2,).
    """

    params: dict
    names: tuple
    wavelength: np.ndarray
    amplitude: np.ndarray
    values: np.ndarray


def log_observables_jacobian(scene: Scene, solver, layout):
    """Per-line program: (ln λ/σ, ln A·v/(Nσ)) of the smooth observables, Jacobian in (ln Γ, ln L/σ[, ln vτ/σ])."""
    sigma, height = scene.sigma_nm, scene.height_scale_nm
    n0_per_gamma = groups.n0_for_gamma(1.0, scene.k_N_m, sigma, scene.v_um_s)
    tau_per_key = 1.0 / groups.tau_over_transit(1.0, scene.v_um_s, sigma)

    def logs(x):
        changes = {"N0_J_s": jnp.exp(x[0]) * n0_per_gamma, "length_um": jnp.exp(x[1]) * sigma * 1e-3}
        if scene.indentation_tau_s is not None:
            changes[TAU] = jnp.exp(x[2]) * tau_per_key
        sim = simulate(scene.replace(**changes), solver, layout=layout, throw=False)
        obs = observables(sim)
        y = jnp.stack([jnp.log(obs.smooth_wavelength_nm / sigma), jnp.log(obs.smooth_amplitude_nm / height)])
        return y, (y, sim.complete)

    keys = [jnp.asarray(scene.Gamma), jnp.asarray(scene.length_over_sigma)]
    if scene.indentation_tau_s is not None:
        keys.append(jnp.asarray(scene.tau_over_transit))
    x = jnp.log(jnp.stack(keys))
    jacobian, (values, complete) = jax.jacfwd(logs, has_aux=True)(x)
    return {"jacobian": jacobian, "values": values}, complete


@arg.accepts("rippljax.elasticities", scene=SCENE, axes=arg.Instance(("collections.abc:Mapping",)),
             solver=arg.SOLVER, scale_N0_with_N=arg.Flag(), chunk_size=arg.Whole(1), progress=arg.Callback())
def elasticities(scene: Scene, axes, *, solver=None, scale_N0_with_N: bool = False, chunk_size: int = 16,
                 progress=None) -> Elasticities:
    """Elasticities of the smooth λ and A with respect to N, N0, k, v, σ over a sweep grid.

    Arguments as :func:`rippljax.sweep` (``axes``: one or two of N, N0, k, v, σ).
    The line length L is held fixed when σ varies.
    """
    params = point_parameters(scene, axes, scale_N0_with_N=scale_N0_with_N)
    shape = params["sigma_nm"].shape
    Gamma, L_over_sigma, tau = dimensionless_keys(params)
    out = run_lines(scene, Gamma, L_over_sigma, tau_over_transit=tau, program=log_observables_jacobian,
                    solver=solver, chunk_size=chunk_size, progress=progress, label="elasticities")
    J = np.asarray(out["jacobian"], np.float64)  # (points, 2 observables, ln Γ, ln L/σ[, ln vτ/σ])
    fG, fL, gG, gL = J[:, 0, 0], J[:, 0, 1], J[:, 1, 0], J[:, 1, 1]
    fT, gT = (J[:, 0, 2], J[:, 1, 2]) if tau is not None else (0.0, 0.0)
    zero, one = np.zeros_like(fG), np.ones_like(fG)
    wavelength = [zero, fG, -fG, -fG + fT, 1.0 - fG - fL - fT]
    amplitude = [one, gG, -gG, -1.0 - gG + gT, 1.0 - gG - gL - gT]
    names = SWEEPABLE
    if tau is not None:
        wavelength.append(fT)
        amplitude.append(gT)
        names = SWEEPABLE + (TAU,)
    wavelength, amplitude = np.stack(wavelength, axis=-1), np.stack(amplitude, axis=-1)
    y = np.exp(np.asarray(out["values"], np.float64))
    sigma = params["sigma_nm"].ravel()
    height = groups.height_scale_nm(params["N_nm_s"].ravel(), sigma, params["v_um_s"].ravel())
    values = np.stack([y[:, 0] * sigma, y[:, 1] * height], axis=-1)
    return Elasticities(
        params=params,
        names=names,
        wavelength=wavelength.reshape(shape + (len(names),)),
        amplitude=amplitude.reshape(shape + (len(names),)),
        values=values.reshape(shape + (2,)),
    )
