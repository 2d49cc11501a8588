"""Hard cases stay numerically stable, mostly through ``rippljax simulate --json``.

What is "physically right" comes from the dimensionless form (docs/model.md section 2):
λ/σ and A·v/(Nσ) depend on Γ = N0/(kσv) and L/σ alone, so an extreme N, v, k or σ
is checked *exactly* against the cheap figure-3(a) line with the same Γ and L/σ,
scaled (λ by σ, heights by Nσ/v); the edges of the regimes (Γ_c, Γ_u, permanent
stick) are checked against the independent NumPy reference in
``tests/reference_numpy.py``. Every line here is 200σ (the figure-3(a) layout,
compiled once for the whole suite), 20σ or 2000σ (the 100 µm line), so the file
compiles few programs.

At the figure-3 values (σ = 50 nm, k = 2 N/m, v = 10 µm/s) kσv = 1e-12 J/s, so
``--N0 {Γ}e-12`` sets Γ directly.
"""

from __future__ import annotations

import contextlib
import io
import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import reference_numpy as ref
import rippljax as rj
from rippljax.cli import main

SIGMA, N, V, K = 50.0, 100.0, 10.0, 2.0
#: the numeric Γ_c of a 200σ line (sweeps.md: 0.5555 on 200σ, 0.5552 on 400σ)
GAMMA_C_200 = 0.5555
NUMERIC = ("wavelength_nm", "amplitude_nm", "max_height_nm", "Gamma", "smooth_wavelength_nm", "smooth_amplitude_nm")


@pytest.fixture
def restore_x64():
    """``simulate --x64`` switches float64 on process-wide; switch it back after the test."""
    before = bool(jax.config.jax_enable_x64)
    yield
    jax.config.update("jax_enable_x64", before)


