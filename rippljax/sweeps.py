"""``sweep``: the observables over a 1-D or 2-D grid of N, N0, k, v, σ, batched with ``vmap``.

The tip's motion depends on Γ = N0/(kσv), α and L/σ alone (docs/model.md section
2), and λ/σ, A·v/(Nσ) with it. So a sweep first maps every grid point to its
dimensionless key (Γ, L/σ), simulates each distinct key once (a sweep over N
with N0 fixed is one line), then scales back: λ by σ, heights by Nσ/v.

The lines are run by the batch driver (:mod:`rippljax.batch`).
"""

from __future__ import annotations

from typing import Callable, Mapping, NamedTuple, Sequence

import numpy as np

from . import arguments as arg
from .batch import run_lines
from .line_observables import Observables
from .model import groups
from .model.scene import SCENE, Scene, validate_scene

#: The model's parameters (Scene field names, units in the names): a sweep may vary them.
SWEEPABLE = ("N_nm_s", "N0_J_s", "k_N_m", "v_um_s", "sigma_nm")
#: The viscoplastic time constant, sweepable too when the scene has one.
TAU = "indentation_tau_s"


class SweepResult(NamedTuple):
    """Observables over a sweep grid.

    params: every Scene parameter on the grid (name -> array of the grid's
    shape, so a tied N0 is visible). observables: :class:`Observables` whose
    fields are NumPy arrays of that shape. n_simulated: distinct lines actually
    run (points sharing Γ and L/σ share one line).
    """

    params: dict
    observables: Observables
    n_simulated: int


def _grid(axes: Mapping[str, Sequence[float]], sweepable):
    if not 1 <= len(axes) <= 2:
        raise ValueError(f"axes: sweep one parameter or a 2-D grid of two, got {list(axes)}")
    for name in axes:
        if name not in sweepable:
            raise ValueError(f"axes: {name!r} cannot be swept; choose from {', '.join(sweepable)}")
    values = []
    for name, v in axes.items():
        v = np.asarray(v, dtype=np.float64)
        if v.ndim != 1 or v.size == 0:
            raise ValueError(f"{name}: expected a non-empty 1-D sequence of values")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{name}: all values must be finite")
        values.append(v)
    return dict(zip(axes, np.meshgrid(*values, indexing="ij")))


def point_parameters(scene: Scene, axes: Mapping[str, Sequence[float]], *, scale_N0_with_N: bool = False) -> dict:
    """Every Scene parameter at every grid point (float64 NumPy arrays).

    scale_N0_with_N: keep N0/N at the scene's ratio while N varies, as the
    paper's figures 3(b) and 4(a) do (both follow the normal load), so that a
    sweep over N crosses the critical value N_c. Off, N changes the heights only.
    """
    names = SWEEPABLE + ((TAU,) if scene.indentation_tau_s is not None else ())
    grid = _grid(axes, names)
    shape = next(iter(grid.values())).shape
    params = {name: np.full(shape, float(getattr(scene, name))) for name in names}
    params["length_um"] = np.full(shape, float(scene.length_um))
    params.update(grid)
    if scale_N0_with_N and "N_nm_s" in grid and "N0_J_s" not in grid:
        if float(scene.N_nm_s) <= 0:
            raise ValueError("N_nm_s: must be positive to keep N0/N fixed while N varies")
        params["N0_J_s"] = grid["N_nm_s"] * (float(scene.N0_J_s) / float(scene.N_nm_s))
    # every point is a scene: the scene's own checks, on the whole grid at once
    validate_scene(scene.replace(**{name: params[name] for name in (*names, "length_um")}))
    return params


def dimensionless_keys(params: dict):
    """(Γ, L/σ, vτ/σ) at every point of a parameter grid (as :func:`point_parameters` returns it).

    vτ/σ is None without a viscoplastic rate (then Γ and L/σ are the whole key).
    """
    Gamma = groups.gamma(params["N0_J_s"], params["k_N_m"], params["sigma_nm"], params["v_um_s"])
    tau = None
    if TAU in params:
        tau = groups.tau_over_transit(params[TAU], params["v_um_s"], params["sigma_nm"])
    return Gamma, groups.length_over_sigma(params["length_um"], params["sigma_nm"]), tau


@arg.accepts(
    "rippljax.sweep", scene=SCENE, axes=arg.Instance(("collections.abc:Mapping",)), solver=arg.SOLVER,
    scale_N0_with_N=arg.Flag(), chunk_size=arg.Whole(1), devices=arg.Instance(("builtins:list", "builtins:tuple"),
                                                                               optional=True),
    progress=arg.Callback(),
)
def sweep(
    scene: Scene,
    axes: Mapping[str, Sequence[float]],
    *,
    solver=None,
    scale_N0_with_N: bool = False,
    chunk_size: int = 64,
    devices=None,
    progress: bool | Callable[[int], None] | None = None,
) -> SweepResult:
    """Observables of ``scene`` over a grid of one or two of N, N0, k, v, σ (and τ when the scene has one).

    axes: ``{"k_N_m": [...]}`` or two such entries (a 2-D grid, ``ij`` order).
    chunk_size: lines per compiled batch (bounds memory). devices: the devices
    to shard each batch over (default ``jax.devices()``: every process's
    under ``jax.distributed``). progress: print progress to
    stderr (default: when more than one chunk), or a callable taking the
    number of lines done.
    """
    params = point_parameters(scene, axes, scale_N0_with_N=scale_N0_with_N)
    shape = params["sigma_nm"].shape
    Gamma, L_over_sigma, tau = dimensionless_keys(params)
    if np.any(L_over_sigma <= 0):
        raise ValueError("length_um: must be positive")
    result = run_lines(scene, Gamma, L_over_sigma, tau_over_transit=tau, solver=solver, chunk_size=chunk_size,
                       devices=devices, progress=progress, label="sweep")
    sigma = params["sigma_nm"]
    height_scale = groups.height_scale_nm(params["N_nm_s"], sigma, params["v_um_s"])
    rippled = result["rippled"].reshape(shape)
    obs = Observables(
        wavelength_nm=np.where(rippled, result["wavelength_over_sigma"].reshape(shape) * sigma, np.nan),
        amplitude_nm=result["amplitude_scaled"].reshape(shape) * height_scale,
        max_height_nm=result["max_height_scaled"].reshape(shape) * height_scale,
        n_slips=result["n_slips"].reshape(shape),
        rippled=rippled,
        Gamma=Gamma.reshape(shape),
        smooth_wavelength_nm=result["smooth_wavelength_over_sigma"].reshape(shape) * sigma,
        smooth_amplitude_nm=result["smooth_amplitude_scaled"].reshape(shape) * height_scale,
    )
    return SweepResult(params=params, observables=obs, n_simulated=result["n_simulated"])
