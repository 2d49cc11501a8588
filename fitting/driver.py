"""The least-squares driver: every fit of this package is a residual problem, solved here.

One Levenberg-Marquardt (:func:`levenberg_marquardt`) solves both kinds of residual problem, from
a batch of starts at once: a host loop over batched evaluations ``evaluate(X) -> (R, J, aux)``
(whitened residuals and their Jacobian at every start), each start damped, accepted and stopped
on its own.

- **Traceable** problems (:class:`fitting.problem.Problem`, the master curves): residuals r(z) in
  the unconstrained z of the bounded log space, a JAX function; the evaluation is one compiled
  call for all starts (``vmap``), the Jacobian by AD. :func:`solve` runs a method on them:

  - ``"lm"`` (default): :func:`levenberg_marquardt`;
  - ``"optimistix"``: ``optimistix.LevenbergMarquardt`` (trust region, QR, a compiled loop);
  - ``"adam"``: ``optax.adam`` on χ² = |r|²;
  - ``"lbfgs"``: ``optax.lbfgs`` (zoom line search) on χ².

- **Host** problems (the simulator fitted through the batch driver: ``fitting.viscoplastic``,
  ``fitting.profile``): residuals and a central finite-difference Jacobian
  (:func:`central_difference`, every stencil point in one batched call) evaluated outside JAX's
  tracing, ``evaluate(x) -> (r, J, aux)``; :func:`solve_host` runs :func:`levenberg_marquardt`
  from one start, with the looser stop a finite-difference Jacobian allows.

The default is this package's Levenberg-Marquardt, not optimistix's, because optimistix's does not
converge on a named case, the load series with an offset load whose F_0 sits at its lower bound
(data/synthetic_load_series.csv with k fixed), where this one does (docs/sections/fitting.md).

Whether a result converged is decided the same way for every method, by the Gauss-Newton test
of :mod:`fitting.uncertainty` (:func:`convergence`).
"""

from __future__ import annotations

import functools
import math
import sys
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax
import optimistix as optx

from rippljax import arguments as arg

from . import accepted
from .uncertainty import RTOL_FINITE_DIFFERENCE, converged, gauss_newton_decrease, rtol_for

#: methods of :func:`solve`
METHODS = ("lm", "optimistix", "adam", "lbfgs")
#: what each method reports as ``optimizer.method``
METHOD_NAMES = {"lm": "levenberg_marquardt", "optimistix": "optimistix_levenberg_marquardt", "adam": "adam",
                "lbfgs": "lbfgs"}


class Solution(NamedTuple):
    """Per start: the result z, its χ² and the iterations the method took."""

    z: np.ndarray  # (starts, params)
    chi2: np.ndarray  # (starts,)
    iterations: np.ndarray  # (starts,)
    method: str


def report(progress, text):
    """One progress line on stderr (when ``progress``)."""
    if progress:
        sys.stderr.write(text + "\n")
        sys.stderr.flush()


# --------------------------------------------------------------------------- traceable problems
@functools.partial(jax.jit, static_argnames=("max_steps", "rtol", "atol"))
def _optimistix_batch(problem, z0, max_steps, rtol, atol):
    solver = optx.LevenbergMarquardt(rtol=rtol, atol=atol)

    def one(z):
        sol = optx.least_squares(lambda y, p: p.residuals_z(y), solver, z, args=problem, max_steps=max_steps,
                                 throw=False)
        return sol.value, problem.chi2_z(sol.value), sol.stats["num_steps"]

    return jax.vmap(one)(z0)


@arg.accepts("fitting.optimistix_lm", problem=accepted.PROBLEM, z0=accepted.STARTS, max_steps=arg.Whole(1),
             rtol=arg.Number(0.0), atol=arg.Number(0.0), progress=arg.Flag())
def optimistix_lm(problem, z0, *, max_steps=256, rtol=1e-10, atol=1e-10, progress=False) -> Solution:
    """``optimistix.LevenbergMarquardt`` from each row of ``z0`` (vmapped)."""
    z, c, n = _optimistix_batch(problem, jnp.asarray(z0), max_steps, rtol, atol)
    report(progress, f"fit: optimistix LM: best chi2 = {float(jnp.min(c)):.6g}")
    return Solution(np.asarray(z), np.asarray(c), np.asarray(n), METHOD_NAMES["optimistix"])


