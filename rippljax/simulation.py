"""``simulate``: a scene in physical units in, a :class:`Simulation` in physical units out.

The one way through the solvers: every entry point (the Python API, every
command, every batch) calls :func:`simulate`, which checks the scene, sizes the
line, runs the solver through :func:`rippljax.solvers.integrate.integrate` and
converts the result to the paper's units.
"""

from __future__ import annotations

import functools
import math

import equinox as eqx
import jax
import jax.numpy as jnp

from . import arguments as arg
from .model import groups
from .model.limits import check_layout, check_line
from .model.scene import SCENE, Scene, validate_scene
from .solvers.base import AbstractTipSolver, Line
from .solvers.field import Fields, grid_origin, grid_spacing, potential
from .solvers.integrate import integrate
from .solvers.layout import MIN_FOLD_SPACING, Layout
from .solvers.slips import SlipLog
from .solvers.smooth import SmoothTracker


class Simulation(eqx.Module):
    """One simulated line.

    Attributes:
        scene: the scene simulated.
        x_nm, height_nm: the final profile h(x) on the solver's grid (the line runs
            from 0 to ``length_um``, with a margin of 10.5σ on each side).
        slips: where each slip landed (σ from the line's start), in order; read by
            :func:`rippljax.observables`.
        tip_nm, support_nm, time_s, lateral_force_nN: per-step records, ``None``
            unless the scene's outputs ask for them.
        exposure_s: with a viscoplastic τ, the exposure e(x) (s) on the grid
            after the line (what a scan program carries to the next pass as
            :class:`rippljax.model.scene.Exposure`); None without τ.
        complete: whether the support reached the line's end and every slip was
            logged (the scan and the slip log are sized for the densest slips a
            line can have; a line beyond that ends short, and its observables would
            not be the line's).
    """

    scene: Scene
    x_nm: jax.Array
    height_nm: jax.Array
    slips: SlipLog
    tip_nm: jax.Array | None = None
    support_nm: jax.Array | None = None
    time_s: jax.Array | None = None
    lateral_force_nN: jax.Array | None = None
    complete: jax.Array | bool = True
    exposure_s: jax.Array | None = None


#: Shortest line (σ): its steady part, the middle 60 %, then spans 3σ (75 grid nodes).
MIN_LENGTH_OVER_SIGMA = 5.0


def concrete_length_over_sigma(scene: Scene) -> float:
    """L/σ as a number, checked; ValueError if it is traced (pass a layout then) or too short."""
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


@arg.accepts("rippljax.layout_for",
             length_over_sigma=arg.Number(0.0, math.inf, lo_open=True, deferred=True, reported_as="where"),
             solver=arg.SOLVER, where=arg.Text(), nodes_where=arg.Text(optional=True),
             steps_where=arg.Text(optional=True), names=arg.Instance(("builtins:dict",), optional=True))
def layout_for(length_over_sigma: float, solver: AbstractTipSolver | None = None, *, where: str = "length_um",
               nodes_where: str | None = None, steps_where: str | None = None, names: dict | None = None) -> Layout:
    """The static array sizes of a line of ``length_over_sigma`` with ``solver`` (default :class:`SmoothTracker`).

    Fix them when the line length or σ is traced (``jax.grad`` with respect to
    σ, a ``vmap`` over lengths): pass the result as ``simulate(..., layout=...)``.
    Raises ValueError, naming ``where`` (or ``nodes_where``/``steps_where`` for
    too many grid nodes or steps), when the line exceeds the resource bounds of
    :mod:`rippljax.model.limits`: checked before anything is allocated or compiled.
    ``names`` renames the line and the steps in the message's advice (a command
    passes its flags).
    """
    solver = SmoothTracker() if solver is None else solver
    L = check_line(length_over_sigma, solver, where=where, nodes_where=nodes_where, steps_where=steps_where,
                   names=names)
    layout = solver.layout(L)
    check_layout(layout, where=where, nodes_where=nodes_where, steps_where=steps_where, names=names)
    return layout


def ended_short_message(what: str) -> str:
    """The error for a line that is not :attr:`Simulation.complete` (one text for every caller)."""
    return (
        f"{what} folded more than once per {MIN_FOLD_SPACING:g}σ of support, more often than the solver's scan has "
        "room for, and ended short of its length; this scene is outside what the solver is sized for"
    )


@arg.accepts("rippljax.simulate", scene=SCENE, solver=arg.SOLVER, layout=arg.LAYOUT, throw=arg.Flag())
def simulate(scene: Scene, solver: AbstractTipSolver | None = None, *, layout: Layout | None = None,
             throw: bool = True) -> Simulation:
    """Simulate one line of ``scene``.

    Arguments:
        scene: the line, in the paper's units (:func:`rippljax.make_scene`).
        solver: the tip model and its resolution (default :class:`SmoothTracker`).
        layout: the static array sizes (default: from the scene's L/σ); give it
            when L/σ is traced.
        throw: raise when the scene is not physical or the line ended short
            (``ValueError`` for concrete values, an ``EquinoxRuntimeError`` under
            ``jit``); with ``throw=False`` a short line only sets
            :attr:`Simulation.complete` to False.

    Returns:
        A :class:`Simulation`. Differentiable in every numeric field of the scene
        and the solver; under ``jax.grad`` with respect to σ or the length the
        array sizes stay those of the primal value, and the grid stretches.
    """
    solver = SmoothTracker() if solver is None else solver
    validate_scene(scene)
    solver.validate(scene)
    if layout is None:
        layout = layout_for(concrete_length_over_sigma(scene), solver)
    sim = _simulate(scene, solver, layout)
    if throw:
        try:
            complete = bool(sim.complete)
        except jax.errors.ConcretizationTypeError:
            return eqx.error_if(sim, ~sim.complete, ended_short_message("the line"))
        if not complete:
            raise ValueError(f"length_um: {ended_short_message('the line')}")
    return sim


