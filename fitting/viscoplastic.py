"""Fitting with a viscoplastic τ: the series through the simulator itself, τ fixed or free.

τ adds the group vτ/σ to Γ (docs/model.md section 8), so λ/σ, A·v/(Nσ) and F_L,max/(kσ)
are functions of two groups, f(Γ, vτ/σ), and the one-axis master curves do not
apply. This fit falls back to the simulator (the master curves do not get a second
axis: a table of the 68 Γ nodes times ≈ 10 nodes in vτ/σ is ≈ 700 long lines,
≈ 2 h on the 2-core CPU per pile-up law, and at small vτ/σ the lines must be long):

- **Model.** Each rippled row is one line of the batch driver (:func:`rippljax.batch.run_lines`,
  keyed by (Γ, L/σ, vτ/σ)) of the SmoothTracker (Δs σ/5, grid :data:`FIT_GRID_STEP`) in
  float64; the line is long enough for 16 measured λ (≥ 400σ, doubled) and held fixed
  through the fit. It returns the hard observables (the data's definitions); their
  derivatives in (ln Γ, ln vτ/σ) are central differences (:data:`FD_STEP`), the four
  stencil lines of every row in the same batch, and the Jacobian in the physical
  log-parameters follows exactly from Γ = N0/(kσv), vτ/σ, λ = σ·f, A = (Nσ/v)·g,
  F_L,max = kσ·p (so the N0/k symmetry is exact).
- **Optimiser.** The driver's host Levenberg-Marquardt
  (:func:`fitting.driver.solve_host`) in ln p, from the
  master-curve fit (τ = ∞) of the fastest third of the rippled rows and, when τ is
  free, ``n_starts`` values of τ: the saturation estimate τ ≈ A/(0.65 N) of the
  slowest row, ten times it, and one all but ∞ (vτ/σ = 1000 there), then ×0.1, ×100, ...;
  the lowest χ² wins.
- **Onset.** Rows without ripples are not fitted (the simulator's regime is not a
  smooth function); the result reports whether the fitted model agrees with them.
- **Errors and identifiability** by :mod:`fitting.uncertainty` (null directions below
  its finite-difference tolerance). τ in addition is identifiable only when the data tell it from
  τ = ∞: in the rate κ = 1/τ (where τ = ∞ is the finite point κ = 0) the fit must
  exclude κ = 0 at 2σ, κ > 2σ_κ. Otherwise τ is reported not identifiable, with the
  2σ lower bound τ > 1/(κ + 2σ_κ) that the data do set (``tau_lower_bound_s``).

Cost: every evaluation is one batch of five lines per rippled row (the row and its
stencil); docs/sections/viscoplastic.md gives the times.
"""

from __future__ import annotations

import math
import time

import jax
import jax.numpy as jnp
import numpy as np

import rippljax as rj
from rippljax import arguments as arg
from rippljax.batch import run_lines
from rippljax.model import groups
from rippljax.regimes import critical_gamma, critical_value

from . import accepted
from .accepted import TAU_BOUNDS
from .driver import report, solve_host
from .master_fit import fit_master
from .models import canonical_fixes, canonical_name, check_within_bounds, model_for
from .result import FitResult
from .simulator import line_length_over_sigma
from .uncertainty import (RTOL_FINITE_DIFFERENCE, analyse_jacobian, convergence_record, correlation,
                          derived_from_gradient, log_ratio_gradient, parameter_report)

TAU = "indentation_tau_s"
UNITS_TAU = "s"
#: τ starts, in units of the saturation estimate (:func:`_tau_from_saturation`); None: a τ that is
#: all but ∞ for the series (vτ/σ = FAR_TAU_OVER_TRANSIT at its slowest row), the master curves' own model
TAU_STARTS = (1.0, 10.0, None, 0.1, 100.0, 3.0, 0.3)
FAR_TAU_OVER_TRANSIT = 1000.0
#: A → SATURATED_A·Nτ as v → 0 (docs/sections/viscoplastic.md: 0.64-0.71 Nτ at figure 2's estimates)
SATURATED_A = 0.65
#: a data row the model puts in the other regime costs this many error bars per value (no gradient)
REGIME_MISS = 30.0
#: the fit of κ = 1/τ must exclude κ = 0 at this many σ for τ to count as identified
TAU_SIGMAS = 2.0
#: central finite-difference step in ln Γ and ln vτ/σ. Not jax.jacfwd: the hard A (half the
#: peak-to-valley height, read off grid nodes) has an AD derivative that carries the ripples'
#: phase (a peak 100σ down the line moves by ~100σ·∂ln λ, and the node beside it with it): at
#: the slow rows of the SYNTHETIC series AD gave d ln A/d ln Γ = 0.17 where the function moves by
#: -0.01 (λ and F_L,max: AD = FD to 1e-3), and LM stopped 0.9 in χ² short by its own test
FD_STEP = 3e-3
#: the lines' grid step (σ): the hard A is read off grid nodes, and at the default σ/5 its
#: derivative (the node's) was 13 % off the trend over a 0.4 % change of Γ (σ/10: 1 %), which
#: left Levenberg-Marquardt 0.4 in χ² short of the optimum of a noisy series
FIT_GRID_STEP = 0.1


