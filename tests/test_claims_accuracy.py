"""The documented accuracy numbers, each pinned at its stated precision against the converged NumPy reference.

Every error here is SIGNED: (JAX − reference) / reference must lie within MARGIN of the value the
the docs state (README.md's figure caption, docs/sections/python.md, the "One line" table of docs/sections/benchmarks.md, docs/sections/accuracy.md). A claim of
"−0.062 %" checked as |err| ≤ 0.07 % would pass a +0.12 % bias (the error would become +0.06 %);
pinned at its stated value ± 0.0015 % it fails either sign of a bias above 0.002 %.

The reference is tests/reference_numpy.py at its converged resolution (ds σ/200, dx σ/50;
session fixture ``converged_reference``), independent of the JAX code. Runs are deterministic
on one machine; float32 and float64 differ by ≤ 1e-5 on these lines (test_hard_cases), so
MARGIN leaves room for another CPU's rounding, not for a bias.
"""

import jax
import numpy as np
import pytest

import reference_numpy as ref
import rippljax as rj

#: Allowed deviation from a stated signed error, in % (rounding of the stated figure to
#: 0.001 % plus 0.001 % for float32 rounding on another CPU: 1e-5 relative, ten times what
#: float32 against float64 moves these lines).
MARGIN = 0.0005 + 0.001

FAST = rj.SmoothTracker(support_step=0.2, grid_step=0.4, newton_iterations=1)  # --accuracy fast
PRECISE = rj.SmoothTracker(support_step=0.02, grid_step=0.04, newton_iterations=2)  # --accuracy precise


def errors_pct(obs, expected):
    """Signed relative errors of λ and A in %, against the reference's observables."""
    return (100 * (float(obs.wavelength_nm) / expected["wavelength_nm"] - 1),
            100 * (float(obs.amplitude_nm) / expected["amplitude_nm"] - 1))


def assert_pinned(got_pct, stated_pct, margin=MARGIN, what=""):
    assert stated_pct - margin <= got_pct <= stated_pct + margin, (
        f"{what}: {got_pct:+.4f} % against the stated {stated_pct:+.4f} % ± {margin} %")


@pytest.fixture(scope="module")
def figure_3a_reference(converged_reference):
    _, expected = converged_reference(0.6)
    assert expected["rippled"]
    return expected


def test_headline_figure_3a_default(figure_3a_reference):
    """python.md: rj.simulate(rj.figure_3("a")): λ 232.035 nm (+0.003 % from converged), A 1.2669 nm (+0.026 %)."""
    with jax.enable_x64(False):  # the claim is the float32 default's
        obs = rj.observables(rj.simulate(rj.figure_3("a")))
    assert bool(obs.rippled) and obs.amplitude_nm.dtype == np.float32
    assert abs(float(obs.wavelength_nm) - 232.035) <= 0.0005 + 0.012  # the stated digits, + 5e-5 relative
    assert abs(float(obs.amplitude_nm) - 1.2669) <= 0.00005 + 0.00006
    lam, amp = errors_pct(obs, figure_3a_reference)
    assert_pinned(lam, +0.003, what="λ")
    assert_pinned(amp, +0.026, what="A")
    # and the converged reference itself is python.md's (232.027 nm, 1.2666 nm) and the paper's (231 nm, 1.3 nm)
    assert abs(figure_3a_reference["wavelength_nm"] - 232.027) <= 0.0005
    assert abs(figure_3a_reference["amplitude_nm"] - 1.2666) <= 0.00005
    assert figure_3a_reference["wavelength_nm"] == pytest.approx(231.0, rel=0.01)
    assert figure_3a_reference["amplitude_nm"] == pytest.approx(1.3, rel=0.05)


