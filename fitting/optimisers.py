"""Optimisers of a :class:`~fitting._problem.Problem`, all batched over starting points (``vmap``).

- :func:`levenberg_marquardt` (default): Gauss-Newton with Marquardt's diagonal
  damping, Jacobian by ``jax.jacfwd``; a Python loop over jitted, vmapped
  steps so progress can be shown.
- :func:`optimistix_lm`: ``optimistix.LevenbergMarquardt`` (trust region, QR).
- :func:`adam`: ``optax.adam`` on χ².
- :func:`lbfgs`: ``optax.lbfgs`` (zoom line search) on χ².

Each works in the unconstrained z of the bounded log space and returns an
:class:`OptimiseResult` with the per-start z, χ² and iteration counts.
"""

from __future__ import annotations

import functools
import sys
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax


class OptimiseResult(NamedTuple):
    z: np.ndarray  # (starts, params)
    chi2: np.ndarray  # (starts,)
    iterations: np.ndarray  # (starts,) iterations until converged (or the cap)
    method: str


def _report(progress, text):
    if progress:
        sys.stderr.write(text + "\n")
        sys.stderr.flush()


def _lm_one(problem, z, mu, c, done, rtol):
    """One damped Gauss-Newton step of one start; rejected steps raise the damping."""
    residuals = problem.residuals_z
    chi2 = problem.chi2_z
    r = residuals(z)
    J = jax.jacfwd(residuals)(z)
    g = J.T @ r
    H = J.T @ J
    D = jnp.diag(H) + 1e-12 * (1.0 + jnp.max(jnp.diag(H)))
    delta = jnp.linalg.solve(H + mu * jnp.diag(D), -g)
    z_try = z + delta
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


@functools.partial(jax.jit, static_argnames=("steps", "learning_rate"))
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
    """``optax.adam`` (cosine-decayed learning rate) on χ²(z) for a fixed number of steps from each row of ``z0``."""
    z, c, history = _adam_batch(problem, jnp.asarray(z0), steps, learning_rate)
    history = np.asarray(history).T
    _report(progress, f"fit: Adam {steps} steps: best chi2 = {float(jnp.min(c)):.6g}")
    return OptimiseResult(np.asarray(z), np.asarray(c), _converged_at(history), "adam")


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
