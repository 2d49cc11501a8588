"""The plain quasi-static tracker: the tip jumps at the end of the step in which its minimum vanished.

Each step finds the tip's equilibrium at the step's start, deposits the whole
step there (a left-point rule) and, if the tip's branch of φ has vanished by
the step's end, lands the tip where φ next rises through the support. Slip
instants are quantised to the step, so it converges at first order and needs a
fine support step; its gradients are not the derivative of the physics
(docs/model.md section 4). It is the exact reference the smooth tracker is
validated against.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax.numpy as jnp
from jax import lax

from . import tracking
from .base import AbstractTipSolver, Line
from .hermite import hermite
from .layout import Layout, line_layout, whole_chunks
from .roots import fold_ahead, implicit_fold, implicit_root, landing_point, newton_bracketed
from .slips import MIN_SLIP


class QuasistaticTracker(AbstractTipSolver):
    """The exact quasi-static tracker (see the module docstring).

    Arguments:
        support_step: Δs in units of σ (rounded down so the line is whole chunks of steps).
        grid_step: grid spacing in units of σ.
        newton_iterations: Newton iterations per root.
    """

    support_step: float = eqx.field(static=True, default=0.005)
    grid_step: float = eqx.field(static=True, default=0.04)
    newton_iterations: int = eqx.field(static=True, default=4)

    def layout(self, length_over_sigma: float) -> Layout:
        L = float(length_over_sigma)
        n_steps = whole_chunks(math.ceil(L / self.support_step))
        return line_layout(L, self.grid_step, tracking.WINDOW_BEHIND, tracking.WINDOW_AHEAD, n_steps, n_steps)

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
        """The step on the window (``state`` without its fields)."""
        sg = lax.stop_gradient
        P, Q, dx, idx, guess, s0, ds_n = f.P, f.Q, f.dx, f.idx, f.guess, f.s0, f.ds_n
        iters = self.newton_iterations
        origin = jnp.zeros((), P.dtype)
        _, x_fold_now = fold_ahead(sg(P), sg(Q), origin, sg(dx), guess, idx)
        tip_hat = newton_bracketed(sg(P), sg(Q), origin, sg(dx), sg(s0), guess - 2 * sg(dx), x_fold_now, guess, iters)
        tip = implicit_root(P, Q, origin, dx, tip_hat, s0)
        s1 = s0 + ds_n
        # the whole step deposits at the tip; has the branch vanished by its end?
        rate = tracking.rate_factor(line, f, tip, ds_n)  # the viscoplastic factor (None: constant rate)
        growth = line.Gamma if rate is None else line.Gamma * rate
        S1, S2 = tracking.kernel_at(f, line.alpha, tip)
        P1, Q1 = P + growth * ds_n * S1, Q + growth * ds_n * S2
        found, x_fold = fold_ahead(sg(P1), sg(Q1), origin, sg(dx), tip_hat, idx)
        x_fold = implicit_fold(P1, Q1, origin, dx, x_fold, found)
        fold = found & (x_fold + hermite(P1, Q1, origin, dx, x_fold)[0] < s1)
        slope = 1.0 + hermite(P1, Q1, origin, dx, tip_hat)[1]
        predicted = tip_hat + ds_n / jnp.maximum(sg(slope), 1e-6)
        stay_hat = newton_bracketed(sg(P1), sg(Q1), origin, sg(dx), sg(s1), tip_hat, x_fold, predicted, iters)
        landing = landing_point(P1, Q1, origin, dx, f.xn, s1, x_fold, idx, iters)
        next_tip = jnp.where(fold, sg(landing), stay_hat)
        slip = fold & (landing - x_fold > MIN_SLIP)  # the jump from the fold, as the smooth tracker measures it
        return tracking.close_step(line, state, f, S1, S2, ds_n, ds_n >= f.ds, next_tip, slip, landing, tip,
                                   rate=rate, centre=tip)
