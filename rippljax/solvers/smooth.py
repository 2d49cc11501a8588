"""The smooth tracker: an event-consistent quasi-static tip, accurate at coarse steps and smooth for AD.

Each support step s0 → s0 + Δs (see :mod:`.tracking` for what every tracker's
step shares):

1. finds the fold of the branch the tip rides (the first φ′ = 0 ahead of it)
   and the tip's equilibrium φ(ξ) = s0 on that branch;
2. shortens the step as the support nears the fold (a graded approach: at most
   half the remaining gap φ* − s0), so the error of the step that ends at a
   slip does not depend on where in the step the slip falls, and where the
   branch is flat (a ride of at most about RIDE_MAX);
3. deposits at the tip's mean position over the step's ride, spread over the
   ride's variance, in two passes: the ride is predicted with the deposit at
   the tip, the deposit point solved from it (one Newton step on x = M(x)),
   then the fold test is redone with the deposit there;
4. if the branch vanishes inside the step, locates the fold instant s* with
   the potential interpolated to s* (the event-consistent tracker of docs/model.md
   section 4), and the landing point where φ next rises through s*; the step
   ends at s*, and the next one starts there from the landing point, so every
   ripple period is stepped from its own slip.

A fold that moves across a step boundary changes nothing discontinuously, so
``jax.grad`` of the smooth observables is the derivative of a smooth map and
agrees with converged finite differences.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax.numpy as jnp
from jax import lax

from . import tracking
from .base import AbstractTipSolver, Line
from .hermite import hermite
from .layout import MIN_FOLD_SPACING, Layout, line_layout, whole_chunks
from .roots import (computed_once, fold_ahead, implicit_fold, implicit_root, landing_point, mean_offset,
                    newton_bracketed, polish_fold)
from .slips import MIN_SLIP

#: Shortest jump (σ) at which a slipping step ends at the fold instant. A fold whose
#: landing is within this of the tip (a tangency that rounding turned into a fold)
#: does not end the step: restarted there, the next step found the same fold at
#: θ = 0 and the support never advanced again (seen in float32). The whole step then
#: goes to the deposit point, which is within this distance of the landing.
MIN_RESTART_JUMP = 0.05
#: Graded approach to a fold: a step that starts GAP = φ* − s short of the fold of
#: the tip's branch advances at most GRADE_RATIO·GAP, but at least GRADE_FLOOR·Δs.
#: Without it the step that ends at a slip is any fraction θ of Δs, and its error
#: (the deposit over a ride with ξ ~ √(φ* − s)) varies with θ: as θ moves with a
#: parameter, the forward map wiggles and AD misses the converged derivative.
GRADE_RATIO = 0.5
GRADE_FLOOR = 0.125
#: A fold's grading fades in with its curvature |φ''| (1/σ) up to this value, so a
#: fold that appears as a tangency (φ'' = 0) does not shorten the step at once.
GRADE_CURVATURE = 0.2
#: Longest ride (σ) a step is meant to take: a step advances at most RIDE_MAX·φ'(ξ_tip)
#: (but at least GRADE_FLOOR·Δs). A step deposits its whole share at one (spread)
#: point; where the branch is flat but does not fold (the fast phase of the tip's
#: oscillation just below the onset of slips) a 0.2σ step rode 0.5-1.2σ, the one-point
#: deposit damped the oscillation and slips set in late. Ripples and bumps never ride
#: that far, so it adds no step there.
RIDE_MAX = 0.3
#: The deposit point solves x = M(x) (M: the mean of the ride the deposit at x leads to)
#: by one Newton step with the analytic slope κ = dM/dx, clipped to this bound.
KAPPA_MAX = 0.5
#: Steps per fold, at most, that the graded approach and the restart take (for sizing the scan).
STEPS_PER_FOLD = 7


class SmoothTracker(AbstractTipSolver):
    """Event-consistent quasi-static tracker (see the module docstring): the default solver.

    Arguments:
        support_step: Δs in units of σ.
        grid_step: grid spacing in units of σ.
        newton_iterations: Newton iterations per root, each from a prediction a
            step ahead (one suffices at the default resolution).

    The accuracy of each resolution is measured in ``benchmarks/bench_accuracy.py``;
    :data:`rippljax.presets.ACCURACY_PRESETS` names the measured ones.
    """

    support_step: float = eqx.field(static=True, default=0.2)
    grid_step: float = eqx.field(static=True, default=0.2)
    newton_iterations: int = eqx.field(static=True, default=1)

    def layout(self, length_over_sigma: float) -> Layout:
        L = float(length_over_sigma)
        n_support = max(1, math.ceil(L / self.support_step - 1e-9))
        # the partial steps of each fold's graded approach and restart; folds are at least
        # MIN_FOLD_SPACING apart in support (chunks past the line's end are skipped)
        n_steps = whole_chunks(n_support + STEPS_PER_FOLD * math.ceil(L / MIN_FOLD_SPACING) + 8)
        return line_layout(L, self.grid_step, tracking.WINDOW_BEHIND, tracking.WINDOW_AHEAD, n_steps, n_support)

    def init(self, line: Line, layout: Layout) -> tracking.TrackerState:
        return tracking.init(line, layout)

    def support(self, line, layout, state):
        return tracking.support(line, layout, state)

    def fields(self, state):
        return tracking.final_fields(state)

    def slips(self, state):
        return state.slips

    def exposure(self, state):
        return tracking.final_exposure(state)

    def step(self, line: Line, layout: Layout, state: tracking.TrackerState):
        return tracking.step(line, layout, state, self._on_window)

    def _on_window(self, line: Line, state: tracking.TrackerState, f: tracking.Frame):
        """Steps 1-4 of the module docstring on the window (``state`` without its fields)."""
        sg = lax.stop_gradient
        P, Q, dx, idx, guess, s0 = f.P, f.Q, f.dx, f.idx, f.guess, f.s0
        iters = self.newton_iterations
        origin = jnp.zeros((), P.dtype)  # the Hermite origin: the window's first node

        # 1. the fold of the branch the tip rides, and the tip's equilibrium on it; if the
        #    branch has already vanished the bracket pins the tip at the fold
        found_now, x_fold_now = fold_ahead(sg(P), sg(Q), origin, sg(dx), guess, idx)
        once = f.for_derivative  # (roots, the step's length and θ: see roots.computed_once)
        tip_hat = newton_bracketed(sg(P), sg(Q), origin, sg(dx), sg(s0), guess - 2 * sg(dx), x_fold_now, guess, iters,
                                   once)
        tip = implicit_root(P, Q, origin, dx, tip_hat, s0)
        # A fold the last step's prediction just missed: the branch is gone at s0 and the
        # tip sits at its fold (no root, so no implicit tangent); θ < 0 below then moves
        # the slip back into the last step, continuously.
        fold_now = implicit_fold(P, Q, origin, dx, x_fold_now, found_now)
        p_fold, _, c_fold = hermite(P, Q, origin, dx, fold_now)
        missed = found_now & (sg(x_fold_now + p_fold) < s0)
        tip = jnp.where(missed, fold_now, tip)

        # 2. the graded approach to the fold
        gap = fold_now + p_fold - s0
        graded = jnp.minimum(f.ds_n, jnp.maximum(GRADE_RATIO * gap, GRADE_FLOOR * f.ds))
        weight = jnp.clip(-sg(c_fold) / GRADE_CURVATURE, 0.0, 1.0)
        ds_n = jnp.where(found_now & ~missed, f.ds_n - weight * (f.ds_n - graded), f.ds_n)
        # and at most a ride of about RIDE_MAX where the branch is flat
        slope_tip = 1.0 + hermite(P, Q, origin, dx, tip)[1]
        ds_n = jnp.minimum(ds_n, jnp.maximum(RIDE_MAX * slope_tip, GRADE_FLOOR * f.ds))
        ds_n = computed_once(ds_n, dx) if once else ds_n
        s1 = s0 + ds_n

        # 3. the deposit point: the ride predicted with the deposit at the tip, then the
        #    fold test redone with the deposit at the tip's mean position over that ride
        rate = tracking.rate_factor(line, f, tip, ds_n)  # the viscoplastic factor (None: constant rate)
        growth = line.Gamma if rate is None else line.Gamma * rate
        S1, S2 = tracking.kernel_at(f, line.alpha, tip)
        test = _FoldTest(P, Q, origin, dx, idx, growth, ds_n, s0, s1, tip_hat, once)
        fold, x_fold, theta = test(S1, S2, refine=False)
        x_dep, spread = _mean_deposit_point(test, S1, S2, fold, x_fold, theta, tip, line.alpha, iters)
        # a decaying rate front-loads the deposit over the ride (the exposure stays at x_dep)
        x_pit = x_dep if rate is None else tracking.rate_weighted_point(line, f, tip, x_dep, theta * ds_n)
        S1, S2 = tracking.kernel_at(f, line.alpha, x_pit, spread)
        fold, x_fold, theta = test(S1, S2, refine=True)

        # 4. the end of the step: on the branch, or the fold instant and the landing point
        s_star = s0 + theta * ds_n
        P_star, Q_star, stay_hat = test.end_root(S1, S2, theta, x_fold, iters)
        landing = landing_point(P_star, Q_star, origin, dx, f.xn, s_star, x_fold, idx, iters, once)
        next_tip = jnp.where(fold, sg(landing), stay_hat)
        # A step that slips ends at the fold instant (θ of the step) and the next starts
        # there; a near-tangency fold (see MIN_RESTART_JUMP) takes the whole step.
        restart = fold & (landing - tip_hat > MIN_RESTART_JUMP)
        advance = jnp.where(restart, theta, 1.0) * ds_n
        full = (ds_n >= f.ds) & ~restart
        # the jump is measured from the fold, not from the step's start (that added the
        # slipping step's ride before its fold, ~√(2·GRADE_FLOOR·Δs/|φ''|), a count that
        # depended on the step near the onset, where jumps grow through MIN_SLIP)
        slip = fold & (landing - x_fold > MIN_SLIP)
        return tracking.close_step(line, state, f, S1, S2, advance, full, next_tip, slip, landing, tip,
                                   rate=rate, centre=x_dep, spread=spread)


class _FoldTest(eqx.Module):
    """Does the tip's branch vanish within the step, if the step deposits (S1, S2)? And when?

    The test must use the very fields the step then deposits: a test made with
    other fields (say, the deposit at the tip while the deposit goes to the tip's
    mean position) misses or invents folds near a step boundary, and each such
    slip jumps by a fraction of a step (many per 1e-3 change of Γ, so FD and AD
    part). φ at a fixed ξ is linear in s within the step, so the
    fold instant is the fraction θ of the step at which φ at the fold point
    falls to the support.
    """

    P: object
    Q: object
    origin: object
    dx: object
    idx: object
    Gamma: object  # Γ times the viscoplastic factor of the step, if any
    ds_n: object
    s0: object
    s1: object
    tip_hat: object
    once: bool = eqx.field(static=True, default=False)  # θ and the roots computed once (a derivative's step)

    def end_fields(self, S1, S2, theta=None):
        grow = self.Gamma * self.ds_n if theta is None else theta * self.Gamma * self.ds_n
        return self.P + grow * S1, self.Q + grow * S2

    def theta_at(self, fold, P_end, Q_end, x_fold):
        """θ of the fold at ``x_fold``: 0 at the step's start, 1 at its end (negative: just missed)."""
        p_start = x_fold + hermite(self.P, self.Q, self.origin, self.dx, x_fold)[0]
        p_end = x_fold + hermite(P_end, Q_end, self.origin, self.dx, x_fold)[0]
        ahead = p_start - self.s0
        behind = jnp.maximum(self.s1 - p_end, 0.0)
        rate = ahead + behind
        ok = fold & (rate > 0)
        theta = jnp.where(ok, ahead / jnp.where(ok, rate, 1.0), 1.0)
        # θ < 0: the fold was passed just before s0 (a missed fold): the slip moves back
        # into the last step, with a negative deposit undoing the excess on the old
        # branch. (θ clipped at 0 pinned such slips to the step boundary, a kink.)
        theta = jnp.clip(theta, -1.0, 1.0)
        return computed_once(theta, self.dx) if self.once else theta

    def __call__(self, S1, S2, refine: bool):
        """(fold, x_fold, θ). With ``refine`` the fold point is moved to the fold of the fields at
        the fold instant, where φ_θ′ = 0: θ is then stationary in it, and a fold instant at
        θ → 0 equals the last step's test at θ = 1 (no jump between them)."""
        sg = lax.stop_gradient
        P_end, Q_end = self.end_fields(S1, S2)
        found, x_fold = fold_ahead(sg(P_end), sg(Q_end), self.origin, sg(self.dx), self.tip_hat, self.idx)
        x_fold = implicit_fold(P_end, Q_end, self.origin, self.dx, x_fold, found)
        fold = found & (x_fold + hermite(P_end, Q_end, self.origin, self.dx, x_fold)[0] < self.s1)
        theta = self.theta_at(fold, P_end, Q_end, x_fold)
        if refine:
            xf = polish_fold(sg(self.P), sg(self.Q), self.origin, sg(self.dx), sg(x_fold), sg(x_fold) - 2 * sg(self.dx),
                             sg(x_fold) + 2 * sg(self.dx), sg(P_end), sg(Q_end), sg(theta))
            x_fold = jnp.where(fold, xf, x_fold)
            theta = self.theta_at(fold, P_end, Q_end, x_fold)
        return fold, x_fold, theta

    def end_root(self, S1, S2, theta, hi, iterations):
        """The fields at the fold instant (the step's end without a fold) and the tip's root on its branch there."""
        sg = lax.stop_gradient
        P_star, Q_star = self.end_fields(S1, S2, theta)
        slope = 1.0 + hermite(P_star, Q_star, self.origin, self.dx, self.tip_hat)[1]
        predicted = self.tip_hat + self.ds_n / jnp.maximum(sg(slope), 1e-6)
        stay_hat = newton_bracketed(sg(P_star), sg(Q_star), self.origin, sg(self.dx), sg(self.s1), self.tip_hat, hi,
                                    predicted, iterations, self.once)
        return P_star, Q_star, stay_hat


