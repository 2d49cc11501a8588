"""Master curves: the splined table against direct simulations at off-grid Γ, Γ_c against a bisection, gradients."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rippljax as rj
from rippljax import master as _master


@pytest.fixture(scope="module", params=["1d", "3d"])
def curves(request):
    return rj.master_curves(request.param)


def test_table_covers_ripples_and_bumps(curves):
    assert curves.Gamma_min == pytest.approx(curves.Gamma_c + 0.01, abs=1e-6)
    assert curves.Gamma_min < curves.Gamma_max < curves.Gamma_s
    assert 4.0 < float(curves.wavelength_over_sigma(curves.Gamma_min)) < 5.0  # λ_c ≈ 4.5σ, the paper's ~2 peaks
    assert float(curves.wavelength_over_sigma(curves.Gamma_max)) > 200.0  # bumps: λ/σ of a few hundred


def test_spline_passes_through_the_nodes(curves):
    columns, _ = _master.read_table(curves.source)
    for name in _master.CURVES:
        got = np.asarray(getattr(curves, name)(jnp.asarray(columns["Gamma"])))
        np.testing.assert_allclose(got, columns[name], rtol=1e-5, atol=1e-6)


def test_gradients_are_exact_and_pass_jit_vmap(curves):
    G = jnp.asarray([0.9, 1.3, 1.7]) + (curves.Gamma_c - 0.555)
    f = jax.jit(jax.vmap(jax.grad(lambda g: jnp.log(curves.wavelength_over_sigma(g)))))
    with jax.enable_x64(True):
        c64 = _master.master_curves(curves.pileup)
        h = 1e-6
        fd = [(np.log(float(c64.wavelength_over_sigma(g + h))) - np.log(float(c64.wavelength_over_sigma(g - h)))) / (2 * h)
              for g in np.asarray(G, float)]
    np.testing.assert_allclose(np.asarray(f(G)), fd, rtol=1e-3)
    assert np.all(np.asarray(f(G)) > 0)  # λ grows with Γ


def test_predict_uses_the_dimensionless_groups():
    c = rj.master_curves("1d")
    a = c.predict(N_nm_s=100.0, N0_J_s=0.6e-12, k_N_m=2.0, v_um_s=10.0, sigma_nm=50.0)
    b = c.predict(N_nm_s=300.0, N0_J_s=1.8e-12, k_N_m=6.0, v_um_s=10.0, sigma_nm=50.0)  # (N, N0, k) x 3
    assert float(a.Gamma) == pytest.approx(0.6)
    assert float(b.wavelength_nm) == pytest.approx(float(a.wavelength_nm), rel=1e-6)
    assert float(b.amplitude_nm) == pytest.approx(3 * float(a.amplitude_nm), rel=1e-6)
    assert bool(a.rippled) and not bool(c.predict(N_nm_s=10.0, N0_J_s=0.06e-12, k_N_m=2.0, v_um_s=10.0, sigma_nm=50.0).rippled)


def test_interpolation_against_direct_simulation_off_grid():
    """Γ between nodes, simulated here (float32, 400σ lines): the lateral-force curve's spline error well
    under 1 %. (λ and A at sweeps.md's precision, in float64: tests/test_claims_master.py.)"""
    c = rj.master_curves("1d")
    G = np.array([0.6317, 0.8713, 1.1371, 1.4629])
    sim = _master.tabulate(G, "1d", 400.0)
    for name in ("lateral_force_max_over_k_sigma",):
        spline = np.asarray(getattr(c, name)(jnp.asarray(G)))
        np.testing.assert_allclose(spline, sim[name], rtol=3e-3, err_msg=name)


def test_gamma_c_against_a_bisection():
    c = rj.master_curves("1d")
    lo, hi = rj.critical_gamma(
        rj.make_scene(pileup="1d"), length_over_sigma=400.0, rtol=4e-3, bracket=(c.Gamma_c - 0.01, c.Gamma_c + 0.01),
        solver=_master.MASTER_TRACKER,  # the table's own tracker
    )
    # The table's Γ_c (0.5552) was bisected with the tracker before its graded approach to
    # folds; with it the same tracker gives 0.5563-0.5566 on 400σ, as the exact quasistatic
    # tracker does (0.5564 at Δs 0.005σ, 0.5568 at 0.0025σ on 200σ): 0.2 % apart.
    assert lo - 2e-3 <= c.Gamma_c <= hi + 2e-3
    # the paper's criterion Γ > 1/1.406 is the analytic estimate; the simulated onset is lower (docs/model.md section 3)
    assert c.Gamma_c < 1 / rj.kernel_curvature_at_centre(0.5)
