"""What the two quasi-static trackers share: their state, the window a step works in, closing a step.

A quasi-static tip sits in the local minimum of U = W(ξ) + ½(ξ − s)² it is in:
it rides a rising branch of φ(ξ) = ξ + W′(ξ) through φ = s and slips when the
branch ends at a fold. Each step of the support:

1. writes the last step's window back into the fields (first, so that every
   read of the fields in this step comes after their one write: written at the
   end of the step instead, the write waited on reads that XLA had fused into
   the root searches, and it copied both fields every step, 1.8× the time);
2. opens a window around the tip's carried position and reads the fields there;
3. (the tracker's own part) finds the tip, the fold, the deposit and the landing;
4. adds its deposit to the window and records a slip.

Steps 3 and 4 see the window alone, not the fields (:func:`step` runs them as
the branch of a ``lax.cond``, see there): XLA:CPU runs them sequentially then,
which is faster (docs/sections/speed.md).

Positions inside a step are measured from the window's first node, and the
tip is carried between steps relative to the last window's first node: absolute
positions are ~200σ on a 10 µm line, where float32 resolves 1.5e-5σ, ~1e-3 of a
fine support step, and φ(ξ) − s, ξ − s and the Hermite cell coordinate were
differences of such numbers (a rough float32 forward map).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

from ..model.kernel import KERNEL_REACH, kernel_d1_d2
from . import field, slips
from .base import Line, StepRecord
from .field import Fields
from .hermite import hermite
from .layout import Layout
from .roots import newton_bracketed, split_bits

#: Window around the tip: behind it the deposit reach, ahead of it the deposit
#: reach plus room for the fold and the landing search (past it the surface is
#: untouched, so a landing there is at ξ = s exactly).
WINDOW_BEHIND = KERNEL_REACH + 0.5
WINDOW_AHEAD = KERNEL_REACH + 1.5


class TrackerState(eqx.Module):
    """The state of a quasi-static tracker between two support steps.

    fields: Ŵ′, Ŵ″ over the grid, without the last step's window; window: that
    window's fields (written back at the start of the next step); window_start:
    its first node; tip: where the next step looks for the tip (σ from that
    node); full_steps, partial: the support s = full_steps·Δs + partial (two
    terms, so full_steps·Δs stays exact in float32); slips: the slip log;
    exposure, exposure_window: with a viscoplastic rate (``line.tau``), the
    exposure e and its slope e′ over the grid and on the last window (in a
    :class:`Fields` pair), else None.
    """

    fields: Fields
    window: Fields
    window_start: jax.Array
    tip: jax.Array
    full_steps: jax.Array
    partial: jax.Array
    slips: slips.SlipLog
    exposure: Fields | None = None
    exposure_window: Fields | None = None


class Grid(NamedTuple):
    """The numbers of the grid and the support that every step uses, the same in every step.

    dx: the node spacing; ds: the full support step; x0: the grid's first node
    (σ); xn: node positions from a window's first node; ds_hi, ds_lo, dx_hi,
    dx_lo: ds and dx split by :func:`~rippljax.solvers.roots.split_bits`; unit:
    an exact 1 that XLA cannot see through (see :func:`open_frame`). Computed
    by :func:`grid` outside the step's branches, so that XLA hoists them out of
    the loop: inside a ``lax.cond`` branch they would be recomputed every step.
    """

    dx: jax.Array
    ds: jax.Array
    x0: jax.Array
    xn: jax.Array
    ds_hi: jax.Array
    ds_lo: jax.Array
    dx_hi: jax.Array
    dx_lo: jax.Array
    unit: jax.Array


class Frame(NamedTuple):
    """One step's view of the line: the window's fields (scaled by Γ and raw), its grid, the support.

    P, Q: Γ·Ŵ′, Γ·Ŵ″ on the window; P_hat, Q_hat: Ŵ′, Ŵ″ there; start: the
    window's first node; origin: its position (σ, absolute; for records and
    slips only); xn: node positions from the window's first node; idx: node
    indices; dx: the spacing; guess: the tip's position carried from the last
    step; s0: the support at the step's start; support: the same from the
    line's start; ds: the full support step; ds_n: this step's (cut at the
    line's end); exposure_window: the exposure on this window (None without a
    viscoplastic rate); for_derivative: whether the step is the one a derivative
    sees (:func:`_flat_step`), in which the tracker computes its roots, step length
    and fold instant once (:func:`~rippljax.solvers.roots.computed_once`).
    """

    P: jax.Array
    Q: jax.Array
    P_hat: jax.Array
    Q_hat: jax.Array
    start: jax.Array
    origin: jax.Array
    xn: jax.Array
    idx: jax.Array
    dx: jax.Array
    guess: jax.Array
    s0: jax.Array
    support: jax.Array
    ds: jax.Array
    ds_n: jax.Array
    exposure_window: Fields | None = None
    for_derivative: bool = False


def init(line: Line, layout: Layout) -> TrackerState:
    """The line's initial surface (flat unless ``line.initial``), its exposure (none unless
    ``line.initial_exposure``), the tip at ξ = 0."""
    dtype = line.length.dtype
    dx = field.grid_spacing(line.length, layout.n_nodes)
    x0 = field.grid_origin(dtype)
    start = field.window_start(0, -x0, dx, layout.n_behind, layout.n_nodes, layout.n_window)
    if line.initial is None:
        fields = field.zeros(layout.n_nodes, dtype)
        window = field.zeros(layout.n_window, dtype)  # the fields start at zero, so the first window is empty
    else:
        fields = line.initial
        window = field.read(fields, start, layout.n_window)
    exposure = exposure_window = None
    if line.tau is not None:
        if line.initial_exposure is None:  # fresh material
            exposure, exposure_window = field.zeros(layout.n_nodes, dtype), field.zeros(layout.n_window, dtype)
        else:  # an earlier pass's exposure (a scan program that carries it, docs/model.md section 8)
            exposure = line.initial_exposure
            exposure_window = field.read(exposure, start, layout.n_window)
    return TrackerState(
        fields=fields,
        window=window,
        window_start=start,
        tip=-x0 - start * dx if line.initial is None else starting_equilibrium(line, window, dx, -x0 - start * dx),
        full_steps=jnp.zeros((), jnp.int32),
        partial=jnp.zeros((), dtype),
        slips=slips.empty(layout.n_slip_slots, dtype),
        exposure=exposure,
        exposure_window=exposure_window,
    )


#: Newton iterations (bisection where Newton strays) of the starting equilibrium on an initial surface.
START_ITERATIONS = 12


def starting_equilibrium(line: Line, window: Fields, dx, tip0):
    """Where a tip set down at ξ = 0, the support there, comes to rest on an existing surface (σ from the window's start).

    The tip slides down the slope of U = ΓŴ + ½(ξ − s)² from where it was set
    down (``tip0``) into the nearest well downhill: backwards to the first upward
    crossing of φ = s behind it if φ(tip0) > s, else forwards to the first ahead
    of it. The crossing is bracketed by the window's nodes and solved on the
    Hermite interpolant (Newton, bisection where it strays). The first step's own
    bracket, [guess − 2Δx, fold], assumes the guess is that equilibrium: on a slope
    the well can be several Δx away (a surface with ripples puts it up to ~2σ
    off). On a flat surface φ(tip0) = s exactly and the tip stays at ``tip0``.
    No gradient: the steps attach the implicit derivative of the tip's root.
    """
    sg = lax.stop_gradient
    P, Q = sg(line.Gamma * window.dW), sg(line.Gamma * window.d2W)
    n = P.shape[0]
    xn = jnp.arange(n) * dx
    origin = jnp.zeros((), P.dtype)
    g = xn + P - tip0  # φ − s at the nodes
    behind = hermite(P, Q, origin, dx, tip0)[0] > 0  # φ(tip0) > s: the slope falls backwards
    below = (xn < tip0) & (g <= 0)
    i_lo = n - 1 - jnp.argmax(below[::-1])  # the last node behind with φ <= s
    above = (xn > tip0) & (g >= 0)
    i_hi = jnp.argmax(above)  # the first node ahead with φ >= s
    lo = jnp.where(behind, xn[i_lo], jnp.maximum(xn[jnp.maximum(i_hi - 1, 0)], tip0))
    hi = jnp.where(behind, jnp.minimum(xn[jnp.minimum(i_lo + 1, n - 1)], tip0), xn[i_hi])
    return newton_bracketed(P, Q, origin, dx, tip0, lo, hi, tip0, START_ITERATIONS)


def full_step(line: Line, layout: Layout):
    return line.length / layout.n_support_steps


def support(line: Line, layout: Layout, state: TrackerState):
    return state.full_steps.astype(line.length.dtype) * full_step(line, layout) + state.partial


def grid(line: Line, layout: Layout) -> Grid:
    """The step's loop invariants (see :class:`Grid`)."""
    ds = full_step(line, layout)
    dx = field.grid_spacing(line.length, layout.n_nodes)
    ds_hi, ds_lo = split_bits(ds)
    dx_hi, dx_lo = split_bits(dx)
    return Grid(
        dx=dx,
        ds=ds,
        x0=field.grid_origin(line.length.dtype),
        xn=jnp.arange(layout.n_window) * dx,
        ds_hi=ds_hi,
        ds_lo=ds_lo,
        dx_hi=dx_hi,
        dx_lo=dx_lo,
        unit=lax.stop_gradient(line.length) / lax.stop_gradient(line.length),
    )


def step(line: Line, layout: Layout, state: TrackerState, on_window) -> tuple[TrackerState, StepRecord | None]:
    """One support step: write the last window back and read this step's (1, 2), then ``on_window`` (3, 4).

    on_window(line, state, frame) -> (state, record): the tracker's own part, given
    the state without its fields (``fields`` and ``exposure`` None) and the
    :class:`Frame`; it ends with :func:`close_step`. It must close over no traced
    value (pass the tracker's bound method): it is a non-differentiable argument
    of the custom JVP below.

    Evaluated, the window's part runs as the branch of a ``lax.cond`` on whether
    the line's length is a number (it always is, but XLA cannot know that; a line
    of NaN length skips its steps, and its profile is NaN all the same, through the
    grid spacing), because of how XLA:CPU runs the thunks (kernels) of a
    computation: one after the other in the calling thread if there are at most 8
    of them or if all their buffers are at most 512 bytes, else through its
    concurrent executor, whose bookkeeping and hand-offs between threads cost more
    than the few ns of work of each of the step's small thunks. The branch holds
    the window's part (about a hundred thunks on buffers of at most one window),
    so it runs sequentially; the line's time is in the README's benchmarks. (Under ``vmap`` with a batched length the ``cond`` becomes a select of
    both branches' results, over the window and the scalars only: the fields are
    written outside it.)

    Differentiated, the step is the flat one (:func:`_flat_step`, the same
    arithmetic without the ``cond``): a custom JVP, because in a gradient the
    ``cond`` kept XLA from fusing across it and its partial evaluation split each
    branch in two, which cost memory to compile.
    """
    return _sequential_step(on_window, layout, line, state)


def _open(line: Line, layout: Layout, state: TrackerState):
    """(grid, start, fields, window, exposure, exposure_window, local): the window swap of a step."""
    g = grid(line, layout)
    start = field.window_start(state.window_start, state.tip, g.dx, layout.n_behind, layout.n_nodes, layout.n_window)
    fields, window, exposure, exposure_window = _swap_windows(layout, state, start)
    local = dataclasses.replace(state, fields=None, exposure=None)
    return g, start, fields, window, exposure, exposure_window, local


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1))
def _sequential_step(on_window, layout: Layout, line: Line, state: TrackerState):
    g, start, fields, window, exposure, exposure_window, local = _open(line, layout, state)

    def on_frame(local, window, exposure_window):
        return on_window(line, local, open_frame(line, layout, local, g, start, window, exposure_window))

    def skipped(local, window, exposure_window):  # the step skipped, the window read
        return dataclasses.replace(local, window=window, window_start=start,
                                   exposure_window=exposure_window), _skipped_record(line, local)

    new, record = lax.cond(jnp.isfinite(line.length), on_frame, skipped, local, window, exposure_window)
    return dataclasses.replace(new, fields=fields, exposure=exposure), record


