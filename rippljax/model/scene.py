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
import jax
import jax.numpy as jnp
import numpy as np

from . import groups
from .kernel import alpha_1d, alpha_3d
from .. import arguments as arg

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


class Surface(eqx.Module):
    """A height profile h(x) the line starts from: x_nm increasing (nm from the line's start), height_nm (nm).

    Any grid: the solver interpolates it to its own (linearly; held at its end
    values outside the given x). Both arrays are leaves, so gradients flow to
    the heights.
    """

    x_nm: jax.Array
    height_nm: jax.Array


class Exposure(eqx.Module):
    """The viscoplastic exposure e(x) (s) a line starts from: x_nm increasing (nm from the line's start), time_s.

    e is the time-integral of exp(−(x − x0)²/(2σ²)) over the passes so far (docs/model.md
    section 8): seconds of tip contact, weighted by the distance from the tip. A
    scan program that carries the exposure between passes gives each line the
    earlier lines' exposure here (read off :attr:`rippljax.Simulation.exposure_s`,
    weighted like the heights); None is fresh material (docs/sections/viscoplastic.md).
    Interpolated to the solver's grid as the initial surface is; both arrays are leaves.
    """

    x_nm: jax.Array
    time_s: jax.Array


class Scene(eqx.Module):
    """One scan line in the paper's units.

    Attributes:
        sigma_nm: tip half-width σ (nm).
        N_nm_s: indentation rate N (nm/s).
        N0_J_s: growth rate of the interaction potential N0 (J/s).
        k_N_m: lateral stiffness k (N/m).
        v_um_s: scan velocity v (µm/s).
        length_um: line length (µm).
        alpha: pile-up factor of eq. (1), set by ``pileup``.
        indentation_tau_s: the viscoplastic time constant τ (s) of the
            indentation rate (docs/model.md section 8), or None for the paper's
            constant rate. Present, it is a leaf like the others.
        initial_surface: the :class:`Surface` the line starts from, or None for
            a flat one.
        initial_exposure: with τ, the :class:`Exposure` the line starts from (an
            earlier pass's), or None for fresh material.
        pileup, outputs: static: the pile-up law's name and the per-step records kept.

    What is None costs nothing: a scene without τ or an initial surface
    compiles to the program of the paper's model.
    """

    sigma_nm: float
    N_nm_s: float
    N0_J_s: float
    k_N_m: float
    v_um_s: float
    length_um: float
    alpha: float
    indentation_tau_s: float | None = None
    initial_surface: Surface | None = None
    initial_exposure: Exposure | None = None
    pileup: str = eqx.field(static=True, default="1d")
    outputs: Outputs = eqx.field(static=True, default=Outputs())

    # -- dimensionless groups (docs/model.md section 2) -------------------------
    @property
    def Gamma(self):
        """Γ = N0 / (k σ v): the one group that sets the tip's motion."""
        return groups.gamma(self.N0_J_s, self.k_N_m, self.sigma_nm, self.v_um_s)

    @property
    def length_over_sigma(self):
        return groups.length_over_sigma(self.length_um, self.sigma_nm)

    @property
    def height_scale_nm(self):
        """N σ / v in nm: h = (Nσ/v) · W/Γ with W the dimensionless potential."""
        return groups.height_scale_nm(self.N_nm_s, self.sigma_nm, self.v_um_s)

    @property
    def tau_over_transit(self):
        """vτ/σ: τ in units of the time σ/v the support takes to cross one half-width (None without τ)."""
        if self.indentation_tau_s is None:
            return None
        return groups.tau_over_transit(self.indentation_tau_s, self.v_um_s, self.sigma_nm)

    @property
    def force_scale_nN(self):
        """k σ in nN per unit of dimensionless spring extension."""
        return groups.force_scale_nN(self.k_N_m, self.sigma_nm)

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
#: The viscoplastic τ (s), and vτ/σ (τ over the transit time σ/v): far outside any
#: experiment (figure 7: 5 s; vτ/σ 1e-2 to 1e4 in docs/sections/viscoplastic.md) and
#: inside float32 (vτ/σ = 1e-300 read as 0 would divide by zero).
TAU_RANGE_S = (1e-9, 1e9)
TAU_OVER_TRANSIT_RANGE = (1e-6, 1e12)


