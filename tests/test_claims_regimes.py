"""Γ_c, Γ_b, Γ_u and the critical value: the regimes table (docs/model.md, docs/sections/sweeps.md) pinned, through rj.regime_bounds and the
``rippljax regimes --json`` / ``rippljax critical --json`` commands, and against independent oracles.

The stated numbers are the table docs/model.md and docs/sections/sweeps.md show, read from
benchmarks/results/regimes.json (written by benchmarks/bench_regimes.py; tests/test_readme_tables.py
ties the docs' table to that file). Each is recomputed here and must equal the printed digits
(half a unit of the last one, plus EXTRA for another CPU's float32 rounding).

Oracles: the criterion in closed form 1/(1 + 6αe⁻²) with α from eq. (4) by quadrature
(tests/reference_numpy.alpha_3d); Γ_c bisected with the NumPy reference (both pile-up laws, same
400σ line, the same slip rule: a jump of more than 1σ from the fold); λ of the NumPy reference at
Γ_b against the trace width found from the reference's kernel by root finding. Γ_u has no
independent check here (λ near the edge needs lines of thousands of σ); it is pinned to the stated
digits and docs/model.md's ≈ 2.0.

regime_bounds runs ≈ 100 lines; it is called once per law and the command reuses its compiled
programs.
"""

import contextlib
import io
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

import reference_numpy as ref
import rippljax as rj
from rippljax.cli import main

LAWS = ("1d", "3d")
RESULTS = json.loads((Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "regimes.json").read_text())
PRINTED = RESULTS["data"]["printed"]


def stated(law, key):
    """The printed value of ``key`` for ``law`` and half a unit of its last digit."""
    text = PRINTED[law][key]
    decimals = len(text.split(".")[1]) if "." in text else 0
    return float(text), 0.5 * 10.0 ** -decimals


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


#: (JAX Γ_c) / (NumPy reference Γ_c) − 1 on 400σ, measured (%), the reference counting slips as
#: rippljax does (jumps of more than 1σ from the fold): 1D −0.033 (reference 0.55811), 3D −0.032
#: (reference 0.79894)
GAMMA_C_OFFSET_PCT = {"1d": -0.033, "3d": -0.032}
#: sweeps.md: the default's Γ_c lies within this of the NumPy reference's (%)
GAMMA_C_CLAIM_PCT = 0.05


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
    alpha = alpha_of(law)
    assert b.alpha == pytest.approx(alpha, rel=1e-12)
    for key, field in (("Gamma_c", "Gamma_c"), ("Gamma_b", "Gamma_b"), ("Gamma_u", "Gamma_u"),
                       ("Gamma_u_err", "Gamma_u_err"), ("width", "trace_width_over_sigma")):
        value, half_unit = stated(law, key)
        assert abs(getattr(b, field) - value) <= half_unit + EXTRA * value, (law, key, getattr(b, field), value)
    # the criterion: Γ = 1/S''(0), S''(0) = 1 + 6αe⁻² in closed form (paper: 1/1.406 in 1D)
    closed_form = 1.0 / (1.0 + 6.0 * alpha * math.exp(-2.0))
    assert b.Gamma_c_criterion == pytest.approx(closed_form, rel=1e-6)
    value, half_unit = stated(law, "criterion")
    assert abs(b.Gamma_c_criterion - value) <= half_unit
    if law == "1d":
        assert round(1.0 / b.Gamma_c_criterion, 3) == 1.406  # the paper's appendix A.1.2
    # the trace width against the kernel's own root
    assert b.trace_width_over_sigma == pytest.approx(trace_width_of_kernel(alpha), abs=2e-3)
    # ordering and docs/model.md's rounded values (1D: Γ_c ≈ 0.55, Γ_b ≈ 1.2, Γ_u ≈ 2.0)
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


