"""Scene: one AFM scan line, its physical parameters and what it asks the solver for.

Numeric parameters are pytree leaves, so ``jit``, ``vmap`` and ``grad`` see them;
what selects effects and outputs is static (``eqx.field(static=True)``), so a
scene that does not ask for the tip trajectory compiles to a solver that never
builds one.
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import numpy as np

from .kernel import alpha_1d, alpha_3d

PILEUP_LAWS = ("1d", "3d", "custom")


@dataclasses.dataclass(frozen=True)
class Outputs:
    """Which per-step records the solver keeps (the final profile is always kept).

    trajectory: tip position x0(t) and support position vt at every step.
    lateral_force: F_L(t) = k (vt - x0) at every step.
    """

    trajectory: bool = False
    lateral_force: bool = False

    @property
    def per_step(self) -> bool:
        return self.trajectory or self.lateral_force


class Scene(eqx.Module):
    """One scan line in the paper's units.

    sigma_nm: tip half-width σ (nm); N_nm_s: indentation rate N (nm/s);
    N0_J_s: growth rate of the interaction potential N0 (J/s); k_N_m: lateral
    stiffness k (N/m); v_um_s: scan velocity v (µm/s); length_um: line length
    (µm); alpha: pile-up factor of eq. (1), set by ``pileup``.
    """

    sigma_nm: float
    N_nm_s: float
    N0_J_s: float
    k_N_m: float
    v_um_s: float
    length_um: float
    alpha: float
    pileup: str = eqx.field(static=True, default="1d")
    outputs: Outputs = eqx.field(static=True, default=Outputs())

    # -- dimensionless groups (DESIGN.md section 2) -------------------------
    @property
    def Gamma(self):
        """Γ = N0 / (k σ v): the one group that sets the tip's motion."""
        return self.N0_J_s * 1e15 / (self.k_N_m * self.sigma_nm * self.v_um_s)

    @property
    def length_over_sigma(self):
        return self.length_um * 1e3 / self.sigma_nm

    @property
    def height_scale_nm(self):
        """N σ / v in nm: h = (Nσ/v) · W/Γ with W the dimensionless potential."""
        return self.N_nm_s * self.sigma_nm / (self.v_um_s * 1e3)

    @property
    def force_scale_nN(self):
        """k σ in nN per unit of dimensionless spring extension."""
        return self.k_N_m * self.sigma_nm

    def replace(self, **changes) -> "Scene":
        """A copy with some fields changed (``pileup`` recomputes α)."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        if "pileup" in changes and "alpha" not in changes:
            changes["alpha"] = _alpha_for(changes["pileup"], None)
        fields.update(changes)
        return Scene(**fields)


def _alpha_for(pileup: str, alpha):
    if pileup == "1d":
        return alpha_1d()
    if pileup == "3d":
        return alpha_3d()
    if pileup == "custom":
        if alpha is None:
            raise ValueError("alpha: a custom pile-up law needs a value of alpha")
        return alpha
    raise ValueError(f"pileup: expected one of {PILEUP_LAWS}, got {pileup!r}")


def make_scene(
    *,
    sigma_nm=50.0,
    N_nm_s=100.0,
    N0_J_s=0.6e-12,
    k_N_m=2.0,
    v_um_s=10.0,
    length_um=10.0,
    pileup: str = "1d",
    alpha=None,
    trajectory: bool = False,
    lateral_force: bool = False,
) -> Scene:
    """Build a scene; defaults are the paper's figure 3(a).

    ``pileup`` is "1d" (α = 1/2, volume conserved), "3d" (α from eq. 4) or
    "custom"; passing ``alpha`` alone selects "custom".
    """
    if alpha is not None and pileup == "1d":
        pileup = "custom"
    return Scene(
        sigma_nm=sigma_nm,
        N_nm_s=N_nm_s,
        N0_J_s=N0_J_s,
        k_N_m=k_N_m,
        v_um_s=v_um_s,
        length_um=length_um,
        alpha=_alpha_for(pileup, alpha),
        pileup=pileup,
        outputs=Outputs(trajectory=trajectory, lateral_force=lateral_force),
    )


# Figure 3 of the paper: σ = 50 nm, k = 2 N/m, v = 10 µm/s, U0/A = 6e-6 J/m, so
# N0 = 6e-6 J/m · N scales with N (DESIGN.md section 1).
_FIGURE_3_N = {"a": 100.0, "b": 10.0, "c": 250.0}
U0_OVER_A_J_M = 12e-15 / 2e-9


def figure_3(panel: str = "a", **overrides) -> Scene:
    """The scene of the paper's figure 3(a), (b) or (c); keywords override."""
    if panel not in _FIGURE_3_N:
        raise ValueError(f"panel: expected 'a', 'b' or 'c', got {panel!r}")
    N = _FIGURE_3_N[panel]
    params = dict(N_nm_s=N, N0_J_s=U0_OVER_A_J_M * N * 1e-9)
    params.update(overrides)
    return make_scene(**params)