def simulate_json(*args: str) -> dict:
    """``rippljax simulate --json ARGS`` in this process (shares the jit cache with the other tests)."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["simulate", "--json", *args])
    assert code == 0, args
    record = json.loads(out.getvalue())
    assert_honest(record, args)
    return record


def assert_honest(record: dict, args=()) -> None:
    """Finite numbers, null wavelength exactly when there are no ripples, non-negative A and λ."""
    for key in NUMERIC:
        value = record[key]
        if key in ("wavelength_nm", "smooth_wavelength_nm") and not record["rippled"]:
            assert value is None, (key, args)
            continue
        assert value is not None and math.isfinite(value), (key, value, args)
    assert record["amplitude_nm"] >= 0.0, args
    if record["rippled"]:
        assert record["wavelength_nm"] > 0.0 and record["n_slips"] >= 2, args


def gamma_flag(gamma: float) -> list[str]:
    return ["--N0", f"{gamma:.6g}e-12"]


@pytest.fixture(scope="module")
def fig3a():
    return simulate_json()


def reference(gamma, length_over_sigma=200.0, N_nm_s=N, sigma_nm=SIGMA, v_um_s=V):
    run = ref.simulate_reference(gamma, length_over_sigma=length_over_sigma, dx=1 / 25, ds=1 / 50)
    return run, ref.observables(run, N_nm_s, sigma_nm, v_um_s)


# ---------------------------------------------------------------------------
# the lower edge: Γ_c ± 1 %
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("factor", [0.99, 1.01])
def test_lower_critical_gamma_plus_minus_one_percent(factor):
    gamma = factor * GAMMA_C_200
    got = simulate_json(*gamma_flag(gamma))
    _, expected = reference(gamma)
    assert got["rippled"] == expected["rippled"] == (factor > 1)
    if factor > 1:
        # just above the edge the ripples are at their shortest, λ_c ≈ 4.4σ
        assert got["wavelength_nm"] == pytest.approx(expected["wavelength_nm"], rel=5e-3)
        assert 4.2 * SIGMA < got["wavelength_nm"] < 4.7 * SIGMA
        assert got["amplitude_nm"] == pytest.approx(expected["amplitude_nm"], rel=1e-2)
    else:
        # no slip: the steady part holds only the decaying start transient of the sliding tip
        assert got["n_slips"] == expected["n_slips"] == 0
        assert got["amplitude_nm"] == pytest.approx(expected["amplitude_nm"], rel=3e-2)


# ---------------------------------------------------------------------------
# the upper edge Γ_u ≈ 2 and permanent stick
# ---------------------------------------------------------------------------
def test_upper_edge_finite_line_shows_no_ripples_sooner():
    # λ grows as (Γ_u - Γ)^-2: 3.7 µm at Γ = 1.7, ≈ 9 µm at 1.8. A 10 µm line has its
    # steady part 2-8 µm, so it shows bumps at 1.7 and none from ≈ 1.75 on, below Γ_u.
    bumps = simulate_json(*gamma_flag(1.7))
    assert bumps["rippled"] and bumps["wavelength_nm"] > 60 * SIGMA
    for gamma in (1.8, 0.99 * 2.0, 1.01 * 2.0):
        got = simulate_json(*gamma_flag(gamma))
        assert not got["rippled"] and got["wavelength_nm"] is None
        # at 1.8 the first slip comes after ≈ 9 µm, past the steady part; nearer Γ_u never
        assert got["n_slips"] <= (1 if gamma < 1.9 else 0)
        # the tip never left the start pit: the steady part is untouched, flat to rounding
        assert got["amplitude_nm"] <= 1e-6 * N * SIGMA / (V * 1e3) * 200


@pytest.mark.parametrize("gamma", [3.0, 60.0])
def test_permanent_stick_tip_lag_longer_than_the_line(gamma):
    got = simulate_json(*gamma_flag(gamma))
    assert not got["rippled"] and got["wavelength_nm"] is None and got["n_slips"] == 0
    # the trajectory (same static outputs as test_figure3's sliding case, so no new compile)
    scene = rj.make_scene(N0_J_s=gamma * 1e-12, trajectory=True)
    sim = rj.simulate(scene)
    tip = np.asarray(sim.tip_nm, float) / SIGMA
    support = np.asarray(sim.support_nm, float) / SIGMA
    h = np.asarray(sim.height_nm, float)
    assert np.all(np.isfinite(tip)) and np.all(np.isfinite(h))
    # the tip never slips: its lag grows with the support until the line ends
    lag = support - tip
    assert lag[-1] > 0.97 * 200 and np.all(np.diff(tip) > -1e-3)
    # a tip stuck for good digs a pit of at most the full-stick depth (Nσ/v)·|S(0)|·L/σ
    full_stick = N * SIGMA / (V * 1e3) * (1 - math.exp(-2.0)) * 200
    assert 0.9 * full_stick < -h.min() <= full_stick * (1 + 1e-4)
    # against the NumPy reference: where the tip ends and how deep the pit is
    run, _ = reference(gamma)
    assert tip[-1] == pytest.approx(run["tip"][-1], abs=0.02)
    ref_depth = N * SIGMA / (V * 1e3) * run["W"].min() / gamma
    assert h.min() == pytest.approx(ref_depth, rel=2e-3)


# ---------------------------------------------------------------------------
# extreme N, v, k, σ: exactly figure 3(a) scaled, or honest stick / sliding
# ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "flags, length_scale, height_scale",
    [
        (["--v", "0.1", "--N0", "0.006e-12"], 1.0, 100.0),  # v = 0.1 µm/s, Γ = 0.6: heights ∝ 1/v
        (["--v", "100", "--N0", "6e-12"], 1.0, 0.1),  # v = 100 µm/s
        (["--k", "0.05", "--N0", "0.015e-12"], 1.0, 1.0),  # (N0, k) → c(N0, k)
        (["--k", "50", "--N0", "15e-12"], 1.0, 1.0),
        (["--N", "1e4"], 1.0, 100.0),  # N = 1e4 nm/s at fixed N0: Γ unchanged, heights ∝ N
        (["--sigma", "5", "--length", "1", "--N0", "0.06e-12"], 0.1, 0.1),  # σ = 5 nm, L/σ = 200
        (["--sigma", "500", "--length", "100", "--N0", "6e-12"], 10.0, 10.0),  # σ = 500 nm, L/σ = 200
    ],
)
def test_extreme_parameters_are_figure_3a_scaled(flags, length_scale, height_scale, fig3a):
    got = simulate_json(*flags)
    assert got["Gamma"] == pytest.approx(0.6, rel=1e-6)
    assert got["rippled"] and got["n_slips"] == fig3a["n_slips"]
    for key in ("wavelength_nm", "smooth_wavelength_nm"):
        assert got[key] == pytest.approx(length_scale * fig3a[key], rel=1e-4), key
    for key in ("amplitude_nm", "max_height_nm", "smooth_amplitude_nm"):
        assert got[key] == pytest.approx(height_scale * fig3a[key], rel=1e-4), key


@pytest.mark.parametrize(
    "flags, gamma",
    [
        (["--v", "0.1"], 60.0),
        (["--v", "100"], 0.06),
        (["--k", "0.05"], 24.0),
        (["--k", "50"], 0.024),
        (["--N", "1e4", "--N0", "60e-12"], 60.0),  # N0 ∝ N (figure 3's U0/A): Γ = 60
        (["--sigma", "5", "--length", "1"], 6.0),
        (["--sigma", "500", "--length", "100"], 0.06),
    ],
)
def test_extreme_parameters_alone_stick_or_slide_honestly(flags, gamma):
    got = simulate_json(*flags)
    assert got["Gamma"] == pytest.approx(gamma, rel=1e-5)
    assert not got["rippled"] and got["wavelength_nm"] is None and got["n_slips"] == 0
    N_ = float(flags[flags.index("--N") + 1]) if "--N" in flags else N
    sigma = float(flags[flags.index("--sigma") + 1]) if "--sigma" in flags else SIGMA
    v = float(flags[flags.index("--v") + 1]) if "--v" in flags else V
    scale = N_ * sigma / (v * 1e3)  # Nσ/v
    if gamma < 0.5:
        # steady sliding with α = 1/2 leaves a flat surface (test_figure3: the lag Γ(1 - e⁻²))
        assert got["amplitude_nm"] < 1e-4 * scale
    else:
        # permanent stick: the steady part is never touched; flat to float32 rounding of a
        # pit (Nσ/v)·(1 - e⁻²)·L/σ deep
        assert got["amplitude_nm"] <= 1e-6 * scale * 200
        assert abs(got["max_height_nm"]) <= 1e-5 * scale * 200


def test_sigma_500nm_on_a_10um_line_is_short_but_right():
    # L/σ = 20: a steady part of 12σ holds two or three slips, still in the start
    # transient, so λ is read as the solver does, from the landing points ('slip_to')
    got = simulate_json("--sigma", "500", "--N0", "6e-12")
    run, expected = reference(0.6, length_over_sigma=20.0, sigma_nm=500.0)
    assert got["rippled"] == expected["rippled"] is True
    landings = np.sort(run["slip_to"][(run["slip_to"] >= 4.0) & (run["slip_to"] <= 16.0)])
    assert got["wavelength_nm"] == pytest.approx(500.0 * np.mean(np.diff(landings)), rel=1e-2)
    assert got["amplitude_nm"] == pytest.approx(expected["amplitude_nm"], rel=2e-2)


# ---------------------------------------------------------------------------
# length: a 100 µm line (2000σ, 10⁵ support steps; ≈ 1 s warm, 3 s compile on 2 cores)
# ---------------------------------------------------------------------------
def test_100um_line_window_follows_the_tip(fig3a):
    got = simulate_json("--length", "100")
    # the window travels 2000σ with the tip: the same ripples as on 10 µm, 10× as many
    assert got["wavelength_nm"] == pytest.approx(fig3a["wavelength_nm"], rel=2e-3)
    assert got["amplitude_nm"] == pytest.approx(fig3a["amplitude_nm"], rel=2e-3)
    assert abs(got["n_slips"] - 10 * fig3a["n_slips"]) <= 10
    # σ = 5 nm on a 10 µm line is the same 2000σ layout, at Γ = 6: permanent stick
    stick = simulate_json("--sigma", "5")
    assert not stick["rippled"] and stick["wavelength_nm"] is None


def test_100um_line_bumps_near_the_upper_edge():
    # Γ = 1.8: λ ≈ 9 µm (docs/model.md section 3) does fit a 100 µm line; reference on 1000σ
    got = simulate_json("--length", "100", *gamma_flag(1.8))
    _, expected = reference(1.8, length_over_sigma=1000.0)
    assert got["rippled"] and expected["rippled"]
    assert got["wavelength_nm"] == pytest.approx(expected["wavelength_nm"], rel=2e-2)
    assert got["amplitude_nm"] == pytest.approx(expected["amplitude_nm"], rel=2e-2)


# ---------------------------------------------------------------------------
# float32 against float64, away from the critical edges
# ---------------------------------------------------------------------------
X64_CASES = [
    [],
    gamma_flag(0.58),
    gamma_flag(0.9),
    gamma_flag(1.5),
    gamma_flag(1.7),
    ["--length", "100"],
]


def test_float32_against_float64(restore_x64):
    single = [simulate_json(*flags) for flags in X64_CASES]
    double = [simulate_json("--x64", *flags) for flags in X64_CASES]
    for flags, a, b in zip(X64_CASES, single, double):
        assert a["rippled"] and b["rippled"], flags
        assert b["inputs"]["x64"] and not a["inputs"]["x64"]
        # accuracy.md (hard cases): "float32 against float64 within 2e-5"; measured ≤ 7e-6 (A on the 100 µm line),
        # ≤ 3.2e-6 elsewhere
        for key in ("wavelength_nm", "amplitude_nm", "smooth_wavelength_nm", "smooth_amplitude_nm"):
            assert a[key] == pytest.approx(b[key], rel=2e-5), (flags, key)


# ---------------------------------------------------------------------------
# clear errors instead of silent truncation
# ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "args, flag, words",
    [
        (["--length", "50000"], "--length", "--grid-step"),  # 5e6 nodes at σ/5: too long for the grid limit
        (["--grid-step", "0.001"], "--length", "--grid-step"),
        (["--support-step", "11"], "--support-step", "too coarse"),  # > σ/5
        (["--grid-step", "21"], "--grid-step", "too coarse"),  # > 0.4σ
    ],
)
def test_too_large_or_too_coarse_is_a_clear_error(args, flag, words, capsys):
    assert main(["simulate", "--json", *args]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    err = captured.err.strip()
    assert len(err.splitlines()) == 1 and flag in err and words in err


def test_line_without_a_steady_part_is_a_clear_error(capsys):
    code = main(["simulate", "--json", "--length", "0.001"])
    err = capsys.readouterr().err
    assert code == 2 and "--length" in err


# ---------------------------------------------------------------------------
# gradients: finite in every case, and exact where the symmetries make them exact
# ---------------------------------------------------------------------------
FIELDS = ("sigma_nm", "N_nm_s", "N0_J_s", "k_N_m", "v_um_s", "length_um", "alpha")
GRADIENT_CASES = {
    "Gamma_c-1%": dict(N0_J_s=0.99 * GAMMA_C_200 * 1e-12),
    "Gamma_c+1%": dict(N0_J_s=1.01 * GAMMA_C_200 * 1e-12),
    "figure 3(a)": dict(),
    "bumps 1.7": dict(N0_J_s=1.7e-12),
    "edge 1.98": dict(N0_J_s=1.98e-12),
    "stick 3": dict(N0_J_s=3e-12),
    "v 0.1": dict(v_um_s=0.1),
    "v 100": dict(v_um_s=100.0),
    "k 0.05": dict(k_N_m=0.05),
    "k 50": dict(k_N_m=50.0),
    "N 1e4": dict(N_nm_s=1e4),
    "N 0": dict(N_nm_s=0.0),
    "N0 0": dict(N0_J_s=0.0),
    "sigma 5": dict(sigma_nm=5.0, length_um=1.0, N0_J_s=0.06e-12),
    "sigma 500": dict(sigma_nm=500.0, length_um=100.0),
}


@pytest.fixture(scope="module")
def gradient_200():
    solver = rj.SmoothTracker()
    layout = rj.layout_for(200.0, solver)

    def smooth(scene):
        obs = rj.observables(rj.simulate(scene, solver, layout=layout))
        # NaN or inf in any one gradient survives the sum, so one backward pass checks all
        total = obs.smooth_amplitude_nm + obs.amplitude_nm + jnp.where(obs.rippled, obs.smooth_wavelength_nm, 0.0)
        return total, (obs.smooth_amplitude_nm + obs.amplitude_nm)

    return jax.jit(jax.grad(smooth, has_aux=True))


@pytest.mark.parametrize("name", list(GRADIENT_CASES))
def test_gradients_finite_and_symmetric(name, gradient_200):
    scene = rj.make_scene(**GRADIENT_CASES[name])
    scene = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), scene)
    grad, heights = gradient_200(scene)
    g = {f: float(getattr(grad, f)) for f in FIELDS}
    assert all(math.isfinite(x) for x in g.values()), (name, g)
    p = {f: float(getattr(scene, f)) for f in FIELDS}
    # (N0, k) → c(N0, k) and (N, N0, v) → c(N, N0, v) change nothing: Euler's relations
    for terms in (("N0_J_s", "k_N_m"), ("N_nm_s", "N0_J_s", "v_um_s")):
        parts = [p[f] * g[f] for f in terms]
        assert abs(sum(parts)) <= 1e-3 * sum(abs(x) for x in parts) + 1e-6, (name, terms, parts)
    # heights are linear in N: N ∂(A + A_smooth)/∂N = A + A_smooth (λ does not depend on N)
    if p["N_nm_s"] > 0:
        assert p["N_nm_s"] * g["N_nm_s"] == pytest.approx(float(heights), rel=1e-4, abs=1e-6)


def test_vmap_of_grad_with_a_batched_line_length_is_finite():
    solver = rj.SmoothTracker()
    layout = rj.layout_for(60.0, solver)
    base = rj.make_scene(length_um=3.0)

    def amplitude(N0, length_um):
        scene = base.replace(N0_J_s=N0, length_um=length_um)
        return rj.observables(rj.simulate(scene, solver, layout=layout)).smooth_amplitude_nm

    one = float(jax.grad(amplitude)(jnp.float32(0.6e-12), jnp.float32(3.0)))
    assert math.isfinite(one)
    batched = jax.vmap(jax.grad(amplitude))(jnp.full(2, 0.6e-12, jnp.float32), jnp.full(2, 3.0, jnp.float32))
    assert np.all(np.isfinite(np.asarray(batched)))
    # float32: moving the inputs by 1-2 ulp moves this gradient by 1.6e-4 (batched and unbatched: 4.4e-5 apart)
    np.testing.assert_allclose(np.asarray(batched), one, rtol=1e-3)


def test_a_line_that_runs_out_of_spare_steps_says_so():
    """Each slipping step ends at the slip, so the scan holds spare steps; without them the line ends short."""
    solver = rj.SmoothTracker(support_step=0.2, grid_step=0.4, newton_iterations=2)
    scene = rj.make_scene(length_um=2.0)  # 40σ of figure 3(a): 8 slips
    layout = rj.layout_for(40.0, solver)
    assert layout.n_steps > layout.n_support_steps
    sim = rj.simulate(scene, solver, layout=layout)
    assert bool(sim.complete) and int(rj.observables(sim).n_slips) >= 5
    no_spares = layout._replace(n_steps=layout.n_support_steps)
    assert not bool(rj.simulate(scene, solver, layout=no_spares, throw=False).complete)
    with pytest.raises(ValueError, match="length_um: .*ended short"):
        rj.simulate(scene, solver, layout=no_spares)
