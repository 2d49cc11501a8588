"""Tabulating the master curves: one simulated line per Γ through the batch driver.

``data/make_master_curves.py`` writes the packaged tables with :func:`tabulate`.
"""

from __future__ import annotations

import numpy as np

from ..batch import run_lines
from ..model.scene import make_scene
from ..solvers.smooth import SmoothTracker

#: The tables' tracker: Δs 0.02σ, Δx 0.04σ (the precise preset's step), ten times
#: finer than the default, since a fit reads λ and A off them.
MASTER_TRACKER = SmoothTracker(support_step=0.02, grid_step=0.04, newton_iterations=2)

# The reference scene the tables are computed on; by the symmetries of section 2
# only Γ (via N0) matters, and heights/forces are divided by Nσ/v and kσ.
_REF = dict(sigma_nm=50.0, N_nm_s=100.0, k_N_m=2.0, v_um_s=10.0)


def tabulate(Gammas, pileup="1d", length_over_sigma=200.0, solver=None, progress=False) -> dict:
    """Simulate one line per Γ (all of length ``length_over_sigma``, batched) and return the curves.

    Returns a dict of NumPy arrays keyed by :data:`rippljax.master.COLUMNS` plus
    ``rippled``; ``wavelength_over_sigma`` is NaN where the line has fewer than
    two slips in its steady part. The lateral force maximum is taken over the
    steps whose support position lies in the steady part.
    """
    solver = MASTER_TRACKER if solver is None else solver
    G = np.atleast_1d(np.asarray(Gammas, dtype=float))
    scene = make_scene(pileup=pileup, lateral_force=True, **_REF)
    out = run_lines(scene, G, np.full(G.shape, float(length_over_sigma)), solver=solver, progress=progress,
                    label="master curves")
    return {
        "Gamma": G,
        "wavelength_over_sigma": out["wavelength_over_sigma"].astype(float),
        "amplitude_v_over_N_sigma": out["amplitude_scaled"].astype(float),
        "max_height_v_over_N_sigma": out["max_height_scaled"].astype(float),
        "lateral_force_max_over_k_sigma": out["lateral_force_max_over_k_sigma"].astype(float),
        "length_over_sigma": np.full(G.shape, float(length_over_sigma)),
        "n_slips": out["n_slips"].astype(int),
        "rippled": out["rippled"].astype(bool),
    }
