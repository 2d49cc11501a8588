"""The dynamic tip (rj.DynamicTip): exact limits, convergence to the quasi-static tracker, gradients."""

import math

import jax
import numpy as np
import pytest

import rippljax as rj

L_SIGMA = 40.0  # a short line (L/σ = 40): ~5 slips in the steady part at Γ = 0.6


def line(Gamma=0.6, length_over_sigma=L_SIGMA, **outputs):
    # k σ v = 1e-12 J/s at the figure-3 values, so N0 = Γ·1e-12 J/s
    return rj.make_scene(N0_J_s=Gamma * 1e-12, length_um=length_over_sigma * 0.05, **outputs)


def obs(scene, solver):
    o = rj.observables(rj.simulate(scene, solver))
    return float(o.wavelength_nm), float(o.amplitude_nm), int(o.n_slips)


@pytest.fixture(scope="module")
def quasistatic():
    return obs(line(), rj.QuasistaticTracker())


def test_dimensionless_numbers():
    scene = rj.figure_3("a")  # k = 2 N/m, σ = 50 nm, v = 10 µm/s: ε = 100 γ, μ = 2e4 m
    tip = rj.DynamicTip(gamma_N_s_m=1e-4, mass_kg=5e-9)
    assert float(tip.epsilon(scene)) == pytest.approx(1e-2, rel=1e-12)
    assert float(tip.mu(scene)) == pytest.approx(1e-4, rel=1e-12)
    back = rj.DynamicTip.from_numbers(scene, 0.03, 1e-3)
    assert float(back.epsilon(scene)) == pytest.approx(0.03, rel=1e-12)
    assert float(back.mu(scene)) == pytest.approx(1e-3, rel=1e-12)
    assert rj.DynamicTip(gamma_N_s_m=1.0).mu(scene) == 0.0


def test_converges_to_quasistatic_as_damping_vanishes(quasistatic):
    """Figure 3(a)'s Γ = 0.6: λ and A approach the exact tracker's as ε = γv/(kσ) → 0."""
    lam_q, amp_q, _ = quasistatic
    errors = []
    for eps in (0.03, 0.01, 0.003):
        lam, amp, n = obs(line(), rj.DynamicTip.from_numbers(line(), eps))
        assert n >= 5, f"ε = {eps}: expected ripples, got {n} slips"
        errors.append((abs(lam / lam_q - 1), abs(amp / amp_q - 1)))
    (l1, a1), (l2, a2), (l3, a3) = errors
    assert l1 > l2 > l3 and a1 > a2 > a3  # the error shrinks with ε
    # measured: λ +1.9, +0.97, +0.48 %; A -13, -5.2, -2.0 %  (∝ ε^0.6 and ε^0.85)
    assert l3 < 0.008 and a3 < 0.03
    assert l3 < 0.4 * l1 and a3 < 0.25 * a1
    # damping delays each slip, so it lengthens λ and lowers A
    lam, amp, _ = obs(line(), rj.DynamicTip.from_numbers(line(), 0.01))
    assert lam > lam_q and amp < amp_q


def test_flat_surface_lag_equals_epsilon():
    """Γ = 0: ξ = s - ε(1 - e^{-s/ε}) exactly; the steady lag ε is the drag γv balancing the spring."""
    scene = rj.make_scene(N0_J_s=0.0, length_um=20 * 0.05, trajectory=True, lateral_force=True)
    eps = 0.05
    tip = rj.DynamicTip.from_numbers(scene, eps)
    sim = rj.simulate(scene, tip)
    s = np.asarray(sim.support_nm) / 50.0
    xi = np.asarray(sim.tip_nm) / 50.0
    exact = s - eps * (1.0 - np.exp(-s / eps))
    assert np.max(np.abs(xi - exact)) < 2e-4
    late = s > 5.0
    assert np.abs(s[late] - xi[late] - eps).max() < 1e-4
    # force balance in physical units: F_L = k (vt - x0) = γ v
    drag_nN = float(tip.gamma_N_s_m) * scene.v_um_s * 1e-6 * 1e9
    assert np.asarray(sim.lateral_force_nN)[late] == pytest.approx(drag_nN, rel=2e-3)
    assert int(rj.observables(sim).n_slips) == 0


def test_flat_surface_inertial_tip_is_the_damped_oscillator():
    """Γ = 0 with mass: μξ'' + εξ' + ξ = s from rest, underdamped (ζ = 0.25), in closed form."""
    scene = rj.make_scene(N0_J_s=0.0, length_um=20 * 0.05, trajectory=True)
    eps, mu = 0.05, 0.01
    sim = rj.simulate(scene, rj.DynamicTip.from_numbers(scene, eps, mu))
    s = np.asarray(sim.support_nm) / 50.0
    xi = np.asarray(sim.tip_nm) / 50.0
    beta = eps / (2 * mu)
    omega = math.sqrt(1 / mu - beta**2)
    exact = s - eps + np.exp(-beta * s) * (eps * np.cos(omega * s) + (beta * eps - 1) / omega * np.sin(omega * s))
    assert np.max(np.abs(xi - exact)) < 5e-4  # the overshoot itself is ~0.1σ
    overdamped = s - eps * (1.0 - np.exp(-s / eps))
    assert np.max(np.abs(xi - overdamped)) > 0.05  # it rings: inertia is really there


def test_small_mass_agrees_with_overdamped():
    scene = line()
    lam0, amp0, n0 = obs(scene, rj.DynamicTip.from_numbers(scene, 0.01))
    lam1, amp1, n1 = obs(scene, rj.DynamicTip.from_numbers(scene, 0.01, 1e-4))
    assert n1 == n0
    assert lam1 == pytest.approx(lam0, rel=0.01)  # measured +0.4 %
    assert amp1 == pytest.approx(amp0, rel=0.01)  # measured -0.03 %


def test_gradient_wrt_damping_matches_finite_differences():
    scene = line()
    tip = rj.DynamicTip.from_numbers(scene, 0.03)
    layout = rj.layout_for(L_SIGMA, tip)
    g0 = float(tip.gamma_N_s_m)

    def amplitude(gamma):
        return rj.observables(rj.simulate(scene, rj.DynamicTip(gamma_N_s_m=gamma), layout=layout)).smooth_amplitude_nm

    value, grad = jax.value_and_grad(amplitude)(g0)
    assert np.isfinite(float(value)) and np.isfinite(float(grad))
    h = 0.01
    fd = (float(amplitude(g0 * (1 + h))) - float(amplitude(g0 * (1 - h)))) / (2 * h * g0)
    assert float(grad) < 0  # more damping, smaller ripples
    assert float(grad) == pytest.approx(fd, rel=0.02)  # measured: 3e-5 apart


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(gamma_N_s_m=0.0), "gamma_N_s_m"),
        (dict(gamma_N_s_m=float("nan")), "gamma_N_s_m"),
        (dict(gamma_N_s_m=1e-4, mass_kg=-1.0), "mass_kg"),
        (dict(gamma_N_s_m=1e-4, mass_kg=0.0), "mass_kg"),
        (dict(gamma_N_s_m=1e-4, ode_solver="euler"), "ode_solver"),
        (dict(gamma_N_s_m=1e-4, support_step=0.5), "support_step"),
        (dict(gamma_N_s_m=1e-4, deposits_per_step=0), "deposits_per_step"),
        (dict(gamma_N_s_m=1e-4, slip_speed=0.5), "slip_speed"),
    ],
)
def test_bad_input_names_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        rj.simulate(line(length_over_sigma=10.0), rj.DynamicTip(**kwargs))
