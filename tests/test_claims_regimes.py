"""Γ_c, Γ_b, Γ_u and the critical value: the README/sweeps table pinned, through rj.regime_bounds and the
``rippljax regimes --json`` / ``rippljax critical --json`` commands, and against independent oracles.

README "Sweeps, critical values, regimes" and docs/sections/sweeps.md (float32; Γ_c by the
critical-value tracker, Δs 0.05σ, on 400σ; Γ_b, Γ_u by the default tracker):

| quantity | 1D | 3D |
| Γ_c | 0.5556 | 0.7933 |
| criterion 1/S''(0) | 0.7112 | 0.8616 |
| Γ_b | 1.199 | 1.410 |
| Γ_u | 1.996 ± 0.004 | 2.40 ± 0.006 |
| k_c (N0 0.56e-12, σ 50 nm, v 10 µm/s, 10 µm) | 2.016 numeric, 1.575 criterion | |

Oracles: the criterion in closed form 1/(1 + 6αe⁻²) with α from eq. (4) by quadrature
(tests/reference_numpy.alpha_3d); Γ_c bisected with the NumPy reference (both pile-up laws, same
400σ line); λ of the NumPy reference at Γ_b against the trace width found from the reference's
kernel by root finding. Γ_u has no independent check here (λ near the edge needs lines of
thousands of σ); it is pinned to the stated digits and DESIGN.md's ≈ 2.0.

regime_bounds runs ≈ 90 lines; it is called once per law (≈ 27 s 1D, 18 s 3D on 2 cores) and the
command reuses its compiled programs.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os

import numpy as np
import pytest
from scipy.optimize import brentq

import reference_numpy as ref
import rippljax as rj
from rippljax.cli import main

LAWS = ("1d", "3d")
#: the README/sweeps table
STATED = {
    "1d": dict(Gamma_c=0.5556, criterion=0.7112, Gamma_b=1.199, Gamma_u=1.996, Gamma_u_err=0.004, width=9.70),
    "3d": dict(Gamma_c=0.7933, criterion=0.8616, Gamma_b=1.410, Gamma_u=2.40, Gamma_u_err=0.006, width=8.93),
}
#: a little float32 room beyond the printed digits (the bracket is cut on fixed Γ grids, so the values
#: are reproducible on one machine; another CPU's rounding can move a bracket only at a line on the edge)
EXTRA = 1e-4
#: reference resolution for the bisections (ds σ/50, dx σ/25: ≈ 1 s per 400σ line; halving both moves
#: the 1D Γ_c by −0.03 %, the 3D one by −0.04 %)
REF_DS, REF_DX = 1 / 50, 1 / 25
REGIME_LINE = 400.0  # σ, the line regime_bounds brackets Γ_c on


def alpha_of(law):
    return 0.5 if law == "1d" else ref.alpha_3d()


@contextlib.contextmanager
def keep_xla_flags():
    """The batched commands set XLA_FLAGS for a fresh JAX (no effect in this process); leave it as it was."""
    before = os.environ.get("XLA_FLAGS")
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("XLA_FLAGS", None)
        else:
            os.environ["XLA_FLAGS"] = before


def command_json(*argv):
    out = io.StringIO()
    with keep_xla_flags(), contextlib.redirect_stdout(out):
        code = main(list(argv))
    assert code == 0, argv
    return json.loads(out.getvalue())


@pytest.fixture(scope="module")
def bounds():
    """rj.regime_bounds once per law, shared by the tests of this module."""
    cache = {}

    def get(law):
        if law not in cache:
            cache[law] = rj.regime_bounds(rj.make_scene(pileup=law))
        return cache[law]

    return get


def reference_rippled(Gamma, alpha, length_over_sigma):
    run = ref.simulate_reference(Gamma, alpha=alpha, length_over_sigma=length_over_sigma, dx=REF_DX, ds=REF_DS)
    return ref.observables(run, 100.0, 50.0, 10.0)["rippled"]


def reference_gamma_c(alpha, length_over_sigma, lo, hi, halvings=2):
    """Bisect the NumPy reference's onset in [lo, hi]: no ripples at lo, ripples at hi (asserted)."""
    assert not reference_rippled(lo, alpha, length_over_sigma), lo
    assert reference_rippled(hi, alpha, length_over_sigma), hi
    for _ in range(halvings):
        mid = 0.5 * (lo + hi)
        if reference_rippled(mid, alpha, length_over_sigma):
            hi = mid
        else:
            lo = mid
    return lo, hi