@pytest.mark.parametrize("law", LAWS)
def test_gamma_c_within_the_claim_of_the_reference(bounds, reference_onset, law):
    lo, hi = reference_onset(law)
    assert abs(bounds(law).Gamma_c / (0.5 * (lo + hi)) - 1) <= GAMMA_C_CLAIM_PCT / 100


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
#: reference's own crossing lies above the package's Γ_b (by 0.39 % and 0.37 %: the results table's
#: "within 0.5 % of the NumPy reference's crossing", Γ_b printed to two decimals)
LAMBDA_AT_GAMMA_B_PCT = {"1d": -1.115, "3d": -0.947}
GAMMA_B_OFFSET_PCT = {"1d": -0.393, "3d": -0.372}


@pytest.mark.parametrize("law", LAWS)
def test_gamma_b_against_the_numpy_reference(bounds, reference_at_gamma_b, law):
    width, lam, crossing = reference_at_gamma_b(law)
    short = 100 * (lam / width - 1)
    assert abs(short - LAMBDA_AT_GAMMA_B_PCT[law]) <= 0.05, f"{law}: λ(Γ_b) {short:+.3f} % from the trace width"
    offset = 100 * (bounds(law).Gamma_b / crossing - 1)
    assert abs(offset - GAMMA_B_OFFSET_PCT[law]) <= 0.05, f"{law}: Γ_b {offset:+.3f} % from the reference crossing"


@pytest.mark.parametrize("law", LAWS)
def test_gamma_b_to_its_stated_digits_of_the_reference(bounds, reference_at_gamma_b, law):
    """The table prints Γ_b to two decimals: the reference's own crossing rounds to the same."""
    _, _, crossing = reference_at_gamma_b(law)
    value, half_unit = stated(law, "Gamma_b")
    assert abs(crossing - value) <= half_unit + EXTRA, (law, crossing, value)


#: the paper's figure 4(c) scene (appendix A.1.2): N = 95 nm/s, N0 = 0.56e-12 J/s, σ = 50 nm, v = 10 µm/s
CRITICAL_ARGS = ("critical", "--param", "k", "--N", "95", "--N0", "0.56e-12", "--json")
#: (JAX Γ_c on this 200σ line, the midpoint of its 1e-3 bracket) / (reference Γ_c) − 1, measured:
#: −0.035 % (reference 0.55814, same slip rule)
CRITICAL_OFFSET_PCT = -0.035


def test_critical_command_k_c():
    out = command_json(*CRITICAL_ARGS)
    assert out["param"] == "k" and out["unit"] == "N/m" and out["rtol"] == 1e-3
    lo, hi = out["numeric_bracket"]
    assert lo <= out["numeric"] <= hi and hi / lo - 1 <= 1e-3
    # model.md, sweeps.md (results/regimes.json): k_c numeric and criterion to their printed digits (paper: ≈ 2.15 and 1.57)
    numeric, half_unit = stated("k_c", "numeric")
    assert abs(out["numeric"] - numeric) <= half_unit + numeric * EXTRA
    criterion, half_unit = stated("k_c", "criterion")
    assert abs(out["criterion"] - criterion) <= half_unit
    # the criterion in closed form: k = N0/(σ v Γ), Γ = 1/(1 + 3e⁻²)
    sigma_v = 50e-9 * 10e-6  # m · m/s
    assert out["criterion"] == pytest.approx(0.56e-12 / sigma_v * (1 + 3 * math.exp(-2.0)), rel=1e-6)
    assert out["Gamma_c_criterion"] == pytest.approx(1 / (1 + 3 * math.exp(-2.0)), rel=1e-6)
    # numeric k_c and Γ_c are one number: k_c = N0/(σ v Γ_c)
    assert out["numeric"] == pytest.approx(0.56e-12 / (sigma_v * out["Gamma_c"]), rel=1e-3)
    assert out["numeric"] == pytest.approx(2.15, rel=0.07)  # the paper's numeric value, 7 % above ours
    # the NumPy reference's onset on the same 200σ line
    G = out["Gamma_c"]
    rlo, rhi = reference_gamma_c(0.5, 200.0, *bracket_around(G, CRITICAL_OFFSET_PCT))
    offset = 100 * (G / (0.5 * (rlo + rhi)) - 1)
    assert abs(offset - CRITICAL_OFFSET_PCT) <= 0.05, f"Γ_c {offset:+.3f} % from the reference"
