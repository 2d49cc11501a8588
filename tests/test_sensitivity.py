"""Batched elasticities of the smooth observables: the exact symmetries and finite differences."""

import jax
import numpy as np
import pytest

import rippljax as rj


@pytest.fixture(scope="module")
def elasticities():
    # figure 3(a) and a softer spring (Γ 0.6 and 0.86), on a 4 µm line to keep CI short
    scene = rj.make_scene(length_um=4.0)
    return rj.elasticities(scene, {"k_N_m": [2.0, 1.4]})


def test_elasticities_obey_the_exact_symmetries(elasticities):
    # rj.elasticities maps a Jacobian in (ln Γ, ln L/σ) to the five parameters by the symmetries
    # of the dimensionless form; a Jacobian taken through the five physical parameters of the
    # solver itself must agree (so the solver obeys them) and must show them.
    e = elasticities
    N, N0, k, v, sigma = range(5)
    assert e.names == ("N_nm_s", "N0_J_s", "k_N_m", "v_um_s", "sigma_nm")
    assert np.all(np.isfinite(e.wavelength)) and np.all(np.isfinite(e.amplitude))
    scene = rj.make_scene(length_um=4.0, k_N_m=1.4)
    layout = rj.layout_for(scene.length_over_sigma)

    def logs(logp):
        p = dict(zip(e.names, jax.numpy.exp(logp)))
        obs = rj.observables(rj.simulate(scene.replace(**p), layout=layout))
        return jax.numpy.stack([jax.numpy.log(obs.smooth_wavelength_nm), jax.numpy.log(obs.smooth_amplitude_nm)])

    direct = np.asarray(jax.jacfwd(logs)(jax.numpy.log(jax.numpy.array([float(getattr(scene, n)) for n in e.names]))))
    np.testing.assert_allclose(direct[0], e.wavelength[1], atol=1e-4 * (1 + np.abs(direct[0]).max()))
    np.testing.assert_allclose(direct[1], e.amplitude[1], atol=1e-4 * (1 + np.abs(direct[1]).max()))
    # N sets the height scale only
    assert abs(direct[0, N]) < 1e-4 and abs(direct[1, N] - 1.0) < 1e-4
    for row in direct:
        # (N0, k) -> c (N0, k) and (N, N0, v) -> c (N, N0, v) change nothing
        assert abs(row[N0] + row[k]) < 1e-4 * (1 + abs(row[N0]))
        assert abs(row[N] + row[N0] + row[v]) < 1e-4 * (1 + abs(row[N0]))


def test_elasticity_values_are_the_sweep_values(elasticities):
    e = elasticities
    result = rj.sweep(rj.make_scene(length_um=4.0), {"k_N_m": [2.0, 1.4]})
    np.testing.assert_allclose(e.values[:, 0], result.observables.smooth_wavelength_nm, rtol=1e-4)
    np.testing.assert_allclose(e.values[:, 1], result.observables.smooth_amplitude_nm, rtol=2e-3)


def test_elasticities_match_finite_differences():
    # away from the critical values (Γ 0.6 and 0.86); along Γ (N0) and σ — the other three follow
    # from these by the symmetries tested above. In float64, so the FD quotients keep their digits
    # (in float32, before the solver's local coordinates, FD over ln σ at 1e-2 and 5e-3 differed by 4.6 %).
    with jax.enable_x64(True):
        scene = rj.make_scene(length_um=4.0)
        e = rj.elasticities(scene, {"k_N_m": [2.0, 1.4]})
        for name, column in (("N0_J_s", 1), ("sigma_nm", 4)):
            fd = []
            for h in (1e-2, 5e-3):
                p = float(getattr(scene, name))
                obs = rj.sweep(scene, {"k_N_m": [2.0, 1.4], name: [p * np.exp(-h), p * np.exp(h)]}).observables
                fd.append(np.stack([np.diff(np.log(obs.smooth_wavelength_nm), axis=1)[:, 0],
                                    np.diff(np.log(obs.smooth_amplitude_nm), axis=1)[:, 0]], axis=1) / (2 * h))
            _compare(e, fd, name, column)


def _compare(e, fd, name, column):
    """FD at two steps agree within 4 % (converged); AD within 5 % of their mean."""
    np.testing.assert_allclose(fd[0], fd[1], rtol=0.04, err_msg=f"{name}: FD not converged")
    reference = 0.5 * (fd[0] + fd[1])
    ad = np.stack([e.wavelength[:, column], e.amplitude[:, column]], axis=1)
    np.testing.assert_allclose(ad, reference, rtol=0.05, err_msg=name)