def line_of(scene: Scene, layout: Layout) -> Line:
    """The scene in the solvers' dimensionless terms (docs/model.md section 2), on the layout's grid."""
    dtype = jnp.result_type(float)
    length = jnp.asarray(scene.length_over_sigma, dtype)
    tau = None if scene.indentation_tau_s is None else jnp.asarray(scene.tau_over_transit, dtype)
    initial = None
    if scene.initial_surface is not None:
        initial = initial_fields(scene, length, layout.n_nodes)
    exposure = None
    if scene.initial_exposure is not None and tau is not None:
        exposure = initial_exposure_fields(scene, length, layout.n_nodes)
    return Line(Gamma=jnp.asarray(scene.Gamma, dtype), alpha=jnp.asarray(scene.alpha, dtype), length=length,
                scene=scene, record=scene.outputs.per_step, tau=tau, initial=initial, initial_exposure=exposure)


def _on_grid(x_nm, values, scene, length, n_nodes: int):
    """A profile interpolated linearly to the solver's nodes (held at its end values beyond the given x)."""
    dtype = length.dtype
    dx = grid_spacing(length, n_nodes)
    xi = grid_origin(dtype) + jnp.arange(n_nodes) * dx
    return jnp.interp(xi * scene.sigma_nm, jnp.asarray(x_nm, dtype), jnp.asarray(values, dtype)), dx


def initial_exposure_fields(scene: Scene, length, n_nodes: int) -> Fields:
    """e and e′ of the scene's initial exposure on the solver's grid, e in units of σ/v (e·v/σ from seconds)."""
    exposure = scene.initial_exposure
    e_s, dx = _on_grid(exposure.x_nm, exposure.time_s, scene, length, n_nodes)
    e = e_s * (scene.v_um_s * 1e3 / scene.sigma_nm)
    return Fields(e, jnp.gradient(e, dx))


def initial_fields(scene: Scene, length, n_nodes: int) -> Fields:
    """Ŵ′ and Ŵ″ of the scene's initial surface on the solver's grid (Ŵ = h/(Nσ/v), docs/model.md section 8).

    The heights are interpolated linearly to the grid's nodes (held at their end
    values beyond the given x), the two derivatives taken by central differences.
    """
    return initial_surface_on_grid(scene, length, n_nodes)[1]


def initial_surface_on_grid(scene: Scene, length, n_nodes: int) -> tuple[jax.Array, Fields]:
    """Ŵ of the scene's initial surface at the grid's nodes, and its :func:`initial_fields`."""
    dtype = length.dtype
    dx = grid_spacing(length, n_nodes)
    xi = grid_origin(dtype) + jnp.arange(n_nodes) * dx
    surface = scene.initial_surface
    h = jnp.interp(xi * scene.sigma_nm, jnp.asarray(surface.x_nm, dtype), jnp.asarray(surface.height_nm, dtype))
    W = h / scene.height_scale_nm
    dW = jnp.gradient(W, dx)
    return W, Fields(dW, jnp.gradient(dW, dx))


def heights_from_fields(scene: Scene, fields: Fields, length, n_nodes: int) -> jax.Array:
    """h (nm) at the grid's nodes of a surface the solver holds as ``fields``.

    Without an initial surface, Ŵ is the Hermite integral of the fields from the
    untouched left end (Ŵ = 0 there). With one, h is the initial surface as
    interpolated (exactly, not the integral of its finite-difference slopes,
    which would drop its height at the left end) plus the integral of what the
    scan changed.
    """
    dx = grid_spacing(length, n_nodes)
    if scene.initial_surface is None:
        return scene.height_scale_nm * potential(fields, dx)
    W0, start = initial_surface_on_grid(scene, length, n_nodes)
    change = Fields(fields.dW - start.dW, fields.d2W - start.d2W)
    return scene.height_scale_nm * (W0 + potential(change, dx))


@functools.partial(jax.jit, static_argnames=("layout",))
def _simulate(scene: Scene, solver: AbstractTipSolver, layout: Layout) -> Simulation:
    raw = integrate(solver, line_of(scene, layout), layout)
    sigma = scene.sigma_nm
    tip_nm = support_nm = time_s = force = None
    if raw.records is not None:
        tip, support = raw.records.tip, raw.records.support
        support_nm = support * sigma
        time_s = groups.time_s(support_nm, scene.v_um_s)
        if scene.outputs.trajectory:
            tip_nm = tip * sigma
        if scene.outputs.lateral_force:
            force = scene.force_scale_nN * (support - tip)
    complete = (raw.support_end >= scene.length_over_sigma * (1.0 - 1e-5)) & ~raw.slips.overflowed
    exposure_s = None if raw.exposure is None else raw.exposure * (sigma / (scene.v_um_s * 1e3))
    return Simulation(
        scene=scene,
        x_nm=raw.xi * sigma,
        height_nm=scene.height_scale_nm * raw.W_hat if scene.initial_surface is None else heights_from_fields(
            scene, raw.fields, jnp.asarray(scene.length_over_sigma, raw.xi.dtype), layout.n_nodes),
        slips=raw.slips,
        tip_nm=tip_nm,
        support_nm=support_nm,
        time_s=time_s,
        lateral_force_nN=force,
        complete=complete,
        exposure_s=exposure_s,
    )
