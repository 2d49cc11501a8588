"""``fit``: a measured series in, fitted parameters with errors and an identifiability report out.

Multi-start: the starting points put the median-velocity rippled row at a
spread of Γ over the master curves' range (uniform in the spline variable) and
read σ, N (and k, when F_L,max is measured) off that row; every start is
optimised at once (``vmap``), the lowest χ² wins. This avoids the wrong basin
near the critical Γ, where λ(Γ) turns.
"""

from __future__ import annotations

import dataclasses
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from rippljax.master import master_curves

from .measurements import Series
from .models import canonical_fixes, canonical_name, model_for
from .optimisers import METHODS, convergence, run_method
from .problem import make_problem
from .uncertainty import CONVERGED_CHI2_DECREASE, analyse, correlation, derived


@dataclasses.dataclass
class FitResult:
    """Fitted parameters (physical units), 1σ errors and what the data determine.

    values/errors: by full parameter name; ``errors[name]`` and ``values[name]``
    are None for a parameter the data cannot determine. identifiable: name → bool
    (fixed parameters count as identifiable). derived: name → (value, err) for
    N0_over_k, F_c_nN (load series) or v_c_um_s (one load).
    """

    model: str
    pileup: str
    names: tuple
    values: dict
    errors: dict
    fixed: dict
    identifiable: dict
    derived: dict
    chi2: float
    dof: int
    correlation: np.ndarray
    free: tuple
    singular_values: np.ndarray
    optimiser: dict
    rows: dict
    source: str
    raw_values: dict  # every parameter at the optimum, including an arbitrary split of a degenerate pair
    logp: np.ndarray = None
    onset: dict = dataclasses.field(default_factory=dict)  # Γ_c, whether the model respects each row's regime
    extra: dict = dataclasses.field(default_factory=dict)  # further JSON keys (the viscoplastic fit's, see below)

    @property
    def converged(self) -> bool:
        """Whether the optimiser reached the optimum (the Gauss-Newton test of :mod:`fitting.uncertainty`)."""
        return bool(self.optimiser.get("converged", False))

    @property
    def onset_respected(self) -> bool:
        """Whether the fitted model puts every no-ripple row below the onset and every rippled row above it."""
        return bool(np.all(np.asarray(self.rows["rippled_model"]) == np.asarray(self.rows["rippled_data"])))

    @property
    def chi2_dof(self):
        return self.chi2 / self.dof if self.dof > 0 else float("nan")

    def to_json(self) -> dict:
        """The JSON object of ``rippljax fit --json`` (see docs/sections/fitting.md)."""

        def num(x):
            return None if x is None or not math.isfinite(float(x)) else float(x)

        out = {"model": self.model, "pileup": self.pileup, "source": self.source}
        for n in self.names:
            out[n] = {"value": num(self.values[n]), "err": num(self.errors[n]), "fixed": n in self.fixed}
        for n, (value, err, unit) in self.derived.items():
            out[n] = {"value": num(value), "err": num(err), "unit": unit}
        out["chi2"] = num(self.chi2)
        out["dof"] = int(self.dof)
        out["chi2_dof"] = num(self.chi2_dof)
        out["identifiable"] = dict(self.identifiable)
        out["fixed"] = dict(self.fixed)
        out["correlation"] = {
            "parameters": list(self.free),
            "matrix": [[num(x) for x in row] for row in self.correlation],
        }
        out["singular_values"] = [float(s) for s in self.singular_values]
        out["optimizer"] = dict(self.optimiser)
        out["onset"] = dict(self.onset)
        for key, value in self.extra.items():  # only the fit with τ has them (fitting/viscoplastic.py)
            out[key] = value
        out["rows"] = [{k: (num(v[i]) if not isinstance(v[i], (bool, np.bool_)) else bool(v[i]))
                        for k, v in self.rows.items()} for i in range(len(self.rows["F_N_nN"]))]
        return out