def _converged_at(history, rtol=1e-6):
    """First iteration whose χ² is within rtol (relative, plus 1e-9 absolute) of the final one, per start."""
    final = history[-1]
    close = np.abs(history - final) <= rtol * np.abs(final) + 1e-9
    bad = ~close
    last_bad = np.where(bad.any(axis=0), history.shape[0] - 1 - np.argmax(bad[::-1], axis=0), -1)
    return last_bad + 2


@functools.partial(jax.jit, static_argnames=("steps",))
def _adam_batch(problem, z0, steps, learning_rate):
    opt = optax.adam(optax.cosine_decay_schedule(learning_rate, steps, alpha=1e-3))
    chi2 = problem.chi2_z

    def one(z):
        def body(carry, _):
            z, state = carry
            value, grad = jax.value_and_grad(chi2)(z)
            updates, state = opt.update(grad, state, z)
            return (optax.apply_updates(z, updates), state), value

        (z, _), history = jax.lax.scan(body, (z, opt.init(z)), None, length=steps)
        return z, chi2(z), history

    return jax.vmap(one)(z0)


@arg.accepts("fitting.adam", problem=accepted.PROBLEM, z0=accepted.STARTS, steps=arg.Whole(1),
             learning_rate=arg.Number(0.0, lo_open=True), progress=arg.Flag())
def adam(problem, z0, *, steps=3000, learning_rate=0.1, progress=False) -> Solution:
    """``optax.adam`` (cosine-decayed learning rate) on χ²(z) from each row of ``z0``: ``steps`` steps on the
    problem's soft form (``problem.soft()``: its onset hinge softened), then ``steps`` more on the problem
    itself at a tenth of the rate.

    The stiff hinge's gradients across the onset would otherwise fill Adam's second moments early and
    stall it.
    """
    z, _, _ = _adam_batch(problem.soft(), jnp.asarray(z0), steps, jnp.asarray(learning_rate))
    z, c, history = _adam_batch(problem, z, steps, jnp.asarray(0.1 * learning_rate))
    history = np.asarray(history).T
    report(progress, f"fit: Adam {2 * steps} steps: best chi2 = {float(jnp.min(c)):.6g}")
    return Solution(np.asarray(z), np.asarray(c), steps + _converged_at(history), METHOD_NAMES["adam"])


@functools.partial(jax.jit, static_argnames=("steps",))
def _lbfgs_batch(problem, z0, steps):
    opt = optax.lbfgs()
    chi2 = problem.chi2_z
    value_and_grad = optax.value_and_grad_from_state(chi2)

    def one(z):
        def body(carry, _):
            z, state = carry
            value, grad = value_and_grad(z, state=state)
            updates, state = opt.update(grad, state, z, value=value, grad=grad, value_fn=chi2)
            z_new = optax.apply_updates(z, updates)
            ok = jnp.all(jnp.isfinite(z_new))
            return (jnp.where(ok, z_new, z), state), value

        (z, _), history = jax.lax.scan(body, (z, opt.init(z)), None, length=steps)
        return z, chi2(z), history

    return jax.vmap(one)(z0)


@arg.accepts("fitting.lbfgs", problem=accepted.PROBLEM, z0=accepted.STARTS, steps=arg.Whole(1), progress=arg.Flag())
def lbfgs(problem, z0, *, steps=300, progress=False) -> Solution:
    """``optax.lbfgs`` (zoom line search) on χ²(z) from each row of ``z0``."""
    z, c, history = _lbfgs_batch(problem, jnp.asarray(z0), steps)
    history = np.asarray(history).T
    report(progress, f"fit: L-BFGS {steps} steps: best chi2 = {float(jnp.min(c)):.6g}")
    return Solution(np.asarray(z), np.asarray(c), _converged_at(history), METHOD_NAMES["lbfgs"])


@arg.accepts("fitting.solve", problem=accepted.PROBLEM, z0=accepted.STARTS, method=arg.Choice(METHODS),
             progress=arg.Flag())
