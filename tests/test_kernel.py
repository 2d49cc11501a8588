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
