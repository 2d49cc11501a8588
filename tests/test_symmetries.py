"""Exact symmetries of the dimensionless form (docs/model.md section 2)."""

import jax
import numpy as np
import pytest

import rippljax as rj

KEYS = ("wavelength_nm", "amplitude_nm", "max_height_nm", "smooth_wavelength_nm", "smooth_amplitude_nm")


def observe(**params):
    return rj.observables(rj.simulate(rj.make_scene(**params)))


@pytest.mark.parametrize("c", [0.37, 4.0])
def test_N0_k_scaling(c):
    base = observe(N0_J_s=0.7e-12, k_N_m=2.0)
    scaled = observe(N0_J_s=c * 0.7e-12, k_N_m=c * 2.0)
    for key in KEYS:
        assert float(getattr(scaled, key)) == pytest.approx(float(getattr(base, key)), rel=1e-4), key


@pytest.mark.parametrize("c", [0.25, 3.0])
def test_N_N0_v_scaling(c):
    base = observe(N_nm_s=100.0, N0_J_s=0.7e-12, v_um_s=10.0)
    scaled = observe(N_nm_s=c * 100.0, N0_J_s=c * 0.7e-12, v_um_s=c * 10.0)
    for key in KEYS:
        assert float(getattr(scaled, key)) == pytest.approx(float(getattr(base, key)), rel=1e-4), key


def test_height_is_linear_in_N_at_fixed_Gamma():
    # N enters only through the height scale Nσ/v
    base = observe(N_nm_s=100.0)
    double = observe(N_nm_s=200.0)
    assert float(double.amplitude_nm) == pytest.approx(2 * float(base.amplitude_nm), rel=1e-5)
    assert float(double.wavelength_nm) == pytest.approx(float(base.wavelength_nm), rel=1e-6)
