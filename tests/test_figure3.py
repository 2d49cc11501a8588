"""Fidelity: the paper's figure 3, the two trackers against each other and an independent NumPy reference."""

import numpy as np
import pytest

import rippljax as rj
import reference_numpy as ref


def run(scene, solver=None):
    solver = solver or rj.SmoothTracker()
    return rj.observables(rj.simulate(scene, solver))


def test_figure_3a():
    obs = run(rj.figure_3("a"))
    assert bool(obs.rippled)
    assert float(obs.wavelength_nm) == pytest.approx(231.0, rel=0.02)
    assert float(obs.amplitude_nm) == pytest.approx(1.3, rel=0.05)


def test_figure_3b_has_no_slips():
    obs = run(rj.figure_3("b"))
    assert int(obs.n_slips) == 0
    assert not bool(obs.rippled)
    assert np.isnan(float(obs.wavelength_nm))


def test_figure_3c_bumps():
    obs = run(rj.figure_3("c"))
    assert bool(obs.rippled)
    assert float(obs.wavelength_nm) > 1000.0
    # well-separated bumps: the profile's maximum no longer equals half its corrugation
    assert float(obs.amplitude_nm) > 1.3 * float(obs.max_height_nm)


@pytest.mark.parametrize("N0", [0.6e-12, 0.8e-12, 1.1e-12])
def test_smooth_against_quasistatic(N0):
    scene = rj.make_scene(N0_J_s=N0)
    smooth = run(scene, rj.SmoothTracker())
    exact = run(scene, rj.QuasistaticTracker())
    assert float(smooth.wavelength_nm) == pytest.approx(float(exact.wavelength_nm), rel=0.01)
    assert float(smooth.amplitude_nm) == pytest.approx(float(exact.amplitude_nm), rel=0.03)


#: Signed errors (%) of (λ, A, max height) against the NumPy reference at ds σ/50, dx σ/25 (itself
#: up to 0.17 % off converged on bumps), measured, per Γ and tracker; pinned to ±0.005 %. (Against
#: the converged reference, at the docs' precision: tests/test_claims_accuracy.py.)
REFERENCE_ERRORS_PCT = {
    0.6: {"smooth": (+0.0152, +0.0458, +0.0385), "quasistatic": (+0.0003, +0.0180, -0.0001)},
    0.9: {"smooth": (+0.0131, +0.0018, -0.0131), "quasistatic": (+0.0130, +0.0001, -0.0227)},
    1.5: {"smooth": (+0.1840, +0.1833, +0.1921), "quasistatic": (+0.1774, +0.1765, +0.1779)},
}


@pytest.mark.parametrize("Gamma", sorted(REFERENCE_ERRORS_PCT))
def test_against_numpy_reference(Gamma):
    sigma, v, N = 50.0, 10.0, 100.0
    scene = rj.make_scene(N0_J_s=Gamma * 1e-12)  # k σ v = 1e-12 J/s at the figure-3 values
    assert float(scene.Gamma) == pytest.approx(Gamma, rel=1e-6)
    expected = ref.observables(ref.simulate_reference(Gamma, length_over_sigma=200.0, dx=1 / 25, ds=1 / 50), N, sigma, v)
    for name, solver in (("smooth", rj.SmoothTracker()), ("quasistatic", rj.QuasistaticTracker())):
        got = run(scene, solver)
        assert bool(got.rippled) == expected["rippled"]
        for key, pinned in zip(("wavelength_nm", "amplitude_nm", "max_height_nm"), REFERENCE_ERRORS_PCT[Gamma][name]):
            err = 100 * (float(getattr(got, key)) / expected[key] - 1)
            assert abs(err - pinned) <= 0.005, (name, key, f"{err:+.4f} %, pinned {pinned:+.4f} %")


@pytest.mark.parametrize("support_step", [0.02, 0.2])
def test_sliding_lag_and_flat_surface(support_step):
    # Below onset the tip slides at the steady lag Γ(1 - 2α e⁻²) and leaves a flat surface (α = 1/2).
    # One step of Δs deposits at the tip's mean position over it (the midpoint rule), so the field at
    # the tip sums the kernel's slope at (k - ½)Δs behind it: by Euler-Maclaurin that exceeds the
    # integral 1 - 2αe⁻² by Δs²·S''(0)/24 (S''(0) = 1 + 6αe⁻²), +0.27 % at Δs = 0.2σ. The tracker
    # spreads each deposit over the ride's variance Δs²/12, which adds -Δs²·S''(0)/24 to the same sum:
    # the two cancel at order Δs², and the lag is the integral's to O(Δs⁴).
    scene = rj.figure_3("b", trajectory=True)
    sim = rj.simulate(scene, rj.SmoothTracker(support_step=support_step, grid_step=support_step))
    lag = (np.asarray(sim.support_nm) - np.asarray(sim.tip_nm)) / 50.0
    middle = lag[len(lag) // 2]
    integral = 1 - np.exp(-2.0)
    midpoint = integral + support_step**2 * rj.kernel_curvature_at_centre(0.5) / 24
    assert middle == pytest.approx(0.06 * integral, rel=4e-4)  # measured +2.8e-4 at Δs 0.2σ
    if support_step > 0.1:  # the midpoint term alone (+2.7e-3) is resolved, not hidden in the tolerance
        assert abs(middle / (0.06 * midpoint) - 1) > 1e-3
    obs = rj.observables(sim)
    assert float(obs.amplitude_nm) < 1e-4


def test_3d_pileup_leaves_uniform_offset():
    # with α ≠ 1/2 a sliding tip removes volume: h = (Nσ/v)·√(2π)(2α - 1) between the end pits
    scene = rj.make_scene(N0_J_s=0.06e-12, N_nm_s=10.0, pileup="3d")
    sim = rj.simulate(scene)
    x = np.asarray(sim.x_nm)
    h = np.asarray(sim.height_nm)
    middle = h[np.argmin(np.abs(x - 5000.0))]
    expected = 10.0 * 50.0 / 1e4 * np.sqrt(2 * np.pi) * (2 * rj.alpha_3d() - 1)
    assert middle == pytest.approx(expected, rel=5e-3)