def _parameter(name, unit, strictly_positive=True):
    """The door of a scene's physical parameter: numbers (a batch may be an array) whose values
    :func:`validate_scene` checks, with its messages, once the scene is built."""
    lo, hi = PARAMETER_RANGES.get(name, (0.0, math.inf))
    return arg.Number(lo, hi, lo_open=strictly_positive, unit=unit, array=True, deferred=True)


@arg.accepts(
    "rippljax.make_scene",
    sigma_nm=_parameter("sigma_nm", "nm"),
    N_nm_s=_parameter("N_nm_s", "nm/s", strictly_positive=False),
    N0_J_s=_parameter("N0_J_s", "J/s", strictly_positive=False),
    k_N_m=_parameter("k_N_m", "N/m"),
    v_um_s=_parameter("v_um_s", "um/s"),
    length_um=_parameter("length_um", "um"),
    pileup=arg.Choice(PILEUP_LAWS),
    alpha=dataclasses.replace(arg.PILEUP_FACTOR, optional=True),
    trajectory=arg.Flag(),
    lateral_force=arg.Flag(),
    indentation_tau_s=arg.Number(*TAU_RANGE_S, unit="s", optional=True, array=True, deferred=True),
    initial_surface=arg.Pair(("rippljax.model.scene:Surface",)),
    initial_exposure=arg.Pair(("rippljax.model.scene:Exposure",)),
)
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
    indentation_tau_s=None,
    initial_surface=None,
    initial_exposure=None,
) -> Scene:
    """Build a scene; defaults are the paper's figure 3(a).

    ``pileup`` is "1d" (α = 1/2, volume conserved), "3d" (α from eq. 4) or
    "custom"; passing ``alpha`` alone selects "custom". ``indentation_tau_s``:
    τ (s) of the viscoplastic rate, None for the paper's model.
    ``initial_surface``: a :class:`Surface`, or a pair (x_nm, height_nm), the
    line starts from; None for a flat surface. ``initial_exposure``: with τ, an
    :class:`Exposure`, or a pair (x_nm, time_s), the line starts from; None for fresh material.
    The scene is checked (:func:`validate_scene`) before it is returned.
    """
    if alpha is not None and pileup == "1d":
        pileup = "custom"
    if initial_surface is not None and not isinstance(initial_surface, Surface):
        x_nm, height_nm = initial_surface
        initial_surface = Surface(jnp.asarray(x_nm), jnp.asarray(height_nm))
    if initial_exposure is not None and not isinstance(initial_exposure, Exposure):
        x_nm, time_s = initial_exposure
        initial_exposure = Exposure(jnp.asarray(x_nm), jnp.asarray(time_s))
    scene = Scene(
        sigma_nm=sigma_nm,
        N_nm_s=N_nm_s,
        N0_J_s=N0_J_s,
        k_N_m=k_N_m,
        v_um_s=v_um_s,
        length_um=length_um,
        alpha=_alpha_for(pileup, alpha),
        indentation_tau_s=indentation_tau_s,
        initial_surface=initial_surface,
        initial_exposure=initial_exposure,
        pileup=pileup,
        outputs=Outputs(trajectory=trajectory, lateral_force=lateral_force),
    )
    validate_scene(scene)
    return scene


# Figure 3 of the paper: σ = 50 nm, k = 2 N/m, v = 10 µm/s, U0/A = 6e-6 J/m, so
# N0 = 6e-6 J/m · N scales with N (docs/model.md section 1).
_FIGURE_3_N = {"a": 100.0, "b": 10.0, "c": 250.0}
U0_OVER_A_J_M = 12e-15 / 2e-9


