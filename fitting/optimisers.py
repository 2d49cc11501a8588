"""Optimisers of the fitting layer.

Batched over starting points (``vmap``), for a :class:`~fitting.problem.Problem`:

- :func:`levenberg_marquardt` (default): Gauss-Newton with Marquardt's diagonal
  damping (:func:`marquardt_step`), Jacobian by ``jax.jacfwd``; a Python loop
  over jitted, vmapped steps so progress can be shown.
- :func:`optimistix_lm`: ``optimistix.LevenbergMarquardt`` (trust region, QR).
- :func:`adam`: ``optax.adam`` on χ².
- :func:`lbfgs`: ``optax.lbfgs`` (zoom line search) on χ².

Each works in the unconstrained z of the bounded log space and returns an
:class:`OptimiseResult` with the per-start z, χ² and iteration counts.

For residuals too costly to trace (the simulator fitted to measured lines,
``fitting.profile``): :func:`levenberg_marquardt_host`, the same damped step
in a host loop on a Jacobian the caller supplies, e.g. :func:`central_difference`
(every stencil point in one batched call).

Whether a result converged is decided the same way for all of them, by the
Gauss-Newton test of :mod:`fitting.uncertainty` (:func:`convergence`).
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


class OptimiseResult(NamedTuple):
    z: np.ndarray  # (starts, params)
    chi2: np.ndarray  # (starts,)
    iterations: np.ndarray  # (starts,) iterations until converged (or the cap)
    method: str


def _report(progress, text):
    if progress:
        sys.stderr.write(text + "\n")
        sys.stderr.flush()


def marquardt_step(H, g, mu, xp=jnp):
    """The damped Gauss-Newton step −(H + μ·diag(D))⁻¹ g, D = diag(H) + 1e-12·(1 + max diag H); ``xp``: jnp or np."""
    d = xp.diag(H)
    D = d + 1e-12 * (1.0 + xp.max(d))
    return xp.linalg.solve(H + mu * xp.diag(D), -g)


def _lm_one(problem, z, mu, c, done, rtol):
    """One damped Gauss-Newton step of one start; rejected steps raise the damping."""
    residuals = problem.residuals_z
    chi2 = problem.chi2_z
    r = residuals(z)
    J = jax.jacfwd(residuals)(z)
    g = J.T @ r
    H = J.T @ J
    z_try = z + marquardt_step(H, g, mu)
    c_try = chi2(z_try)
    accept = (c_try < c) & jnp.isfinite(c_try) & ~done
    small = (c - c_try) <= rtol * (1.0 + c)
    new_done = done | (accept & small) | (mu > 1e12) | (jnp.max(jnp.abs(g)) < 1e-14)
    return (jnp.where(accept, z_try, z), jnp.where(accept, mu * 0.3, jnp.minimum(mu * 4.0, 1e13)),
            jnp.where(accept, c_try, c), new_done)


@functools.partial(jax.jit, static_argnames=("rtol",))
def _lm_step(problem, z, mu, c, done, rtol):
    return jax.vmap(lambda *a: _lm_one(problem, *a, rtol))(z, mu, c, done)


@jax.jit
def _chi2_batch(problem, z):
    return jax.vmap(problem.chi2_z)(z)


def levenberg_marquardt(problem, z0, *, max_iter=200, rtol=1e-12, progress=False) -> OptimiseResult:
    """Levenberg-Marquardt on ``problem.residuals_z`` from each row of ``z0`` (compiled once per problem layout)."""
    z = jnp.asarray(z0)
    c = _chi2_batch(problem, z)
    mu = jnp.full(z.shape[0], 1e-2)
    done = jnp.zeros(z.shape[0], bool)
    iterations = np.zeros(z.shape[0], int)
    best, since = np.inf, 0
    for it in range(1, max_iter + 1):
        z, mu, c, done = _lm_step(problem, z, mu, c, done, rtol)
        d = np.asarray(done)
        cc = np.asarray(c)
        iterations[~d] = it
        i = int(np.argmin(cc))
        since = 0 if cc[i] < best * (1 - 1e-10) else since + 1
        best = min(best, float(cc[i]))
        # stop when every start has converged, or the best one has and nothing improved for 15 iterations
        stop = d.all() or (d[i] and since >= 15)
        if it == 1 or it % 10 == 0 or stop:
            _report(progress, f"fit: LM iteration {it:3d}: best chi2 = {best:.6g} "
                              f"({int(d.sum())}/{d.size} starts converged)")
        if stop:
            break
    return OptimiseResult(np.asarray(z), np.asarray(c), iterations, "levenberg_marquardt")


@functools.partial(jax.jit, static_argnames=("max_steps", "rtol", "atol"))
def _optx_batch(problem, z0, max_steps, rtol, atol):
    import optimistix as optx

    solver = optx.LevenbergMarquardt(rtol=rtol, atol=atol)

    def one(z):
        sol = optx.least_squares(lambda y, p: p.residuals_z(y), solver, z, args=problem, max_steps=max_steps,
                                 throw=False)
        return sol.value, problem.chi2_z(sol.value), sol.stats["num_steps"]

    return jax.vmap(one)(z0)


def optimistix_lm(problem, z0, *, max_steps=256, rtol=1e-10, atol=1e-10, progress=False) -> OptimiseResult:
    """``optimistix.LevenbergMarquardt`` from each row of ``z0`` (vmapped)."""
    z, c, n = _optx_batch(problem, jnp.asarray(z0), max_steps, rtol, atol)
    _report(progress, f"fit: optimistix LM: best chi2 = {float(jnp.min(c)):.6g}")
    return OptimiseResult(np.asarray(z), np.asarray(c), np.asarray(n), "optimistix_levenberg_marquardt")


def _converged_at(history, rtol=1e-6):
    """First iteration whose χ² is within rtol (relative, plus 1e-9 absolute) of the final one, per start."""
    final = history[-1]
    close = np.abs(history - final) <= rtol * np.abs(final) + 1e-9
    # the first index after which it stays close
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


def adam(problem, z0, *, steps=3000, learning_rate=0.1, progress=False) -> OptimiseResult:
    """``optax.adam`` (cosine-decayed learning rate) on χ²(z) from each row of ``z0``: ``steps`` steps on the
    soft onset hinge (``problem.soft()``), then ``steps`` more on the problem's own at a tenth of the rate.

    The stiff hinge's gradients across the onset would otherwise fill Adam's second moments early and
    stall it (the load series: χ² 32 against 9.3).
    """
    z, _, _ = _adam_batch(problem.soft(), jnp.asarray(z0), steps, jnp.asarray(learning_rate))
    z, c, history = _adam_batch(problem, z, steps, jnp.asarray(0.1 * learning_rate))
    history = np.asarray(history).T
    _report(progress, f"fit: Adam {2 * steps} steps: best chi2 = {float(jnp.min(c)):.6g}")
    return OptimiseResult(np.asarray(z), np.asarray(c), steps + _converged_at(history), "adam")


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


def lbfgs(problem, z0, *, steps=300, progress=False) -> OptimiseResult:
    """``optax.lbfgs`` (zoom line search) on χ²(z) from each row of ``z0``."""
    z, c, history = _lbfgs_batch(problem, jnp.asarray(z0), steps)
    history = np.asarray(history).T
    _report(progress, f"fit: L-BFGS {steps} steps: best chi2 = {float(jnp.min(c)):.6g}")
    return OptimiseResult(np.asarray(z), np.asarray(c), _converged_at(history), "lbfgs")


METHODS = ("lm", "optimistix", "adam", "lbfgs")


def run_method(method, problem, z0, progress=False) -> OptimiseResult:
    if method == "lm":
        return levenberg_marquardt(problem, z0, progress=progress)
    if method == "optimistix":
        return optimistix_lm(problem, z0, progress=progress)
    if method == "adam":
        return adam(problem, z0, progress=progress)
    if method == "lbfgs":
        return lbfgs(problem, z0, progress=progress)
    raise ValueError(f"--method: expected one of {METHODS}, got {method!r}")


# --------------------------------------------------------------------------- convergence, one rule for all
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


# --------------------------------------------------------------------------- host loop for costly residuals
class HostResult(NamedTuple):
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


def levenberg_marquardt_host(evaluate, x0, *, max_iter=15, mu=1e-3, max_step=0.5, tries=3, rtol=None,
                             chi2_rtol=1e-5, chi2_atol=1e-2, step_atol=1e-5) -> HostResult:
    """Levenberg-Marquardt in a host loop: ``evaluate(x) -> (r, J, aux)``, whitened residuals and Jacobian.

    Same damped step as :func:`levenberg_marquardt` (:func:`marquardt_step`), each component clipped to
    ±``max_step``; a rejected step raises μ tenfold (at most ``tries`` times per iteration), an accepted
    one lowers it tenfold. Stops when χ² moves by less than max(``chi2_atol``, ``chi2_rtol``·χ²), the step is
    below ``step_atol``, no step is accepted, or after ``max_iter`` iterations; then reports the
    Gauss-Newton convergence test at the result (``rtol``: the Jacobian's accuracy, default
    :data:`fitting.uncertainty.RTOL_FINITE_DIFFERENCE`).
    """
    rtol = RTOL_FINITE_DIFFERENCE if rtol is None else rtol

    def chi2_of(r):
        return float(np.sum(r**2)) if np.all(np.isfinite(r)) else math.inf

    x = np.asarray(x0, float)
    r, J, aux = evaluate(x)
    chi = chi2_of(r)
    it, stop = 0, "no free parameters" if x.size == 0 else f"{max_iter} iterations"
    for it in range(1, max_iter + 1) if x.size else ():
        A, g = J.T @ J, J.T @ r
        accepted = False
        for _ in range(tries):
            step = np.clip(np.asarray(marquardt_step(A, g, mu, xp=np), float), -max_step, max_step)
            r_t, J_t, aux_t = evaluate(x + step)
            chi_t = chi2_of(r_t)
            if chi_t <= chi:
                accepted = True
                break
            mu *= 10.0
        if not accepted:
            stop = "no step lowered chi2"
            break
        x, r, J, aux = x + step, r_t, J_t, aux_t
        small = chi - chi_t <= max(chi2_atol, chi2_rtol * chi) or np.max(np.abs(step)) < step_atol
        chi = chi_t
        mu = max(mu / 10.0, 1e-7)
        if small:
            stop = "chi2 or step below tolerance"
            break
    dec = gauss_newton_decrease(J, r, rtol) if x.size else 0.0
    return HostResult(x, r, J, aux, chi, it, converged(dec), dec, stop)