class _Model:
    """The series' rows through the simulator at given parameters (physical, a dict)."""

    def __init__(self, series, model, pileup, length_over_sigma, solver=None):
        self.series, self.model, self.pileup = series, model, pileup
        self.L = float(length_over_sigma)
        self.solver = solver
        self.rows = np.flatnonzero(series.rippled)

    def row_logs(self, logp: dict):
        """ln N, ln N0, ln k, ln σ of each row from the log-parameters (JAX: differentiable)."""
        p = {n: jnp.exp(v) for n, v in logp.items()}
        N, N0, k, sigma = self.model.row_parameters(p, jnp.asarray(self.series.F_N_nN), jnp.asarray(self.series.v_um_s))
        return jnp.log(jnp.stack([N, N0, k, jnp.broadcast_to(sigma, N.shape)]))

    def simulate(self, p: dict, rows=None, *, jacobian=True):
        """Per row: model λ, A, F (nm, nm, nN; NaN off the regime), ``rippled``, and d ln(λ, A, F)/d(ln Γ, ln vτ/σ)."""
        rows = self.rows if rows is None else rows
        logp = {n: math.log(v) for n, v in p.items()}
        N, N0, k, sigma = np.exp(np.asarray(self.row_logs(logp)))[:, rows]
        v = self.series.v_um_s[rows]
        tau = p[TAU]
        Gamma = groups.gamma(N0, k, sigma, v)
        tau_hat = groups.tau_over_transit(tau, v, sigma)
        scene = rj.make_scene(sigma_nm=float(sigma[0]), v_um_s=float(np.median(v)), pileup=self.pileup,
                              lateral_force=True, indentation_tau_s=1.0)
        # the rows' lines, and with ``jacobian`` the central-difference stencil in (ln Γ, ln vτ/σ) of each,
        # all in one batch: (Γ, vτ/σ), (Γe^{±h}, vτ/σ), (Γ, vτ/σ·e^{±h})
        n = rows.size
        G_all, T_all = [Gamma], [tau_hat]
        if jacobian:
            for dG, dT in ((FD_STEP, 0.0), (-FD_STEP, 0.0), (0.0, FD_STEP), (0.0, -FD_STEP)):
                G_all.append(Gamma * math.exp(dG))
                T_all.append(tau_hat * math.exp(dT))
        G_all, T_all = np.concatenate(G_all), np.concatenate(T_all)
        with jax.enable_x64(True):
            out = run_lines(scene, G_all, np.full(G_all.size, self.L), tau_over_transit=T_all, solver=self.solver,
                            progress=False, label="fit")
        with np.errstate(divide="ignore", invalid="ignore"):
            y_all = np.log(np.stack([out["wavelength_over_sigma"], out["amplitude_scaled"],
                                     out["lateral_force_max_over_k_sigma"]], axis=1))
        rippled = out["rippled"].astype(bool)[:n]
        y = y_all[:n]
        J = None
        if jacobian:
            stencil = y_all[n:].reshape(4, n, 3)
            J = np.stack([stencil_derivative(stencil[0], stencil[1]), stencil_derivative(stencil[2], stencil[3])],
                         axis=-1)
        scale = np.stack([sigma, groups.height_scale_nm(N, sigma, v), groups.force_scale_nN(k, sigma)], axis=1)
        values = np.where(rippled[:, None], np.exp(y) * scale, np.nan)
        return {"values": values, "rippled": rippled, "dlog": J, "Gamma": Gamma, "tau_over_transit": tau_hat}