@arg.accepts("rippljax.figure_3", panel=arg.Choice(tuple(_FIGURE_3_N)))
def figure_3(panel: str = "a", **overrides) -> Scene:
    """The scene of the paper's figure 3(a), (b) or (c); keywords override."""
    if panel not in _FIGURE_3_N:
        raise ValueError(f"panel: expected 'a', 'b' or 'c', got {panel!r}")
    N = _FIGURE_3_N[panel]
    params = dict(N_nm_s=N, N0_J_s=U0_OVER_A_J_M * N * 1e-9)
    params.update(overrides)
    return make_scene(**params)




@arg.accepts("rippljax.validate_scene", scene=arg.Instance(("rippljax.model.scene:Scene",)))
def validate_scene(scene: Scene) -> None:
    """Raise ValueError naming the first parameter that is not physical.

    Finite, positive (σ, k, v, length) or non-negative (N, N0), inside
    :data:`PARAMETER_RANGES`, Γ at most :data:`MAX_GAMMA`, the height scale
    Nσ/v inside :data:`HEIGHT_SCALE_NM`, α in [0, 1); τ positive, an initial
    surface finite on increasing x. The line's size (L/σ at the solver's steps)
    is checked by the solver's layout. A field may be an array (a batch of
    scenes, e.g. every point of a sweep: ``scene.replace(N_nm_s=grid, ...)``),
    and then every element is checked and the first bad one reported. Values
    traced by ``jit``, ``vmap`` or ``grad`` are skipped (``rippljax.simulate``
    cannot read them).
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
        array = _concrete(getattr(scene, name))
        if array is None:
            continue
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
    alpha = _concrete(scene.alpha)
    if alpha is not None and not np.all(np.isfinite(alpha) & (alpha >= ALPHA_RANGE[0]) & (alpha < ALPHA_RANGE[1])):
        value = float(alpha[~(np.isfinite(alpha) & (alpha >= 0) & (alpha < 1))].flat[0]) if alpha.ndim else float(alpha)
        raise ValueError(f"alpha: must be a finite number in [0, 1), got {value}")
    if all(n in values for n in ("N0_J_s", "k_N_m", "sigma_nm", "v_um_s")):
        gamma = values["N0_J_s"] * 1e15 / (values["k_N_m"] * values["sigma_nm"] * values["v_um_s"])
        if not np.all(gamma <= MAX_GAMMA):
            value = float(np.max(gamma))
            raise ValueError(f"N0_J_s: Γ = N0/(kσv) = {value:.3g} exceeds {MAX_GAMMA:g} (permanent stick sets in "
                             "at Γ ≈ 2); check the units of N0 (J/s), k, σ and v")
    if all(n in values for n in ("N_nm_s", "sigma_nm", "v_um_s")):
        scale = values["N_nm_s"] * values["sigma_nm"] / (values["v_um_s"] * 1e3)
        lo, hi = HEIGHT_SCALE_NM
        outside = (values["N_nm_s"] > 0) & ((scale < lo) | (scale > hi))
        if np.any(outside):
            value = float(np.broadcast_to(scale, outside.shape)[outside].flat[0])
            raise ValueError(f"N_nm_s: the height scale Nσ/v = {value:.3g} nm is outside [{lo:g}, {hi:g}] nm; "
                             "check the units of N (nm/s), σ (nm) and v (µm/s)")
    _validate_effects(scene)


#: A scene argument of a public function: a :class:`Scene` that :func:`validate_scene` accepts.
SCENE = arg.Instance(("rippljax.model.scene:Scene",), then=lambda name, scene: validate_scene(scene))


def _concrete(value):
    """A parameter's values as a float64 array (as given), or None when they are traced."""
    try:
        return np.asarray(value, dtype=np.float64)
    except (jax.errors.ConcretizationTypeError, jax.errors.TracerArrayConversionError, TypeError):
        return None