def _flat_step(on_window, layout: Layout, line: Line, state: TrackerState):
    """The step of :func:`step` without its ``cond`` (what a derivative sees).

    The window's part is under ``jax.checkpoint``: a gradient's recomputed chunk
    (:func:`~rippljax.solvers.integrate.integrate`) keeps only its window-sized
    inputs, and the backward pass relinearises it step by step: the same
    derivative, compiled in less memory. (``prevent_cse=False``: inside a scan CSE
    cannot merge the recomputation into the forward pass, and the optimisation
    barriers would cost compile memory.)
    """
    g, start, fields, window, exposure, exposure_window, local = _open(line, layout, state)

    @functools.partial(jax.checkpoint, prevent_cse=False)
    def on_frame(line, local, g, start, window, exposure_window):
        frame = open_frame(line, layout, local, g, start, window, exposure_window, for_derivative=True)
        return on_window(line, local, frame)

    new, record = on_frame(line, local, g, start, window, exposure_window)
    return dataclasses.replace(new, fields=fields, exposure=exposure), record


@_sequential_step.defjvp
def _sequential_step_jvp(on_window, layout, primals, tangents):
    return jax.jvp(lambda line, state: _flat_step(on_window, layout, line, state), primals, tangents)


def _swap_windows(layout: Layout, state: TrackerState, start):
    """(fields, window, exposure, exposure_window): the last window written back, this one read at node ``start``."""
    fields = field.write(state.fields, state.window_start, state.window)
    window = field.read(fields, start, layout.n_window)
    exposure = exposure_window = None
    if state.exposure is not None:
        exposure = field.write(state.exposure, state.window_start, state.exposure_window)
        exposure_window = field.read(exposure, start, layout.n_window)
    return fields, window, exposure, exposure_window


