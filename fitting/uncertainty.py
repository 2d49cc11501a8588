"""Uncertainty and identifiability at the optimum, from the Jacobian of the whitened residuals.

With J = ∂r/∂(ln p) over the free parameters (r whitened by the errors) and its
SVD J = U S Vᵀ, directions with s_i ≤ rtol·s_max (or missing, when there are
fewer data than parameters) are *null*: the data do not move along them. A
parameter is identifiable when the null space has no component along it
(|V_null[:, j]| < 1e-3); the covariance of ln p is the pseudo-inverse
V diag(1/s²) Vᵀ over the other directions (errors taken as given: not rescaled
by χ²/dof), and a derived quantity q(ln p) has a finite error only when ∇q is
orthogonal to the null space. For λ/A data without the lateral force the null
direction is (ln N0, ln k) → (ln N0 + c, ln k + c), the exact symmetry of
DESIGN.md section 2: N0/k is identifiable, N0 and k are not.

Errors are 1σ and linear: σ_p = p·σ_{ln p}.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

NULL_COMPONENT = 1e-3


class Analysis(NamedTuple):
    covariance: np.ndarray  # of ln p (free parameters), pseudo-inverse
    singular_values: np.ndarray  # padded with zeros to the number of free parameters
    null_space: np.ndarray  # (k, P) rows spanning the null directions
    identifiable: np.ndarray  # (P,) bool
    rank: int


def rtol_for(dtype) -> float:
    return 1e3 * float(jnp.finfo(dtype).eps)


def analyse(residuals: Callable, logp) -> Analysis:
    """SVD of the Jacobian of ``residuals`` at ``logp``: covariance, null space, identifiability."""
    logp = jnp.asarray(logp)
    J = np.asarray(jax.jacfwd(residuals)(logp), dtype=float)
    P = J.shape[1]
    _, s, Vt = np.linalg.svd(J, full_matrices=True)
    s_pad = np.zeros(P)
    s_pad[: s.size] = s
    tol = rtol_for(logp.dtype) * (s_pad.max() if s_pad.max() > 0 else 1.0)
    keep = s_pad > tol
    V = Vt.T
    Vr = V[:, keep]
    covariance = (Vr / s_pad[keep] ** 2) @ Vr.T
    null = V[:, ~keep].T
    identifiable = np.linalg.norm(null, axis=0) < NULL_COMPONENT if null.size else np.ones(P, bool)
    return Analysis(covariance, s_pad, null, identifiable, int(keep.sum()))


def derived(fn: Callable, logp, analysis: Analysis):
    """(value, 1σ error, identifiable) of the positive quantity fn(ln p) by the delta method on ln fn."""
    logp = jnp.asarray(logp)
    value = float(fn(logp))
    g = np.asarray(jax.grad(lambda x: jnp.log(fn(x)))(logp), dtype=float)
    norm = np.linalg.norm(g)
    ok = True
    if analysis.null_space.size and norm > 0:
        ok = bool(np.linalg.norm(analysis.null_space @ g) < NULL_COMPONENT * norm)
    if not ok:
        return value, None, False
    sigma_log = float(np.sqrt(max(g @ analysis.covariance @ g, 0.0)))
    return value, value * sigma_log, True


def correlation(covariance: np.ndarray, identifiable: np.ndarray) -> np.ndarray:
    """Correlation matrix of the free parameters (NaN in rows/columns of non-identifiable ones)."""
    d = np.sqrt(np.clip(np.diag(covariance), 0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        c = covariance / np.outer(d, d)
    bad = ~identifiable
    c[bad, :] = np.nan
    c[:, bad] = np.nan
    return c
