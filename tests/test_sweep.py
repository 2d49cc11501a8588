"""Sweeps: points equal single runs, shared-Γ runs are shared, sharding changes nothing; critical values."""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import reference_numpy as ref
import rippljax as rj
from rippljax import regimes as _regimes
from rippljax.sweeps import sweep


def test_sweep_points_equal_single_runs():
    scene = rj.make_scene(length_um=3.0)
    k = np.array([1.4, 1.8, 2.6])  # Γ 0.86, 0.67, 0.46: ripples, ripples, none
    result = sweep(scene, {"k_N_m": k})
    for i, ki in enumerate(k):
        single = rj.observables(rj.simulate(scene.replace(k_N_m=ki)))
        assert bool(result.observables.rippled[i]) == bool(single.rippled)
        assert int(result.observables.n_slips[i]) == int(single.n_slips)
        # float32: a vmapped line rounds differently from a single one (a few 1e-4 after 10^4 steps)
        np.testing.assert_allclose(result.observables.amplitude_nm[i], float(single.amplitude_nm), rtol=2e-3)
        np.testing.assert_allclose(result.observables.max_height_nm[i], float(single.max_height_nm), rtol=2e-3, atol=1e-4)
        if single.rippled:
            np.testing.assert_allclose(result.observables.wavelength_nm[i], float(single.wavelength_nm), rtol=1e-4)
        else:
            assert math.isnan(result.observables.wavelength_nm[i])


def test_points_sharing_gamma_share_one_line():
    scene = rj.make_scene(length_um=3.0)
    N = np.array([50.0, 100.0, 200.0, 400.0])
    result = sweep(scene, {"N_nm_s": N})  # N0 fixed: Γ is the same everywhere
    assert result.n_simulated == 1
    # N scales the heights only
    np.testing.assert_allclose(result.observables.amplitude_nm / N, result.observables.amplitude_nm[0] / N[0], rtol=1e-12)
    # a 2-D grid over (N0, k) along constant N0/k is one line per distinct Γ
    grid = sweep(scene, {"N0_J_s": [0.6e-12, 1.2e-12], "k_N_m": [2.0, 4.0]})
    assert grid.n_simulated == 3
    np.testing.assert_allclose(grid.observables.wavelength_nm[0, 0], grid.observables.wavelength_nm[1, 1], rtol=1e-6)


def test_N_sweep_with_N0_following_N_crosses_N_c():
    scene = rj.make_scene(length_um=3.0)
    result = sweep(scene, {"N_nm_s": [60.0, 140.0]}, scale_N0_with_N=True)
    np.testing.assert_allclose(result.params["N0_J_s"], [0.36e-12, 0.84e-12], rtol=1e-12)
    assert list(result.observables.rippled) == [False, True]


def test_bad_sweep_axes_are_named():
    scene = rj.make_scene()
    with pytest.raises(ValueError, match="alpha"):
        sweep(scene, {"alpha": [0.1]})
    with pytest.raises(ValueError, match="k_N_m"):
        sweep(scene, {"k_N_m": [1.0, -1.0]})


SHARDED = """
import json, numpy as np, jax, rippljax as rj
from rippljax.sweeps import sweep
assert len(jax.devices()) == 4, jax.devices()
scene = rj.make_scene(length_um=2.0)
k = np.linspace(1.2, 2.0, 6)  # Γ 1.0 ... 0.6: ripples, away from the critical edge
four = sweep(scene, {"k_N_m": k}, chunk_size=4, devices=jax.devices()).observables
one = sweep(scene, {"k_N_m": k}, chunk_size=4, devices=jax.devices()[:1]).observables
print(json.dumps({name: [np.asarray(getattr(four, name)).tolist(), np.asarray(getattr(one, name)).tolist()]
                  for name in ("amplitude_nm", "max_height_nm", "n_slips", "smooth_amplitude_nm")}))
"""