def _skipped_record(line: Line, state: TrackerState) -> StepRecord | None:
    nan = jnp.full_like(state.tip, jnp.nan)
    return StepRecord(tip=nan, support=nan) if line.record else None


def open_frame(line: Line, layout: Layout, state: TrackerState, g: Grid, start, window: Fields,
               exposure_window: Fields | None, for_derivative: bool = False) -> Frame:
    """This step's :class:`Frame`: the window at node ``start``, the support measured from it."""
    shift = (state.window_start - start).astype(g.dx.dtype) * g.dx
    # n·Δs − a·dx without rounding the two products (each ~L; see the module docstring)
    nf, af = state.full_steps.astype(g.dx.dtype), start.astype(g.dx.dtype)
    s0 = (nf * g.ds_hi - af * g.dx_hi) + (nf * g.ds_lo - af * g.dx_lo) - g.x0 + state.partial
    s_abs = support(line, layout, state)
    # Divided by an exact traced 1, because XLA counts a division as expensive and so
    # computes the window once: a plain product was fused into each of its ~50
    # consumers, every one of which then read the whole field (1.6x the step time).
    return Frame(
        P=(line.Gamma * window.dW) / g.unit,
        Q=(line.Gamma * window.d2W) / g.unit,
        P_hat=window.dW,
        Q_hat=window.d2W,
        start=start,
        origin=g.x0 + start * g.dx,
        xn=g.xn,
        idx=jnp.arange(g.xn.shape[0]),  # (an iota is not hoisted out of the loop, but fuses into its users)
        dx=g.dx,
        guess=lax.stop_gradient(state.tip + shift),
        s0=s0,
        support=s_abs,
        # the line ends at s = L: the last step is cut there, later ones advance nothing
        ds=g.ds,
        ds_n=jnp.clip(line.length - s_abs, 0.0, g.ds),
        exposure_window=exposure_window,
        for_derivative=for_derivative,
    )


