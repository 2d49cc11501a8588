"""Fit the simulator itself to phase-free statistics of measured lines (``rippljax fit-profile``).

The statistics come in as a :class:`ProfileData` (plain arrays; ``rippljax.afm``
computes them from a measured image, :func:`rippljax.afm.fit_profile`), so
this module knows nothing of files or images. Why this design
(docs/sections/afm.md argues it at length):

- **Phase-free statistics of the line average.** Measured lines are not in
  phase with a simulated one (nor with each other), so the loss compares
  statistics that do not depend on where a ripple sits: the wavelength λ and
  the *height distribution* (CDF) of the levelled line over whole periods of
  its steady part, at fixed heights (the pooled quantiles at
  :data:`QUANTILES`). Their mean over the rippled lines is the "line average",
  their scatter over lines the measurement error.
- **Model statistics through the simulator.** :func:`rippljax.simulate` with
  one fixed :class:`rippljax.Layout` for the measured line length; the model's
  λ is the simulator's smooth (tapered) slip spacing, its heights are levelled
  over the same steady part with the same polynomial degree as the measured
  lines, and the measured pixel noise is convolved exactly into the model's
  distribution (:func:`noisy_cdf`), so the loss is smooth in the parameters.
- **Start from the measurement.** λ and A inverted through the master curves;
  all starts are simulated at once (``vmap``) and the lowest χ² wins.
- **Refine** with the driver's host Levenberg-Marquardt
  (:func:`fitting.driver.solve_host`) in ln p of the free parameters, on a central
  finite-difference Jacobian (:func:`fitting.driver.central_difference`,
  every stencil point in one ``vmap``); each fit reports how far the Jacobian
  moves when the step is halved (``jacobian_check``) and whether it converged
  (the Gauss-Newton test of :mod:`fitting.uncertainty`).
- **Errors and identifiability** by :mod:`fitting.uncertainty`, the rule of
  ``rippljax fit`` (null directions below :data:`~fitting.uncertainty.RTOL_FINITE_DIFFERENCE`
  of the largest singular value for this FD Jacobian): the fit is a smooth
  function of the mean statistics d̄, so Cov(ln p) = G Σ_d Gᵀ / n
  (:func:`~fitting.uncertainty.sandwich_covariance`) with Σ_d the covariance of
  the per-line statistics; one line has no scatter: then (JᵀWJ)⁻¹·χ²/dof.
  Γ = N0/(kσv) is all the dynamics see, so N0 and k enter only as N0/k: with
  neither fixed, k is held at ``K_REFERENCE`` internally and N0, k are reported
  ``identifiable: false`` with null values, not an arbitrary split.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import ndtr

import rippljax as rj
from rippljax import arguments as arg
from rippljax.batch import run_lines
from rippljax.model import groups
from rippljax.solvers.field import grid_origin, grid_spacing

from . import accepted
from .driver import central_difference, solve_host
from .models import canonical_fixes
from .result import FitResult
from .uncertainty import (CONVERGED_CHI2_DECREASE, RTOL_FINITE_DIFFERENCE, Analysis, analyse_jacobian,
                          derived_from_gradient, parameter_report, sandwich_covariance)

#: probabilities whose pooled measured quantiles are the heights at which the distributions are compared
QUANTILES = tuple(np.round(np.linspace(0.02, 0.98, 25), 4))
#: names ``fix`` accepts (short forms as in ``rippljax fit``)
PARAMETERS = ("N_nm_s", "N0_J_s", "k_N_m", "sigma_nm")
ALIASES = {"N": "N_nm_s", "N0": "N0_J_s", "k": "k_N_m", "sigma": "sigma_nm"}
UNITS = {"N_nm_s": "nm/s", "N0_J_s": "J/s", "k_N_m": "N/m", "sigma_nm": "nm"}
#: k used internally when neither N0 nor k is fixed (only N0/k is determined then)
K_REFERENCE = 1.0
#: central finite-difference step in ln p
FD_STEP = 2e-3
#: relative noise floor of the model's height distribution (see :func:`noisy_cdf`)
NOISE_FLOOR = 2e-3
#: model heights resampled on this many points over the steady part
MODEL_POINTS = 2048
RATIO_UNIT = "J/s per N/m (= m^2/s)"


def canonical(name: str) -> str:
    """Full parameter name (``k`` → ``k_N_m``); ValueError naming ``fix`` for an unknown one."""
    full = ALIASES.get(name.strip(), name.strip())
    if full not in PARAMETERS:
        raise ValueError(f"fix: unknown parameter {name!r} (expected one of "
                         f"{', '.join(f'{s} ({f})' for s, f in ALIASES.items())})")
    return full


# --------------------------------------------------------------------------- measured statistics (a container)
@dataclasses.dataclass(frozen=True)
class ProfileData:
    """Per-line phase-free statistics of the rippled lines of a measured image (made by ``rippljax.afm``).

    stats: (n_lines, 1 + len(QUANTILES)): λ (nm), then the fraction of the line's levelled pixels over the
    whole-period window ``window_nm`` of its steady part that lie at or below each of ``levels_nm`` (the
    pooled quantiles of all lines at :data:`QUANTILES`): the empirical height distribution at fixed
    heights, an unbiased estimate of the model's (its quantiles, order statistics, are not). noise_nm:
    the pixel-noise std; line_length_nm, pixel_nm, trim, degree: how the lines were sampled and levelled;
    wavelength_nm, amplitude_nm (and errors): the image's measurement, for the start; median_line: the
    levelled median-A line (for the plot).
    """

    stats: np.ndarray
    noise_nm: float
    line_length_nm: float
    pixel_nm: float
    trim: float
    degree: int
    wavelength_nm: float
    amplitude_nm: float
    wavelength_err_nm: float | None
    single_line_lambda_err_nm: float | None
    median_line: np.ndarray
    window_nm: tuple  # the whole-period window whose heights give the distribution
    levels_nm: np.ndarray  # heights at which the distribution is compared (pooled quantiles at QUANTILES)

    @property
    def n_lines(self) -> int:
        return int(self.stats.shape[0])

    @property
    def mean(self) -> np.ndarray:
        return self.stats.mean(axis=0)


# --------------------------------------------------------------------------- the model
def dimensionless_profile(scene, solver, layout):
    """Per-line program of the batch driver: Ŵ = h/(Nσ/v) on the grid, smooth λ/σ, hard A/(Nσ/v)."""
    sim = rj.simulate(scene, solver, layout=layout, throw=False)
    obs = rj.observables(sim)
    height = scene.height_scale_nm
    out = {"W": sim.height_nm / height, "smooth_wavelength_over_sigma": obs.smooth_wavelength_nm / scene.sigma_nm,
           "amplitude_scaled": obs.amplitude_nm / height}
    return out, sim.complete


@jax.jit
def _statistics(W, lam_over_sigma, amp_scaled, L_over_sigma, sigma, height, xs, project, xw, levels, noise):
    """The phase-free statistics of simulated lines: [smooth λ, CDF at the levels] (nm), and the hard A (nm).

    W: Ŵ of each line on its grid of ``W.shape[1]`` nodes over L/σ and the margins
    (the layout's; it stretches with each line's L/σ).
    """
    n_nodes = W.shape[1]

    def one(W, lam, amp, L, sigma, height):
        x_nm = sigma * (grid_origin(W.dtype) + jnp.arange(n_nodes) * grid_spacing(L, n_nodes))
        h = project @ jnp.interp(xs, x_nm, height * W)  # levelled over the steady part like the measured lines
        h = jnp.interp(xw, xs, h)  # over the whole-period window
        return jnp.concatenate([(sigma * lam)[None], noisy_cdf(h, levels, noise)]), height * amp

    return jax.vmap(one)(W, lam_over_sigma, amp_scaled, L_over_sigma, sigma, height)


def noisy_cdf(h, levels, noise_nm):
    """P(h + ε ≤ level) for h uniform over the samples, ε ~ N(0, s²), s = √(noise² + floor²).

    Exact and smooth in every h_j. The floor, ``NOISE_FLOOR`` × the span of ``levels``, keeps it smooth
    for noise-free data (a few sample spacings in height); it adds 4e-6 of the span² to the variance.
    (A floor of 1 % of the span, about the pixel noise of the bump images, biased their fitted N by
    several per cent: it must stay below the noise.)
    """
    s = jnp.sqrt(noise_nm**2 + (NOISE_FLOOR * (levels[-1] - levels[0])) ** 2)
    return jnp.mean(ndtr((levels[:, None] - h[None, :]) / s), axis=1)


class Model:
    """Model statistics (λ, height CDF) of parameter sets, through the batch driver.

    Every parameter set is a line of :func:`rippljax.batch.run_lines` (sets that
    share Γ and L/σ share it); the lines share one layout, sized for the smallest
    σ seen at the start, so the finite-difference stencils over σ compile once.
    :meth:`observables` gives λ and A at one parameter set the way every other
    entry point does (its own layout).
    """

    def __init__(self, data: ProfileData, v_um_s: float, pileup: str, sigma_min_nm: float, solver=None,
                 batch: int = 5):
        self.v_um_s, self.pileup = float(v_um_s), pileup
        self.batch, self.calls = int(batch), 0
        self.solver = rj.SmoothTracker() if solver is None else solver
        L = data.line_length_nm
        self.length_nm = L
        self.layout = rj.layout_for(L / sigma_min_nm, self.solver, where="sigma_nm")
        lo, hi = data.trim * L, (1.0 - data.trim) * L
        xs = np.linspace(lo, hi, MODEL_POINTS)
        t = np.linspace(-1.0, 1.0, MODEL_POINTS)
        V = np.vander(t, data.degree + 1) if data.degree is not None else np.zeros((MODEL_POINTS, 0))
        project = np.eye(MODEL_POINTS) - V @ np.linalg.pinv(V) if V.shape[1] else np.eye(MODEL_POINTS)
        self.base = rj.make_scene(length_um=L * 1e-3, pileup=pileup, v_um_s=self.v_um_s)
        xw = np.linspace(*data.window_nm, MODEL_POINTS)
        self.consts = (jnp.asarray(xs), jnp.asarray(project), jnp.asarray(xw), jnp.asarray(data.levels_nm),
                       jnp.asarray(data.noise_nm))
        self.xs = xs

    def _keys(self, logp_full):
        N, N0, k, sigma = (np.exp(logp_full[:, i]) for i in range(4))
        return N, sigma, groups.gamma(N0, k, sigma, self.v_um_s), groups.length_over_sigma(self.length_nm * 1e-3, sigma)

    def stats(self, logp_full: np.ndarray):
        """(batch, 4) ln(N, N0, k, σ) → (stats (batch, 1+Q), hard amplitude (batch,))."""
        x = np.atleast_2d(np.asarray(logp_full, float))
        N, sigma, Gamma, L_over_sigma = self._keys(x)
        lines = run_lines(self.base, Gamma, L_over_sigma, program=dimensionless_profile, solver=self.solver,
                          layout=self.layout, chunk_size=self.batch, progress=False, label="fit-profile")
        dtype = jnp.result_type(float)
        height = groups.height_scale_nm(N, sigma, self.v_um_s)
        S, amp = _statistics(*(jnp.asarray(a, dtype) for a in (
            lines["W"], lines["smooth_wavelength_over_sigma"], lines["amplitude_scaled"], L_over_sigma, sigma,
            height)), *self.consts)
        self.calls += 1
        return np.asarray(S, float), np.asarray(amp, float)

    def observables(self, p: dict) -> dict:
        """λ (nm; NaN without ripples), smooth λ and A (nm) at parameters ``p``, as every entry point gives them."""
        logp = np.log([[float(p[n]) for n in PARAMETERS]])
        N, sigma, Gamma, L_over_sigma = self._keys(logp)
        out = run_lines(self.base, Gamma, L_over_sigma, solver=self.solver, progress=False, label="fit-profile")
        height = groups.height_scale_nm(N, sigma, self.v_um_s)
        lam = np.where(out["rippled"], out["wavelength_over_sigma"] * sigma, np.nan)
        return {"wavelength_nm": float(lam[0]), "smooth_wavelength_nm": float(out["smooth_wavelength_over_sigma"][0] * sigma[0]),
                "amplitude_nm": float(out["amplitude_scaled"][0] * height[0])}

    def profile(self, p: dict):
        """(x_nm, height_nm) of the simulated line at parameters ``p``."""
        scene = self.base.replace(**{n: float(p[n]) for n in PARAMETERS})
        sim = rj.simulate(scene, self.solver)
        return np.asarray(sim.x_nm, float), np.asarray(sim.height_nm, float)


def _profile_extra(data: ProfileData, model_stats, model_observables, start, jacobian_check, error_basis) -> dict:
    """The JSON keys only a profile fit writes: the measurement, the model at the optimum, how it was fitted."""
    d = data
    return {
        "measured": {"wavelength_nm": d.wavelength_nm, "wavelength_err_nm": d.wavelength_err_nm,
                     "amplitude_nm": d.amplitude_nm, "n_lines_used": d.n_lines, "pixel_noise_nm": d.noise_nm,
                     "line_length_nm": d.line_length_nm, "pixel_nm": d.pixel_nm},
        # the model's λ and A at the optimum, as rj.simulate and every command give them for that scene
        "model": dict(model_observables),
        "height_distribution": {"height_nm": list(d.levels_nm), "cdf_measured": list(d.mean[1:]),
                                "cdf_model": list(model_stats[1:]), "window_nm": list(d.window_nm)},
        "start": start,
        "jacobian": f"central finite differences in ln p, step {FD_STEP:g}",
        "jacobian_check": jacobian_check,
        "error_basis": error_basis,
        "method": ("simulator fit (rippljax.simulate, SmoothTracker) to the lines' mean wavelength and "
                   f"height distribution (CDF at the pooled {QUANTILES[0]:g}..{QUANTILES[-1]:g} quantiles, "
                   f"{len(QUANTILES)} levels) over whole periods of the levelled steady part, pixel noise "
                   "added to the model; Levenberg-Marquardt in ln p"),
    }


def _free_and_full(fixed: dict):
    """Free parameter names and a function ln(free) -> ln(N, N0, k, σ) (k at K_REFERENCE if N0, k both free)."""
    free = [n for n in PARAMETERS if n not in fixed]
    ratio_only = "N0_J_s" in free and "k_N_m" in free
    if ratio_only:
        free.remove("k_N_m")

    def full(logq):
        logq = np.atleast_2d(logq)
        out = np.empty((logq.shape[0], 4))
        for j, n in enumerate(PARAMETERS):
            if n in free:
                out[:, j] = logq[:, free.index(n)]
            elif n == "k_N_m" and ratio_only:
                out[:, j] = math.log(K_REFERENCE)
            else:
                out[:, j] = math.log(fixed[n])
        return out

    return tuple(free), ratio_only, full


def _starts(data: ProfileData, fixed: dict, v: float, curves, n_spread: int = 9):
    """Candidate (N, N0, k, σ) from the master curves, as a list of dicts."""
    lam, A = data.wavelength_nm, data.amplitude_nm
    Gs = np.asarray(curves.Gamma_s * -np.expm1(-np.linspace(float(curves._u(curves.Gamma_c + 0.005)),
                                                            float(curves._u(curves.Gamma_max)), 400)))
    f = np.asarray(curves.wavelength_over_sigma(Gs), float)
    g = np.asarray(curves.amplitude_v_over_N_sigma(Gs), float)
    cands = []
    if "sigma_nm" in fixed:
        sigma = fixed["sigma_nm"]
        if "N0_J_s" in fixed and "k_N_m" in fixed:
            Gam = [fixed["N0_J_s"] * 1e15 / (fixed["k_N_m"] * sigma * v)]
        else:
            mis = np.abs(np.log(f * sigma / lam))
            # every local minimum of the mismatch (λ(Γ) turns near Γ_c), best first
            idx = [i for i in range(len(Gs)) if (i == 0 or mis[i] <= mis[i - 1]) and (i == len(Gs) - 1 or mis[i] <= mis[i + 1])]
            idx = sorted(idx, key=lambda i: mis[i])[:3]
            Gam = [float(Gs[i]) for i in idx]
        sig = [sigma] * len(Gam)
    else:
        pick = np.linspace(0, len(Gs) - 1, n_spread).astype(int)
        # σ = λ/f(Γ); keep lines of at most 1000 σ (the cost grows with L/σ)
        Gam, sig = [], []
        for i in pick:
            s = lam / f[i]
            if data.line_length_nm / s <= 1000:
                Gam.append(float(Gs[i]))
                sig.append(float(s))
    for G0, s in zip(Gam, sig):
        gi = float(np.interp(G0, Gs, g)) if G0 >= Gs[0] else float(g[0])
        p = {"sigma_nm": s, "N_nm_s": fixed.get("N_nm_s", A * v * 1e3 / (s * gi))}
        if "k_N_m" in fixed:
            p["k_N_m"] = fixed["k_N_m"]
            p["N0_J_s"] = fixed.get("N0_J_s", G0 * p["k_N_m"] * s * v * 1e-15)
        elif "N0_J_s" in fixed:
            p["N0_J_s"] = fixed["N0_J_s"]
            p["k_N_m"] = p["N0_J_s"] * 1e15 / (G0 * s * v)
        else:
            p["k_N_m"] = K_REFERENCE
            p["N0_J_s"] = G0 * K_REFERENCE * s * v * 1e-15
        p["Gamma"] = G0
        cands.append(p)
    return cands


def _check_arguments(data, source) -> None:
    """ValueError naming ``data`` when it holds no line to fit (each argument alone is checked at the door:
    :data:`rippljax.arguments.ACCEPTS`)."""
    if data.n_lines < 1:
        raise ValueError(f"data: {source or 'profile'}: no rippled lines to fit")


def _weights(data: ProfileData):
    """1/error of each mean statistic (the scatter over lines, floored; fixed scales for one line), and the
    sentence saying how the errors are propagated."""
    n = data.n_lines
    if n > 1:
        var = data.stats.var(axis=0, ddof=1) / n
        basis = (f"linearised propagation of the covariance of the per-line statistics over {n} lines "
                 "(Cov = G Sigma_d G^T / n, G = (J^T W J)^-1 J^T W)")
    else:
        lam_err = data.single_line_lambda_err_nm or 0.005 * data.wavelength_nm
        n_px = data.median_line.size * (data.window_nm[1] - data.window_nm[0]) / max(data.line_length_nm, 1e-30)
        p_ = np.asarray(QUANTILES)
        var = np.concatenate([[lam_err**2], p_ * (1 - p_) / max(n_px, 1.0)])
        basis = "one line: (J^T W J)^-1 scaled by chi2/dof (no scatter over lines to propagate)"
    floor = np.concatenate([[(1e-4 * data.wavelength_nm) ** 2], np.full(len(QUANTILES), 1e-3**2)])
    return 1.0 / np.sqrt(np.maximum(var, floor)), basis


class _Problem:
    """The host residual problem: whitened (model − measured) mean statistics in ln q of the free
    parameters, the Jacobian by central differences (every stencil point in one batch)."""

    def __init__(self, model: Model, full, dbar, w):
        self.model, self.full, self.dbar, self.w = model, full, dbar, w

    def batch(self, X):
        return self.model.stats(self.full(X))

    def chi2_of(self, S):
        r = (S - self.dbar) * self.w
        return float(np.sum(r**2)) if np.all(np.isfinite(r)) else math.inf

    def evaluate(self, logq):
        """(r, J, (statistics, hard A, raw J)) at ln q = ``logq``: the driver's host-problem interface."""
        if logq.size == 0:
            S, amp = (x[0] for x in self.batch(np.zeros((1, 0))))
            J = np.zeros((len(self.dbar), 0))
        else:
            S, amp, J = central_difference(self.batch, logq, FD_STEP)
        return (S - self.dbar) * self.w, J * self.w[:, None], (S, amp, J)