def _validate_effects(scene: Scene) -> None:
    """The optional effects: τ positive; an initial surface or exposure finite, on increasing x, of matching
    shape (an exposure non-negative, and only with τ)."""
    if scene.indentation_tau_s is not None:
        tau = _concrete(scene.indentation_tau_s)
        if tau is not None and not np.all(np.isfinite(tau) & (tau > 0)):
            value = float(tau[~(np.isfinite(tau) & (tau > 0))].flat[0]) if tau.ndim else float(tau)
            raise ValueError(f"indentation_tau_s: must be a positive number of seconds, got {value}")
        if tau is not None:
            lo, hi = TAU_RANGE_S
            if np.any((tau < lo) | (tau > hi)):
                value = float(tau[(tau < lo) | (tau > hi)].flat[0]) if tau.ndim else float(tau)
                raise ValueError(f"indentation_tau_s: {value:g} s is outside the accepted range [{lo:g}, {hi:g}] s")
            v, sigma = _concrete(scene.v_um_s), _concrete(scene.sigma_nm)
            if v is not None and sigma is not None:
                ratio = np.asarray(groups.tau_over_transit(tau, v, sigma))
                lo, hi = TAU_OVER_TRANSIT_RANGE
                bad = (ratio < lo) | (ratio > hi)
                if np.any(bad):
                    value = float(ratio[bad].flat[0]) if ratio.ndim else float(ratio)
                    raise ValueError(f"indentation_tau_s: vτ/σ = {value:.3g} is outside [{lo:g}, {hi:g}]; check "
                                     "the units of τ (s), v (µm/s) and σ (nm)")
    if scene.initial_exposure is not None:
        if scene.indentation_tau_s is None:
            raise ValueError("initial_exposure: an exposure only matters with a viscoplastic rate; "
                             "give indentation_tau_s too")
        _validate_profile("initial_exposure", scene.initial_exposure.x_nm, scene.initial_exposure.time_s, "time_s")
        e = _concrete(scene.initial_exposure.time_s)
        if e is not None and np.any(e < 0):
            raise ValueError("initial_exposure: time_s must not be negative")
    surface = scene.initial_surface
    if surface is None:
        return
    _validate_profile("initial_surface", surface.x_nm, surface.height_nm, "height_nm")
    _validate_coverage(surface.x_nm, _concrete(scene.length_um))


def _validate_coverage(x_nm, length_um) -> None:
    """An initial surface spans the line, 0 to its length (nm), to within one of its own steps at each end:
    outside its x the solver holds its end values, which for a profile beside the line is a flat surface."""
    x = _concrete(x_nm)
    if x is None or length_um is None or x.ndim != 1:
        return
    step = float(np.median(np.diff(x)))
    end = float(np.max(length_um)) * 1e3
    if x[0] > step or x[-1] < end - step:
        raise ValueError(f"initial_surface: x_nm spans {x[0]:g} to {x[-1]:g} nm, which does not cover the line "
                         f"(0 to {end:g} nm from its start); give h0 over the whole line")


def _validate_profile(what, x, y, y_name):
    """A profile (x_nm, y) given by the user: the same length (>= 2), finite, x increasing strictly."""
    x, h = _concrete(x), _concrete(y)
    if x is None or h is None:
        return
    if x.shape[-1:] != h.shape[-1:] or x.shape[-1] < 2:
        raise ValueError(f"{what}: x_nm and {y_name} need the same length (>= 2), got "
                         f"{x.shape} and {h.shape}")
    for name, array in (("x_nm", x), (y_name, h)):
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{what}: {name} must be finite (a NaN or inf at index "
                             f"{int(np.argmax(~np.isfinite(array.reshape(-1))))})")
    if np.any(np.diff(x, axis=-1) <= 0):
        raise ValueError(f"{what}: x_nm must increase strictly")