def stencil_derivative(plus, minus, h=FD_STEP):
    """(plus − minus)/(2h) of the stencil's ln(λ, A, F) values, NaN where either point is not finite.

    A stencil point past the onset is a line without ripples: its λ is NaN and its A is 0, so ln A
    is −∞, and the difference across the onset has no value (it would be −∞ − (−∞)); the observable
    is not differentiable there and the row's Jacobian gets no derivative through that group.
    """
    plus, minus = np.asarray(plus, float), np.asarray(minus, float)
    ok = np.isfinite(plus) & np.isfinite(minus)
    return np.where(ok, (np.where(ok, plus, 0.0) - np.where(ok, minus, 0.0)) / (2 * h), np.nan)


def _data(series):
    data = np.stack([series.wavelength_nm, series.amplitude_nm, series.lateral_force_max_nN], axis=1)
    err = np.stack([series.wavelength_err_nm, series.amplitude_err_nm, series.lateral_force_max_err_nN], axis=1)
    mask = np.stack([series.rippled, series.has_amplitude, series.has_force], axis=1)
    return np.where(mask, data, 1.0), np.where(mask, err, 1.0), mask


def _check_arguments(series) -> None:
    """ValueError naming ``series`` when it has too few rippled rows for :func:`fit_viscoplastic` (each argument
    alone is checked at the door: :data:`rippljax.arguments.ACCEPTS`)."""
    if int(np.sum(series.rippled)) < 2:
        raise ValueError("series: a fit through the simulator needs at least two rippled rows")


def _master_start(series, pileup, fixed, offset):
    """The master-curve fit (τ = ∞) of the fastest third of the rippled rows (at least 3), where vτ/σ is
    largest and τ matters least, with the rows without ripples; the whole series when that subset cannot
    be fitted (e.g. a load series whose fastest rows share one load)."""
    rippled = np.flatnonzero(series.rippled)
    order = rippled[np.argsort(series.v_um_s[rippled])[::-1]]
    fast = order[:max(3, math.ceil(order.size / 3))]
    start_series = series if fast.size >= order.size else _subset(series, np.union1d(fast, np.flatnonzero(~series.rippled)))
    try:
        with jax.enable_x64(True):
            return fit_master(start_series, pileup=pileup, fix=fixed, offset=offset)
    except ValueError:
        with jax.enable_x64(True):
            return fit_master(series, pileup=pileup, fix=fixed, offset=offset)


class _Problem:
    """The host residual problem: whitened residuals of the rippled rows through the simulator, in ln p
    of the free parameters (clipped to their bounds), and their Jacobian (module docstring)."""

    def __init__(self, series, model, sim, free, fixed_all, bounds):
        self.series, self.model, self.sim, self.free, self.fixed_all = series, model, sim, free, fixed_all
        self.lo = np.array([math.log(bounds[n][0]) for n in free])
        self.hi = np.array([math.log(bounds[n][1]) for n in free])
        self.data, self.err, self.mask = _data(series)

    def params(self, x):
        p = {n: math.exp(float(v)) for n, v in zip(self.free, x)}
        return p | {n: float(v) for n, v in self.fixed_all.items()}

    def row_log_jacobian(self, p):
        """d(ln N, ln N0, ln k, ln σ)_row / d ln p_free (AD through the model's row law), and d ln τ / d ln p_free."""
        logp = {n: jnp.log(jnp.asarray(v)) for n, v in p.items() if n != TAU}

        def rl(x):
            lp = dict(logp) | {n: x[i] for i, n in enumerate(self.free) if n != TAU}
            return self.sim.row_logs(lp)

        x = jnp.asarray([math.log(p[n]) for n in self.free])
        with jax.enable_x64(True):
            R = np.asarray(jax.jacfwd(rl)(x))  # (4, rows, free)
        return R, np.array([1.0 if n == TAU else 0.0 for n in self.free])

    def evaluate(self, x):
        """(r, J, simulation) at ln p_free = ``x``: the driver's host-problem interface."""
        x = np.clip(x, self.lo, self.hi)
        p = self.params(x)
        out = self.sim.simulate(p)
        rows = self.sim.rows
        R, T = self.row_log_jacobian(p)
        R = R[:, rows, :]
        values, m = out["values"], self.mask[rows]
        hit = out["rippled"][:, None] & m
        r = np.where(m, np.where(hit, (values - self.data[rows]) / self.err[rows], REGIME_MISS), 0.0)
        # d ln(value)/d ln p: direct factors (σ; Nσ/v; kσ) and the groups Γ = N0/(kσv), vτ/σ
        dlnG = R[1] - R[2] - R[3]
        dlnT = T[None, :] - R[3]
        direct = np.stack([R[3], R[0] + R[3], R[2] + R[3]], axis=1)  # (rows, 3, free)
        # no derivative (0) where the stencil leaves the regime (a line without ripples: masked below)
        J_groups = np.where(np.isfinite(out["dlog"]), out["dlog"], 0.0)
        dlog = direct + J_groups[:, :, :1] * dlnG[:, None, :] + J_groups[:, :, 1:] * dlnT[:, None, :]
        J = np.where(hit[:, :, None], (np.where(hit, values, 0.0) / self.err[rows])[:, :, None] * dlog, 0.0)
        return r.reshape(-1), J.reshape(-1, len(self.free)), out


