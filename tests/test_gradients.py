"""Gradients of the smooth observables: finite, exact where the physics is exact, and against finite differences."""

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


# Points of the ripple regime (Γ = N0/(kσv) set through N0) and the FD steps (in ln p).
GRADIENT_POINTS = {"figure 3(a), Γ = 0.6": 0.6e-12, "Γ = 0.75": 0.75e-12, "Γ = 0.9": 0.9e-12, "Γ = 1.1": 1.1e-12}
FD_STEPS = (1e-2, 3e-3, 1e-3)
# The paper's 10 µm line of figure 3(a) (200σ, 43 slips). Before the tracker restarted
# its steps at each slip, AD was 5-14 % off FD here and the test used a 4 µm line.
GRADIENT_LINE_UM = 10.0


def _line_observables(log_params):
    """Smooth λ and A of the GRADIENT_LINE_UM line; one module-level function, so the
    three points share one compiled forward and one compiled jacfwd (per dtype)."""
    solver = rj.SmoothTracker()
    layout = rj.layout_for(GRADIENT_LINE_UM * 1e3 / 50.0, solver)
    p = {name: jnp.exp(value) for name, value in zip(PARAMS, log_params)}
    obs = rj.observables(rj.simulate(rj.make_scene(length_um=GRADIENT_LINE_UM, **p), solver, layout=layout))
    return jnp.stack([obs.smooth_wavelength_nm, obs.smooth_amplitude_nm])


_line_jit = jax.jit(_line_observables)
_line_jacfwd = jax.jit(jax.jacfwd(_line_observables))


@pytest.mark.parametrize("N0", GRADIENT_POINTS.values(), ids=GRADIENT_POINTS.keys())
def test_gradients_match_converged_finite_differences(N0):
    """AD (jacfwd) of smooth λ and A w.r.t. ln N, ln N0, ln k, ln v, ln σ against central FD.

    float64 (the FD quotient needs it). The FD step is shown to be converged:
    the three steps agree within 2 %; AD must then match within 5 %.
    """
    with jax.enable_x64(True):
        x = jnp.log(jnp.array([100.0, N0, 2.0, 10.0, 50.0], dtype=jnp.float64))
        ad = np.asarray(_line_jacfwd(x))
        fd = np.array(
            [[np.asarray(_line_jit(x + h * e) - _line_jit(x - h * e)) / (2 * h) for e in np.eye(5)] for h in FD_STEPS]
        ).transpose(0, 2, 1)  # [step, observable, parameter]
    assert ad.dtype == np.float64
    assert np.all(np.isfinite(ad))
    for k in range(2):  # λ, A; the absolute floor covers dλ/dlnN = 0 exactly
        floor = 1e-3 * float(np.abs(fd[1, k]).max())
        for other in (fd[0, k], fd[2, k]):
            np.testing.assert_allclose(other, fd[1, k], rtol=0.02, atol=floor)  # FD converged
        np.testing.assert_allclose(ad[k], fd[1, k], rtol=0.05, atol=floor)