def kernel_at(frame: Frame, alpha, centre, spread=None):
    """S′ and S″ of a deposit centred at ``centre`` (σ from the window's first node), on the window.

    spread: a variance (σ²) the deposit point is spread over (see ``kernel_d1_d2``).

    Three exponentials per deposit. (A one-exponential shift of one kernel per step,
    g(u − δ) = g(u)·exp(uδ − δ²/2), overflowed float32: NaN gradients at σ = 5 nm and
    NaN profiles for a tip lagging by tens of σ; it was measured no faster.)
    """
    return kernel_d1_d2((frame.xn - frame.guess) - (centre - frame.guess), alpha, spread)


def _decay(line: Line, frame: Frame, tip, ds):
    """The exposure at the tip, e0, and z = ρ·ds/τ̂: how far the rate decays (in e-folds) over a ride of ``ds``.

    ρ = ∂e/∂s + e′·dξ/ds ≈ 1 + e′(tip)/φ′(tip) is the rate at which the tip's exposure
    grows (the Gaussian exposure kernel is 1 at its centre; the tip rides its branch at
    dξ/ds = 1/φ′; a deposit centred at the tip adds no slope to φ there).
    """
    E = frame.exposure_window
    e0, de0, _ = hermite(E.dW, E.d2W, 0.0, frame.dx, tip)
    slope = 1.0 + hermite(frame.P, frame.Q, 0.0, frame.dx, tip)[1]
    rho = jnp.maximum(1.0 + de0 / jnp.maximum(slope, 0.1), 0.0)
    return e0, rho * ds / line.tau


