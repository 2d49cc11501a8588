"""Uncertainty, identifiability and convergence at an optimum, from the Jacobian of the whitened residuals.

One rule for every fit of this package (``rippljax fit`` through the master
curves, ``rippljax fit-profile`` through the simulator):

- **Null directions.** With J = ∂r/∂(ln p) over the free parameters (r
  whitened by the errors) and its SVD J = U S Vᵀ, directions with
  s_i ≤ rtol·s_max (or missing, when there are fewer data than parameters)
  are *null*: the data do not move along them. rtol is the relative accuracy
  of the Jacobian: :func:`rtol_for` (1e3·eps) for an exact (AD) Jacobian,
  :data:`RTOL_FINITE_DIFFERENCE` for a finite-difference one.
- **Identifiable** parameter: the null space has no component along it
  (|V_null[:, j]| < :data:`NULL_COMPONENT`). A derived quantity q(ln p) is
  determined only when ∇q is orthogonal to the null space.
- **Covariance** of ln p: the pseudo-inverse V diag(1/s²) Vᵀ over the other
  directions (errors taken as given: not rescaled by χ²/dof), or the sandwich
  G Σ Gᵀ / n (:func:`sandwich_covariance`) when the data are means whose
  covariance Σ was measured. Errors are 1σ and linear: σ_p = p·σ_{ln p}.
- **Converged**: the Gauss–Newton step from the result would lower χ² by at
  most :data:`CONVERGED_CHI2_DECREASE` (:func:`gauss_newton_decrease`), i.e.
  the result lies within √0.01 = 0.1 of its own 1σ errors of the local
  optimum, whichever optimiser produced it.

For λ/A data without the lateral force the null direction is
(ln N0, ln k) → (ln N0 + c, ln k + c), the exact symmetry of docs/model.md
section 2: N0/k is identifiable, N0 and k are not.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

#: a parameter with a larger component in the null space is not identifiable
NULL_COMPONENT = 1e-3
#: relative accuracy assumed of a central finite-difference Jacobian (singular values below it are null)
RTOL_FINITE_DIFFERENCE = 1e-6
#: a result is converged when the Gauss-Newton step from it would lower χ² by at most this
CONVERGED_CHI2_DECREASE = 1e-2


class Analysis(NamedTuple):
    covariance: np.ndarray  # of ln p (free parameters), pseudo-inverse
    singular_values: np.ndarray  # padded with zeros to the number of free parameters
    null_space: np.ndarray  # (k, P) rows spanning the null directions
    identifiable: np.ndarray  # (P,) bool
    rank: int


def rtol_for(dtype) -> float:
    """Null-direction threshold of an exact (AD) Jacobian in ``dtype``: 1e3·eps."""
    return 1e3 * float(jnp.finfo(dtype).eps)


def _svd(J: np.ndarray, rtol: float):
    J = np.asarray(J, dtype=float)
    P = J.shape[1]
    U, s, Vt = np.linalg.svd(J, full_matrices=True)
    s_pad = np.zeros(P)
    s_pad[: s.size] = s
    tol = rtol * (s_pad.max() if s_pad.max() > 0 else 1.0)
    return U, s_pad, Vt, s_pad > tol


def analyse_jacobian(J, rtol: float) -> Analysis:
    """Covariance, null space and identifiability from the whitened Jacobian ``J`` (data × free parameters)."""
    _, s_pad, Vt, keep = _svd(J, rtol)
    P = s_pad.size
    V = Vt.T
    Vr = V[:, keep]
    covariance = (Vr / s_pad[keep] ** 2) @ Vr.T
    null = V[:, ~keep].T
    identifiable = np.linalg.norm(null, axis=0) < NULL_COMPONENT if null.size else np.ones(P, bool)
    return Analysis(covariance, s_pad, null, identifiable, int(keep.sum()))


def analyse(residuals: Callable, logp) -> Analysis:
    """SVD of the (AD) Jacobian of ``residuals`` at ``logp``: covariance, null space, identifiability."""
    logp = jnp.asarray(logp)
    J = np.asarray(jax.jacfwd(residuals)(logp), dtype=float)
    return analyse_jacobian(J, rtol_for(logp.dtype))


def gauss_newton_decrease(J, r, rtol: float) -> float:
    """χ² decrease the Gauss-Newton step from here would give: |P_J r|² over the non-null directions of J.

    Zero at a stationary point of χ² = |r|² (Jᵀr = 0), whatever the size of the residuals; directions the
    data do not determine (null, by the same rtol as :func:`analyse_jacobian`) do not count.
    """
    r = np.asarray(r, dtype=float)
    if not np.all(np.isfinite(r)) or not np.all(np.isfinite(J)):
        return float("inf")
    U, _, _, keep = _svd(J, rtol)
    k = int(keep.sum())
    # the kept singular values are the largest: the first k columns of U span the kept directions
    proj = U[:, :k].T @ r
    return float(proj @ proj)


def converged(decrease: float) -> bool:
    return bool(np.isfinite(decrease) and decrease <= CONVERGED_CHI2_DECREASE)


def sandwich_covariance(analysis: Analysis, Jw, w, Sigma, n: int) -> np.ndarray:
    """Cov(ln p) = G Σ Gᵀ / n with G = (JᵀWJ)⁺JᵀW: the fit of means d̄ of n samples whose covariance is Σ.

    ``Jw`` is the whitened Jacobian (rows scaled by ``w`` = 1/error), ``analysis`` its :func:`analyse_jacobian`.
    """
    G = analysis.covariance @ (np.asarray(Jw).T * np.asarray(w)[None, :])
    return G @ np.asarray(Sigma) @ G.T / n


def derived_from_gradient(value: float, g, analysis: Analysis):
    """(value, 1σ error, identifiable) of a positive quantity q with ∇ ln q = ``g`` over ln p (delta method)."""
    g = np.asarray(g, dtype=float)
    norm = np.linalg.norm(g)
    ok = True
    if analysis.null_space.size and norm > 0:
        ok = bool(np.linalg.norm(analysis.null_space @ g) < NULL_COMPONENT * norm)
    if not ok:
        return value, None, False
    sigma_log = float(np.sqrt(max(g @ analysis.covariance @ g, 0.0))) if g.size else 0.0
    return value, value * sigma_log, True


def derived(fn: Callable, logp, analysis: Analysis):
    """(value, 1σ error, identifiable) of the positive quantity fn(ln p) by the delta method on ln fn."""
    logp = jnp.asarray(logp)
    value = float(fn(logp))
    g = np.asarray(jax.grad(lambda x: jnp.log(fn(x)))(logp), dtype=float)
    return derived_from_gradient(value, g, analysis)


def correlation(covariance: np.ndarray, identifiable: np.ndarray) -> np.ndarray:
    """Correlation matrix of the free parameters (NaN in rows/columns of non-identifiable ones)."""
    d = np.sqrt(np.clip(np.diag(covariance), 0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        c = covariance / np.outer(d, d)
    bad = ~identifiable
    c[bad, :] = np.nan
    c[:, bad] = np.nan
    return c


def parameter_report(names, fixed: dict, free, p: dict, analysis: Analysis):
    """(values, errors, identifiable) by parameter name: a fixed parameter is its value with error 0, a free
    one its optimum ``p[name]`` with p·σ_{ln p}, or None and None where the data do not determine it."""
    values, errors, identifiable = {}, {}, {}
    for n in names:
        if n in fixed:
            values[n], errors[n], identifiable[n] = fixed[n], 0.0, True
        elif n in free:
            j = list(free).index(n)
            ok = bool(analysis.identifiable[j])
            identifiable[n] = ok
            values[n] = float(p[n]) if ok else None
            errors[n] = float(p[n] * np.sqrt(max(analysis.covariance[j, j], 0.0))) if ok else None
    return values, errors, identifiable


def log_ratio_gradient(free, a: str, b: str) -> np.ndarray:
    """∇ ln(p_a/p_b) over the free ln p (a fixed parameter contributes nothing)."""
    g = np.zeros(len(free))
    for name, sign in ((a, 1.0), (b, -1.0)):
        if name in free:
            g[list(free).index(name)] += sign
    return g


def convergence_record(method: str, chi2, best: int, iterations, wall_s: float, converged_each, decrease) -> dict:
    """The optimiser's record of a fit from several starts (``optimizer`` in the JSON of a fit)."""
    chi2 = np.asarray(chi2, float)
    return {
        "method": method,
        "starts": int(chi2.size),
        "iterations": int(np.asarray(iterations)[best]),
        "wall_s": float(wall_s),
        "starts_within_1_of_best": int(np.sum(chi2 <= chi2[best] + 1.0)),
        "converged": bool(np.asarray(converged_each)[best] and np.isfinite(chi2[best])),
        "predicted_chi2_decrease": float(decrease),
        "starts_converged": int(np.sum(converged_each)),
        "convergence_criterion": (f"a Gauss-Newton step from the result would lower chi2 by <= "
                                  f"{CONVERGED_CHI2_DECREASE:g} (within 0.1 sigma of the local optimum)"),
    }