#: Accepted range of each parameter, in its unit (far outside any AFM experiment; inside,
#: every quantity the solver forms stays well within float32: σ 5-500 nm, v 0.1-100 µm/s,
#: k 0.05-50 N/m and N to 1e4 nm/s are tested). Outside them float32 under- or overflows
#: and observables come out NaN or wrong (σ = 1e-20 nm: NaN amplitude; N = 1e-30 nm/s: a
#: smooth amplitude of 1e-15 nm where 1e-32 was due).
PARAMETER_RANGES = {
    "sigma_nm": (1e-2, 1e6),
    "k_N_m": (1e-6, 1e6),
    "v_um_s": (1e-6, 1e6),
    "N_nm_s": (0.0, 1e9),
    "N0_J_s": (0.0, 1.0),
}
#: Γ = N0/(kσv) up to this (Γ above ≈ 2 is permanent stick; tested to 1e30 in float32).
MAX_GAMMA = 1e12
#: The height scale Nσ/v (nm) of a line with N > 0: heights are this times W/Γ = O(1).
HEIGHT_SCALE_NM = (1e-9, 1e9)
#: The pile-up factor α: 1/2 (1D) conserves volume, eq. (4) gives 0.198 (3D).
ALPHA_RANGE = (0.0, 1.0)


def validate_scene(scene: Scene) -> None:
    """Raise ValueError naming the first parameter that is not physical.

    Finite, positive (σ, k, v, length) or non-negative (N, N0), inside
    :data:`PARAMETER_RANGES`, Γ at most :data:`MAX_GAMMA`, the height scale
    Nσ/v inside :data:`HEIGHT_SCALE_NM`, α in [0, 1). The line's size (L/σ at
    the solver's steps) is checked by :func:`rippljax.model.limits.layout_checked`.
    Works on concrete values only (call it before tracing); a field may be an
    array (a batch of scenes, e.g. every point of a sweep: ``scene.replace(
    N_nm_s=grid, ...)``), and then every element is checked and the first bad
    one reported.
    """
    checks = [
        ("sigma_nm", True),
        ("k_N_m", True),
        ("v_um_s", True),
        ("length_um", True),
        ("N_nm_s", False),
        ("N0_J_s", False),
    ]
    values = {}
    for name, strictly_positive in checks:
        # float64, as given: float32 would turn 1e-300 into 0 and 1e300 into inf
        array = np.asarray(getattr(scene, name), dtype=np.float64)
        lo, hi = PARAMETER_RANGES.get(name, (0.0, math.inf))
        for bad, problem in (
            (~np.isfinite(array), "must be a finite number, got {value}"),
            (array <= 0 if strictly_positive else array < 0,
             "must be positive, got {value}" if strictly_positive else "must not be negative, got {value}"),
            ((array < lo) | (array > hi), "{value:g} is outside the accepted range " + f"[{lo:g}, {hi:g}]"),
        ):
            if np.any(bad):
                value = float(array[bad].flat[0])
                raise ValueError(f"{name}: " + problem.format(value=value))
        values[name] = array
    alpha = np.asarray(scene.alpha, dtype=np.float64)
    if not np.all(np.isfinite(alpha) & (alpha >= ALPHA_RANGE[0]) & (alpha < ALPHA_RANGE[1])):
        value = float(alpha[~(np.isfinite(alpha) & (alpha >= 0) & (alpha < 1))].flat[0]) if alpha.ndim else float(alpha)
        raise ValueError(f"alpha: must be a finite number in [0, 1), got {value}")
    gamma = values["N0_J_s"] * 1e15 / (values["k_N_m"] * values["sigma_nm"] * values["v_um_s"])
    if not np.all(gamma <= MAX_GAMMA):
        value = float(np.max(gamma))
        raise ValueError(f"N0_J_s: Γ = N0/(kσv) = {value:.3g} exceeds {MAX_GAMMA:g} (permanent stick sets in "
                         "at Γ ≈ 2); check the units of N0 (J/s), k, σ and v")
    scale = values["N_nm_s"] * values["sigma_nm"] / (values["v_um_s"] * 1e3)
    lo, hi = HEIGHT_SCALE_NM
    outside = (values["N_nm_s"] > 0) & ((scale < lo) | (scale > hi))
    if np.any(outside):
        value = float(np.broadcast_to(scale, outside.shape)[outside].flat[0])
        raise ValueError(f"N_nm_s: the height scale Nσ/v = {value:.3g} nm is outside [{lo:g}, {hi:g}] nm; "
                         "check the units of N (nm/s), σ (nm) and v (µm/s)")
