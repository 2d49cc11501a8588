"""Critical values and regimes: where ripples start (Γ_c), turn into bumps (Γ_b) and stop (Γ_u).

Γ = N0/(kσv) alone sets the tip's motion (docs/model.md section 2), so every
critical value is a critical Γ mapped back to one parameter with the others
fixed: k_c = N0/(σ v Γ_c), v_c = N0/(k σ Γ_c), and, with N0 following N (the
paper's figures 3(b), 4(a): both follow the load), N_c = N·Γ_c/Γ.

- Γ_c, numeric: the smallest Γ at which the line has ripples (``rippled``:
  at least two slips in its steady part), found by batched bracketing (a
  batch of Γ per round, the bracket cut to one interval of it) to a stated
  tolerance. It depends on the line: near Γ_c the first slip comes late, so a
  short line reports a slightly higher Γ_c.
- Γ_c, criterion (appendix A.1.2): stick-slip once the pit's curvature after a
  time σ/v exceeds the spring's, Γ > 1/S''(0); S''(0) = 1 + 6αe⁻² (1.406 for
  α = 1/2) is derived here by differentiating the kernel twice.
- Γ_b: ripples become separate bumps when λ exceeds the width of one stick
  trace (the kernel's support above 1 % of its peak; 9.6σ for α = 1/2).
- Γ_u: above it the tip never slips (permanent stick). λ diverges roughly as
  (Γ_u − Γ)^−2 (the bumps regime of docs/model.md section 3); Γ_u is the pole of λ = C (Γ_u − Γ)^−p
  (p free, about 2.2) fitted to λ measured on long lines close to the edge. A finite line shows the
  edge lower (where λ exceeds the line); Γ_u here is the infinite-line value.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import numpy as np

from . import arguments as arg
from .model.kernel import kernel
from .model.scene import SCENE, Scene
from .batch import run_lines, simulate_dimensionless

#: Parameters with a critical value, and their units.
CRITICAL_UNITS = {"N": "nm/s", "v": "um/s", "k": "N/m"}
#: Line length (σ) on which the regime bounds are measured.
REGIME_LINE = 400.0
#: Line lengths (σ) of the ladder above Γ_c and of the runs near Γ_u.
LADDER_LINE = 1000.0
UPPER_EDGE_LINE = 3000.0
#: Finest relative bracket of a critical Γ: below it the bracket is under float32's
#: resolution of the lines' Γ, and each halving of it costs a round of lines.
MIN_RTOL = 1e-5


def kernel_centre_curvature(alpha) -> float:
    """S''(0) by differentiating the kernel twice (the paper's 1.406 for α = 1/2)."""
    return float(jax.grad(jax.grad(kernel))(0.0, alpha))


@arg.accepts("rippljax.criterion_gamma", alpha=arg.Number(0.0, 1.0, hi_open=True))
def criterion_gamma(alpha) -> float:
    """The analytic ripple criterion Γ > 1/S''(0) of appendix A.1.2."""
    return 1.0 / kernel_centre_curvature(alpha)


def trace_width(alpha, fraction: float = 0.01) -> float:
    """Width (σ) of one stick trace: where |S(u)| exceeds ``fraction`` of its peak."""
    u = np.linspace(-12.0, 12.0, 24001)
    s = np.abs(np.asarray(kernel(u, alpha), np.float64))
    inside = u[s >= fraction * s.max()]
    return float(inside.max() - inside.min())


def _run(scene, Gamma, L, solver, progress, tau_of_gamma=None):
    """Dimensionless observables of lines of length L (σ) at each Γ (and vτ/σ = tau_of_gamma(Γ) when given)."""
    Gamma = np.asarray(Gamma, np.float64)
    if tau_of_gamma is None:
        return simulate_dimensionless(scene, Gamma, np.full(len(Gamma), L), solver=solver, progress=progress)
    return run_lines(scene, Gamma, np.full(len(Gamma), L), tau_over_transit=tau_of_gamma(Gamma), solver=solver,
                     progress=progress, label="sweep")


@arg.accepts(
    "rippljax.critical_gamma", scene=SCENE, length_over_sigma=arg.Number(0.0, math.inf, lo_open=True, optional=True),
    solver=arg.SOLVER, rtol=arg.Number(MIN_RTOL, 0.5, hi_open=True), batch=arg.Whole(1, 1024),
    bracket=arg.Instance(("builtins:tuple", "builtins:list"), then=lambda name, value: _check_bracket(value)),
    progress=arg.Callback(), tau_of_gamma=arg.Callback(flag=False),
)
def critical_gamma(
    scene: Scene,
    *,
    length_over_sigma: float | None = None,
    solver=None,
    rtol: float = 1e-3,
    batch: int = 8,
    bracket: tuple[float, float] = (0.2, 1.6),
    progress=False,
    tau_of_gamma=None,
) -> tuple[float, float]:
    """Bracket (lo, hi) of the lower critical Γ: no ripples at lo, ripples at hi, hi/lo − 1 ≤ rtol.

    The scene sets α; the line is the scene's unless ``length_over_sigma`` is given;
    without a solver, the default :class:`~rippljax.SmoothTracker` runs the lines (the same
    lines every other entry point runs, so a sweep's transition and Γ_c agree).
    With a viscoplastic τ the lines keep the scene's vτ/σ unless ``tau_of_gamma`` maps
    each Γ to its own (a critical velocity moves both: Γ ∝ 1/v, vτ/σ ∝ v). The onset is
    bracketed from below: when the top of ``bracket`` does not ripple on this line, a grid over
    it, and then a grown bracket, find the first Γ that does (:func:`_bracket_from_below`).
    """
    L = float(scene.length_over_sigma) if length_over_sigma is None else float(length_over_sigma)
    lo, hi = _bracket_from_below(scene, L, bracket, solver, progress, tau_of_gamma, batch)
    while hi / lo - 1.0 > rtol:
        Gamma = np.linspace(lo, hi, batch + 2)[1:-1]
        rippled = _run(scene, Gamma, L, solver, progress, tau_of_gamma)["rippled"]
        first = int(np.argmax(rippled)) if rippled.any() else batch
        hi = Gamma[first] if first < batch else hi
        lo = Gamma[first - 1] if first > 0 else lo
    return float(lo), float(hi)


#: How far the bracket of a critical Γ grows, each way, before the line is declared to show no onset
#: (Γ from 0.2/4³ to 1.6·2² by default: the onset is near 0.7, permanent stick near 1.6-2).
GROW_DOWN, GROW_UP = 3, 2


def _check_bracket(bracket) -> None:
    if len(bracket) != 2:
        raise ValueError(f"bracket: expected two values of Γ (lo, hi), got {bracket!r}")
    try:
        lo, hi = (float(b) for b in bracket)
    except (TypeError, ValueError):
        raise ValueError(f"bracket: expected two numbers, got {bracket!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise ValueError(f"bracket: expected finite 0 < lo < hi, got {bracket!r}")


def _bracket_from_below(scene, L, bracket, solver, progress, tau_of_gamma, batch):
    """(lo, hi): no ripples at lo, ripples at hi, hi the smallest Γ of a grid over the bracket that ripples.

    The ends first; when the top does not ripple (on a short line λ grows past the line near the
    permanent-stick edge, so the top may slip only once), the grid from below, then the bracket grown
    upwards; when the bottom ripples, the bracket grown downwards. A ValueError names what would
    show an onset: a longer line (``length_um``), or with a viscoplastic τ, ``indentation_tau_s``.
    """
    lo, hi = (float(b) for b in bracket)
    ends = _run(scene, np.array([lo, hi]), L, solver, progress, tau_of_gamma)["rippled"]
    for _ in range(GROW_DOWN):
        if not ends[0]:
            break
        lo, hi = lo / 4.0, lo
        ends = np.array([_run(scene, np.array([lo]), L, solver, progress, tau_of_gamma)["rippled"][0], True])
    if ends[0]:
        raise ValueError(f"Gamma: the line already has ripples at Γ = {lo:.3g}; no lower critical value above it")
    if ends[1]:
        return lo, hi
    found, top = _grow_upwards(scene, L, lo, hi, solver, progress, tau_of_gamma, batch)
    if found is not None:
        return found
    if scene.indentation_tau_s is not None and _grow_upwards(scene.replace(indentation_tau_s=None, initial_exposure=None), L, lo, hi, solver,
                                                             progress, None, batch)[0] is not None:
        raise ValueError(f"indentation_tau_s: no Γ from {bracket[0]:g} to {top:g} ripples on a line of {L:.0f}σ at "
                         "this τ, while the line without τ does (a short τ suppresses them: "
                         "docs/sections/viscoplastic.md); use a longer τ")
    raise ValueError(f"length_um: no Γ from {bracket[0]:g} to {top:g} ripples on a line of {L:.0f}σ "
                     "(it slips too rarely to show an onset); use a longer line")


def _grow_upwards(scene, L, lo, hi, solver, progress, tau_of_gamma, batch):
    """((lo, hi) around the first Γ above ``lo`` that ripples, or None; the highest Γ tried), from a grid over
    (lo, hi] that doubles its top until :data:`GROW_UP` doublings found nothing."""
    top = hi
    for _ in range(GROW_UP + 1):
        Gamma = np.linspace(lo, top, batch + 2)[1:]
        rippled = _run(scene, Gamma, L, solver, progress, tau_of_gamma)["rippled"]
        if rippled.any():
            first = int(np.argmax(rippled))
            return ((float(Gamma[first - 1]) if first > 0 else lo), float(Gamma[first])), top
        lo, top = top, 2.0 * top
    return None, lo


def param_at_gamma(scene: Scene, param: str, Gamma_target: float) -> float:
    """The value of N, v or k (the others fixed; N0/N kept for N) at which the scene's Γ becomes ``Gamma_target``."""
    Gamma = float(scene.Gamma)
    if param == "N":  # Γ ∝ N when N0 follows N
        return float(scene.N_nm_s) * Gamma_target / Gamma
    field = {"v": "v_um_s", "k": "k_N_m"}[param]  # Γ ∝ 1/v, Γ ∝ 1/k
    return float(getattr(scene, field)) * Gamma / Gamma_target


class CriticalValue(NamedTuple):
    param: str
    numeric: float  # midpoint of the bracket
    numeric_bracket: tuple[float, float]
    criterion: float
    unit: str
    Gamma_c: float
    Gamma_c_criterion: float
    rtol: float


@arg.accepts("rippljax.critical_value", scene=SCENE, param=arg.Choice(tuple(CRITICAL_UNITS)), solver=arg.SOLVER,
             rtol=arg.Number(MIN_RTOL, 0.5, hi_open=True), batch=arg.Whole(1, 1024))
def critical_value(scene: Scene, param: str, *, solver=None, rtol: float = 1e-3, batch: int = 8) -> CriticalValue:
    """Numeric critical N, v or k of ``scene`` (the others fixed; N0/N kept for N) and the criterion's.

    With a viscoplastic τ the numeric value is the first edge above Γ = 0.2 that Γ's bracket crosses
    (for v: the upper v_c, above which ripples vanish; vτ/σ follows v); the criterion is
    the paper's, which knows no τ. A short τ also closes the ripple window at low
    velocity: docs/sections/viscoplastic.md.
    """
    if param not in CRITICAL_UNITS:
        raise ValueError(f"param: expected one of {', '.join(CRITICAL_UNITS)}, got {param!r}")
    if param == "N" and float(scene.N_nm_s) <= 0:
        raise ValueError("N_nm_s: must be positive for a critical N (N0 follows N at the scene's N0/N)")
    if float(scene.Gamma) <= 0:
        raise ValueError("N0_J_s: must be positive to have a critical value (Γ = 0 never ripples)")
    tau_of_gamma = None
    if param == "v" and scene.indentation_tau_s is not None:
        # the velocity moves both groups: Γ ∝ 1/v and vτ/σ ∝ v, so vτ/σ = (vτ/σ)_scene · Γ_scene / Γ
        tau0, Gamma0 = float(scene.tau_over_transit), float(scene.Gamma)
        tau_of_gamma = lambda G: tau0 * Gamma0 / np.asarray(G, np.float64)  # noqa: E731
    lo, hi = critical_gamma(scene, solver=solver, rtol=rtol, batch=batch, tau_of_gamma=tau_of_gamma)
    crit = criterion_gamma(float(scene.alpha))
    bracket = tuple(sorted((param_at_gamma(scene, param, lo), param_at_gamma(scene, param, hi))))
    return CriticalValue(
        param=param,
        numeric=0.5 * (bracket[0] + bracket[1]),
        numeric_bracket=bracket,
        criterion=param_at_gamma(scene, param, crit),
        unit=CRITICAL_UNITS[param],
        Gamma_c=0.5 * (lo + hi),
        Gamma_c_criterion=crit,
        rtol=rtol,
    )


class RegimeBounds(NamedTuple):
    alpha: float
    Gamma_c: float  # ripples start (line of REGIME_LINE σ)
    Gamma_b: float  # ripples become bumps (λ = one trace width)
    Gamma_u: float  # permanent stick (infinite-line extrapolation)
    Gamma_u_err: float  # spread of the extrapolation
    Gamma_c_criterion: float
    trace_width_over_sigma: float


def _power_law_edge(G, lam):
    """Γ_u of λ = C (Γ_u − Γ)^−p, fitted in log space (p free): least squares over a Γ_u scan."""
    y = np.log(lam)

    def residual(edge):
        X = np.stack([np.ones_like(G), np.log(edge - G)], axis=1)
        coef, res, *_ = np.linalg.lstsq(X, y, rcond=None)
        return float(np.sum((X @ coef - y) ** 2))

    lo, hi = G.max() + 1e-4, G.max() + 1.5
    for _ in range(4):  # scan, then zoom around the best
        edges = np.linspace(lo, hi, 201)
        best = int(np.argmin([residual(e) for e in edges]))
        lo, hi = edges[max(best - 2, 0)], edges[min(best + 2, 200)]
    return float(edges[best])


def _upper_edge(scene, Gamma_c, solver, progress):
    """Γ_u where λ diverges, and the (Γ, λ/σ) samples used for Γ_b."""
    # a coarse ladder above Γ_c; the runs with enough slips measure λ
    Gamma = Gamma_c * np.geomspace(1.05, 3.6, 10)
    r = _run(scene, Gamma, LADDER_LINE, solver, progress)
    good = r["rippled"] & (r["n_slips"] >= 6)
    if good.sum() < 3:
        raise ValueError("Gamma: too few rippled runs to locate the permanent-stick edge")
    G, lam = Gamma[good], r["wavelength_over_sigma"][good]
    samples = (G, lam)
    # three long lines between the last good point and the edge that λ^−1/2 points to
    slope, intercept = np.polyfit(G[-3:], lam[-3:] ** -0.5, 1)
    closer = G[-1] + (-intercept / slope - G[-1]) * np.array([0.3, 0.5, 0.65])
    r = _run(scene, closer, UPPER_EDGE_LINE, solver, progress)
    ok = r["rippled"] & (r["n_slips"] >= 6)
    G = np.concatenate([G, closer[ok]])
    lam = np.concatenate([lam, r["wavelength_over_sigma"][ok]])
    edge_wide = _power_law_edge(G[-5:], lam[-5:])
    edge_near = _power_law_edge(G[-4:], lam[-4:])
    return 0.5 * (edge_wide + edge_near), 0.5 * abs(edge_wide - edge_near), samples


@arg.accepts("rippljax.regime_bounds", scene=SCENE, solver=arg.SOLVER,
             rtol=arg.Number(MIN_RTOL, 0.5, hi_open=True), progress=arg.Callback())
def regime_bounds(scene: Scene, *, solver=None, rtol: float = 2e-4, progress=False) -> RegimeBounds:
    """Γ_c, Γ_b and Γ_u of the scene's pile-up law (the rest of the scene does not matter).

    Arguments:
        scene: only its pile-up law α matters.
        solver: the tip model (default :class:`~rippljax.SmoothTracker`).
        rtol: the relative width of Γ_c's bracket (on a line of ``REGIME_LINE`` σ).
        progress: report each round of lines on stderr.

    Returns:
        A :class:`RegimeBounds` (Γ_c the bracket's midpoint).
    """
    alpha = float(scene.alpha)
    lo, hi = critical_gamma(scene, length_over_sigma=REGIME_LINE, solver=solver, rtol=rtol, progress=progress)
    Gamma_c = 0.5 * (lo + hi)
    Gamma_u, Gamma_u_err, (G, lam) = _upper_edge(scene, Gamma_c, solver, progress)
    width = trace_width(alpha)
    above = np.nonzero(lam >= width)[0]
    if above.size and above[0] > 0:
        i = above[0]
        # log-linear interpolation of λ(Γ) between the ladder points around the width
        t = (math.log(width) - math.log(lam[i - 1])) / (math.log(lam[i]) - math.log(lam[i - 1]))
        Gamma_b = float(G[i - 1] + t * (G[i] - G[i - 1]))
    else:
        Gamma_b = float(G[0]) if above.size else float("nan")
    return RegimeBounds(
        alpha=alpha,
        Gamma_c=Gamma_c,
        Gamma_b=Gamma_b,
        Gamma_u=float(Gamma_u),
        Gamma_u_err=float(Gamma_u_err),
        Gamma_c_criterion=criterion_gamma(alpha),
        trace_width_over_sigma=width,
    )


@arg.accepts("rippljax.classify", Gamma=arg.Number(0.0, math.inf),
             bounds=arg.Instance(("rippljax.regimes:RegimeBounds",)))
def classify(Gamma: float, bounds: RegimeBounds) -> str:
    """The regime of a Γ: continuous sliding, ripples, bumps or permanent stick."""
    if not math.isfinite(Gamma) or Gamma < 0:
        raise ValueError(f"Gamma: must be a finite non-negative number, got {Gamma}")
    if Gamma < bounds.Gamma_c:
        return "continuous sliding"
    if Gamma < bounds.Gamma_b:
        return "ripples"
    if Gamma < bounds.Gamma_u:
        return "bumps"
    return "permanent stick"
