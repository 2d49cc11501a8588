"""The kernel of eq. (1), the pile-up laws and the 1.406 of the criterion."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate, optimize

import rippljax as rj
from rippljax.model.kernel import kernel_d1_d2


def test_alpha_1d_conserves_volume():
    total, _ = integrate.quad(lambda u: float(rj.kernel(u, rj.alpha_1d())), -30, 30)
    assert abs(total) < 1e-6  # float32 kernel; the exact integral is 0


def test_alpha_3d_solves_equation_4_numerically():
    # eq. (4): ∫_0^∞ (-g(r) + α g(r-2) + α g(r+2)) π r dr = 0, solved here by quadrature + root finding
    def volume(alpha):
        f = lambda r: (-math.exp(-r * r / 2) + alpha * (math.exp(-(r - 2) ** 2 / 2) + math.exp(-(r + 2) ** 2 / 2))) * math.pi * r
        return integrate.quad(f, 0, 40)[0]

    alpha_numeric = optimize.brentq(volume, 0.01, 1.0, xtol=1e-14)
    assert rj.alpha_3d() == pytest.approx(alpha_numeric, rel=1e-10)
    assert rj.alpha_3d() == pytest.approx(0.1978, abs=5e-5)  # the paper's rounded value


def test_kernel_derivatives_match_autodiff():
    u = jnp.linspace(-7.0, 7.0, 57)
    d1, d2 = kernel_d1_d2(u, 0.37)
    k = lambda x: rj.kernel(x, 0.37)
    np.testing.assert_allclose(d1, jax.vmap(jax.grad(k))(u), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(d2, jax.vmap(jax.grad(jax.grad(k)))(u), rtol=1e-5, atol=1e-6)


def test_criterion_constant_is_kernel_curvature():
    # S''(0) by a finite difference of the kernel itself, independent of the closed form
    S = lambda u: -np.exp(-u * u / 2) + 0.5 * (np.exp(-((u - 2) ** 2) / 2) + np.exp(-((u + 2) ** 2) / 2))
    h = 1e-4
    fd = (S(h) - 2 * S(0.0) + S(-h)) / h**2
    assert float(rj.kernel(0.3, 0.5)) == pytest.approx(S(0.3), rel=1e-6)
    assert rj.kernel_curvature_at_centre(0.5) == pytest.approx(fd, rel=1e-5)
    assert rj.kernel_curvature_at_centre(0.5) == pytest.approx(1.406, abs=5e-4)


def _spread_kernel_by_quadrature(u, alpha, v):
    """S′ and S″ convolved with a Gaussian of variance v, by quadrature of the closed-form derivatives."""
    def d(order, x):
        g = lambda y: math.exp(-y * y / 2)
        h = {1: lambda y: -y, 2: lambda y: y * y - 1}[order]
        return -h(x) * g(x) + alpha * (h(x - 2) * g(x - 2) + h(x + 2) * g(x + 2))

    w = lambda y: math.exp(-y * y / (2 * v)) / math.sqrt(2 * math.pi * v)
    return tuple(integrate.quad(lambda y: d(k, u - y) * w(y), -12 * math.sqrt(v), 12 * math.sqrt(v))[0] for k in (1, 2))


@pytest.mark.parametrize("v", [0.003, 0.05, 0.4])
def test_spread_kernel_is_the_kernel_convolved_with_the_spread(v):
    with jax.enable_x64(True):
        for u in (-3.1, -0.7, 0.0, 0.45, 2.2, 5.0):
            got = kernel_d1_d2(jnp.float64(u), 0.5, jnp.float64(v))
            want = _spread_kernel_by_quadrature(u, 0.5, v)
            np.testing.assert_allclose([float(g) for g in got], want, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("spread", [None, 0.02])
def test_kernel_derivative_is_the_central_difference(spread):
    # the custom JVP (tangents from the higher derivatives and the heat equation) against
    # central differences of the kernel's own value, forward and reverse mode, float64
    with jax.enable_x64(True):
        u0 = jnp.linspace(-6.0, 6.0, 41)

        def f(p):  # p = (shift of u, α, v): every argument moves
            u = u0 * (1.0 + 0.1 * p[0]) + p[0]
            return jnp.concatenate(kernel_d1_d2(u, p[1], None if spread is None else p[2]))

        p = jnp.array([0.3, 0.37, 0.0 if spread is None else spread])
        h = 1e-6
        fd = jnp.stack([(f(p.at[i].add(h)) - f(p.at[i].add(-h))) / (2 * h) for i in range(3)], axis=1)
        for jac in (jax.jacfwd(f)(p), jax.jacrev(f)(p)):
            np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-8)
