"""The line solver: ``lax.scan`` over support steps, the surface as two fields, the tip tracked.

State (dimensionless, DESIGN.md section 2): the interaction potential per unit Γ,
stored as its derivatives Ŵ' and Ŵ'' on a uniform grid (W = Γ·Ŵ, h = (Nσ/v)·Ŵ),
and the tip position ξ. Each step of the support s → s + Δs

1. finds the tip's equilibrium φ(ξ) = ξ + W'(ξ) = s from its carried guess
   (Newton on the C¹ Hermite interpolant; the gradient is attached by one
   implicit-function step, so it is the exact dξ = -∂φ/φ');
2. looks ahead on the tip's rising branch of φ for the fold φ* (where φ' = 0);
3. if the branch vanishes inside the step, locates the fold instant s* and
   the landing point ξ_L (where φ next rises through s*), and ends the step
   there: the next step starts at s* from ξ_L, so each ripple period is stepped
   from its own slip; steps shorten geometrically as the support nears φ*, so
   the last steps before a slip, where ξ(s) ~ √(φ* − s), are short;
4. deposits the kernel of eq. (1) in a window around the tip only, at the
   tip's mean position over the step.

Two trackers share this loop. :class:`SmoothTracker` locates the fold *within*
the step with the potential interpolated to s* (the event-consistent tracker of
DESIGN.md section 4): a fold that crosses a step boundary changes nothing
discontinuously, so ``jax.grad`` of the observables agrees with finite
differences. :class:`QuasistaticTracker` lets the tip jump at the end of the
step in which its minimum vanished: the plain exact tracker, used at a fine
support step to validate the smooth one.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

from .hermite import hermite
from ..model.kernel import KERNEL_REACH, kernel_d1_d2
from ..model.scene import Scene
from .slips import record_slip

#: Grid margin (σ) on both sides of the line, so every deposit stays on the grid.
GRID_MARGIN = KERNEL_REACH + 1.0
#: Window around the tip: behind it the deposit reach, ahead of it the deposit
#: reach plus room for the fold and the landing search (past it the surface is
#: untouched, so a landing there is at ξ = s exactly).
WINDOW_BEHIND = KERNEL_REACH + 0.5
WINDOW_AHEAD = KERNEL_REACH + 1.5
#: Steps per checkpointed chunk: backprop stores the fields once per chunk and
#: recomputes the chunk, so gradient memory grows with line/chunk, not line×steps.
CHUNK = 64
#: Passes that move the fold point to the fold of the fields at the fold instant
#: (in the fold test whose fields are deposited; the first, predicting pass has none).
FOLD_REFINE = 1
#: Newton steps on φ' = 0 from the linear guess between two nodes (φ* is stationary there).
FOLD_POLISH = 1
#: Deposit the pre-fold part of a step at the tip's mean position (two-pass fold test).
DEPOSIT_MEAN = True
#: Shortest jump (σ) counted as a slip.
MIN_SLIP = 1.0
#: Shortest jump (σ) at which a slipping step ends at the fold instant (see the step's deposit).
MIN_RESTART_JUMP = 0.05
#: Support travelled (σ) between two folds, at least, for sizing the scan: slips are
#: λ ≥ λ_c ≈ 4.4σ apart; near Γ_c the sub-σ jumps before the first slips came 5.9σ apart.
#: A line that still runs out of steps ends short, and ``Simulation.complete`` says so.
MIN_FOLD_SPACING = 4.0
#: Graded approach to a fold: a step that starts GAP = φ* − s short of the fold of
#: the tip's branch advances at most GRADE_RATIO·GAP, but at least GRADE_FLOOR·Δs.
#: Without it the step that ends at a slip was any fraction θ of Δs, and its error
#: (the deposit over a ride with ξ ~ √(φ* − s)) varied with θ: as θ moved with a
#: parameter, the forward map wiggled and AD at Δs = 0.2σ was 11 % off the
#: converged derivative at Γ = 0.75 (now within 0.1 %).
GRADE_RATIO = 0.5
GRADE_FLOOR = 0.125
#: A fold's grading fades in with its curvature |φ''| (1/σ) up to this value, so a
#: fold that appears as a tangency (φ'' = 0) does not shorten the step at once.
GRADE_CURVATURE = 0.2
#: Steps per fold, at most, that the graded approach and the restart take (for sizing the scan).
STEPS_PER_FOLD = 6


class SmoothTracker(eqx.Module):
    """Event-consistent quasi-static tracker: accurate at coarse steps, smooth for AD.

    support_step: Δs in units of σ; grid_step: grid spacing in units of σ;
    newton_iterations: per root, from a prediction a step ahead. The defaults
    (σ/5, σ/5, 1) are the ``default`` accuracy preset: λ and A within 0.35 % of
    converged over ripples, the onset and bumps (0.06 % at figure 3(a)), AD
    within 1.5 % of converged finite differences on the paper's 10 µm line, and
    the onset of slips 1.4 % high in Γ (``rippljax.critical_gamma`` uses Δs
    σ/20). Measured in ``benchmarks/`` and the tests; see the README.
    """

    support_step: float = eqx.field(static=True, default=0.2)
    grid_step: float = eqx.field(static=True, default=0.2)
    newton_iterations: int = eqx.field(static=True, default=1)

    event_consistent = True


class QuasistaticTracker(eqx.Module):
    """The exact tracker: the tip jumps at the end of the step in which its minimum vanished.

    The slip time is quantised to the step, so it needs a fine support step;
    it is the reference the smooth tracker is validated against.
    """

    support_step: float = eqx.field(static=True, default=0.005)
    grid_step: float = eqx.field(static=True, default=0.04)
    newton_iterations: int = eqx.field(static=True, default=4)

    event_consistent = False


SOLVERS = {"smooth": SmoothTracker, "quasistatic": QuasistaticTracker}


class Layout(NamedTuple):
    """Static array sizes of one line (shapes must be known to ``jit``).

    n_steps: scan length; n_support_steps: L / Δs (the support step is
    L / n_support_steps). They are equal unless the tracker restarts its steps
    at each slip, which takes one extra, partial step per slip.
    """

    n_steps: int
    n_nodes: int
    n_behind: int
    n_window: int
    n_support_steps: int


def layout_for(length_over_sigma: float, solver) -> Layout:
    """Array sizes for a line of the given length (in σ) at the solver's resolution."""
    L = float(length_over_sigma)
    event = getattr(solver, "event_consistent", False)
    if event:  # exact: the total below is rounded to whole chunks instead
        n_support = max(1, math.ceil(L / solver.support_step - 1e-9))
    else:
        n_support = CHUNK * max(1, math.ceil(L / solver.support_step / CHUNK))
    n_steps = n_support
    if event:
        # the partial steps of each fold's graded approach and restart; folds are at
        # least MIN_FOLD_SPACING apart in support (chunks past the line's end are skipped)
        n_steps = n_support + STEPS_PER_FOLD * math.ceil(L / MIN_FOLD_SPACING) + 8
        # whole chunks only: a last, shorter chunk is a second copy of the step in the
        # compiled program (four in a gradient), which doubled the compile's memory
        n_steps = CHUNK * math.ceil(n_steps / CHUNK)
    n_nodes = math.ceil((L + 2 * GRID_MARGIN) / solver.grid_step) + 1
    n_behind = math.ceil(WINDOW_BEHIND / solver.grid_step)
    n_window = n_behind + math.ceil(WINDOW_AHEAD / solver.grid_step) + 1
    if n_window > n_nodes:
        n_nodes = n_window
    return Layout(n_steps, n_nodes, n_behind, n_window, n_support)


