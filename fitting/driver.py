"""The least-squares driver: every fit of this package is a residual problem, solved here.

Two kinds of residual problem, one driver:

- **Traceable** problems (:class:`fitting.problem.Problem`, the master curves): residuals r(z) in
  the unconstrained z of the bounded log space, a JAX function, the Jacobian by AD.
  :func:`solve` runs a method from every start at once (``vmap``):

  - ``"lm"`` and ``"optimistix"``: ``optimistix.LevenbergMarquardt`` (trust region, QR);
  - ``"adam"``: ``optax.adam`` on χ² = |r|²;
  - ``"lbfgs"``: ``optax.lbfgs`` (zoom line search) on χ².

- **Host** problems (the simulator fitted through the batch driver: ``fitting.viscoplastic``,
  ``fitting.profile``): residuals and a central finite-difference Jacobian
  (:func:`central_difference`, every stencil point in one batched call) evaluated outside JAX's
  tracing, ``evaluate(x) -> (r, J, aux)``. :func:`solve_host` runs Levenberg-Marquardt on them in a
  host loop: optimistix's loop is traced and compiled, and these residuals are batches of
  simulations whose layout the batch driver picks per call.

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

from .uncertainty import RTOL_FINITE_DIFFERENCE, converged, gauss_newton_decrease, rtol_for

#: methods of :func:`solve` (``"lm"`` is optimistix's Levenberg-Marquardt, ``"optimistix"`` its other name)
METHODS = ("lm", "optimistix", "adam", "lbfgs")
#: what each method reports as ``optimizer.method``
METHOD_NAMES = {"lm": "optimistix_levenberg_marquardt", "optimistix": "optimistix_levenberg_marquardt",
                "adam": "adam", "lbfgs": "lbfgs"}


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
    import optimistix as optx

    solver = optx.LevenbergMarquardt(rtol=rtol, atol=atol)

    def one(z):
        sol = optx.least_squares(lambda y, p: p.residuals_z(y), solver, z, args=problem, max_steps=max_steps,
                                 throw=False)
        return sol.value, problem.chi2_z(sol.value), sol.stats["num_steps"]

    return jax.vmap(one)(z0)


def optimistix_lm(problem, z0, *, max_steps=256, rtol=1e-10, atol=1e-10, progress=False) -> Solution:
    """``optimistix.LevenbergMarquardt`` from each row of ``z0`` (vmapped)."""
    z, c, n = _optimistix_batch(problem, jnp.asarray(z0), max_steps, rtol, atol)
    report(progress, f"fit: optimistix LM: best chi2 = {float(jnp.min(c)):.6g}")
    return Solution(np.asarray(z), np.asarray(c), np.asarray(n), METHOD_NAMES["lm"])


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


def lbfgs(problem, z0, *, steps=300, progress=False) -> Solution:
    """``optax.lbfgs`` (zoom line search) on χ²(z) from each row of ``z0``."""
    z, c, history = _lbfgs_batch(problem, jnp.asarray(z0), steps)
    history = np.asarray(history).T
    report(progress, f"fit: L-BFGS {steps} steps: best chi2 = {float(jnp.min(c)):.6g}")
    return Solution(np.asarray(z), np.asarray(c), _converged_at(history), METHOD_NAMES["lbfgs"])


def check_method(method):
    """ValueError naming ``method`` unless it is one of :data:`METHODS`."""
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")


def solve(problem, z0, method="lm", progress=False) -> Solution:
    """Minimise the traceable ``problem``'s χ² from every row of ``z0`` with ``method`` (:data:`METHODS`)."""
    check_method(method)
    if method in ("lm", "optimistix"):
        return optimistix_lm(problem, z0, progress=progress)
    if method == "adam":
        return adam(problem, z0, progress=progress)
    return lbfgs(problem, z0, progress=progress)


class Convergence(NamedTuple):
    converged: np.ndarray  # (starts,) bool: the Gauss-Newton test of fitting.uncertainty passes
    decrease: np.ndarray  # (starts,) χ² decrease a Gauss-Newton step from the result would give


