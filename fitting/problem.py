"""The master-curve residual problem of a series: whitened residuals of λ, A and F_L,max, the onset
penalty of every row (censored rows included), and its starting points.

Predictions come from the master curves (``rippljax.master_curves``): each row's
Γ = N0/(kσv) gives λ = σ·f(Γ), A = (Nσ/v)·g(Γ), F_L,max = kσ·p(Γ). Residuals are
(model − data)/error for every measured value of a rippled row.

The onset is an inequality: a row without ripples (a censored observation) must
have Γ < Γ_c, a rippled row Γ > Γ_c. It enters as a stiff smooth hinge on
x = (Γ − Γ_c)/Γ_c: a row without ripples costs ``hinge(x)/τ``, a rippled row
``hinge(−x)/τ``, hinge(x) = ε·softplus((x + m)/ε) with ε = 5e-4, τ = 1e-3 and a
margin m = 1e-3: a model on the wrong side of the onset by 0.1 % of Γ_c costs
about 2 error bars, and the penalty's pull at the onset itself outweighs
several error bars of any data, so a fit that can keep a row on its side does
(it then sits about 0.1 % inside). The penalties are ≈ 0 wherever the data and
the model agree on the regime away from the onset, and are not counted as data
in χ²/dof or in the errors (:mod:`fitting.master_fit`).

Parameters live in log space, bounded (:data:`fitting.models.BOUNDS`), free or fixed; the optimisers
of :mod:`fitting.driver` see the unconstrained z with ln p = ln lo + (ln hi − ln lo)·sigmoid(z).

Starts (:func:`starting_points`): the median-velocity rippled row is put at a spread of Γ over the
master curves' range (uniform in the spline variable) and σ, N (and k, when F_L,max is measured)
are read off that row; this avoids the wrong basin near the critical Γ, where λ(Γ) turns.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from rippljax.master import MasterCurves

#: width ε, scale τ and margin m of the onset hinge (relative to Γ_c)
ONSET_EPS = 5e-4
ONSET_TAU = 1e-3
ONSET_MARGIN = 1e-3
#: the soft hinge first-order optimisers start on (then they continue on the stiff one): ε, τ, m
SOFT_ONSET = (2e-3, 1e-2, 0.0)


def _hinge(x, eps, margin):
    return eps * jax.nn.softplus((x + margin) / eps)


class Problem(eqx.Module):
    """A series, its model, which parameters are free and the master curves, ready for jit/grad."""

    curves: MasterCurves
    F_N_nN: jax.Array
    v_um_s: jax.Array
    data: jax.Array  # (3, n): λ, A, F_L,max (1 where missing)
    err: jax.Array  # (3, n)
    mask: jax.Array  # (3, n) bool
    rippled: jax.Array
    fixed_log: dict
    log_lo: jax.Array
    log_hi: jax.Array
    onset: jax.Array  # (ε, τ, m) of the hinge: data, not static, so a softer hinge reuses the compilation
    free: tuple = eqx.field(static=True)
    model: object = eqx.field(static=True)

    @property
    def n_rows(self):
        return self.F_N_nN.shape[0]

    def soft(self):
        """The same problem with the soft onset hinge :data:`SOFT_ONSET` (a start for first-order optimisers)."""
        return eqx.tree_at(lambda p: p.onset, self, jnp.asarray(SOFT_ONSET, self.onset.dtype))

    # -- parameters ---------------------------------------------------------
    def params(self, logp):
        """Physical parameter dict from the free log-parameters (fixed ones added)."""
        p = {n: jnp.exp(logp[i]) for i, n in enumerate(self.free)}
        p.update({n: jnp.exp(v) for n, v in self.fixed_log.items()})
        return p

    def logp_of_z(self, z):
        return self.log_lo + (self.log_hi - self.log_lo) * jax.nn.sigmoid(z)

    def z_of_logp(self, logp):
        t = jnp.clip((logp - self.log_lo) / (self.log_hi - self.log_lo), 1e-9, 1 - 1e-9)
        return jnp.log(t) - jnp.log1p(-t)

    # -- model --------------------------------------------------------------
    def row_parameters(self, logp):
        return self.model.row_parameters(self.params(logp), self.F_N_nN, self.v_um_s)

    def predict(self, logp):
        N, N0, k, sigma = self.row_parameters(logp)
        return self.curves.predict(N_nm_s=N, N0_J_s=N0, k_N_m=k, v_um_s=self.v_um_s, sigma_nm=sigma)

    def data_residuals(self, logp):
        pred = self.predict(logp)
        model = jnp.stack([pred.wavelength_nm, pred.amplitude_nm, pred.lateral_force_max_nN])
        return jnp.where(self.mask, (model - self.data) / self.err, 0.0).reshape(-1), pred.Gamma

    def residuals(self, logp):
        """All residuals: 3n data entries (zero where not measured), then n onset penalties."""
        r, Gamma = self.data_residuals(logp)
        x = (Gamma - self.curves.Gamma_c) / self.curves.Gamma_c
        eps, tau, margin = self.onset[0], self.onset[1], self.onset[2]
        penalty = jnp.where(self.rippled, _hinge(-x, eps, margin), _hinge(x, eps, margin)) / tau
        return jnp.concatenate([r, penalty])

    def residuals_z(self, z):
        return self.residuals(self.logp_of_z(z))

    def chi2(self, logp):
        r = self.residuals(logp)
        return jnp.sum(r * r)

    def chi2_z(self, z):
        return self.chi2(self.logp_of_z(z))


def make_problem(series, model, curves: MasterCurves, fixed: dict, bounds: dict) -> Problem:
    """Build the :class:`Problem`; ``fixed`` maps full parameter names to physical values."""
    data = np.stack([series.wavelength_nm, series.amplitude_nm, series.lateral_force_max_nN])
    err = np.stack([series.wavelength_err_nm, series.amplitude_err_nm, series.lateral_force_max_err_nN])
    mask = np.stack([series.rippled, series.has_amplitude, series.has_force])
    data = np.where(mask, data, 1.0)
    err = np.where(mask, err, 1.0)
    free = tuple(n for n in model.names if n not in fixed)
    if not free:
        raise ValueError("fix: every parameter is fixed; nothing left to fit")
    lo = np.array([np.log(bounds[n][0]) for n in free])
    hi = np.array([np.log(bounds[n][1]) for n in free])
    return Problem(
        curves=curves,
        F_N_nN=jnp.asarray(series.F_N_nN),
        v_um_s=jnp.asarray(series.v_um_s),
        data=jnp.asarray(data),
        err=jnp.asarray(err),
        mask=jnp.asarray(mask),
        rippled=jnp.asarray(series.rippled),
        fixed_log={n: jnp.asarray(np.log(v)) for n, v in fixed.items()},
        log_lo=jnp.asarray(lo),
        log_hi=jnp.asarray(hi),
        onset=jnp.asarray([ONSET_EPS, ONSET_TAU, ONSET_MARGIN], dtype=jnp.asarray(lo).dtype),
        free=free,
        model=model,
    )


def starting_points(problem: Problem, series, curves: MasterCurves, fixed: dict, n_starts: int):
    """Starting points (starts × free) in ln p, from the median-velocity rippled row (module docstring)."""
    rows = np.flatnonzero(series.rippled)
    r = rows[np.argsort(series.v_um_s[rows])[len(rows) // 2]]
    lam, v = series.wavelength_nm[r], series.v_um_s[r]
    u_lo = float(curves._u(curves.Gamma_c + 0.01))
    u_hi = float(curves._u(curves.Gamma_max))
    Gammas = np.asarray(curves.Gamma_s * -np.expm1(-np.linspace(u_lo, u_hi, n_starts + 2)[1:-1]))
    f = np.asarray(curves.wavelength_over_sigma(Gammas))
    g = np.asarray(curves.amplitude_v_over_N_sigma(Gammas))
    p_force = np.asarray(curves.lateral_force_max_over_k_sigma(Gammas))
    offset = "F_0_nN" in problem.model.names
    load = series.F_N_nN[r] - (fixed.get("F_0_nN", 0.3 * series.F_N_nN.min()) if offset else 0.0)
    starts = []
    for G0, f0, g0, p0 in zip(Gammas, f, g, p_force):
        sigma = fixed.get("sigma_nm", lam / f0)
        k = fixed.get("k_N_m")
        N0 = fixed.get("N0_J_s", fixed.get("u_F_J_s_per_nN", np.nan) * load)
        if k is None:
            if np.isfinite(N0):
                k = N0 * 1e15 / (G0 * sigma * v)
            elif series.has_force[r]:
                k = series.lateral_force_max_nN[r] / (sigma * p0)
            else:
                k = 1.0
        if not np.isfinite(N0):
            N0 = G0 * k * sigma * v * 1e-15
        N = series.amplitude_nm[r] * v * 1e3 / (sigma * g0) if series.has_amplitude[r] else 100.0
        guess = {"N_nm_s": N, "N0_J_s": N0, "k_N_m": k, "sigma_nm": sigma, "n_F_nm_s_per_nN": N / load,
                 "u_F_J_s_per_nN": N0 / load, "F_0_nN": 0.3 * series.F_N_nN.min()}
        starts.append([math.log(guess[n]) for n in problem.free])
    logp = np.clip(np.asarray(starts), np.asarray(problem.log_lo) + 1e-6, np.asarray(problem.log_hi) - 1e-6)
    return jnp.asarray(logp)