class Carry(NamedTuple):
    dW: jax.Array  # Ŵ' on the grid
    d2W: jax.Array  # Ŵ'' on the grid
    n_slips: jax.Array
    last_landing: jax.Array
    steady_first: jax.Array
    steady_last: jax.Array
    steady_count: jax.Array
    taper_sum: jax.Array
    taper_spacing_sum: jax.Array


class LineResult(NamedTuple):
    """Raw solver output in dimensionless units (see :func:`rippljax.simulate`)."""

    xi: jax.Array
    W_hat: jax.Array
    carry: Carry
    tip: jax.Array | None
    support: jax.Array | None
    support_end: jax.Array  # σ; equals L unless the line ran out of steps


def _newton_bracketed(Pw, Qw, xa, dx, target, lo, hi, guess, iterations):
    """Root of ξ + P(ξ) = target in [lo, hi] (f(lo) <= 0 <= f(hi)); Newton, bisection if it strays.

    Runs without gradients: the caller attaches the implicit derivative.

    A Newton step that leaves the bracket by rounding only (a few ulps) is
    clipped to it, not replaced by a bisection. At a converged iterate that has
    just become the bracket's end, f is rounding noise of either sign (a recorded
    f and the bracket test were seen to disagree in sign), so the step can
    overshoot by an ulp; bisecting there threw the root away, and the remaining
    iterations left it up to 1e-3σ off. Which roots hit this depended on the
    rounding of the compiled program, which vmap over the line length changes:
    batched lines disagreed with unbatched ones in value (1e-5, float64) and in
    gradient (1e-4).
    """
    x = jnp.clip(guess, lo, hi)
    eps = jnp.finfo(x.dtype).eps
    for _ in range(iterations):
        p, dp, _ = hermite(Pw, Qw, xa, dx, x)
        f = x + p - target
        fp = 1.0 + dp
        below = f < 0
        lo = jnp.where(below, x, lo)
        hi = jnp.where(below, hi, x)
        step = x - f / jnp.where(fp > 0, fp, 1.0)
        tol = 4 * eps * (1.0 + jnp.abs(x))
        ok = (fp > 0) & (step >= lo - tol) & (step <= hi + tol)
        x = jnp.where(ok, jnp.clip(step, lo, hi), 0.5 * (lo + hi))
    return x