def solve(problem, z0, method="lm", progress=False) -> Solution:
    """Minimise the traceable ``problem``'s χ² from every row of ``z0`` with ``method`` (:data:`METHODS`)."""
    if method == "lm":
        return traceable_lm(problem, z0, progress=progress)
    if method == "optimistix":
        return optimistix_lm(problem, z0, progress=progress)
    if method == "adam":
        return adam(problem, z0, progress=progress)
    return lbfgs(problem, z0, progress=progress)


# --------------------------------------------------------------------------- the one Levenberg-Marquardt
class LMResult(NamedTuple):
    """Per start: the result and the whitened residuals, Jacobian and auxiliary output there."""

    x: np.ndarray  # (S, P)
    r: np.ndarray  # (S, D)
    J: np.ndarray  # (S, D, P)
    aux: list  # (S,) the evaluation's auxiliary output of each start
    chi2: np.ndarray  # (S,)
    iterations: np.ndarray  # (S,) iterations until the start stopped
    stop: list  # (S,) why each start stopped


def marquardt_step(H, g, mu):
    """The damped Gauss-Newton step −(H + μ·diag(D))⁻¹ g, D = diag(H) + 1e-12·(1 + max diag H)."""
    d = np.diag(H)
    D = d + 1e-12 * (1.0 + np.max(d))
    return np.linalg.solve(H + mu * np.diag(D), -g)


def _chi2_of(r):
    return float(np.sum(r**2)) if np.all(np.isfinite(r)) else math.inf


class _Starts:
    """The loop's state, one row per start."""

    def __init__(self, evaluate, X0, mu):
        self.evaluate = evaluate
        self.x = np.array(X0, float)
        self.r, self.J, self.aux = evaluate(self.x)
        self.chi = np.array([_chi2_of(r) for r in self.r])
        S = self.x.shape[0]
        self.mu = np.full(S, float(mu))
        self.active = np.ones(S, bool) if self.x.shape[1] else np.zeros(S, bool)
        self.iterations = np.zeros(S, int)
        self.stop = ["no free parameters" if not self.x.shape[1] else "" for _ in range(S)]

    def damped_tries(self, max_step, tries):
        """Up to ``tries`` damped steps of every active start, μ tenfold after each rejected one; the
        accepted steps, their evaluation and χ² (per start; None where none was accepted).

        One start takes the plain 2-D arithmetic; several take it stacked (one numpy call for all)."""
        S = self.x.shape[0]
        if S > 1:
            return self._damped_tries_stacked(max_step, tries)
        A = [self.J[i].T @ self.J[i] for i in range(S)]
        g = [self.J[i].T @ self.r[i] for i in range(S)]
        pending, accepted = self.active.copy(), [None] * S
        for _ in range(tries):
            if not pending.any():
                break
            steps = np.zeros_like(self.x)
            for i in np.flatnonzero(pending):
                steps[i] = np.clip(marquardt_step(A[i], g[i], self.mu[i]), -max_step, max_step)
            R, Jt, aux = self.evaluate(self.x + steps)
            for i in np.flatnonzero(pending):
                chi_t = _chi2_of(R[i])
                if chi_t <= self.chi[i]:
                    accepted[i] = (steps[i], R[i], Jt[i], aux[i], chi_t)
                    pending[i] = False
                else:
                    self.mu[i] *= 10.0
        return accepted


    def _damped_tries_stacked(self, max_step, tries):
        act = np.flatnonzero(self.active)
        Ja = self.J[act]
        Jt_a = np.swapaxes(Ja, 1, 2)
        A = Jt_a @ Ja
        g = (Jt_a @ self.r[act][..., None])[..., 0]
        d = np.diagonal(A, axis1=1, axis2=2)
        damping = (d + 1e-12 * (1.0 + d.max(axis=1, keepdims=True)))[:, :, None] * np.eye(A.shape[1])
        pending, accepted = np.ones(act.size, bool), [None] * self.x.shape[0]
        for _ in range(tries):
            if not pending.any():
                break
            p = act[pending]
            M = A[pending] + self.mu[p][:, None, None] * damping[pending]
            steps = np.zeros_like(self.x)
            steps[p] = np.clip(np.linalg.solve(M, -g[pending][..., None])[..., 0], -max_step, max_step)
            R, Jt, aux = self.evaluate(self.x + steps)
            chi_t = np.where(np.all(np.isfinite(R), axis=1), np.sum(R**2, axis=1), math.inf)
            ok = chi_t[p] <= self.chi[p]
            for i in p[ok]:
                accepted[i] = (steps[i], R[i], Jt[i], aux[i], float(chi_t[i]))
            self.mu[p[~ok]] *= 10.0
            pending[pending] = ~ok
        return accepted