@pytest.mark.parametrize(
    "solver, lam_pct, amp_pct",
    [
        pytest.param(FAST, +0.001, -0.013, id="fast"),  # benchmarks.md, line table: --accuracy fast row
        pytest.param(rj.QuasistaticTracker(), -0.012, -0.002, id="quasistatic"),  # Δs σ/200, Δx σ/25 row
        # --accuracy precise in float32 (the presets table gives the worst of three regimes against the
        # quasistatic float64 reference; against the NumPy reference on figure 3(a) it measures
        # +0.0018 %, +0.0082 %)
        pytest.param(PRECISE, +0.0018, +0.0082, id="precise-float32"),
    ],
)
def test_preset_rows_on_figure_3a(figure_3a_reference, solver, lam_pct, amp_pct):
    with jax.enable_x64(False):
        obs = rj.observables(rj.simulate(rj.figure_3("a"), solver))
    lam, amp = errors_pct(obs, figure_3a_reference)
    assert_pinned(lam, lam_pct, what="λ")
    assert_pinned(amp, amp_pct, what="A")


@pytest.mark.parametrize(
    "Gamma, length_over_sigma, lam_pct, amp_pct, worst_claim_pct",
    [
        # README.md / accuracy.md presets table, default row (against bench_accuracy's quasistatic float64 reference):
        # near Γ_c 0.021 %, bumps 0.015 %. Against the NumPy reference: near Γ_c (Γ = 0.58, 200σ)
        # λ −0.0015 %, A +0.0070 %, inside the table's figure; bumps (Γ = 1.5, 400σ) +0.054 %, +0.055 %,
        # the table's figure plus the NumPy reference's own error on bumps (≈ 0.04 % low at dx σ/50)
        pytest.param(0.58, 200.0, -0.0015, +0.0070, 0.021, id="near-Gamma_c"),
        pytest.param(1.5, 400.0, +0.0544, +0.0552, 0.015 + 0.045, id="bumps"),
    ],
)
def test_default_in_the_other_regimes(converged_reference, Gamma, length_over_sigma, lam_pct, amp_pct,
                                      worst_claim_pct):
    _, expected = converged_reference(Gamma, length_over_sigma=length_over_sigma)
    scene = rj.make_scene(N0_J_s=Gamma * 1e-12, length_um=length_over_sigma * 50e-3)
    with jax.enable_x64(False):
        obs = rj.observables(rj.simulate(scene))
    lam, amp = errors_pct(obs, expected)
    assert max(abs(lam), abs(amp)) <= worst_claim_pct
    assert_pinned(lam, lam_pct, what="λ")
    assert_pinned(amp, amp_pct, what="A")


@pytest.mark.parametrize(
    "Gamma, default_pct, precise_pct",
    [
        # 3D pile-up law (α from eq. 4), the reference run with the same α: default (float32) and
        # precise (float64) errors of (λ, A) in %
        pytest.param(0.9, (+0.0047, +0.0159), (+0.0027, +0.0118), id="3d-0.9"),
        pytest.param(1.2, (+0.0077, +0.0105), (+0.0055, +0.0047), id="3d-1.2"),
    ],
)
def test_3d_pileup_against_the_reference_with_the_same_alpha(converged_reference, Gamma, default_pct, precise_pct):
    alpha = ref.alpha_3d()  # eq. (4) by quadrature, independent of the package's closed form
    assert rj.alpha_3d() == pytest.approx(alpha, rel=1e-12)
    run, expected = converged_reference(Gamma, alpha=alpha)
    assert run["alpha"] == alpha != 0.5 and expected["rippled"]
    scene = rj.make_scene(N0_J_s=Gamma * 1e-12, pileup="3d")
    for (lam_pct, amp_pct), solver, x64 in ((default_pct, rj.SmoothTracker(), False), (precise_pct, PRECISE, True)):
        with jax.enable_x64(x64):
            obs = rj.observables(rj.simulate(scene, solver))
        lam, amp = errors_pct(obs, expected)
        assert_pinned(lam, lam_pct, what=f"λ x64={x64}")
        assert_pinned(amp, amp_pct, what=f"A x64={x64}")