@jax.custom_jvp
def _implicit(Pw, Qw, xa, dx, x_hat, target):
    """x̂ (a root of ξ + P(ξ) = target found without gradients) with the implicit gradient.

    The value is x̂ exactly; the tangent is -(∂P - ∂target)/φ', the
    implicit-function derivative of the root. (A plain Newton step here would
    also move the value, and by a lot where φ' is near zero.) A custom JVP, so
    the forward pass computes nothing here.
    """
    return lax.stop_gradient(x_hat)


@_implicit.defjvp
def _implicit_jvp(primals, tangents):
    Pw, Qw, xa, dx, x_hat, target = primals
    tPw, tQw, txa, tdx, _, ttarget = tangents
    x_hat = lax.stop_gradient(x_hat)
    (_, dp, _), (tp, _, _) = jax.jvp(lambda P, Q, a, d: hermite(P, Q, a, d, x_hat), (Pw, Qw, xa, dx), (tPw, tQw, txa, tdx))
    # A root its bracket pinned at a fold (the end-of-step root of a step that slips,
    # the tip at a missed fold) has φ' = 0 to rounding, in float32 often exactly 0.0.
    # Its caller discards it (jnp.where), but backprop still divides the zero
    # cotangent by φ': 0/0 = NaN in the gradient. There is no derivative there; give 0.
    slope = lax.stop_gradient(1.0 + dp)
    ok = slope != 0
    return x_hat, jnp.where(ok, -(tp - ttarget) / jnp.where(ok, slope, 1.0), 0.0)


def _fold(Pw, Qw, xa, dx, tip, idx):
    """The fold of the tip's rising branch: first φ' = 0 ahead of the tip (no gradient).

    Returns whether there is one in the window, its position (the window's end
    if none) and the node just past it.
    """
    n = Pw.shape[0]
    i_tip = jnp.floor((tip - xa) / dx)
    mask = (idx > i_tip) & (1.0 + Qw <= 0.0)
    found = jnp.any(mask)
    f = jnp.clip(jnp.argmax(mask), 1, n - 1)
    q0 = 1.0 + Qw[f - 1]
    q1 = 1.0 + Qw[f]
    left = xa + (f - 1) * dx
    x = left + dx * jnp.where(q0 > 0, q0 / (q0 - q1), 0.0)
    x = _polish_fold(Pw, Qw, xa, dx, x, jnp.maximum(left, tip), left + dx)
    end = xa + (n - 1) * dx
    return found, lax.stop_gradient(jnp.where(found, x, end))


@jax.custom_jvp
def _implicit_fold(Pw, Qw, xa, dx, x_hat, found):
    """x̂ (a zero of φ' found without gradients) with the implicit gradient -∂φ'/φ''.

    φ at the fold is stationary in ξ only for the fields whose fold it is (the
    step's end prediction); θ also reads φ there with the step's *start* fields,
    where φ' = O(Δs) ≠ 0, so the fold's own motion with the parameters matters.
    A custom JVP, so the forward pass computes nothing here.
    """
    return lax.stop_gradient(x_hat)


