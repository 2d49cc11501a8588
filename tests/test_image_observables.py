"""Image observables (rippljax.image_observables): one implementation for simulated and measured images."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rippljax as rj
from rippljax.afm import make_topography, measure_image

LAMBDA, PIXEL, DY = 210.0, 10.0, 40.0
X = np.arange(1000) * PIXEL
ROWS = np.arange(64)[:, None]


def tilted(theta_deg, amplitude=2.0, tilt_nm_per_um=(0.0, 0.0)):
    """Ridges at x = x0 + y·tanθ (y = m·Δy), plus a plane tilt."""
    shift = ROWS * DY * np.tan(np.radians(theta_deg))
    image = amplitude * np.cos(2 * np.pi * (X[None] - shift) / LAMBDA)
    return image + tilt_nm_per_um[0] * X[None] * 1e-3 + tilt_nm_per_um[1] * ROWS * DY * 1e-3


@pytest.mark.parametrize("theta", [0.0, 10.0, -25.0])
def test_tilted_ripples(theta):
    o = rj.observe_image(tilted(theta, tilt_nm_per_um=(0.3, -0.2)), PIXEL, DY)
    assert float(o.wavelength_nm) == pytest.approx(LAMBDA, rel=1e-4)
    assert float(o.amplitude_nm) == pytest.approx(2.0, rel=1e-3)
    assert float(o.orientation_deg) == pytest.approx(theta, abs=0.05)
    shift = DY * np.tan(np.radians(theta))
    assert float(o.adjacent_correlation) == pytest.approx(np.cos(2 * np.pi * shift / LAMBDA), abs=2e-3)
    np.testing.assert_allclose(np.asarray(o.row_wavelength_nm), LAMBDA, rtol=1e-4)
    assert np.isnan(o.row_correlation[0])


def test_random_phases_are_disordered():
    rng = np.random.default_rng(0)
    random = np.stack([2 * np.cos(2 * np.pi * (X - rng.uniform(0, LAMBDA)) / LAMBDA) for _ in range(64)])
    aligned, disordered = rj.observe_image(tilted(0.0), PIXEL, DY), rj.observe_image(random, PIXEL, DY)
    assert abs(float(disordered.adjacent_correlation)) < 0.05
    # the box of ±half f_x bounds the width: a flat spectrum in it gives 0.5/√3 = 0.29
    assert float(disordered.peak_width_slow) > 4 * float(aligned.peak_width_slow)
    assert float(disordered.wavelength_nm) == pytest.approx(LAMBDA, rel=1e-3)


def test_numpy_and_jax_compute_the_same():
    image = tilted(7.0) + 0.1 * np.random.default_rng(1).standard_normal((64, 1000))
    a = rj.observe_image(image, PIXEL, DY)
    with jax.enable_x64(True):
        b = rj.observe_image(jnp.asarray(image), PIXEL, DY)
        for name, value in a._asdict().items():
            np.testing.assert_allclose(np.asarray(getattr(b, name)), np.asarray(value), rtol=1e-9, atol=1e-12)
        grad = jax.grad(lambda h: rj.observe_image(h, PIXEL, DY).adjacent_correlation)(jnp.asarray(image))
    assert np.all(np.isfinite(np.asarray(grad)))


def test_one_line_has_no_orientation():
    o = rj.observe_image(tilted(0.0)[:1], PIXEL)
    s = o.summary()
    assert s["orientation_deg"] is None and s["adjacent_correlation"] is None and s["peak_width_slow"] is None
    assert s["wavelength_nm"] == pytest.approx(LAMBDA, rel=1e-4)


def test_measure_adds_the_image_observables_and_keeps_its_keys():
    topo = make_topography("synthetic", tilted(5.0), PIXEL, line_spacing_nm=DY)
    m = measure_image(topo)
    summary = m.summary()
    keys = ("wavelength_nm", "wavelength_err_nm", "wavelength_std_nm", "wavelength_acf_nm", "amplitude_nm",
            "amplitude_err_nm", "amplitude_std_nm", "amplitude_extreme_nm", "max_height_nm", "n_lines",
            "n_rippled_lines", "rippled", "ripple_rule", "error_basis", "pixel_nm", "line_length_nm", "steady_nm",
            "trim_fraction", "method")
    assert list(summary)[:len(keys)] == list(keys) and list(summary)[len(keys):] == ["image_observables"]
    direct = rj.observe_image(m.levelled_nm, PIXEL, DY).summary()
    assert summary["image_observables"] == direct
    assert summary["image_observables"]["orientation_deg"] == pytest.approx(5.0, abs=0.05)