def levenberg_marquardt(evaluate, X0, *, max_iter=15, mu=1e-3, max_step=0.5, tries=3, chi2_rtol=1e-5,
                        chi2_atol=1e-2, step_atol=1e-5, patience=None, progress=None) -> LMResult:
    """Levenberg-Marquardt from every row of ``X0`` (S starts × P parameters) at once.

    ``evaluate(X)`` maps (S, P) to whitened residuals R (S, D), their Jacobian J (S, D, P) and an
    auxiliary output per start. Marquardt's diagonal damping (:func:`marquardt_step`), each step
    component clipped to ±``max_step``; a rejected step raises a start's μ tenfold (at most ``tries``
    times per iteration), an accepted one lowers it tenfold (to at least 1e-7). A start stops when
    its χ² moves by less than max(``chi2_atol``, ``chi2_rtol``·χ²) or its step is below
    ``step_atol``, when no step is accepted, or after ``max_iter`` iterations; with ``patience`` the
    loop also ends once the best start has stopped and the best χ² has not improved for that many
    iterations. ``progress(iteration, chi2, active)``: called after every iteration.
    """
    st = _Starts(evaluate, X0, mu)
    best, since = np.inf, 0
    for it in range(1, max_iter + 1):
        if not st.active.any():
            break
        accepted = st.damped_tries(max_step, tries)
        for i in np.flatnonzero(st.active):
            st.iterations[i] = it
            if accepted[i] is None:
                st.active[i], st.stop[i] = False, "no step lowered chi2"
                continue
            step, st.r[i], st.J[i], st.aux[i], chi_t = accepted[i]
            st.x[i] = st.x[i] + step
            small = st.chi[i] - chi_t <= max(chi2_atol, chi2_rtol * st.chi[i]) or np.max(np.abs(step)) < step_atol
            st.chi[i] = chi_t
            st.mu[i] = max(st.mu[i] / 10.0, 1e-7)
            if small:
                st.active[i], st.stop[i] = False, "chi2 or step below tolerance"
        if progress is not None:
            progress(it, st.chi, st.active)
        b = int(np.argmin(st.chi))
        since = 0 if st.chi[b] < best * (1 - 1e-10) else since + 1
        best = min(best, float(st.chi[b]))
        if patience is not None and not st.active[b] and since >= patience:
            break
    for i in np.flatnonzero(st.active):
        st.stop[i] = f"{max_iter} iterations"
    return LMResult(st.x, st.r, st.J, st.aux, st.chi, st.iterations, st.stop)


# --------------------------------------------------------------------------- traceable problems through it
@jax.jit
def _residuals_and_jacobian(problem, z):
    return jax.vmap(lambda x: (problem.residuals_z(x), jax.jacfwd(problem.residuals_z)(x)))(z)


#: the stop of :func:`levenberg_marquardt` on a traceable problem (an exact Jacobian: to rounding)
TRACEABLE_LM = {"max_iter": 200, "mu": 1e-2, "max_step": math.inf, "tries": 14, "chi2_rtol": 1e-12,
                "chi2_atol": 1e-12, "step_atol": 0.0, "patience": 15}


def traceable_lm(problem, z0, *, progress=False) -> Solution:
    """:func:`levenberg_marquardt` on a traceable problem from each row of ``z0``: residuals and AD Jacobian
    of all starts in one compiled call per iteration."""

    def evaluate(Z):
        R, J = _residuals_and_jacobian(problem, jnp.asarray(Z))
        return np.array(R, float), np.array(J, float), [None] * Z.shape[0]

    def show(it, chi, active):
        if it == 1 or it % 10 == 0 or not active.any():
            report(progress, f"fit: LM iteration {it:3d}: best chi2 = {float(np.min(chi)):.6g} "
                             f"({int((~active).sum())}/{active.size} starts converged)")

    out = levenberg_marquardt(evaluate, np.asarray(z0, float), progress=show, **TRACEABLE_LM)
    return Solution(out.x, out.chi2, out.iterations, METHOD_NAMES["lm"])


