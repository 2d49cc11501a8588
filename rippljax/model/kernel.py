"""The indentation kernel of eq. (1) and the pile-up laws that set its side lobes.

In units of σ the kernel is ``S(u) = -g(u) + α g(u-2) + α g(u+2)`` with
``g(u) = exp(-u²/2)``: a Gaussian pit under the tip and two pile-up lobes 2σ
ahead and behind. The solver needs its first and second derivatives (the
interaction potential is stored as the fields W' and W''), so they are given in
closed form here rather than by autodiff of ``S``.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from .. import arguments as arg

#: Distance (in σ) from the tip at which deposits are cut: the pile-up lobes (2σ off centre) are
#: down to 6e-13 of their peak 7.5σ from their centre, so the cut conserves the volume of h to
#: float64 rounding (at 7σ, a 1.35e-7 cut of the rear lobe drifted ∫h by 3e-5 of ∫|h| on 3 µm).
KERNEL_REACH = 9.5


@arg.accepts("rippljax.alpha_1d")
def alpha_1d() -> float:
    """Pile-up factor of the 1D model: ∫S du = 0 (volume conserved) gives α = 1/2."""
    return 0.5


@arg.accepts("rippljax.alpha_3d")
def alpha_3d() -> float:
    """Pile-up factor of the axisymmetric problem, eq. (4) solved in closed form.

    Eq. (4) asks ``∫_0^∞ [-g(r) + α g(r-2) + α g(r+2)] r dr = 0``. With
    ``∫_0^∞ g(r) r dr = 1`` and
    ``∫_0^∞ [g(r-2) + g(r+2)] r dr = 2 e^{-2} + 2√(2π) erf(√2)`` (shift r = u ± 2
    and collect the Gaussian moments), α = 1 / that integral, i.e.
    ``(e²/2) / (1 + e²·√(2π)·erf(√2))`` as the paper's appendix A.1.1 states.
    """
    e2 = math.exp(2.0)
    return (e2 / 2.0) / (1.0 + e2 * math.sqrt(2.0 * math.pi) * math.erf(math.sqrt(2.0)))


@arg.accepts("rippljax.kernel", u=arg.Number(array=True), alpha=arg.PILEUP_FACTOR)
def kernel(u, alpha):
    """S(u): the surface growth rate of eq. (1) per unit N, u = (x - x0)/σ."""
    g0 = jnp.exp(-0.5 * u * u)
    gm = jnp.exp(-0.5 * (u - 2.0) ** 2)
    gp = jnp.exp(-0.5 * (u + 2.0) ** 2)
    return -g0 + alpha * (gm + gp)


def kernel_d1_d2(u, alpha, spread=None):
    """First and second derivatives S'(u), S''(u), sharing the three exponentials.

    Arguments:
        u: positions (σ) from the deposit's centre.
        alpha: the pile-up factor α.
        spread: a variance v (σ²) over which the deposit point is spread, or None;
            the kernel is then convolved with a Gaussian of that variance, i.e. each
            g becomes g_v(u) = (1 + v)^(-1/2) exp(-u²/(2(1 + v))) (a kernel of
            Gaussians stays one).

    Returns:
        (S', S'') at ``u``.

    Its derivative is given in closed form too (a custom JVP): d/du moves each
    derivative one order up, and d/dv is half of two orders up (the Gaussian of
    variance 1 + v solves the heat equation ∂g_v/∂v = ½ ∂²g_v/∂u²), so the
    tangents reuse the three exponentials. Autodiff through the exponentials'
    arguments gives the same numbers by a longer program, which a gradient's
    compilation pays for in memory (``benchmarks/line_probe.py grad``).
    """
    if spread is None:
        return _kernel_d1_d2(u, alpha)
    return _spread_kernel_d1_d2(u, alpha, spread)


def _gaussians(u, w):
    """(u − 2, u + 2, g_v(u), g_v(u − 2), g_v(u + 2)) for w = 1/(1 + v).

    ``w`` is the Python number 1.0 without a spread: every factor w (and √w) is
    then an exact 1, so the values are those of the plain kernel's formulas.
    """
    um, up = u - 2.0, u + 2.0
    c = jnp.sqrt(w)
    return um, up, c * jnp.exp(-0.5 * w * u * u), c * jnp.exp(-0.5 * w * um * um), c * jnp.exp(-0.5 * w * up * up)


def _first_two(u, alpha, w, gaussians):
    """(S_v', S_v''): g_v' = -w u g_v, g_v'' = w (w u² - 1) g_v."""
    um, up, g0, gm, gp = gaussians
    d1 = w * (u * g0 - alpha * (um * gm + up * gp))
    d2 = -w * (w * u * u - 1.0) * g0 + alpha * w * ((w * um * um - 1.0) * gm + (w * up * up - 1.0) * gp)
    return d1, d2


def _tangent_terms(u, alpha, w, gaussians, fourth: bool):
    """S_v''' (and S_v'''' if ``fourth``), ∂S_v'/∂α and ∂S_v''/∂α, for the tangents.

    S = -g(u) + α(g(u - 2) + g(u + 2)); g_v^(k)/g_v is w(w x² - 1) for k = 2,
    w² x (3 - w x²) for k = 3 and w² (w² x⁴ - 6 w x² + 3) for k = 4.
    """
    um, up, g0, gm, gp = gaussians
    x2 = [w * x * x for x in (u, um, up)]
    c3, m3, p3 = (w * w * x * (3.0 - wx2) for x, wx2 in zip((u, um, up), x2))
    d3 = -c3 * g0 + alpha * (m3 * gm + p3 * gp)
    d4 = None
    if fourth:
        c4, m4, p4 = (w * w * (wx2 * wx2 - 6.0 * wx2 + 3.0) for wx2 in x2)
        d4 = -c4 * g0 + alpha * (m4 * gm + p4 * gp)
    a1 = -w * (um * gm + up * gp)
    a2 = w * (x2[1] - 1.0) * gm + w * (x2[2] - 1.0) * gp
    return d3, d4, a1, a2


@jax.custom_jvp
def _kernel_d1_d2(u, alpha):
    return _first_two(u, alpha, 1.0, _gaussians(u, 1.0))


@_kernel_d1_d2.defjvp
def _kernel_d1_d2_jvp(primals, tangents):
    u, alpha = primals
    du, dalpha = tangents
    g = _gaussians(u, 1.0)
    d1, d2 = _first_two(u, alpha, 1.0, g)
    d3, _, a1, a2 = _tangent_terms(u, alpha, 1.0, g, fourth=False)
    return (d1, d2), (d2 * du + a1 * dalpha, d3 * du + a2 * dalpha)


@jax.custom_jvp
def _spread_kernel_d1_d2(u, alpha, spread):
    w = 1.0 / (1.0 + spread)
    return _first_two(u, alpha, w, _gaussians(u, w))


@_spread_kernel_d1_d2.defjvp
def _spread_kernel_d1_d2_jvp(primals, tangents):
    u, alpha, spread = primals
    du, dalpha, dspread = tangents
    w = 1.0 / (1.0 + spread)
    g = _gaussians(u, w)
    d1, d2 = _first_two(u, alpha, w, g)
    d3, d4, a1, a2 = _tangent_terms(u, alpha, w, g, fourth=True)
    return (d1, d2), (d2 * du + 0.5 * d3 * dspread + a1 * dalpha, d3 * du + 0.5 * d4 * dspread + a2 * dalpha)


@arg.accepts("rippljax.kernel_curvature_at_centre", alpha=arg.PILEUP_FACTOR)
def kernel_curvature_at_centre(alpha) -> float:
    """S''(0) = 1 + 6α·e⁻²: the stiffness a pit adds per unit of growth at its centre.

    With α = 1/2 this is 1 + 3e⁻² = 1.406, the number of the paper's criterion
    ``k < 1.406 N0 / (σ v)`` (appendix A.1.2): the pit's curvature after the time
    σ/v must exceed the spring's.
    """
    return 1.0 + 6.0 * alpha * math.exp(-2.0)