def _tau_starts(series, model, start, n_starts):
    """The τ starts (s): :data:`TAU_STARTS` times the saturation estimate, None as a τ all but ∞."""
    saturated = _tau_from_saturation(series, model, start)
    far = FAR_TAU_OVER_TRANSIT * start["sigma_nm"] / (float(series.v_um_s[series.rippled].min()) * 1e3)
    return [far if t is None else t * saturated for t in TAU_STARTS[:n_starts]]


def _solve(problem, x0, tau_starts, max_iter, progress, t0):
    """One host Levenberg-Marquardt run per τ start (``None``: τ fixed); all runs, the best first."""
    free = problem.free
    runs = []
    for t_start in tau_starts:
        x = x0.copy()
        if t_start is not None:
            x[free.index(TAU)] = math.log(t_start)
        x = np.clip(x, problem.lo + 1e-9, problem.hi - 1e-9)
        result = solve_host(problem.evaluate, x, max_iter=max_iter, rtol=RTOL_FINITE_DIFFERENCE)
        runs.append(result)
        tau_shown = math.exp(x[free.index(TAU)]) if TAU in free else problem.fixed_all[TAU]
        report(progress, f"fit --tau: start τ = {tau_shown:.4g} s: chi2 {result.chi2:.4g} after "
                         f"{result.iterations} iterations ({time.perf_counter() - t0:.0f} s)")
    return runs


def _tau_against_infinity(J, p, free, analysis, identifiable, values, errors):
    """τ against τ = ∞ in the rate κ = 1/τ (d/dκ = −τ·d/d ln τ): the JSON keys it adds; τ made not
    identifiable (in place) unless κ > 2σ_κ."""
    j = free.index(TAU)
    Jk = J.copy()
    Jk[:, j] *= -p[TAU]
    ak = analyse_jacobian(Jk, RTOL_FINITE_DIFFERENCE)
    kappa = 1.0 / p[TAU]
    s_kappa = math.sqrt(max(ak.covariance[j, j], 0.0))
    resolved = bool(ak.identifiable[j]) and kappa > TAU_SIGMAS * s_kappa
    if not resolved:
        identifiable[TAU], values[TAU], errors[TAU] = False, None, None
    return {"tau_rate_per_s": {"value": kappa, "err": s_kappa if ak.identifiable[j] else None},
            "tau_lower_bound_s": 1.0 / (kappa + TAU_SIGMAS * s_kappa) if ak.identifiable[j] else None,
            "tau_rule": (f"identifiable when the fit of 1/tau excludes 0 (tau = infinity) at {TAU_SIGMAS:g} "
                         "sigma; otherwise tau_lower_bound_s is the 2-sigma lower bound the data set")}


def _derived(problem, p, analysis, identifiable, pileup, solver):
    """N0/k by the delta method and the onset through the simulator (bisected: no error propagated)."""
    model, free = problem.model, problem.free
    a, b = model.ratio_pair
    ratio_unit = "J/s per N/m (= m^2/s)" if model.kind == "one_load" else "J/s per nN per N/m (N0/k = value * (F_N - F_0))"
    value, e, ok = derived_from_gradient(p[a] / p[b], log_ratio_gradient(free, a, b), analysis)
    out = {"N0_over_k": (value, e, ratio_unit)}
    identifiable["N0_over_k"] = ok
    edge_name, edge_value, edge_unit = _edge(problem.series, model, p, pileup, problem.sim.L, solver)
    out[edge_name] = (edge_value, None, edge_unit)
    identifiable[edge_name] = bool(identifiable["N0_over_k"] and identifiable.get(TAU, True))
    return out