@_implicit_fold.defjvp
def _implicit_fold_jvp(primals, tangents):
    Pw, Qw, xa, dx, x_hat, found = primals
    tPw, tQw, txa, tdx, _, _ = tangents
    x_hat = lax.stop_gradient(x_hat)
    (_, _, d2p), (_, tdp, _) = jax.jvp(lambda P, Q, a, d: hermite(P, Q, a, d, x_hat), (Pw, Qw, xa, dx), (tPw, tQw, txa, tdx))
    curvature = lax.stop_gradient(d2p)
    ok = found & (curvature < 0)
    return x_hat, -jnp.where(ok, tdp / jnp.where(ok, curvature, -1.0), 0.0)


def _polish_fold(Pw, Qw, xa, dx, x, lo, hi, Pb=None, Qb=None, weight=None):
    """Newton on φ' = 0 within [lo, hi] (φ* is stationary there, so few steps suffice).

    With (Pb, Qb, weight) the fields are (1 − weight)·(Pw, Qw) + weight·(Pb, Qb),
    interpolated at the point only: the interpolant is linear in the fields, so no
    window-wide blend is formed.
    """
    x = jnp.clip(x, lo, hi)
    for _ in range(FOLD_POLISH):
        _, dp, d2p = hermite(Pw, Qw, xa, dx, x)
        if weight is not None:
            _, dp_b, d2p_b = hermite(Pb, Qb, xa, dx, x)
            dp, d2p = dp + weight * (dp_b - dp), d2p + weight * (d2p_b - d2p)
        x = jnp.clip(x - (1.0 + dp) / jnp.where(d2p < 0, d2p, -1.0), lo, hi)
    return x


def _landing(Pw, Qw, xa, dx, xn, target, after, idx, iterations):
    """Where φ next rises through ``target`` beyond ``after``; ξ = target if past the window."""
    phi = xn + Pw
    phi_prev = jnp.concatenate([phi[:1], phi[:-1]])
    # The first node past the fold is on the falling branch (φ' < 0), where φ is below
    # s* by only φ''δ²/2; rounding can put it above, which read as a landing at the
    # fold itself (a jump of zero, seen in float32). A rise through s* needs φ' > 0
    # at the node unless the whole cell lies past the fold.
    rising = (1.0 + Qw > 0.0) | (jnp.concatenate([xn[:1], xn[:-1]]) > after)
    cross = (xn > after) & (phi >= target) & (phi_prev < target) & rising
    found = jnp.any(cross)
    j = jnp.clip(jnp.argmax(cross), 1, Pw.shape[0] - 1)
    lo, hi = xn[j - 1], xn[j]
    f0, f1 = phi[j - 1] - target, phi[j] - target
    guess = lo + (hi - lo) * f0 / jnp.where(f0 - f1 != 0, f0 - f1, -1.0)
    x_hat = _newton_bracketed(
        lax.stop_gradient(Pw), lax.stop_gradient(Qw), lax.stop_gradient(xa), lax.stop_gradient(dx),
        lax.stop_gradient(target), lo, hi, guess, iterations,
    )
    x_hat = lax.stop_gradient(x_hat)
    inside = _implicit(Pw, Qw, xa, dx, x_hat, target)
    return jnp.where(found, inside, target)


def _mean_offset(Pa, Qa, Pb, Qb, xa, dx, x_start, x_end, s_start, s_end):
    """Mean tip position over the ride [s_start, s_end] minus x_start, by Simpson in ξ.

    The fields go linearly from (Pa, Qa) at s_start to (Pb, Qb) at s_end, so the
    tip at ξ is reached at the fraction t(ξ) = (φ_a − s_start)/(span + φ_a − φ_b)
    of the ride, and ∫ξ dt = x_end − ∫t dξ: the offset is ∫(1 − t) dξ over
    [x_start, x_end] (t = 0 and 1 at the ends, since φ_a(x_start) = s_start and
    φ_b(x_end) = s_end). Reading the ride off the end fields alone (φ_a = φ_b)
    was first-order wrong in the step: bumps at Δs 0.2σ were 0.77 % off, now 0.34 %.
    """
    span = s_end - s_start
    width = x_end - x_start

    def rest(x):
        p_b = hermite(Pb, Qb, xa, dx, x)[0]
        p_a = hermite(Pa, Qa, xa, dx, x)[0]
        den = span + p_a - p_b
        ok = den > 0
        return jnp.where(ok, (s_end - x - p_b) / jnp.where(ok, den, 1.0), 0.0)

    r = [rest(x) for x in (x_start, x_start + 0.5 * width, x_end)]
    return jnp.where(span > 0, width / 6.0 * (r[0] + 4.0 * r[1] + r[2]), 0.0)