def test_sharded_sweep_equals_single_device():
    # float64: a batch split over 4 devices vectorises differently, and float32 rounding differences
    # grow over 10^4 steps to ~1e-3 (more near Γ_c); in float64 they stay at rounding level
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4", JAX_PLATFORMS="cpu",
               JAX_ENABLE_X64="1")
    out = subprocess.run([sys.executable, "-c", SHARDED], env=env, capture_output=True, text=True, check=True)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    for name, (four, one) in result.items():
        np.testing.assert_allclose(four, one, rtol=1e-8, err_msg=name)


def test_criterion_curvature_is_derived():
    assert _regimes.kernel_centre_curvature(0.5) == pytest.approx(1 + 3 * math.exp(-2), rel=1e-6)
    assert _regimes.kernel_centre_curvature(rj.alpha_3d()) == pytest.approx(1 + 6 * rj.alpha_3d() * math.exp(-2), rel=1e-6)
    assert round(_regimes.kernel_centre_curvature(0.5), 3) == 1.406


@pytest.fixture(scope="module")
def paper_critical_k():
    # the paper's figure 4(c) scene (appendix A.1.2): N = 95 nm/s, N0 = 0.56e-12 J/s, σ = 50 nm, v = 10 µm/s
    scene = rj.make_scene(N_nm_s=95.0, N0_J_s=0.56e-12, sigma_nm=50.0, v_um_s=10.0, k_N_m=2.0)
    return scene, _regimes.critical_value(scene, "k", rtol=3e-3)


def test_critical_k_against_the_paper(paper_critical_k):
    _, value = paper_critical_k
    assert value.criterion == pytest.approx(1.57, abs=0.01)  # the paper's analytic value
    assert value.numeric == pytest.approx(2.15, rel=0.08)  # the paper's numeric ≈ 2.15 N/m
    assert value.numeric_bracket[1] / value.numeric_bracket[0] - 1 <= 3e-3


def test_critical_k_against_the_numpy_reference(paper_critical_k):
    scene, value = paper_critical_k
    L = float(scene.length_over_sigma)
    # 2 % either side of the numeric Γ_c, the independent reference must agree on ripples / none
    for factor, rippled in ((0.98, False), (1.02, True)):
        result = ref.simulate_reference(value.Gamma_c * factor, length_over_sigma=L, dx=1 / 25, ds=1 / 50)
        assert ref.observables(result, 95.0, 50.0, 10.0)["rippled"] is rippled, factor


def test_regime_classification():
    b = _regimes.RegimeBounds(0.5, 0.555, 1.2, 2.0, 0.01, 0.711, 9.7)
    assert [_regimes.classify(G, b) for G in (0.3, 0.8, 1.5, 2.5)] == [
        "continuous sliding", "ripples", "bumps", "permanent stick"]
    with pytest.raises(ValueError, match="Gamma"):
        _regimes.classify(float("nan"), b)


def test_batched_commands_make_every_cpu_core_a_device(monkeypatch):
    from rippljax.cli.common import use_every_cpu_core

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2}, raising=False)
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=false")
    use_every_cpu_core()
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_enable_fast_math=false --xla_force_host_platform_device_count=3"
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=1")  # the user's choice stands
    use_every_cpu_core()
    assert os.environ["XLA_FLAGS"] == "--xla_force_host_platform_device_count=1"


def test_sweep_command_on_every_core_equals_the_library_sweep():
    """`rippljax sweep` in a fresh process (one device per core) against rj.sweep here (one device)."""
    env = {key: value for key, value in os.environ.items() if key != "XLA_FLAGS"}
    env["JAX_PLATFORMS"] = "cpu"
    args = ["sweep", "--param", "k", "--from", "1.2", "--to", "2.0", "--num", "6", "--length", "2", "--json"]
    out = subprocess.run([sys.executable, "-m", "rippljax", *args], env=env, capture_output=True, text=True, check=True)
    points = json.loads(out.stdout)
    expected = sweep(rj.make_scene(length_um=2.0), {"k_N_m": np.linspace(1.2, 2.0, 6)}).observables
    assert [p["rippled"] for p in points] == np.asarray(expected.rippled).tolist()
    # float32: a batch split over the cores rounds differently (≤ 1e-3 away from Γ_c)
    np.testing.assert_allclose([p["amplitude_nm"] for p in points], np.asarray(expected.amplitude_nm), rtol=2e-3)