def bracket_around(Gamma, offset_pct, half_width=6e-4):
    """[lo, hi] around the reference onset that the measured offset predicts, ±half_width relative:
    asserting no ripples at lo and ripples at hi already pins the offset to ±0.06 %; two halvings
    then cut the bracket to 0.03 %."""
    centre = Gamma / (1 + offset_pct / 100)
    return centre * (1 - half_width), centre * (1 + half_width)


#: (JAX Γ_c) / (NumPy reference Γ_c) − 1 on 400σ, measured (%): 1D +0.239 (reference 0.55428; at
#: ds σ/100, dx σ/50 it is 0.55413, +0.27 %), 3D −0.006 (reference 0.79336; finer: 0.79306, +0.03 %)
GAMMA_C_OFFSET_PCT = {"1d": +0.239, "3d": -0.006}


@pytest.fixture(scope="module")
def reference_onset(bounds):
    """Γ_c of the NumPy reference on the regime line, bisected around the package's value."""
    cache = {}

    def get(law):
        if law not in cache:
            lo, hi = bracket_around(bounds(law).Gamma_c, GAMMA_C_OFFSET_PCT[law])
            cache[law] = reference_gamma_c(alpha_of(law), REGIME_LINE, lo, hi)
        return cache[law]

    return get


def trace_width_of_kernel(alpha, fraction=0.01):
    """Width (σ) where |S| exceeds 1 % of its peak |S(0)|, from the reference's kernel by root finding."""
    peak = abs(float(ref.kernel(0.0, alpha)))
    u = np.linspace(0.0, 12.0, 12001)
    inside = np.nonzero(np.abs(ref.kernel(u, alpha)) >= fraction * peak)[0][-1]
    f = lambda x: abs(float(ref.kernel(x, alpha))) - fraction * peak  # noqa: E731
    return 2.0 * brentq(f, u[inside], u[inside + 1], xtol=1e-13)


@pytest.mark.parametrize("law", LAWS)
def test_regime_bounds_as_stated(bounds, law):
    b = bounds(law)
    s = STATED[law]
    alpha = alpha_of(law)
    assert b.alpha == pytest.approx(alpha, rel=1e-12)
    # printed digits: half a unit of the last one, plus EXTRA
    assert abs(b.Gamma_c - s["Gamma_c"]) <= 0.5e-4 + EXTRA, b.Gamma_c
    assert abs(b.Gamma_b - s["Gamma_b"]) <= 0.5e-3 + EXTRA, b.Gamma_b
    digits_u = 0.5e-3 if law == "1d" else 0.5e-2
    assert abs(b.Gamma_u - s["Gamma_u"]) <= digits_u + EXTRA, b.Gamma_u
    assert abs(b.Gamma_u_err - s["Gamma_u_err"]) <= 0.5e-3 + EXTRA, b.Gamma_u_err
    # the criterion: Γ = 1/S''(0), S''(0) = 1 + 6αe⁻² in closed form (paper: 1/1.406 in 1D)
    closed_form = 1.0 / (1.0 + 6.0 * alpha * math.exp(-2.0))
    assert b.Gamma_c_criterion == pytest.approx(closed_form, rel=1e-6)
    assert abs(b.Gamma_c_criterion - s["criterion"]) <= 0.5e-4
    if law == "1d":
        assert round(1.0 / b.Gamma_c_criterion, 3) == 1.406  # the paper's appendix A.1.2
    # the trace width (sweeps.md: 9.70σ, 8.93σ) against the kernel's own root
    exact = trace_width_of_kernel(alpha)
    assert b.trace_width_over_sigma == pytest.approx(exact, abs=2e-3)
    assert abs(exact - s["width"]) <= 0.005
    # ordering and DESIGN.md's round numbers (1D: Γ_c ≈ 0.55, Γ_b ≈ 1.2, Γ_u ≈ 2.0)
    assert b.Gamma_c < b.Gamma_c_criterion < b.Gamma_b < b.Gamma_u
    if law == "1d":
        assert b.Gamma_c == pytest.approx(0.55, abs=0.01)
        assert b.Gamma_b == pytest.approx(1.2, abs=0.01)
        assert b.Gamma_u == pytest.approx(2.0, abs=0.01)


