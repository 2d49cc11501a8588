"""Batched elasticities of the smooth observables: the exact symmetries and finite differences."""

import numpy as np
import pytest

import rippljax as rj


@pytest.fixture(scope="module")
def elasticities():
    # figure 3(a) and a softer spring (Γ 0.6 and 0.86), on a 4 µm line to keep CI short
    scene = rj.make_scene(length_um=4.0)
    return rj.elasticities(scene, {"k_N_m": [2.0, 1.4]})


def test_elasticities_obey_the_exact_symmetries(elasticities):
    e = elasticities
    N, N0, k, v, sigma = range(5)
    assert e.names == ("N_nm_s", "N0_J_s", "k_N_m", "v_um_s", "sigma_nm")
    assert np.all(np.isfinite(e.wavelength)) and np.all(np.isfinite(e.amplitude))
    # N sets the height scale only
    np.testing.assert_allclose(e.wavelength[:, N], 0.0, atol=1e-4)
    np.testing.assert_allclose(e.amplitude[:, N], 1.0, atol=1e-4)
    for obs in (e.wavelength, e.amplitude):
        # (N0, k) -> c (N0, k) and (N, N0, v) -> c (N, N0, v) change nothing
        np.testing.assert_allclose(obs[:, N0] + obs[:, k], 0.0, atol=1e-4)
        np.testing.assert_allclose(obs[:, N] + obs[:, N0] + obs[:, v], 0.0, atol=1e-4)


def test_elasticity_values_are_the_sweep_values(elasticities):
    e = elasticities
    result = rj.sweep(rj.make_scene(length_um=4.0), {"k_N_m": [2.0, 1.4]})
    np.testing.assert_allclose(e.values[:, 0], result.observables.smooth_wavelength_nm, rtol=1e-4)
    np.testing.assert_allclose(e.values[:, 1], result.observables.smooth_amplitude_nm, rtol=2e-3)
