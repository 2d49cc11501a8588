"""The viscoplastic indentation rate (docs/model.md section 8) against its closed forms.

The law: an exposure e(x, t) with ∂e/∂t = exp(−(x − x0)²/(2σ²)), and eq. (1)'s
rate scaled by r = exp(−e(x0, t)/τ), one factor for the whole kernel. Closed forms:

- a tip at rest indents N τ (1 − e^{−t/τ}) (1 − 2α e⁻²) (the kernel's centre depth);
- a tip sliding at constant speed over fresh material has e(x0) = √(π/2)·σ/v, so with
  the 3D pile-up law it leaves a groove (N/v)·σ√(2π)(1 − 2α)·exp(−√(π/2)·σ/(vτ)) deep
  (0.7575 nm at N = 100 nm/s, v = 10 µm/s, σ = 50 nm, τ = ∞);
- τ → ∞ is the paper's model, and a scene without τ is the paper's program.

Measured numbers (float64, default SmoothTracker Δs = Δx = σ/5 unless said) are in the
comments and in docs/sections/viscoplastic.md.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rippljax as rj
from rippljax.model import groups
from rippljax.solvers import smooth, tracking

SQRT_HALF_PI = math.sqrt(math.pi / 2)


# --------------------------------------------------------------------------- steady sliding
def _sliding_scene(tau_over_transit, **kw):
    # below the 3D onset (Γ_c ≈ 0.79): the tip slides continuously, the groove is flat
    sigma, v = 50.0, 10.0
    tau = None if tau_over_transit is None else tau_over_transit * sigma / (v * 1e3)
    return rj.make_scene(sigma_nm=sigma, N_nm_s=100.0, v_um_s=v, k_N_m=2.0,
                         N0_J_s=groups.n0_for_gamma(0.3, 2.0, sigma, v), pileup="3d", length_um=5.0,
                         indentation_tau_s=tau, **kw)


def _groove_depth(sim):
    x = sim.x_nm
    steady = (x > 1000.0) & (x < 4000.0)
    return -jnp.sum(jnp.where(steady, sim.height_nm, 0.0)) / jnp.sum(steady)


def _groove_closed_form(tau_over_transit):
    base = (100.0 * 50.0 / 1e4) * math.sqrt(2 * math.pi) * (1 - 2 * rj.alpha_3d())
    r = 1.0 if tau_over_transit is None else math.exp(-SQRT_HALF_PI / tau_over_transit)
    return base * r


def test_groove_closed_form_numbers():
    assert _groove_closed_form(None) == pytest.approx(0.7575, abs=5e-5)
    # vτ/σ = 1: r = exp(−√(π/2)) = 0.2856, a 71 % reduction
    assert _groove_closed_form(1.0) / _groove_closed_form(None) == pytest.approx(0.2856, abs=5e-5)
    # v = 10 µm/s, τ = 5 s, σ = 50 nm: vτ/σ = 1000, r = 0.9987
    assert math.exp(-SQRT_HALF_PI / groups.tau_over_transit(5.0, 10.0, 50.0)) == pytest.approx(0.9987, abs=5e-5)


@pytest.mark.parametrize("tau_over_transit", [None, 10.0, 1.0, 0.3])
def test_steady_sliding_groove_depth(tau_over_transit):
    # measured at Δs σ/5: relative errors -6e-8 (τ = ∞), 1.7e-6 (vτ/σ = 10), 8.9e-6 (1), 2.0e-6 (0.3)
    with jax.enable_x64(True):
        sim = rj.simulate(_sliding_scene(tau_over_transit))
        assert int(sim.slips.count) == 0
        x, h = np.asarray(sim.x_nm), np.asarray(sim.height_nm)
        steady = (x > 1000.0) & (x < 4000.0)
        expected = _groove_closed_form(tau_over_transit)
        assert float(_groove_depth(sim)) == pytest.approx(expected, rel=5e-5)
        assert np.ptp(h[steady]) < 1e-4 * expected  # flat (the start-up oscillation has decayed to 1e-5)


# --------------------------------------------------------------------------- a tip at rest
#: figure 7's time constant; the line 0.25 µm at 0.025 µm/s takes T = 10 s. k = 1e-3 N/m
#: makes Γ = 8e5: the pit holds the tip within 1e-3 nm of its start the whole time.
DWELL = dict(sigma_nm=50.0, N_nm_s=95.0, v_um_s=0.025, k_N_m=1e-3, N0_J_s=1e-12, length_um=0.25)
DWELL_T = 10.0


def _dwell_depth(tau, solver, **kw):
    sim = rj.simulate(rj.make_scene(indentation_tau_s=tau, trajectory=True, **DWELL, **kw), solver)
    # the grid step σ/20 puts a node at x = 0, the pit's centre
    return float(-np.interp(0.0, np.asarray(sim.x_nm), np.asarray(sim.height_nm))), sim


def test_tip_at_rest_approaches_n_tau_exponentially():
    """Figure 7: the depth under a suddenly applied load grows at an exponentially decreasing rate."""
    centre = 1.0 - 2.0 * 0.5 * math.exp(-2.0)  # the 1D kernel's centre depth, 1 − 2αe⁻²
    with jax.enable_x64(True):
        solver = rj.SmoothTracker(grid_step=0.05)
        for tau in (1.0, 2.5, 5.0, 10.0, 50.0):  # T/τ = 10 … 0.2, one compile (τ is a leaf)
            depth, sim = _dwell_depth(tau, solver)
            expected = DWELL["N_nm_s"] * tau * -math.expm1(-DWELL_T / tau) * centre
            # measured: relative error -3.7e-8 at every τ
            assert depth == pytest.approx(expected, rel=1e-6), tau
            assert float(np.max(np.abs(np.asarray(sim.tip_nm)))) < 5e-3  # nm: held at rest
        # τ = ∞: the constant rate's N T
        depth, _ = _dwell_depth(None, solver)
        assert depth == pytest.approx(DWELL["N_nm_s"] * DWELL_T * centre, rel=1e-6)


def test_tip_at_rest_converges_at_the_default_support_step():
    # the step-mean factor exp(−e0/τ̂)(1 − e^{−z})/z is exact at rest: Δs σ/5 against σ/50
    with jax.enable_x64(True):
        coarse, _ = _dwell_depth(5.0, rj.SmoothTracker(grid_step=0.05))
        fine, _ = _dwell_depth(5.0, rj.SmoothTracker(grid_step=0.05, support_step=0.02))
        assert coarse == pytest.approx(fine, rel=1e-6)


def test_exposure_output_and_carried_exposure():
    """Simulation.exposure_s is ∫exp(−(x − x0)²/2σ²)dt; a line started from an exposure indents less."""
    with jax.enable_x64(True):
        solver = rj.SmoothTracker(grid_step=0.05)
        tau = 5.0
        fresh, sim = _dwell_depth(tau, solver)
        x, e = np.asarray(sim.x_nm), np.asarray(sim.exposure_s)
        near = np.abs(x) < 150.0
        np.testing.assert_allclose(e[near], DWELL_T * np.exp(-0.5 * (x[near] / 50.0) ** 2), rtol=1e-4, atol=1e-9)
        # carried: a uniform earlier exposure of τ·c scales the whole new pit by e^{−c}
        c = 0.7
        grid = np.linspace(-2000.0, 2000.0, 9)
        carried, _ = _dwell_depth(tau, solver, initial_exposure=(grid, np.full(9, c * tau)))
        assert carried == pytest.approx(fresh * math.exp(-c), rel=1e-6)
        assert rj.simulate(rj.figure_3("a", length_um=1.0)).exposure_s is None
        with pytest.raises(ValueError, match="initial_exposure"):
            rj.validate_scene(rj.figure_3("a", initial_exposure=(grid, np.zeros(9))))
        with pytest.raises(ValueError, match="initial_exposure: time_s must not be negative"):
            rj.validate_scene(rj.figure_3("a", indentation_tau_s=1.0, initial_exposure=(grid, -np.ones(9))))


# --------------------------------------------------------------------------- slow, stick-slip
@pytest.mark.slow
def test_small_tau_over_transit_converges_at_the_default_step():
    """vτ/σ = 0.01, twenty times below the support step: the saturated stick-slip of low velocities.

    Converged (Δs σ/500): λ/σ = 6.08024, A·v/(Nσ) = 0.00713359. At Δs σ/5 the step-mean
    factor and the rate-weighted deposit point give +0.011 %, −0.011 % (with the deposit at
    the ride's uniform mean: +0.52 %, −0.60 %).
    """
    with jax.enable_x64(True):
        sigma, v, k = 50.0, 1.0, 2.0
        scene = rj.make_scene(sigma_nm=sigma, N_nm_s=100.0, v_um_s=v, k_N_m=k, length_um=25.0,
                              N0_J_s=groups.n0_for_gamma(560.0, k, sigma, v), indentation_tau_s=0.01 * sigma / (v * 1e3))
        obs = rj.observables(rj.simulate(scene))
        assert float(obs.wavelength_nm) / sigma == pytest.approx(6.08024, rel=1e-3)
        assert float(obs.amplitude_nm) / float(scene.height_scale_nm) == pytest.approx(0.00713359, rel=1e-3)


# --------------------------------------------------------------------------- τ → ∞, τ = None
def test_large_tau_approaches_the_base_model():
    with jax.enable_x64(True):
        base = rj.observables(rj.simulate(rj.figure_3("a")))
        gaps = []
        for tau in (1.0, 10.0, 100.0, 1e6):  # vτ/σ = 200 … 2e8
            obs = rj.observables(rj.simulate(rj.figure_3("a", indentation_tau_s=tau)))
            gaps.append(abs(float(obs.smooth_amplitude_nm) / float(base.smooth_amplitude_nm) - 1.0))
            assert int(obs.n_slips) == int(base.n_slips) or tau < 10.0
        # the effect falls as 1/τ: each decade a decade smaller, and nothing left at τ = 1e6 s
        assert gaps[1] < 0.2 * gaps[0] and gaps[2] < 0.2 * gaps[1]
        assert gaps[3] < 1e-6
        obs = rj.observables(rj.simulate(rj.figure_3("a", indentation_tau_s=1e6)))
        assert float(obs.wavelength_nm) == pytest.approx(float(base.wavelength_nm), rel=1e-6)
        assert float(obs.amplitude_nm) == pytest.approx(float(base.amplitude_nm), rel=1e-6)


def _stub_tau_hooks(monkeypatch):
    """Every viscoplastic hook of the trackers replaced by the constant rate's no-op."""
    monkeypatch.setattr(tracking, "rate_factor", lambda *a, **k: None)
    monkeypatch.setattr(tracking, "rate_weighted_point", lambda line, f, tip, x, ride: x)
    monkeypatch.setattr(tracking, "final_exposure", lambda state: None)


@pytest.mark.parametrize("solver", [rj.SmoothTracker(), rj.QuasistaticTracker(support_step=0.02)],
                         ids=["smooth", "quasistatic"])
def test_scene_without_tau_is_the_constant_rate_program(solver, monkeypatch):
    """No τ: the same compiled program as with every τ hook removed, no exposure state, bit-identical heights."""
    scene = rj.figure_3("a", length_um=3.0)
    layout = rj.layout_for(scene.length_over_sigma, solver)

    def lowered():
        return jax.jit(lambda sc: rj.simulate(sc, solver, layout=layout)).lower(scene)

    text = lowered().as_text()
    heights = np.asarray(rj.simulate(scene, solver).height_nm)
    state = jax.eval_shape(lambda sc: solver.init(rj.simulation.line_of(sc, layout), layout), scene)
    assert state.exposure is None and state.exposure_window is None
    out = lowered().compile().memory_analysis().output_size_in_bytes
    itemsize = np.dtype(jnp.result_type(float)).itemsize
    assert out < 4 * layout.n_nodes * itemsize  # x and h, a few scalars: no exposure output
    with_tau = jax.jit(lambda sc: rj.simulate(sc, solver, layout=layout)).lower(
        scene.replace(indentation_tau_s=5.0)).compile().memory_analysis().output_size_in_bytes
    assert with_tau >= out + layout.n_nodes * itemsize  # the exposure e(x) comes out with τ
    _stub_tau_hooks(monkeypatch)
    assert lowered().as_text() == text
    stubbed = np.asarray(jax.jit(lambda sc: rj.simulate(sc, solver, layout=layout))(scene).height_nm)
    assert np.array_equal(stubbed, heights)


# --------------------------------------------------------------------------- gradients in ln τ
def _ad_and_fd(scene, fn, solver=None, steps=(1e-2, 3e-3, 1e-3)):
    solver = rj.SmoothTracker() if solver is None else solver
    layout = rj.layout_for(scene.length_over_sigma, solver)

    def f(log_tau):
        return fn(rj.simulate(scene.replace(indentation_tau_s=jnp.exp(log_tau)), solver, layout=layout, throw=False))

    x0 = math.log(float(scene.indentation_tau_s))
    value, ad = jax.jit(jax.value_and_grad(f))(x0)
    forward = jax.jit(f)
    fd = [(float(forward(x0 + h)) - float(forward(x0 - h))) / (2 * h) for h in steps]
    return float(value), float(ad), fd


def test_gradient_in_log_tau_steady_sliding_closed_form():
    # d depth/d ln τ = depth·√(π/2)·σ/(vτ): at vτ/σ = 1, 1.253314 × 0.216316 = 0.271111; AD 0.271114
    with jax.enable_x64(True):
        value, ad, fd = _ad_and_fd(_sliding_scene(1.0), _groove_depth, steps=(1e-3,))
        assert ad == pytest.approx(SQRT_HALF_PI * _groove_closed_form(1.0), rel=1e-4)
        assert ad == pytest.approx(fd[0], rel=1e-4)


def test_gradient_in_log_tau_at_rest_closed_form():
    # depth D = N c τ(1 − e^{−T/τ}): dD/d ln τ = N c (τ(1 − e^{−T/τ}) − T e^{−T/τ}); at T = τ = 10 s,
    # N = 95 nm/s: 82.14 × 2.6424 = 217.06
    with jax.enable_x64(True):
        scene = rj.make_scene(indentation_tau_s=10.0, **DWELL)
        c = DWELL["N_nm_s"] * (1.0 - math.exp(-2.0))
        tau = 10.0
        expected = c * (tau * -math.expm1(-DWELL_T / tau) - DWELL_T * math.exp(-DWELL_T / tau))
        _, ad, fd = _ad_and_fd(scene, lambda sim: -jnp.min(sim.height_nm), rj.SmoothTracker(grid_step=0.05),
                               steps=(1e-3,))
        assert ad == pytest.approx(expected, rel=1e-5)
        assert ad == pytest.approx(fd[0], rel=1e-5)


@pytest.mark.slow
def test_gradient_in_log_tau_of_saturated_ripples():
    """v = 1 µm/s, τ = 0.05 s (vτ/σ = 1, Γ = 5.6: ripples only because the rate decays).

    Measured (float64): dλ/d ln τ AD 245.80 nm, FD 245.77 / 245.80 / 245.80 (steps 1e-2, 3e-3,
    1e-3); dA/d ln τ AD 1.02203 nm, FD 1.02298 / 1.02168 / 1.02185.
    """
    with jax.enable_x64(True):
        scene = rj.make_scene(N_nm_s=95.0, N0_J_s=0.56e-12, v_um_s=1.0, indentation_tau_s=0.05)
        for fn, spread in ((lambda sim: rj.observables(sim).smooth_wavelength_nm, 0.005),
                           (lambda sim: rj.observables(sim).smooth_amplitude_nm, 0.01)):
            _, ad, fd = _ad_and_fd(scene, fn)
            assert max(fd) - min(fd) < spread * abs(fd[-1])  # FD converged
            assert ad == pytest.approx(fd[-1], rel=0.01)


# --------------------------------------------------------------------------- batches and sweeps
def test_batch_key_holds_tau_over_transit():
    scene = rj.figure_3("a", length_um=3.0, indentation_tau_s=0.05)
    from rippljax.batch import run_lines

    Gamma = np.array([0.6, 0.6, 0.6, 0.7])
    out = run_lines(scene, Gamma, np.full(4, 60.0), tau_over_transit=np.array([10.0, 10.0, 1.0, 10.0]))
    assert out["n_simulated"] == 3  # (0.6, 10) twice is one line; vτ/σ = 1 is another
    assert out["amplitude_scaled"][0] == out["amplitude_scaled"][1]
    assert out["amplitude_scaled"][2] != out["amplitude_scaled"][0]


def test_sweep_over_velocity_moves_tau_over_transit_with_v():
    scene = rj.figure_3("a", length_um=3.0, indentation_tau_s=0.02)
    v = np.array([5.0, 10.0])
    result = rj.sweep(scene, {"v_um_s": v})
    for i, vi in enumerate(v):
        direct = rj.observables(rj.simulate(scene.replace(v_um_s=float(vi))))
        assert float(result.observables.amplitude_nm[i]) == pytest.approx(float(direct.amplitude_nm), rel=1e-4)  # float32, batch vs direct
    # τ as a sweep axis (only with a τ in the scene)
    result = rj.sweep(scene, {"indentation_tau_s": [0.02, 0.2]})
    assert result.n_simulated == 2
    with pytest.raises(ValueError, match="cannot be swept"):
        rj.sweep(rj.figure_3("a", length_um=3.0), {"indentation_tau_s": [0.02, 0.2]})


def test_validate_tau():
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="indentation_tau_s: must be a positive number of seconds"):
            rj.validate_scene(rj.figure_3("a", indentation_tau_s=bad))
    with pytest.raises(ValueError, match="indentation_tau_s: 1e-300 s is outside"):
        rj.validate_scene(rj.figure_3("a", indentation_tau_s=1e-300))
    with pytest.raises(ValueError, match="dynamic tip has no viscoplastic rate"):
        rj.simulate(rj.figure_3("a", length_um=1.0, indentation_tau_s=1.0), rj.DynamicTip(gamma_N_s_m=1e-4))


def test_cli_tau(tmp_path, capsys):
    from rippljax.cli.main import main

    assert main(["simulate", "--tau", "5", "--length", "2", "--json"]) == 0
    import json

    record = json.loads(capsys.readouterr().out)
    assert record["inputs"]["indentation_tau_s"] == 5.0
    assert record["inputs"]["tau_over_transit"] == pytest.approx(1000.0)
    for args, message in ((["--tau", "-1"], "--tau: must be a positive number of seconds"),
                          (["--tau", "0"], "--tau: must be a positive number of seconds"),
                          (["--tau", "1e-300"], "--tau: 1e-300 s is outside"),
                          (["--tau", "1", "--tau", "2"], "--tau: given more than once"),
                          (["--tau", "1", "--solver", "dynamic", "--damping", "1e-4"], "--tau: the dynamic tip")):
        with pytest.raises(SystemExit) as exit_info:
            code = main(["simulate", "--length", "2", *args])
            raise SystemExit(code)
        assert exit_info.value.code == 2
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err