def _rows_and_onset(problem, p):
    """Every row (rippled or not) simulated at ``p``: the model's values and regimes against the data's."""
    series = problem.series
    all_rows = problem.sim.simulate(p, np.arange(series.n_rows), jacobian=False)
    rows = {
        "F_N_nN": series.F_N_nN,
        "v_um_s": series.v_um_s,
        "Gamma": all_rows["Gamma"],
        "tau_over_transit": all_rows["tau_over_transit"],
        "rippled_data": series.rippled,
        "rippled_model": all_rows["rippled"],
        "wavelength_model_nm": all_rows["values"][:, 0],
        "amplitude_model_nm": all_rows["values"][:, 1],
        "lateral_force_max_model_nN": all_rows["values"][:, 2],
    }
    mismatch = rows["rippled_model"] != series.rippled
    onset = {"Gamma_c": None, "no_ripple_rows": int(np.sum(~series.rippled)), "respected": bool(not mismatch.any()),
             "penalty_chi2": 0.0, "mismatched_lines": [int(x) for x in series.lines[mismatch]],
             "rule": "with tau the regime of each row is the simulator's (rows without ripples are not fitted; "
                     "this reports whether the fitted model agrees with them)"}
    return rows, onset


def _optimiser_record(runs, best, wall, n_starts, free_tau):
    chis = np.array([r.chi2 for r in runs])
    record = convergence_record("lm (host, simulator)", chis, int(np.argmin(chis)), [r.iterations for r in runs], wall,
                                [bool(r.converged) for r in runs], best.decrease)
    record["converged"] = bool(best.converged and math.isfinite(best.chi2))
    record["stop"] = best.stop
    taus = ", ".join("(vtau/sigma = %g)" % FAR_TAU_OVER_TRANSIT if t is None else f"{t:g}" for t in TAU_STARTS[:n_starts])
    record["start"] = ("master curves (tau = infinity) on the fastest third of the rippled rows"
                       + (f"; tau = {taus} x A/(0.65 N) of the slowest row" if free_tau else ""))
    return record


@arg.accepts("fitting.fit_viscoplastic", series=accepted.SERIES, tau=accepted.TAU, pileup=accepted.PILEUP,
             fix=accepted.FIX, offset=arg.Flag(), n_starts=arg.Whole(1), max_iter=arg.Whole(1), solver=arg.SOLVER,
             progress=arg.Flag(), length_over_sigma=accepted.LENGTH_OVER_SIGMA)
def fit_viscoplastic(series, *, tau="free", pileup="1d", fix=None, offset=False, n_starts=3, max_iter=25,
                     solver=None, progress=False, length_over_sigma=None) -> FitResult:
    """Fit a series with a viscoplastic τ through the simulator (see the module docstring).

    tau: "free" (fit τ) or a number of seconds (τ held there). Other arguments as
    :func:`fitting.fit`; n_starts: how many τ starts when τ is free (each a full
    LM run). Returns a :class:`fitting.FitResult` whose names end with
    ``indentation_tau_s``; ``extra`` holds what only this fit reports.
    """
    _check_arguments(series)
    free_tau = isinstance(tau, str)
    model = model_for(series, offset=offset)
    solver = rj.SmoothTracker(grid_step=FIT_GRID_STEP) if solver is None else solver
    fixed = canonical_fixes(fix, lambda n: canonical_name(n, model))
    bounds = model.bounds(series) | {TAU: TAU_BOUNDS}
    check_within_bounds(fixed, bounds)
    t0 = time.perf_counter()
    start = dict(_master_start(series, pileup, fixed, offset).raw_values)
    if length_over_sigma is None:
        length_over_sigma = line_length_over_sigma(series.wavelength_nm[series.rippled] / start["sigma_nm"])
    sim = _Model(series, model, pileup, length_over_sigma, solver)
    names = model.names + (TAU,)
    free = tuple(n for n in names if n not in fixed and not (n == TAU and not free_tau))
    problem = _Problem(series, model, sim, free, dict(fixed) | ({} if free_tau else {TAU: float(tau)}), bounds)
    x0 = np.array([math.log(start[n]) if n != TAU else 0.0 for n in free])
    runs = _solve(problem, x0, _tau_starts(series, model, start, n_starts) if free_tau else [None], max_iter,
                  progress, t0)
    best = runs[int(np.argmin([r.chi2 for r in runs]))]
    x = np.clip(best.x, problem.lo, problem.hi)
    p = problem.params(x)
    analysis = analyse_jacobian(best.J, RTOL_FINITE_DIFFERENCE)
    values, errors, identifiable = parameter_report(names, problem.fixed_all, free, p, analysis)
    out = best.aux
    extra = {"predictions": "simulator (SmoothTracker, support step %g sigma, grid %g sigma, float64, lines of %g sigma)"
             % (solver.support_step, solver.grid_step, sim.L),
             "tau_over_transit_range": [float(out["tau_over_transit"].min()), float(out["tau_over_transit"].max())]}
    if free_tau:
        extra.update(_tau_against_infinity(best.J, p, free, analysis, identifiable, values, errors))
    derived_q = _derived(problem, p, analysis, identifiable, pileup, solver)
    rows, onset = _rows_and_onset(problem, p)
    return FitResult(
        names=names, values=values, errors=errors, fixed=problem.fixed_all, identifiable=identifiable,
        derived=derived_q, chi2=float(np.sum(best.r**2)), dof=series.n_data - analysis.rank, free=free, raw_values=p,
        head={"model": model.kind, "pileup": pileup, "source": series.source},
        correlation=correlation(analysis.covariance, analysis.identifiable), singular_values=analysis.singular_values,
        optimiser=_optimiser_record(runs, best, time.perf_counter() - t0, n_starts, free_tau),
        rows=rows, logp=np.asarray(x), onset=onset, extra=extra)