@pytest.mark.parametrize("law", LAWS)
def test_regimes_command_json(bounds, law):
    out = command_json("regimes", "--pileup", law, "--json")
    b = bounds(law)
    assert out["pileup"] == law
    for key in ("alpha", "Gamma_c", "Gamma_b", "Gamma_u", "Gamma_u_err", "Gamma_c_criterion", "trace_width_over_sigma"):
        assert out[key] == pytest.approx(getattr(b, key), rel=1e-12), key
    assert set(out["definitions"]) == {"Gamma_c", "Gamma_b", "Gamma_u"}


@pytest.mark.parametrize("law", LAWS)
def test_gamma_c_against_the_numpy_reference(bounds, reference_onset, law):
    lo, hi = reference_onset(law)
    assert hi / lo - 1 < 3.5e-4  # the reference's bracket
    offset = 100 * (bounds(law).Gamma_c / (0.5 * (lo + hi)) - 1)
    assert abs(offset - GAMMA_C_OFFSET_PCT[law]) <= 0.05, f"{law}: Γ_c {offset:+.3f} % from the reference"


@pytest.mark.parametrize("law", [
    pytest.param("1d", marks=pytest.mark.xfail(strict=True, reason=(
        "README/accuracy.md: Γ_c 'within 0.2 %' at Δs 0.05σ; the NumPy reference on the same 400σ line puts "
        "the 1D onset 0.24 % lower (0.5543; 0.27 % at its finer ds σ/100), so the claim holds against the "
        "JAX trackers only"))),
    "3d",
])
def test_gamma_c_within_0p2_percent_as_the_readme_claims(bounds, reference_onset, law):
    lo, hi = reference_onset(law)
    assert abs(bounds(law).Gamma_c / (0.5 * (lo + hi)) - 1) <= 2e-3


@pytest.fixture(scope="module")
def reference_at_gamma_b(bounds):
    """λ/σ of the NumPy reference at Γ_b and 0.6 % above it (400σ), and the Γ where it equals the trace width."""
    cache = {}

    def get(law):
        if law not in cache:
            alpha, Gb = alpha_of(law), bounds(law).Gamma_b
            width = trace_width_of_kernel(alpha)
            points = []
            for G in (Gb, 1.006 * Gb):
                run = ref.simulate_reference(G, alpha=alpha, length_over_sigma=REGIME_LINE, dx=REF_DX, ds=REF_DS)
                points.append((G, ref.observables(run, 100.0, 50.0, 10.0)["wavelength_nm"] / 50.0))
            (g0, l0), (g1, l1) = points
            crossing = g0 + (math.log(width) - math.log(l0)) * (g1 - g0) / (math.log(l1) - math.log(l0))
            cache[law] = (width, l0, crossing)
        return cache[law]

    return get