def _initial_logp(problem, series: Series, curves, fixed, n_starts):
    """Starting points (starts × free) in ln p, from the median-velocity rippled row."""
    rows = np.flatnonzero(series.rippled)
    r = rows[np.argsort(series.v_um_s[rows])[len(rows) // 2]]
    lam, v, F = series.wavelength_nm[r], series.v_um_s[r], series.F_N_nN[r]
    u_lo = float(curves._u(curves.Gamma_c + 0.01))
    u_hi = float(curves._u(curves.Gamma_max))
    Gammas = np.asarray(curves.Gamma_s * -np.expm1(-np.linspace(u_lo, u_hi, n_starts + 2)[1:-1]))
    f = np.asarray(curves.wavelength_over_sigma(Gammas))
    g = np.asarray(curves.amplitude_v_over_N_sigma(Gammas))
    p_force = np.asarray(curves.lateral_force_max_over_k_sigma(Gammas))
    load = F - (fixed.get("F_0_nN", 0.3 * series.F_N_nN.min()) if "F_0_nN" in problem.model.names else 0.0)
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


def fit(series: Series, *, pileup="1d", fix=None, offset=False, method="lm", n_starts=None,
        progress=False, curves=None, tau=None) -> FitResult:
    """Fit a series (see the module docstring and docs/sections/fitting.md).

    fix: {name: value} in the parameters' units (short names k, N0, sigma, ... accepted).
    method: "lm" (Levenberg-Marquardt, default), "optimistix", "adam" or "lbfgs".
    n_starts: starting points (default 12; with τ, the τ starts: default 3).
    tau: None for the paper's constant rate (the master curves); a viscoplastic τ in
    seconds, held fixed, or "free" to fit it: then the series goes through the
    simulator (:func:`fitting.viscoplastic.fit_viscoplastic`; only ``method="lm"``).
    Runs in float64 (``jax.enable_x64`` inside, the global setting is left alone),
    so the exact N0/k symmetry shows as a singular value at rounding level.
    """
    if tau is not None:
        from .viscoplastic import fit_viscoplastic

        if method != "lm":
            raise ValueError(f"--method: a fit with --tau runs its own Levenberg-Marquardt through the simulator; "
                             f"got --method {method}")
        return fit_viscoplastic(series, tau=tau, pileup=pileup, fix=fix, offset=offset,
                                n_starts=3 if n_starts is None else n_starts, progress=progress)
    n_starts = 12 if n_starts is None else n_starts
    with jax.enable_x64(True):
        return _fit(series, pileup, fix, offset, method, n_starts, progress, curves)


def _fit(series, pileup, fix, offset, method, n_starts, progress, curves):
    if pileup not in ("1d", "3d"):
        raise ValueError(f"--pileup: expected 1d or 3d, got {pileup!r}")
    if method not in METHODS:
        raise ValueError(f"--method: expected one of {', '.join(METHODS)}, got {method!r}")
    if isinstance(n_starts, bool) or not isinstance(n_starts, (int, np.integer)) or n_starts < 1:
        raise ValueError(f"--starts: must be an integer >= 1, got {n_starts!r}")
    curves = master_curves(pileup) if curves is None else curves
    model = model_for(series, offset=offset)
    fixed = canonical_fixes(fix, lambda n: canonical_name(n, model))
    bounds = model.bounds(series)
    for n, v in fixed.items():
        lo, hi = bounds[n]
        if not (lo <= v <= hi):
            raise ValueError(f"--fix: {n} = {v:g} is outside its range [{lo:g}, {hi:g}]")
    problem = make_problem(series, model, curves, fixed, bounds)
    logp0 = _initial_logp(problem, series, curves, fixed, n_starts)
    z0 = jax.vmap(problem.z_of_logp)(logp0)
    t0 = time.perf_counter()
    result = run_method(method, problem, z0, progress=progress)
    wall = time.perf_counter() - t0
    chi2 = np.where(np.isfinite(result.chi2), result.chi2, np.inf)
    best = int(np.argmin(chi2))
    logp = problem.logp_of_z(jnp.asarray(result.z[best]))
    check = convergence(problem, result.z)

    # errors and χ² from the data residuals alone: the onset is an inequality the result respects (or the
    # onset report says where not), not a measurement; its penalty is ~0 at a consistent optimum
    analysis = analyse(lambda x: problem.data_residuals(x)[0], logp)
    n_data = series.n_data
    r = np.asarray(problem.data_residuals(logp)[0])
    chi2_best = float(np.sum(r**2))
    penalty_chi2 = float(np.sum(np.asarray(problem.residuals(logp))[r.size:] ** 2))
    dof = n_data - analysis.rank

    params = {n: float(v) for n, v in problem.params(logp).items()}
    values, errors, identifiable = {}, {}, {}
    for n in model.names:
        if n in fixed:
            values[n], errors[n], identifiable[n] = fixed[n], 0.0, True
            continue
        j = problem.free.index(n)
        ok = bool(analysis.identifiable[j])
        identifiable[n] = ok
        values[n] = params[n] if ok else None
        errors[n] = params[n] * math.sqrt(max(analysis.covariance[j, j], 0.0)) if ok else None

    def p_of(x):
        return problem.params(x)

    derived_q = {}
    a, b = model.ratio_pair
    ratio_unit = "J/s per N/m (= m^2/s)" if model.kind == "one_load" else "J/s per nN per N/m (N0/k = value * (F_N - F_0))"
    value, err, ok = derived(lambda x: p_of(x)[a] / p_of(x)[b], logp, analysis)
    derived_q["N0_over_k"] = (value, err, ratio_unit)
    identifiable["N0_over_k"] = ok
    Gc = curves.Gamma_c
    if model.kind == "load_series":
        v_ref = float(np.median(series.v_um_s))

        def F_c(x):
            p = p_of(x)
            F0 = p["F_0_nN"] if "F_0_nN" in p else 0.0
            return F0 + Gc * p["k_N_m"] * p["sigma_nm"] * v_ref * 1e-15 / p["u_F_J_s_per_nN"]

        value, err, ok = derived(F_c, logp, analysis)
        derived_q["F_c_nN"] = (value, err, f"nN (onset load at v = {v_ref:g} um/s)")
        identifiable["F_c_nN"] = ok
    else:
        def v_c(x):
            p = p_of(x)
            return p["N0_J_s"] * 1e15 / (p["k_N_m"] * p["sigma_nm"] * Gc)

        value, err, ok = derived(v_c, logp, analysis)
        derived_q["v_c_um_s"] = (value, err, "um/s (onset velocity: ripples for v < v_c)")
        identifiable["v_c_um_s"] = ok

    pred = problem.predict(logp)
    rows = {
        "F_N_nN": series.F_N_nN,
        "v_um_s": series.v_um_s,
        "Gamma": np.asarray(pred.Gamma),
        "rippled_data": series.rippled,
        "rippled_model": np.asarray(pred.Gamma) >= Gc,
        "wavelength_model_nm": np.asarray(pred.wavelength_nm),
        "amplitude_model_nm": np.asarray(pred.amplitude_nm),
        "lateral_force_max_model_nN": np.asarray(pred.lateral_force_max_nN),
    }
    ident = analysis.identifiable
    mismatch = rows["rippled_model"] != series.rippled
    onset = {
        "Gamma_c": float(Gc),
        "no_ripple_rows": int(np.sum(~series.rippled)),
        "respected": bool(not mismatch.any()),
        "penalty_chi2": penalty_chi2,
        "mismatched_lines": [int(x) for x in series.lines[mismatch]],
    }
    return FitResult(
        model=model.kind,
        pileup=pileup,
        names=model.names,
        values=values,
        errors=errors,
        fixed=fixed,
        identifiable=identifiable,
        derived=derived_q,
        chi2=chi2_best,
        dof=dof,
        correlation=correlation(analysis.covariance, ident),
        free=problem.free,
        singular_values=analysis.singular_values,
        optimiser={
            "method": result.method,
            "starts": int(len(result.chi2)),
            "iterations": int(result.iterations[best]),
            "wall_s": wall,
            "starts_within_1_of_best": int(np.sum(chi2 <= chi2[best] + 1.0)),
            "converged": bool(check.converged[best] and np.isfinite(chi2[best])),
            "predicted_chi2_decrease": float(check.decrease[best]),
            "starts_converged": int(np.sum(check.converged)),
            "convergence_criterion": (f"a Gauss-Newton step from the result would lower chi2 by <= "
                                      f"{CONVERGED_CHI2_DECREASE:g} (within 0.1 sigma of the local optimum)"),
        },
        rows=rows,
        source=series.source,
        raw_values=params,
        logp=np.asarray(logp),
        onset=onset,
    )