def _tau_from_saturation(series, model, start):
    """τ (s) if the slowest rippled row were in the saturated regime: A ≈ 0.65·N·τ (its N from ``start``)."""
    rows = np.flatnonzero(series.rippled & series.has_amplitude)
    if rows.size == 0:
        rows = np.flatnonzero(series.rippled)
        v = float(series.v_um_s[rows].min())
        return 10.0 * start["sigma_nm"] / (v * 1e3)  # vτ/σ = 10 at the slowest row
    i = rows[np.argmin(series.v_um_s[rows])]
    p = {n: jnp.asarray(v) for n, v in start.items()}
    N = float(np.asarray(model.row_parameters(p, jnp.asarray(series.F_N_nN), jnp.asarray(series.v_um_s))[0])[i])
    return float(np.clip(series.amplitude_nm[i] / (SATURATED_A * max(N, 1e-9)), *TAU_BOUNDS))


def _subset(series, rows):
    rows = np.sort(np.asarray(rows))
    return series._replace(**{f: getattr(series, f)[rows] for f in series._fields
                              if isinstance(getattr(series, f), np.ndarray)})


def _edge(series, model, p, pileup, L, solver):
    """The onset with τ: v_c (one load: `critical_value` over v, vτ/σ following v) or F_c (load series)."""
    v_ref = float(np.median(series.v_um_s))
    logp = {n: math.log(v) for n, v in p.items() if n != TAU}
    N, N0, k, sigma = (float(np.exp(a)) for a in np.asarray(_Model(series, model, pileup, L).row_logs(logp))[:, 0])
    try:  # fitted values outside the simulator's ranges (make_scene refuses them) leave the onset unfound too
        scene = rj.make_scene(sigma_nm=sigma, N_nm_s=max(N, 1e-9), N0_J_s=N0, k_N_m=k, v_um_s=v_ref,
                              length_um=L * sigma * 1e-3, pileup=pileup, indentation_tau_s=p[TAU])
        with jax.enable_x64(True):
            if model.kind == "one_load":
                c = critical_value(scene, "v", solver=solver, rtol=2e-3)
                return "v_c_um_s", c.numeric, "um/s (onset velocity: ripples for v < v_c; simulator, tau included)"
            lo, hi = critical_gamma(scene, solver=solver, rtol=2e-3)
    except ValueError:
        name = "v_c_um_s" if model.kind == "one_load" else "F_c_nN"
        return name, None, "not found (no onset in the bracketed range)"
    F0 = p.get("F_0_nN", 0.0)
    Gamma_c = 0.5 * (lo + hi)
    F_c = F0 + Gamma_c * k * sigma * v_ref * 1e-15 / p["u_F_J_s_per_nN"]
    return "F_c_nN", F_c, f"nN (onset load at v = {v_ref:g} um/s; simulator, tau included)"