@jax.jit
def _residuals_and_jacobian(problem, z):
    return jax.vmap(lambda x: (problem.residuals_z(x), jax.jacfwd(problem.residuals_z)(x)))(z)


def convergence(problem, z) -> Convergence:
    """The Gauss-Newton convergence test (:func:`fitting.uncertainty.gauss_newton_decrease`) at every start."""
    z = jnp.atleast_2d(jnp.asarray(z))
    r, J = (np.asarray(x, float) for x in _residuals_and_jacobian(problem, z))
    rtol = rtol_for(z.dtype)
    dec = np.array([gauss_newton_decrease(J[i], r[i], rtol) for i in range(z.shape[0])])
    return Convergence(np.array([converged(d) for d in dec]), dec)


# --------------------------------------------------------------------------- host problems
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


def marquardt_step(H, g, mu):
    """The damped Gauss-Newton step −(H + μ·diag(D))⁻¹ g, D = diag(H) + 1e-12·(1 + max diag H)."""
    d = np.diag(H)
    D = d + 1e-12 * (1.0 + np.max(d))
    return np.linalg.solve(H + mu * np.diag(D), -g)


def _chi2_of(r):
    return float(np.sum(r**2)) if np.all(np.isfinite(r)) else math.inf


def _damped_try(evaluate, x, J, r, chi, mu, max_step, tries):
    """Up to ``tries`` damped steps from ``x``, μ tenfold after each rejected one: (accepted, step, eval, χ², μ)."""
    A, g = J.T @ J, J.T @ r
    for _ in range(tries):
        step = np.clip(marquardt_step(A, g, mu), -max_step, max_step)
        trial = evaluate(x + step)
        chi_t = _chi2_of(trial[0])
        if chi_t <= chi:
            return True, step, trial, chi_t, mu
        mu *= 10.0
    return False, None, None, chi, mu


def solve_host(evaluate, x0, *, max_iter=15, mu=1e-3, max_step=0.5, tries=3, rtol=None,
               chi2_rtol=1e-5, chi2_atol=1e-2, step_atol=1e-5) -> HostSolution:
    """Levenberg-Marquardt in a host loop on a host problem, ``evaluate(x) -> (r, J, aux)``.

    Marquardt's diagonal damping (:func:`marquardt_step`), each component clipped to ±``max_step``; a
    rejected step raises μ tenfold (at most ``tries`` times per iteration), an accepted one lowers it
    tenfold. Stops when χ² moves by less than max(``chi2_atol``, ``chi2_rtol``·χ²), the step is below
    ``step_atol``, no step is accepted, or after ``max_iter`` iterations; then reports the Gauss-Newton
    convergence test at the result (``rtol``: the Jacobian's accuracy, default
    :data:`fitting.uncertainty.RTOL_FINITE_DIFFERENCE`).
    """
    rtol = RTOL_FINITE_DIFFERENCE if rtol is None else rtol
    x = np.asarray(x0, float)
    r, J, aux = evaluate(x)
    chi = _chi2_of(r)
    it, stop = 0, "no free parameters" if x.size == 0 else f"{max_iter} iterations"
    for it in range(1, max_iter + 1) if x.size else ():
        accepted, step, trial, chi_t, mu = _damped_try(evaluate, x, J, r, chi, mu, max_step, tries)
        if not accepted:
            stop = "no step lowered chi2"
            break
        x, (r, J, aux) = x + step, trial
        small = chi - chi_t <= max(chi2_atol, chi2_rtol * chi) or np.max(np.abs(step)) < step_atol
        chi = chi_t
        mu = max(mu / 10.0, 1e-7)
        if small:
            stop = "chi2 or step below tolerance"
            break
    dec = gauss_newton_decrease(J, r, rtol) if x.size else 0.0
    return HostSolution(x, r, J, aux, chi, it, converged(dec), dec, stop)