def _split(value):
    """value = hi + lo with hi of few mantissa bits (no gradient) and lo carrying the gradient.

    An integer below 2^17 times hi is then exact, so n·Δs - a·dx can be formed
    without the rounding of the two products (each ~200σ: float32 keeps them to
    1.5e-5σ, i.e. 1e-3 of a support step). The mask is applied to the bits, so no
    algebraic simplification can undo it.
    """
    v = lax.stop_gradient(value)
    if v.dtype == jnp.float32:
        bits = lax.bitcast_convert_type(v, jnp.uint32) & jnp.uint32(0xFFFE0000)  # 6 mantissa bits
        hi = lax.bitcast_convert_type(bits, jnp.float32)
    else:
        bits = lax.bitcast_convert_type(v, jnp.uint64) & jnp.uint64(0xFFFFFFFFF0000000)  # 24 mantissa bits
        hi = lax.bitcast_convert_type(bits, v.dtype)
    return hi, value - hi


def solve_line(scene: Scene, solver, layout: Layout) -> LineResult:
    """Run one line. ``layout`` is static; every number in ``scene`` may be traced."""
    dtype = jnp.result_type(float)
    Gamma = jnp.asarray(scene.Gamma, dtype)
    alpha = jnp.asarray(scene.alpha, dtype)
    L = jnp.asarray(scene.length_over_sigma, dtype)
    n_steps, G, n_behind, Wn, n_support = layout
    ds = L / n_support
    x0 = -jnp.asarray(GRID_MARGIN, dtype)
    dx = (L + 2 * GRID_MARGIN) / (G - 1)
    idx = jnp.arange(Wn)
    iters = solver.newton_iterations
    record = scene.outputs.per_step
    event = solver.event_consistent

    unit = lax.stop_gradient(L) / lax.stop_gradient(L)  # 1.0 exactly (L > 0), opaque to XLA
    ds_hi, ds_lo = _split(ds)
    dx_hi, dx_lo = _split(dx)

    def window_after(a_ref, local):
        """The window for a position given relative to window a_ref's first node."""
        return jnp.clip(a_ref + jnp.floor(local / dx).astype(jnp.int32) - n_behind, 0, G - Wn)

    # Local coordinates: inside a step every position is measured from the window's
    # first node (xa = x0 + a·dx), and positions carried between steps are measured
    # from the last window's first node. Absolute positions are ~200σ on a 10 µm
    # line, where float32 resolves 1.5e-5σ, ~1e-3 of the step Δs = 0.02σ; φ(ξ) - s,
    # ξ - s and the Hermite cell coordinate were differences of such numbers, and
    # their rounding made the float32 forward map rough in the parameters.
    def support_local(n, a):
        """n·Δs - (x0 + a·dx), without rounding the two products."""
        nf, af = n.astype(dtype), a.astype(dtype)
        return (nf * ds_hi - af * dx_hi) + (nf * ds_lo - af * dx_lo) - x0

    def support_at(n_full, extra):
        """The support s (σ from the line's start) after n_full full steps and partial ones totalling extra."""
        return n_full.astype(dtype) * ds + extra

    def step(state, _):
        # n_full full steps and the partial ones' total `extra` make the support:
        # s = n_full·Δs + extra (two terms, so n_full·Δs stays exact in float32)
        carry, n_full, extra, a_prev, guess_prev, window_dW, window_d2W = state
        sg = lax.stop_gradient
        # The last step's window goes back into the fields first, so that every read
        # of the fields in this step comes after their one write. (Written at the end
        # of the step instead, the write waited on reads that XLA had fused into the
        # landing search and the roots, and it copied both fields every step: 1.8x the time.)
        dW_all = lax.dynamic_update_slice(carry.dW, window_dW, (a_prev,))
        d2W_all = lax.dynamic_update_slice(carry.d2W, window_d2W, (a_prev,))
        # the window, from the tip's carried position (local to the last window)
        a = window_after(a_prev, guess_prev)
        shift = (a_prev - a).astype(dtype) * dx
        xa = x0 + a * dx  # absolute, for the outputs only
        s0 = support_local(n_full, a) + extra
        s_abs = support_at(n_full, extra)
        # the line ends at s = L: the last step is cut there, later ones advance nothing
        ds_n = jnp.clip(L - s_abs, 0.0, ds)
        guess = sg(guess_prev + shift)
        x_org = jnp.zeros((), dtype)  # the Hermite origin: the window's first node (a constant)
        xn = idx * dx
        u = xn - guess

        def kernel_at(c):
            # Three exponentials per deposit. (A one-exponential shift of one kernel per step,
            # g(u - δ) = g(u)·exp(uδ - δ²/2), overflowed float32: NaN gradients at σ = 5 nm and
            # NaN profiles for a tip lagging by tens of σ; it was measured no faster.)
            return kernel_d1_d2(u - (c - guess), alpha)

        Pw_hat = lax.dynamic_slice(dW_all, (a,), (Wn,))
        Qw_hat = lax.dynamic_slice(d2W_all, (a,), (Wn,))
        # Divided by an exact traced 1, because XLA counts a division as expensive and
        # so computes the window once: a plain product was fused into each of its ~50
        # consumers, every one of which then read the whole field (1.6x the step time).
        Pw, Qw = (Gamma * Pw_hat) / unit, (Gamma * Qw_hat) / unit

        # 1. the fold of the branch the tip rides (where φ' first turns negative ahead)
        found_now, x_fold_now = _fold(sg(Pw), sg(Qw), x_org, sg(dx), guess, idx)

        # 2. the tip's equilibrium at s0 on that branch; if the branch has already
        #    vanished the bracket pins the tip at the fold and step 3 slips at once
        tip_hat = _newton_bracketed(sg(Pw), sg(Qw), x_org, sg(dx), sg(s0), guess - 2 * sg(dx), x_fold_now, guess, iters)
        tip = _implicit(Pw, Qw, x_org, dx, tip_hat, s0)
        if event:
            # A fold the last step's prediction just missed: the branch is gone at s0
            # and the tip sits at its fold (no root, so no implicit tangent); θ < 0 below
            # then moves the slip back into the last step, continuously.
            fold_now = _implicit_fold(Pw, Qw, x_org, dx, x_fold_now, found_now)
            p_fold, _, c_fold = hermite(Pw, Qw, x_org, dx, fold_now)
            missed = found_now & (sg(x_fold_now + p_fold) < s0)
            tip = jnp.where(missed, fold_now, tip)
            # the graded approach to the fold (see GRADE_RATIO)
            gap = fold_now + p_fold - s0
            graded = jnp.minimum(ds_n, jnp.maximum(GRADE_RATIO * gap, GRADE_FLOOR * ds))
            weight = jnp.clip(-sg(c_fold) / GRADE_CURVATURE, 0.0, 1.0)
            ds_n = jnp.where(found_now & ~missed, ds_n - weight * (ds_n - graded), ds_n)
        s1 = s0 + ds_n

        # 3. does the branch vanish within the step? φ at the fold point is linear in s
        #    at fixed ξ. The test must use the very fields the step then deposits:
        #    a test made with other fields (say, the deposit at the tip while the
        #    deposit goes to the tip's mean position) misses or invents folds near a
        #    step boundary, and each such slip jumps by a fraction of a step. Those
        #    jumps, many per 1e-3 change of Γ, made FD disagree with AD by 15-40 %.
        def fold_test(S1, S2, refine):
            """The fields if the step deposits (S1, S2); the fold, whether it falls in the step, θ."""
            Pe, Qe = Pw + Gamma * ds_n * S1, Qw + Gamma * ds_n * S2
            found, x_fold = _fold(sg(Pe), sg(Qe), x_org, sg(dx), tip_hat, idx)
            x_fold = _implicit_fold(Pe, Qe, x_org, dx, x_fold, found)
            fold = found & (x_fold + hermite(Pe, Qe, x_org, dx, x_fold)[0] < s1)
            if not event:
                return fold, x_fold, jnp.ones((), dtype)

            def theta_at(xf):
                p_start = xf + hermite(Pw, Qw, x_org, dx, xf)[0]
                p_end = xf + hermite(Pe, Qe, x_org, dx, xf)[0]
                ahead = p_start - s0
                behind = jnp.maximum(s1 - p_end, 0.0)
                rate = ahead + behind
                ok = fold & (rate > 0)
                th = jnp.where(ok, ahead / jnp.where(ok, rate, 1.0), 1.0)
                return jnp.clip(th, -1.0, 1.0)

            # θ < 0: the fold was passed just before s0 (see "missed"): the slip moves
            # back into the last step, with a negative deposit undoing the excess on
            # the old branch. (θ clipped at 0 pinned such slips to the step boundary,
            # a kink whose tangent loses the slip's timing.)
            theta = theta_at(x_fold)
            for _ in range(refine):
                # move the fold point to the fold of the fields at the fold instant,
                # where φ_θ' = 0: θ is then stationary in it, and a fold instant at
                # θ → 0 equals the last step's test at θ = 1 (no jump between them)
                th = sg(theta)
                xf = _polish_fold(sg(Pw), sg(Qw), x_org, sg(dx), sg(x_fold), sg(x_fold) - 2 * sg(dx),
                                  sg(x_fold) + 2 * sg(dx), sg(Pe), sg(Qe), th)
                x_fold = jnp.where(fold, xf, x_fold)
                theta = theta_at(x_fold)
            return fold, x_fold, theta

        def end_root(S1, S2, theta, hi):
            """The fields at the fold instant (s1 without a fold) and the end-of-step root on the branch."""
            Pl, Ql = Pw + theta * Gamma * ds_n * S1, Qw + theta * Gamma * ds_n * S2
            slope = 1.0 + hermite(Pl, Ql, x_org, dx, tip_hat)[1]
            predicted = tip_hat + ds_n / jnp.maximum(sg(slope), 1e-6)
            stay_hat = _newton_bracketed(sg(Pl), sg(Ql), x_org, sg(dx), sg(s1), tip_hat, hi, predicted, iters)
            return Pl, Ql, stay_hat

        def mean_deposit_point(S1, S2, fold, x_fold, theta):
            # Deposit at the tip's mean position over its ride, not its start: near a
            # fold ξ(s) ~ √(φ* - s) has an unbounded derivative, and a left-point
            # rule makes the forward map wiggle with each slip's phase in its step
            # (AD 30 % below FD at Γ = 0.9). The mean ∫(s_end - φ)dξ/Δs is stationary
            # in both end positions (φ = s there). First pass: the ride from the test
            # at the tip; second pass: the test redone with the deposit at that mean.
            s_star = s0 + theta * ds_n
            Pl, Ql, stay_hat = end_root(S1, S2, theta, x_fold)
            stay = _implicit(Pl, Ql, x_org, dx, stay_hat, s1)
            x_end = jnp.where(fold, x_fold, stay)
            return tip + _mean_offset(Pw, Qw, Pl, Ql, x_org, dx, tip, x_end, s0, s_star)

        S1, S2 = kernel_at(tip)
        # (the first pass only predicts the ride, so it skips the fold refinement)
        fold, x_fold, theta = fold_test(S1, S2, 0 if event and DEPOSIT_MEAN else FOLD_REFINE)
        if event and DEPOSIT_MEAN:
            # second pass: the test redone with the deposit at the mean position.
            # (Skipping this pass and the fold refinement far from a fold, under a
            # lax.cond, made the step slower on XLA:CPU, not faster: see speed.md.)
            x_dep = mean_deposit_point(S1, S2, fold, x_fold, theta)
            S1, S2 = kernel_at(x_dep)
            fold, x_fold, theta = fold_test(S1, S2, FOLD_REFINE)
        s_star = s0 + theta * ds_n  # the fold instant (s1 for the quasistatic tracker)
        Pl, Ql, stay_hat = end_root(S1, S2, theta, x_fold)
        landing = _landing(Pl, Ql, x_org, dx, xn, s_star, x_fold, idx, iters)
        next_guess = jnp.where(fold, sg(landing), stay_hat)

        # 4. deposit θΔs at the deposit point (the fields the fold test used). A step
        #    that slips ends at the fold instant: the next step starts there, from the
        #    landing point. So every ripple period is stepped from its own slip, and
        #    the discretisation does not depend on where a slip falls on a fixed step
        #    grid. (With a fixed grid, each slip's phase in its step moves by
        #    dsᵢ/dp ÷ Δs per unit change of a parameter p, and dsᵢ/dp grows along the
        #    line: the phase-dependent error of every slip entered AD's derivative
        #    with that lever, 5-14 % off FD on a 10 µm line.)
        #    A fold whose landing is within MIN_RESTART_JUMP of the tip (a tangency that
        #    rounding turned into a fold) does not end the step: restarted there, the next
        #    step found the same fold at θ = 0 and the support never advanced again
        #    (seen in float32). The whole step then goes to the deposit point, which is
        #    within that distance of the landing, so the two choices differ little.
        restart = fold & (landing - tip_hat > MIN_RESTART_JUMP) if event else fold
        advance = jnp.where(restart, theta, 1.0) * ds_n
        window_dW = Pw_hat + advance * S1
        window_d2W = Qw_hat + advance * S2
        full = (ds_n >= ds) & ~restart if event else ds_n >= ds
        n_full = n_full + full.astype(n_full.dtype)
        extra = extra + jnp.where(full, 0.0, advance)

        # slip statistics for the observables (kept in the carry: O(1) memory)
        # A slip carries the tip over the pile-up ahead (λ_c ≈ 4.4σ); a "fold" whose
        # landing is within MIN_SLIP of the tip is a near-tangency resolved by
        # rounding (float32 at large s), not a slip, so it is not counted.
        slip = fold & (landing - tip_hat > MIN_SLIP)
        new = record_slip(carry._replace(dW=dW_all, d2W=d2W_all), slip, xa + landing, L)
        out = (xa + tip, s_abs) if record else None
        return (new, n_full, extra, a, next_guess, window_dW, window_d2W), out

    zero = jnp.zeros((), dtype)
    init = Carry(
        dW=jnp.zeros(G, dtype),
        d2W=jnp.zeros(G, dtype),
        n_slips=jnp.zeros((), jnp.int32),
        last_landing=zero,
        steady_first=zero,
        steady_last=zero,
        steady_count=jnp.zeros((), jnp.int32),
        taper_sum=zero,
        taper_spacing_sum=zero,
    )

    @jax.checkpoint
    def chunk(state, steps):
        if record:
            return lax.scan(step, state, steps)
        # A chunk after the line's end advances nothing: skip it. The scan's spare steps
        # are sized for the densest slips, so most lines leave a chunk or more unused.
        # (Under vmap the cond becomes a select and both branches run.)
        _, n_full, extra = state[:3]
        done = L - support_at(n_full, extra) <= 1e-6 * L
        return lax.cond(done, lambda st: (st, None), lambda st: lax.scan(step, st, steps), state)

    n_chunks, n_rest = divmod(n_steps, CHUNK)
    # the tip starts at ξ = 0, i.e. at -x0 from the grid's first node
    a_init = window_after(0, -x0)
    empty = jnp.zeros(Wn, dtype)  # the fields start at zero, so the first window is empty
    state0 = (init, jnp.zeros((), jnp.int32), zero, a_init, -x0 - a_init * dx, empty, empty)
    state, per_step = lax.scan(chunk, state0, jnp.arange(n_chunks * CHUNK).reshape(n_chunks, CHUNK))
    if record:
        per_step = tuple(p.reshape(-1) for p in per_step)
    if n_rest:  # the spare steps of a restarting tracker, in a last, shorter chunk
        state, tail = chunk(state, jnp.arange(n_chunks * CHUNK, n_steps))
        if record:
            per_step = tuple(jnp.concatenate([p, q]) for p, q in zip(per_step, tail))
    final, n_full, extra, a_last, _, window_dW, window_d2W = state
    final = final._replace(
        dW=lax.dynamic_update_slice(final.dW, window_dW, (a_last,)),
        d2W=lax.dynamic_update_slice(final.d2W, window_d2W, (a_last,)),
    )
    support_end = support_at(n_full, extra)

    xi = x0 + jnp.arange(G) * dx
    # Ŵ from Ŵ' and Ŵ'' by the Hermite rule (exact for cubics); Ŵ = 0 at the untouched left end
    increments = 0.5 * dx * (final.dW[:-1] + final.dW[1:]) + dx * dx / 12.0 * (final.d2W[:-1] - final.d2W[1:])
    W_hat = jnp.concatenate([jnp.zeros(1, dtype), jnp.cumsum(increments)])
    tip = support = None
    if record:
        tip, support = per_step
    return LineResult(xi=xi, W_hat=W_hat, carry=final, tip=tip, support=support, support_end=support_end)