class Convergence(NamedTuple):
    converged: np.ndarray  # (starts,) bool: the Gauss-Newton test of fitting.uncertainty passes
    decrease: np.ndarray  # (starts,) χ² decrease a Gauss-Newton step from the result would give


def convergence(problem, z) -> Convergence:
    """The Gauss-Newton convergence test (:func:`fitting.uncertainty.gauss_newton_decrease`) at every start."""
    z = jnp.atleast_2d(jnp.asarray(z))
    r, J = (np.asarray(x, float) for x in _residuals_and_jacobian(problem, z))
    rtol = rtol_for(z.dtype)
    dec = np.array([gauss_newton_decrease(J[i], r[i], rtol) for i in range(z.shape[0])])
    return Convergence(np.array([converged(d) for d in dec]), dec)


# --------------------------------------------------------------------------- host problems through it
class HostSolution(NamedTuple):
    x: np.ndarray  # parameters at the result
    r: np.ndarray  # whitened residuals there
    J: np.ndarray  # whitened Jacobian there
    aux: object  # the evaluation's auxiliary output there
    chi2: float
    iterations: int
    converged: bool  # the Gauss-Newton test of fitting.uncertainty at the result
    decrease: float  # χ² decrease a Gauss-Newton step from the result would give
    stop: str  # why the loop ended


@arg.accepts("fitting.central_difference", batch=arg.Callback(optional=False, flag=False),
             x=accepted.PARAMETERS, h=arg.Number(0.0, lo_open=True))
def central_difference(batch, x, h):
    """(f(x), aux(x), J) with J the central-difference Jacobian of f at ``x`` (step ``h``), one call of ``batch``.

    ``batch(X)`` maps (n, P) parameter sets to (F (n, D), aux (n, ...)); the centre and all 2P stencil
    points go in one call.
    """
    x = np.asarray(x, float)
    P = x.size
    E = np.eye(P)
    F, aux = batch(np.concatenate([x[None, :], x + h * E, x - h * E]))
    F = np.asarray(F, float)
    J = (F[1:1 + P] - F[1 + P:]).T / (2 * h)
    return F[0], aux[0], J


@arg.accepts("fitting.solve_host", evaluate=arg.Callback(optional=False, flag=False), x0=accepted.PARAMETERS,
             max_iter=arg.Whole(0), mu=arg.Number(0.0, lo_open=True), max_step=arg.Number(0.0, lo_open=True),
             tries=arg.Whole(1), rtol=arg.Number(0.0, lo_open=True, optional=True), chi2_rtol=arg.Number(0.0),
             chi2_atol=arg.Number(0.0), step_atol=arg.Number(0.0))
def solve_host(evaluate, x0, *, max_iter=15, mu=1e-3, max_step=0.5, tries=3, rtol=None,
               chi2_rtol=1e-5, chi2_atol=1e-2, step_atol=1e-5) -> HostSolution:
    """:func:`levenberg_marquardt` on a host problem from one start, ``evaluate(x) -> (r, J, aux)``; then the
    Gauss-Newton convergence test at the result (``rtol``: the Jacobian's accuracy, default
    :data:`fitting.uncertainty.RTOL_FINITE_DIFFERENCE`)."""
    rtol = RTOL_FINITE_DIFFERENCE if rtol is None else rtol

    def batch(X):
        r, J, aux = evaluate(X[0])
        return np.asarray(r, float)[None], np.asarray(J, float)[None], [aux]

    out = levenberg_marquardt(batch, np.asarray(x0, float)[None], max_iter=max_iter, mu=mu, max_step=max_step,
                              tries=tries, chi2_rtol=chi2_rtol, chi2_atol=chi2_atol, step_atol=step_atol)
    x, r, J = out.x[0], out.r[0], out.J[0]
    dec = gauss_newton_decrease(J, r, rtol) if x.size else 0.0
    return HostSolution(x, r, J, out.aux[0], float(out.chi2[0]), int(out.iterations[0]), converged(dec), dec,
                        out.stop[0])
