"""Tabulating the master curves: one simulated line per Γ, batched (``data/make_master_curves.py`` writes the tables)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..line_observables import observables
from ..model.scene import make_scene
from ..simulation import simulate
from ..solvers.trackers import SmoothTracker, layout_for

#: The tables' tracker: Δs 0.02σ, Δx 0.04σ (the precise preset's step; 0.01 % from
#: converged), ten times finer than the default, since a fit reads λ and A off them.
MASTER_TRACKER = SmoothTracker(support_step=0.02, grid_step=0.04, newton_iterations=2)

# The reference scene the tables are computed on; by the symmetries of section 2
# only Γ (via N0) matters, and heights/forces are divided by Nσ/v and kσ.
_REF = dict(sigma_nm=50.0, N_nm_s=100.0, k_N_m=2.0, v_um_s=10.0)


def _n0_for(Gamma):
    return Gamma * _REF["k_N_m"] * _REF["sigma_nm"] * _REF["v_um_s"] * 1e-15


@functools.partial(jax.jit, static_argnames=("pileup", "length_over_sigma", "solver"))
def _tabulate_batch(Gammas, pileup, length_over_sigma, solver):
    layout = layout_for(length_over_sigma, solver)
    base = make_scene(length_um=length_over_sigma * _REF["sigma_nm"] * 1e-3, pileup=pileup, lateral_force=True, **_REF)
    L_nm = length_over_sigma * _REF["sigma_nm"]

    def one(Gamma):
        sim = simulate(base.replace(N0_J_s=_n0_for(Gamma)), solver, layout=layout)
        obs = observables(sim)
        s = sim.support_nm
        steady = (s >= 0.2 * L_nm) & (s <= 0.8 * L_nm)
        force = jnp.max(jnp.where(steady, sim.lateral_force_nN, -jnp.inf))
        h = base.height_scale_nm
        return (
            obs.wavelength_nm / base.sigma_nm,
            obs.amplitude_nm / h,
            obs.max_height_nm / h,
            force / base.force_scale_nN,
            obs.n_slips,
            obs.rippled,
        )

    return jax.vmap(one)(Gammas)


def tabulate(Gammas, pileup="1d", length_over_sigma=200.0, solver=None) -> dict:
    """Simulate one line per Γ (all of length ``length_over_sigma``, batched) and return the curves.

    Returns a dict of NumPy arrays keyed by :data:`COLUMNS` plus ``rippled``;
    ``wavelength_over_sigma`` is NaN where the line has fewer than two slips in
    its steady part. The lateral force maximum is taken over the steps whose
    support position lies in the steady part.
    """
    solver = MASTER_TRACKER if solver is None else solver
    G = np.atleast_1d(np.asarray(Gammas, dtype=float))
    out = _tabulate_batch(jnp.asarray(G), pileup, float(length_over_sigma), solver)
    lam, amp, top, force, slips, rippled = (np.asarray(o) for o in out)
    return {
        "Gamma": G,
        "wavelength_over_sigma": lam.astype(float),
        "amplitude_v_over_N_sigma": amp.astype(float),
        "max_height_v_over_N_sigma": top.astype(float),
        "lateral_force_max_over_k_sigma": force.astype(float),
        "length_over_sigma": np.full(G.shape, float(length_over_sigma)),
        "n_slips": slips.astype(int),
        "rippled": rippled.astype(bool),
    }