def _best_start(problem: _Problem, cands, free):
    """The candidate with the lowest χ² (all simulated at once): its ln q and the start record."""
    logq_c = np.array([[math.log(c[nm]) for nm in free] for c in cands]).reshape(len(cands), len(free))
    S_c, _ = problem.batch(logq_c)
    chi_c = [problem.chi2_of(s) for s in S_c]
    best = int(np.argmin(chi_c))
    start = {k_: float(x) for k_, x in cands[best].items()}
    start["chi2"] = chi_c[best]
    start["candidates"] = len(cands)
    return logq_c[best], start


def _jacobian_check(problem: _Problem, logq, J) -> dict:
    """How far the FD Jacobian moves when its step is halved (relative to each column's largest entry)."""
    if not logq.size:
        return {}
    _, _, J2 = central_difference(problem.batch, logq, FD_STEP / 2)
    scale = np.maximum(np.abs(J).max(axis=0), 1e-30)
    return {"fd_step": FD_STEP, "max_relative_change_at_half_step": float(np.max(np.abs(J2 - J) / scale))}


def _analysis(data: ProfileData, Jw, w, chi, dof, n_free) -> Analysis:
    """Null space and identifiability of the whitened FD Jacobian; the sandwich covariance over lines
    (or, for one line, (JᵀWJ)⁻¹ scaled by χ²/dof)."""
    if not n_free:
        return Analysis(np.zeros((0, 0)), np.zeros(0), np.zeros((0, 0)), np.ones(0, bool), 0)
    analysis = analyse_jacobian(Jw, RTOL_FINITE_DIFFERENCE)
    if data.n_lines > 1:
        cov = sandwich_covariance(analysis, Jw, w, np.cov(data.stats, rowvar=False, ddof=1), data.n_lines)
    else:
        cov = analysis.covariance * (chi / max(dof, 1))
    return analysis._replace(covariance=cov)


