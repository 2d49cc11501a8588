"""``simulate``: a scene in physical units in, a :class:`Simulation` in physical units out."""

from __future__ import annotations

import functools
import math

import equinox as eqx
import jax

from .model.scene import Scene
from .solvers.trackers import MIN_FOLD_SPACING, Carry, Layout, SmoothTracker, layout_for, solve_line


class Simulation(eqx.Module):
    """One simulated line.

    x_nm, height_nm: the final profile h(x) on the solver grid (the line runs
    from 0 to length_um, with a margin of GRID_MARGIN = 10.5σ on each side). tip_nm, support_nm,
    time_s, lateral_force_nN: per-step records, ``None`` unless the scene's
    outputs ask for them. slips: slip statistics in dimensionless units, which
    :func:`rippljax.observables` turns into λ and the slip count. complete:
    whether the support reached the line's end (the smooth tracker ends each
    slipping step at the slip, so its scan holds spare steps; a line that used
    them all up would end short, and its observables would not be the line's).
    """

    scene: Scene
    x_nm: jax.Array
    height_nm: jax.Array
    slips: Carry
    tip_nm: jax.Array | None = None
    support_nm: jax.Array | None = None
    time_s: jax.Array | None = None
    lateral_force_nN: jax.Array | None = None
    complete: jax.Array | bool = True


#: Shortest line (σ): its steady part, the middle 60 %, then spans 3σ (75 grid nodes).
MIN_LENGTH_OVER_SIGMA = 5.0


def concrete_length_over_sigma(scene: Scene) -> float:
    try:
        value = float(scene.length_over_sigma)
    except (jax.errors.ConcretizationTypeError, TypeError) as error:
        raise ValueError(
            "length_um/sigma_nm: the array sizes depend on the line length in units of σ; "
            "when tracing the scene, pass layout=rippljax.layout_for(L_over_sigma, solver)"
        ) from error
    if not math.isfinite(value) or value < MIN_LENGTH_OVER_SIGMA:
        raise ValueError(
            f"length_um: the line must be at least {MIN_LENGTH_OVER_SIGMA:g}σ long for a steady part "
            f"(its middle 60 %) to exist, got L/σ = {value:g}"
        )
    return value


def simulate(scene: Scene, solver=None, *, layout: Layout | None = None) -> Simulation:
    """Simulate one line of ``scene`` with ``solver`` (default :class:`SmoothTracker`).

    Differentiable in every numeric field of the scene. The array sizes come
    from the line length in units of σ; under ``jax.grad`` with respect to σ or
    the length they are fixed at the primal value, and the grid stretches.
    """
    solver = SmoothTracker() if solver is None else solver
    if hasattr(solver, "simulate"):  # a solver with its own driver (rj.DynamicTip: numeric leaves, not static)
        return solver.simulate(scene, layout=layout)
    if layout is None:
        layout = layout_for(concrete_length_over_sigma(scene), solver)
    return _simulate(scene, solver, layout)


@functools.partial(jax.jit, static_argnames=("solver", "layout"))
def _simulate(scene: Scene, solver, layout: Layout) -> Simulation:
    raw = solve_line(scene, solver, layout)
    return simulation_from_line(scene, raw, raw.carry)


def simulation_from_line(scene: Scene, raw, slips: Carry) -> Simulation:
    """A dimensionless line result (grid, W/Γ, per-step tip and support) in the scene's physical units."""
    sigma = scene.sigma_nm
    tip_nm = support_nm = time_s = force = None
    if raw.tip is not None:
        support_nm = raw.support * sigma
        time_s = support_nm / (scene.v_um_s * 1e3)
        if scene.outputs.trajectory:
            tip_nm = raw.tip * sigma
        if scene.outputs.lateral_force:
            force = scene.force_scale_nN * (raw.support - raw.tip)
    return Simulation(
        scene=scene,
        x_nm=raw.xi * sigma,
        height_nm=scene.height_scale_nm * raw.W_hat,
        slips=slips._replace(dW=None, d2W=None),
        tip_nm=tip_nm,
        support_nm=support_nm,
        time_s=time_s,
        lateral_force_nN=force,
        complete=raw.support_end >= scene.length_over_sigma * (1.0 - 1e-5),
    )


def ended_short_message(what: str) -> str:
    """The error for a line that is not ``Simulation.complete`` (one text for the CLI and rj.sweep)."""
    return (
        f"{what} folded more than once per {MIN_FOLD_SPACING:g}σ of support, more often than the solver's scan has "
        "room for, and ended short of its length; this scene is outside what the solver is sized for"
    )
