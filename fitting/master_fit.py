"""The master-curve fit of a series: the residual problem of :mod:`fitting.problem` on the driver.

λ/σ = f(Γ), A·v/(Nσ) = g(Γ) (and F_L,max/(kσ) = p(Γ)) through the shipped master curves; every start
(:func:`fitting.problem.starting_points`) is optimised at once (``vmap``) by :func:`fitting.driver.solve`,
the lowest χ² wins. Errors, identifiability and the derived onset by :mod:`fitting.uncertainty`.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from rippljax import arguments as arg
from rippljax.master import master_curves

from . import accepted

from .driver import METHODS, convergence, solve
from .measurements import Series
from .models import canonical_fixes, canonical_name, check_within_bounds, model_for
from .problem import make_problem, starting_points
from .result import FitResult
from .uncertainty import analyse, convergence_record, correlation, derived, parameter_report


def check_arguments(series, method, curves, tau=None) -> None:
    """ValueError naming the parameter for the combinations of :func:`fitting.fit`'s arguments that cannot
    be fitted with (each argument alone is checked at the door: :data:`rippljax.arguments.ACCEPTS`)."""
    if tau is not None and method != "lm":
        raise ValueError(f"method: a fit with tau runs the driver's host Levenberg-Marquardt through the simulator "
                         f"(method 'lm'); got {method!r}")
    if tau is not None and curves is not None:
        raise ValueError("curves: a fit with tau goes through the simulator, not master curves")
    if int(np.sum(series.rippled)) < 1:
        raise ValueError("series: no rippled row to fit (every row is below the onset)")


@arg.accepts(series=accepted.SERIES, pileup=accepted.PILEUP, fix=accepted.FIX, offset=arg.Flag(),
             method=arg.Choice(METHODS), n_starts=arg.Whole(1, optional=True), progress=arg.Flag(),
             curves=accepted.CURVES)
def fit_master(series: Series, *, pileup="1d", fix=None, offset=False, method="lm", n_starts=12, progress=False,
               curves=None) -> FitResult:
    """Fit ``series`` through the master curves of ``pileup`` (arguments as :func:`fitting.fit`), in float64."""
    check_arguments(series, method, curves)
    n_starts = 12 if n_starts is None else n_starts
    with jax.enable_x64(True):
        curves = master_curves(pileup) if curves is None else curves
        model = model_for(series, offset=offset)
        fixed = canonical_fixes(fix, lambda n: canonical_name(n, model))
        bounds = model.bounds(series)
        check_within_bounds(fixed, bounds)
        problem = make_problem(series, model, curves, fixed, bounds)
        z0 = jax.vmap(problem.z_of_logp)(starting_points(problem, series, curves, fixed, n_starts))
        t0 = time.perf_counter()
        solution = solve(problem, z0, method, progress=progress)
        wall = time.perf_counter() - t0
        return _result(problem, series, pileup, fixed, solution, wall)


def _derived(problem, series, logp, analysis):
    """N0/k (or u_F/k) and the onset (v_c for one load, F_c at the median velocity for a load series)."""
    model, Gc = problem.model, problem.curves.Gamma_c
    p_of = problem.params
    a, b = model.ratio_pair
    out, ok = {}, {}
    ratio_unit = "J/s per N/m (= m^2/s)" if model.kind == "one_load" else "J/s per nN per N/m (N0/k = value * (F_N - F_0))"
    value, err, ok["N0_over_k"] = derived(lambda x: p_of(x)[a] / p_of(x)[b], logp, analysis)
    out["N0_over_k"] = (value, err, ratio_unit)
    if model.kind == "load_series":
        v_ref = float(np.median(series.v_um_s))

        def F_c(x):
            p = p_of(x)
            F0 = p["F_0_nN"] if "F_0_nN" in p else 0.0
            return F0 + Gc * p["k_N_m"] * p["sigma_nm"] * v_ref * 1e-15 / p["u_F_J_s_per_nN"]

        value, err, ok["F_c_nN"] = derived(F_c, logp, analysis)
        out["F_c_nN"] = (value, err, f"nN (onset load at v = {v_ref:g} um/s)")
    else:
        def v_c(x):
            p = p_of(x)
            return p["N0_J_s"] * 1e15 / (p["k_N_m"] * p["sigma_nm"] * Gc)

        value, err, ok["v_c_um_s"] = derived(v_c, logp, analysis)
        out["v_c_um_s"] = (value, err, "um/s (onset velocity: ripples for v < v_c)")
    return out, ok


def _rows_and_onset(problem, series, logp, penalty_chi2):
    """The model's value and regime at every row, and whether it respects the data's regimes."""
    Gc = problem.curves.Gamma_c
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
    mismatch = rows["rippled_model"] != series.rippled
    onset = {"Gamma_c": float(Gc), "no_ripple_rows": int(np.sum(~series.rippled)), "respected": bool(not mismatch.any()),
             "penalty_chi2": penalty_chi2, "mismatched_lines": [int(x) for x in series.lines[mismatch]]}
    return rows, onset


def _result(problem, series, pileup, fixed, solution, wall) -> FitResult:
    """The best start's :class:`FitResult`: errors and χ² from the data residuals alone.

    The onset is an inequality the result respects (or the onset report says where not), not a
    measurement: its penalty is ~0 at a consistent optimum and is not counted as data.
    """
    chi2 = np.where(np.isfinite(solution.chi2), solution.chi2, np.inf)
    best = int(np.argmin(chi2))
    logp = problem.logp_of_z(jnp.asarray(solution.z[best]))
    check = convergence(problem, solution.z)
    analysis = analyse(lambda x: problem.data_residuals(x)[0], logp)
    r = np.asarray(problem.data_residuals(logp)[0])
    penalty_chi2 = float(np.sum(np.asarray(problem.residuals(logp))[r.size:] ** 2))
    params = {n: float(v) for n, v in problem.params(logp).items()}
    model = problem.model
    values, errors, identifiable = parameter_report(model.names, fixed, problem.free, params, analysis)
    derived_q, derived_ok = _derived(problem, series, logp, analysis)
    identifiable.update(derived_ok)
    rows, onset = _rows_and_onset(problem, series, logp, penalty_chi2)
    return FitResult(
        names=model.names, values=values, errors=errors, fixed=fixed, identifiable=identifiable, derived=derived_q,
        chi2=float(np.sum(r**2)), dof=series.n_data - analysis.rank, free=problem.free, raw_values=params,
        head={"model": model.kind, "pileup": pileup, "source": series.source},
        correlation=correlation(analysis.covariance, analysis.identifiable), singular_values=analysis.singular_values,
        optimiser=convergence_record(solution.method, chi2, best, solution.iterations, wall, check.converged,
                                     check.decrease[best]),
        rows=rows, logp=np.asarray(logp), onset=onset)