def _report(fixed, free, ratio_only, lp, analysis, v):
    """values, errors, identifiable of N, N0, k, σ and the derived N0/k and Γ (delta method on the free part)."""
    p = dict(zip(PARAMETERS, np.exp(lp)))
    values, errors, identifiable = parameter_report(PARAMETERS, fixed, free, p, analysis)
    for nm in PARAMETERS:
        if nm not in values or (ratio_only and nm == "N0_J_s"):  # k held at the reference: only N0/k is known
            values[nm], errors[nm], identifiable[nm] = None, None, False

    def derived_q(grad_full):
        value = float(np.exp(np.dot(grad_full, lp)))
        gq = np.array([grad_full[PARAMETERS.index(nm)] for nm in free])
        return derived_from_gradient(value, gq, analysis)

    val, err, identifiable["N0_over_k"] = derived_q(np.array([0.0, 1.0, -1.0, 0.0]))
    derived = {"N0_over_k": (val, err, RATIO_UNIT)}
    val, err, identifiable["Gamma"] = derived_q(np.array([0.0, 1.0, -1.0, -1.0]))
    derived["Gamma"] = (val * 1e15 / v, None if err is None else err * 1e15 / v, "dimensionless: N0/(k sigma v)")
    return {n: values[n] for n in PARAMETERS}, {n: errors[n] for n in PARAMETERS}, identifiable, derived, p


