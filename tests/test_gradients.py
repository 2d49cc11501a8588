"""Gradients of the smooth observables: finite, jacfwd = jacrev, exact where the physics is exact (against FD: test_claims_gradients.py)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rippljax as rj

PARAMS = ("N_nm_s", "N0_J_s", "k_N_m", "v_um_s", "sigma_nm")
#: Figure 3(a) in log parameters (the order of PARAMS).
AT_3A = jnp.log(jnp.array([100.0, 0.6e-12, 2.0, 10.0, 50.0]))


def smooth_observables(log_params, solver, layout):
    p = {name: jnp.exp(value) for name, value in zip(PARAMS, log_params)}
    obs = rj.observables(rj.simulate(rj.make_scene(**p), solver, layout=layout))
    return jnp.stack([obs.smooth_wavelength_nm, obs.smooth_amplitude_nm])


@pytest.fixture(scope="module")
def jacobian_at_3a():
    solver = rj.SmoothTracker()
    layout = rj.layout_for(200.0, solver)
    f = lambda x: smooth_observables(x, solver, layout)
    return f(AT_3A), jax.jacfwd(f)(AT_3A), jax.jacrev(f)(AT_3A)


def test_gradients_finite_and_modes_agree(jacobian_at_3a):
    _, fwd, rev = jacobian_at_3a
    assert np.all(np.isfinite(fwd)) and np.all(np.isfinite(rev))
    np.testing.assert_allclose(fwd, rev, rtol=1e-3, atol=1e-4)


def test_gradients_respect_exact_symmetries(jacobian_at_3a):
    value, J, _ = (np.asarray(a) for a in jacobian_at_3a)
    dN, dN0, dk, dv, _ = J.T
    # only Γ = N0/(kσv) sets the tip's motion: (N0, k) → c(N0, k) changes nothing
    np.testing.assert_allclose(dN0 + dk, 0.0, atol=1e-3 * np.abs(value).max())
    # (N, N0, v) → c(N, N0, v) changes nothing
    np.testing.assert_allclose(dN + dN0 + dv, 0.0, atol=2e-3 * np.abs(value).max())
    # N sets only the height scale: d ln A / d ln N = 1, d λ / d ln N = 0
    assert float(dN[1]) == pytest.approx(float(value[1]), rel=1e-4)
    assert abs(dN[0]) < 1e-4 * value[0]


def test_gradient_compiled_with_the_legacy_emitters_is_the_same(jacobian_at_3a):
    """docs/sections/speed.md's recipe for a gradient compiled in less memory: the same gradient."""
    _, _, rev = jacobian_at_3a
    solver = rj.SmoothTracker()
    layout = rj.layout_for(200.0, solver)
    f = jax.jacrev(lambda x: smooth_observables(x, solver, layout))
    legacy = jax.jit(f, compiler_options={"xla_cpu_use_fusion_emitters": False})(AT_3A)
    # the smooth A's row (dλ/d ln N is zero by symmetry, so λ's row has no relative scale)
    legacy_A, default_A = np.asarray(legacy)[1], np.asarray(rev)[1]
    assert np.all(np.isfinite(legacy_A)) and abs(default_A[1]) > 0.1
    np.testing.assert_allclose(legacy_A, default_A, rtol=1e-4)


# AD against converged finite differences on the paper's 10 µm line, entry by entry of the
# The gradient table (docs/sections/gradients.md): tests/test_claims_gradients.py.