def rate_factor(line: Line, frame: Frame, tip, ds_n):
    """The viscoplastic factor r̄ of this step's indentation rate (docs/model.md section 8), or None without τ.

    The rate is scaled by r = exp(−e(x0)/τ̂), e the exposure at the tip (in units of
    σ/v, τ̂ = vτ/σ). Over the step e(x0) grows at the rate ρ (:func:`_decay`), so the
    step's mean factor is exp(−e0/τ̂)·(1 − e^{−z})/z with z = ρΔs/τ̂: exact for a tip
    at rest (e = s) and for steady sliding (ρ = 0).
    """
    if frame.exposure_window is None:
        return None
    e0, z = _decay(line, frame, tip, ds_n)
    mean = jnp.where(z > 1e-4, -jnp.expm1(-z) / jnp.where(z > 1e-4, z, 1.0), 1.0 - 0.5 * z)
    return jnp.exp(-e0 / line.tau) * mean


def rate_weighted_point(line: Line, frame: Frame, tip, x_dep, ride):
    """The deposit point of a ride of ``ride`` (support, σ) from ``tip`` whose uniform mean is ``x_dep``,
    weighted by the decaying rate (None-free: call only with a viscoplastic rate).

    Over the ride the rate falls as e^{−z t} (t: the fraction of the ride, z from
    :func:`_decay`), so the deposit is front-loaded: for a ride linear in t its
    weighted mean sits at the fraction m(z) = 1/z − 1/(e^z − 1) of the way
    (1/2 for z → 0) instead of at half. Without it a tip landing on fresh material
    at vτ/σ below the step put the whole new pit half a ride too far ahead, a
    first-order error in the step (tests/test_viscoplastic.py holds the default
    step to the converged one at vτ/σ = 0.01).
    """
    _, z = _decay(line, frame, tip, ride)
    live = z > 1e-3
    zs = jnp.where(live, z, 1.0)
    m = jnp.where(live, 1.0 / zs - 1.0 / jnp.expm1(zs), 0.5 - z / 12.0)
    return tip + (x_dep - tip) * (2.0 * m)


def close_step(line: Line, state: TrackerState, frame: Frame, S1, S2, advance, full, next_tip, slip, landing,
               tip, *, rate=None, centre=None, spread=None) -> tuple[TrackerState, StepRecord | None]:
    """Add the deposit ``advance``·(S1, S2) to the window, move the support, log a slip.

    full: whether the step was a full support step (else ``advance`` goes to the
    partial total); next_tip: where the next step looks for the tip (σ from this
    window's first node); slip, landing: whether the tip slipped, and where to;
    tip: the tip at the step's start, for the record; rate: the viscoplastic
    factor of the deposit (None: 1), centre, spread: where it was deposited and
    the variance it was spread over, for the exposure it adds (the ride's
    exposure ∫g(ξ − ξ0(s))ds, a Gaussian of unit peak convolved with the ride).
    """
    grow = advance if rate is None else advance * rate
    window = Fields(frame.P_hat + grow * S1, frame.Q_hat + grow * S2)
    exposure_window = None
    if frame.exposure_window is not None:
        u = frame.xn - centre
        w = 1.0 if spread is None else 1.0 / (1.0 + spread)
        g = jnp.exp(-0.5 * w * u * u) if spread is None else jnp.sqrt(w) * jnp.exp(-0.5 * w * u * u)
        exposure_window = Fields(frame.exposure_window.dW + advance * g,
                                 frame.exposure_window.d2W - advance * w * u * g)
    new = TrackerState(
        fields=state.fields,
        window=window,
        window_start=frame.start,
        tip=next_tip,
        full_steps=state.full_steps + full.astype(state.full_steps.dtype),
        partial=state.partial + jnp.where(full, 0.0, advance),
        slips=slips.record(state.slips, slip, frame.origin + landing),
        exposure=state.exposure,
        exposure_window=exposure_window,
    )
    record = StepRecord(tip=frame.origin + tip, support=frame.support) if line.record else None
    return new, record


def final_fields(state: TrackerState) -> Fields:
    return field.write(state.fields, state.window_start, state.window)


def final_exposure(state: TrackerState) -> Fields | None:
    """The exposure e, e′ over the grid after the last step (units of σ/v), or None without τ."""
    if state.exposure is None:
        return None
    return field.write(state.exposure, state.window_start, state.exposure_window)