def _mean_deposit_point(test: _FoldTest, S1, S2, fold, x_fold, theta, tip, alpha, iterations):
    """The deposit point and spread: the tip's mean position over its ride to the fold instant (or the step's end).

    Near a fold ξ(s) ~ √(φ* − s) has an unbounded derivative, and a deposit at the
    step's start (a left-point rule) makes the forward map wiggle with each slip's
    phase in its step. The mean ∫(s_end − φ)dξ/Δs is stationary in both end
    positions (φ = s there). The deposit changes the ride it is the mean of: the
    point solves x = M(x), here by one Newton step from the first pass's point (the
    tip) with the slope κ = dM/dx of the ride's model. It carries the ride's
    variance too, over which the kernel is spread (the midpoint rule's Δξ²/24·S″ bias).
    """
    s_star = test.s0 + theta * test.ds_n
    P_star, Q_star, stay_hat = test.end_root(S1, S2, theta, x_fold, iterations)
    stay = implicit_root(P_star, Q_star, test.origin, test.dx, stay_hat, test.s1)
    x_end = jnp.where(fold, x_fold, stay)
    offset, spread, kappa = mean_offset(test.P, test.Q, P_star, Q_star, test.origin, test.dx, tip, x_end, test.s0,
                                        s_star, theta * test.Gamma * test.ds_n, tip, alpha)
    kappa = jnp.clip(kappa, -KAPPA_MAX, KAPPA_MAX)
    return tip + offset / (1.0 - kappa), spread