#: measured: at the package's Γ_b the reference's λ is short of one trace width by (%), and the
#: reference's own crossing lies above the package's Γ_b (1D 1.2031, 3D 1.4127)
LAMBDA_AT_GAMMA_B_PCT = {"1d": -0.965, "3d": -0.542}
GAMMA_B_OFFSET_PCT = {"1d": -0.340, "3d": -0.212}


@pytest.mark.parametrize("law", LAWS)
def test_gamma_b_against_the_numpy_reference(bounds, reference_at_gamma_b, law):
    width, lam, crossing = reference_at_gamma_b(law)
    short = 100 * (lam / width - 1)
    assert abs(short - LAMBDA_AT_GAMMA_B_PCT[law]) <= 0.05, f"{law}: λ(Γ_b) {short:+.3f} % from the trace width"
    offset = 100 * (bounds(law).Gamma_b / crossing - 1)
    assert abs(offset - GAMMA_B_OFFSET_PCT[law]) <= 0.05, f"{law}: Γ_b {offset:+.3f} % from the reference crossing"


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.xfail(strict=True, reason=(
    "README: Γ_b 1.199 / 1.410 'λ = one trace width'; the coarse ladder's log-linear interpolation puts it "
    "0.34 % / 0.21 % below the NumPy reference's crossing (1.2031 / 1.4127): write Γ_b ≈ 1.20 / 1.41"))
def test_gamma_b_to_its_stated_digits_of_the_reference(bounds, reference_at_gamma_b, law):
    _, _, crossing = reference_at_gamma_b(law)
    assert abs(bounds(law).Gamma_b - crossing) <= 0.5e-3 + EXTRA


#: the paper's figure 4(c) scene (appendix A.1.2): N = 95 nm/s, N0 = 0.56e-12 J/s, σ = 50 nm, v = 10 µm/s
CRITICAL_ARGS = ("critical", "--param", "k", "--N", "95", "--N0", "0.56e-12", "--json")
#: (JAX Γ_c on this 200σ line) / (reference Γ_c) − 1, measured: +0.16 % (reference 0.55473; at ds σ/100
#: 0.55452)
CRITICAL_OFFSET_PCT = +0.160


def test_critical_command_k_c():
    out = command_json(*CRITICAL_ARGS)
    assert out["param"] == "k" and out["unit"] == "N/m" and out["rtol"] == 1e-3
    lo, hi = out["numeric_bracket"]
    assert lo <= out["numeric"] <= hi and hi / lo - 1 <= 1e-3
    # README: k_c 2.016 N/m numeric, 1.575 N/m criterion (paper: ≈ 2.15 and 1.57)
    assert abs(out["numeric"] - 2.016) <= 0.0005 + 2.016 * EXTRA
    assert abs(out["criterion"] - 1.575) <= 0.0005
    # the criterion in closed form: k = N0/(σ v Γ), Γ = 1/(1 + 3e⁻²)
    sigma_v = 50e-9 * 10e-6  # m · m/s
    assert out["criterion"] == pytest.approx(0.56e-12 / sigma_v * (1 + 3 * math.exp(-2.0)), rel=1e-6)
    assert out["Gamma_c_criterion"] == pytest.approx(1 / (1 + 3 * math.exp(-2.0)), rel=1e-6)
    # numeric k_c and Γ_c are one number: k_c = N0/(σ v Γ_c)
    assert out["numeric"] == pytest.approx(0.56e-12 / (sigma_v * out["Gamma_c"]), rel=1e-3)
    assert out["numeric"] == pytest.approx(2.15, rel=0.07)  # the paper's numeric value, 6 % above ours
    # the NumPy reference's onset on the same 200σ line
    G = out["Gamma_c"]
    rlo, rhi = reference_gamma_c(0.5, 200.0, *bracket_around(G, CRITICAL_OFFSET_PCT))
    offset = 100 * (G / (0.5 * (rlo + rhi)) - 1)
    assert abs(offset - CRITICAL_OFFSET_PCT) <= 0.05, f"Γ_c {offset:+.3f} % from the reference"
