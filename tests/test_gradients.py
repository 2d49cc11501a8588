"""Gradients of the smooth observables: finite, jacfwd = jacrev, exact where the physics is exact (against FD: test_claims_gradients.py)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rippljax as rj

PARAMS = ("N_nm_s", "N0_J_s", "k_N_m", "v_um_s", "sigma_nm")


def smooth_observables(log_params, solver, layout):
    p = {name: jnp.exp(value) for name, value in zip(PARAMS, log_params)}
    obs = rj.observables(rj.simulate(rj.make_scene(**p), solver, layout=layout))
    return jnp.stack([obs.smooth_wavelength_nm, obs.smooth_amplitude_nm])


@pytest.fixture(scope="module")
def jacobian_at_3a():
    solver = rj.SmoothTracker()
    layout = rj.layout_for(200.0, solver)
    x = jnp.log(jnp.array([100.0, 0.6e-12, 2.0, 10.0, 50.0]))
    f = lambda x: smooth_observables(x, solver, layout)
    return f(x), jax.jacfwd(f)(x), jax.jacrev(f)(x)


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


# AD against converged finite differences on the paper's 10 µm line, entry by entry of the
# README's gradient table: tests/test_claims_gradients.py.


def test_gradient_compiled_with_the_legacy_emitters_is_the_same():
    """docs/sections/speed.md's recipe for a gradient compiled in less memory: the same gradient."""
    solver = rj.SmoothTracker()
    layout = rj.layout_for(60.0, solver)

    def amplitude(log_n0):
        scene = rj.make_scene(N0_J_s=jnp.exp(log_n0), length_um=3.0)
        return rj.observables(rj.simulate(scene, solver, layout=layout)).smooth_amplitude_nm

    x = jnp.log(jnp.asarray(0.6e-12))
    f = jax.value_and_grad(amplitude)
    default = jax.jit(f)(x)
    legacy = jax.jit(f, compiler_options={"xla_cpu_use_fusion_emitters": False})(x)
    assert np.isfinite(float(default[1])) and abs(float(default[1])) > 0.1
    np.testing.assert_allclose(np.asarray(legacy), np.asarray(default), rtol=1e-4)