@arg.accepts("fitting.fit_profile_data", data=arg.Instance(("fitting.profile:ProfileData",)),
             v_um_s=arg.Number(0.0, lo_open=True, unit="um/s (the scan velocity)"), fix=accepted.FIX,
             pileup=accepted.PILEUP, max_iter=arg.Whole(0), solver=arg.SOLVER, source=arg.Text())
def fit_profile_data(data: ProfileData, *, v_um_s: float, fix: dict | None = None, pileup: str = "1d",
                     max_iter: int = 15, solver=None, source: str = "") -> FitResult:
    """Fit the simulator to the statistics ``data`` of measured lines at scan velocity ``v_um_s`` (µm/s).

    ``fix``: {name: value} in the parameters' units (short names k, N0, sigma, N accepted). Runs in
    float64 (``jax.enable_x64`` inside; the global setting is left alone), so the FD Jacobian is clear
    of rounding. ValueError (naming the parameter) for bad input.
    """
    fixed = canonical_fixes(fix, canonical)
    _check_arguments(data, source)
    v = float(v_um_s)
    with jax.enable_x64(True):
        return _fit(data, v, fixed, pileup, max_iter, solver, source)


def _fit(data, v, fixed, pileup, max_iter, solver, source):
    curves = rj.master_curves(pileup)
    free, ratio_only, full = _free_and_full(fixed)
    cands = _starts(data, fixed, v, curves)
    if not cands:
        raise ValueError(f"data: {source}: no start: lambda = {data.wavelength_nm:g} nm is outside the master curves")
    model = Model(data, v, pileup, sigma_min_nm=min(c["sigma_nm"] for c in cands), solver=solver,
                  batch=2 * len(free) + 1)
    w, basis = _weights(data)
    problem = _Problem(model, full, data.mean, w)
    logq0, start = _best_start(problem, cands, free)
    lm = solve_host(problem.evaluate, logq0, max_iter=max_iter)
    logq, (S, amp, J), chi = lm.x, lm.aux, lm.chi2
    jac_check = _jacobian_check(problem, logq, J)
    dof = len(data.mean) - len(free)
    analysis = _analysis(data, J * w[:, None], w, chi, dof, len(free))
    lp = full(logq)[0]
    values, errors, identifiable, derived, p = _report(fixed, free, ratio_only, lp, analysis, v)
    optimiser = {"method": "lm (host, simulator)", "iterations": lm.iterations, "converged": lm.converged,
                 "predicted_chi2_decrease": float(lm.decrease),
                 "criterion": f"a Gauss-Newton step from the result would lower chi2 by <= {CONVERGED_CHI2_DECREASE:g}",
                 "stop": lm.stop}
    return FitResult(
        names=PARAMETERS, values=values, errors=errors, fixed=fixed, identifiable=identifiable, derived=derived,
        chi2=chi, dof=dof, free=free, optimiser=optimiser, raw_values={k_: float(x) for k_, x in p.items()},
        head={"file": source, "v_um_s": v, "pileup": pileup}, layout="profile", logp=np.asarray(logq),
        extra=_profile_extra(data, S, model.observables(p), start, jac_check, basis),
        details={"data": data, "model_stats": S, "model_amplitude_nm": float(amp), "simulator": model})
