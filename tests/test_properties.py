"""Invariants as property tests, over random parameters drawn by hypothesis.

- The exact symmetries of docs/model.md section 2: (N0, k) → c(N0, k) and
  (N, N0, v) → c(N, N0, v) leave λ and A unchanged; N alone scales every height
  linearly and leaves λ alone.
- Volume conservation in 1D (α = 1/2): ∫h dx over the whole grid stays zero, up to
  rounding and the kernel's truncation at the deposit window (bound derived below).
- A, λ (and their smooth surrogates) are non-negative.
- No ripples ⇔ ``wavelength_nm`` null in ``simulate --json`` (NaN in ``rj.observables``).

Every example is a cheap line of L/σ = 60 (3000 support steps), all on one layout,
so the whole file compiles one program per precision; examples are few and
derandomized, so CI draws the same ones every time.
"""

from __future__ import annotations

import contextlib
import io
import json
import math

import jax
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rippljax as rj
from rippljax.model.kernel import KERNEL_REACH
from rippljax.solvers.layout import GRID_MARGIN
from rippljax.solvers.tracking import WINDOW_BEHIND
from rippljax.cli import main

L_OVER_SIGMA = 60.0
SOLVER = rj.SmoothTracker()
LAYOUT = rj.layout_for(L_OVER_SIGMA, SOLVER)
#: σ (nm) and the line length (µm) that make L/σ exactly 60, so the CLI picks LAYOUT too
SIGMA_AND_LENGTH = [(5.0, "0.3"), (50.0, "3"), (500.0, "30")]

FEW = settings(
    max_examples=12,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


def log_uniform(lo, hi):
    return st.floats(math.log(lo), math.log(hi)).map(math.exp)


def observe(**params):
    sigma = params.get("sigma_nm", 50.0)
    scene = rj.make_scene(length_um=L_OVER_SIGMA * sigma * 1e-3, **params)
    return rj.observables(rj.simulate(scene, SOLVER, layout=LAYOUT))


def values(obs):
    return {k: float(getattr(obs, k)) for k in ("wavelength_nm", "amplitude_nm", "max_height_nm",
                                                  "smooth_wavelength_nm", "smooth_amplitude_nm")}


def assert_same(a, b, height_factor=1.0, rel=1e-4):
    for key in a:
        expected = a[key] * (height_factor if key in ("amplitude_nm", "max_height_nm", "smooth_amplitude_nm") else 1.0)
        if math.isnan(expected):
            assert math.isnan(b[key]), key
        else:
            assert b[key] == pytest.approx(expected, rel=rel, abs=1e-6 * abs(height_factor) * (1 + abs(a["amplitude_nm"]))), key


# Γ from deep sliding to past the bumps; every other parameter over the ranges
scenes = st.fixed_dictionaries(
    {
        "Gamma": st.floats(0.3, 1.65),
        "sigma_nm": log_uniform(5.0, 500.0),
        "v_um_s": log_uniform(0.1, 100.0),
        "k_N_m": log_uniform(0.05, 50.0),
        "N_nm_s": log_uniform(1.0, 1e4),
    }
)


def physical(d):
    p = dict(d)
    gamma = p.pop("Gamma")
    p["N0_J_s"] = gamma * p["k_N_m"] * p["sigma_nm"] * p["v_um_s"] * 1e-15
    return p


@FEW
@given(scenes, log_uniform(0.1, 10.0))
def test_exact_symmetries_and_linear_heights(draw, c):
    p = physical(draw)
    base = values(observe(**p))
    # (N0, k) → c(N0, k)
    assert_same(base, values(observe(**(p | {"N0_J_s": c * p["N0_J_s"], "k_N_m": c * p["k_N_m"]}))))
    # (N, N0, v) → c(N, N0, v)
    assert_same(base, values(observe(**(p | {"N_nm_s": c * p["N_nm_s"], "N0_J_s": c * p["N0_J_s"],
                                             "v_um_s": c * p["v_um_s"]}))))
    # N → cN: heights scale by c, λ does not move
    assert_same(base, values(observe(**(p | {"N_nm_s": c * p["N_nm_s"]}))), height_factor=c)
    # non-negative observables
    for key in ("amplitude_nm", "smooth_amplitude_nm"):
        assert base[key] >= 0.0
    for key in ("wavelength_nm", "smooth_wavelength_nm"):
        assert math.isnan(base[key]) or base[key] > 0.0


def volume(gamma, N_nm_s=100.0):
    """∫h dx over the whole grid (nm²), ∫|h| dx, and the bound the discretisation allows."""
    sim = rj.simulate(rj.make_scene(N0_J_s=gamma * 1e-12, N_nm_s=N_nm_s, length_um=3.0), SOLVER, layout=LAYOUT)
    single = sim.height_nm.dtype == np.float32
    x = np.asarray(sim.x_nm, float)
    h = np.asarray(sim.height_nm, float)
    dx = x[1] - x[0]
    integral = float(np.sum(0.5 * (h[1:] + h[:-1])) * dx)
    absolute = float(np.sum(np.abs(h)) * dx)
    # The deposit window starts WINDOW_BEHIND (10σ) behind the tip, where the rear
    # lobe S ≈ α·g(8) ≈ 6e-15 is cut off; W is rebuilt from W' from the left, so
    # each unit of support travel leaves a step of that size on everything ahead of the
    # window, a volume of at most 1.5·S·(L/σ)·(L/σ + 2·margin)·σ·(Nσ/v) over the line.
    rear = 0.5 * math.exp(-0.5 * (WINDOW_BEHIND - 2.0 - SOLVER.grid_step) ** 2)
    scale = N_nm_s * 50.0 / 1e4 * 50.0  # (Nσ/v)·σ
    truncation = 1.5 * rear * L_OVER_SIGMA * (L_OVER_SIGMA + 2 * GRID_MARGIN + KERNEL_REACH) * scale
    # W is a cumulative sum over the grid: its rounding grows with the number of nodes
    eps = np.finfo(np.float32 if single else np.float64).eps
    rounding = 0.5 * len(h) * eps * absolute
    return integral, absolute, truncation + rounding


@FEW
@given(st.floats(0.0, 3.0), log_uniform(1.0, 1e4))
def test_volume_is_conserved_in_1d(gamma, N_nm_s):
    integral, absolute, bound = volume(gamma, N_nm_s)
    assert math.isfinite(integral)
    assert abs(integral) <= bound, (integral, absolute, bound)


@pytest.mark.parametrize("gamma", [0.3, 0.6, 1.0])  # sliding, ripples (figure 3(a)'s Γ), ripples near bumps
def test_volume_is_zero_to_float64_rounding(gamma):
    """accuracy.md (hard cases): ∫h dx = 0 to 2e-12 of ∫|h| dx in float64 (measured: ≤ 1.5e-14 on these lines)."""
    with jax.enable_x64(True):
        sim = rj.simulate(rj.make_scene(N0_J_s=gamma * 1e-12, length_um=3.0), SOLVER, layout=LAYOUT)
        h = np.asarray(sim.height_nm)
        rippled = bool(rj.observables(sim).rippled)
    assert h.dtype == np.float64
    assert rippled is (gamma > 0.5)
    assert abs(h.sum()) <= 2e-12 * np.abs(h).sum()


def simulate_json(*args):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["simulate", "--json", *args]) == 0
    return json.loads(out.getvalue())


@FEW
@given(
    st.one_of(st.floats(0.05, 0.5), st.floats(2.1, 50.0), st.floats(0.6, 1.2)),
    st.sampled_from(SIGMA_AND_LENGTH),
)
def test_null_wavelength_exactly_when_not_rippled(gamma, sigma_and_length):
    sigma, length = sigma_and_length
    N0 = gamma * 2.0 * sigma * 10.0 * 1e-15
    got = simulate_json("--sigma", str(sigma), "--length", length, "--N0", repr(N0))
    obs = observe(sigma_nm=sigma, N0_J_s=N0)
    rippled = 0.6 <= gamma <= 1.2  # ripples (λ ≈ 4.6σ-9.6σ fit the 36σ steady part)
    assert got["rippled"] is rippled is bool(obs.rippled)
    assert got["amplitude_nm"] is not None and got["amplitude_nm"] >= 0.0
    if rippled:
        assert got["wavelength_nm"] == pytest.approx(float(obs.wavelength_nm), rel=1e-6)
        assert got["wavelength_nm"] > 0 and got["smooth_wavelength_nm"] > 0
    else:
        assert got["wavelength_nm"] is None and got["smooth_wavelength_nm"] is None
        assert math.isnan(float(obs.wavelength_nm)) and math.isnan(float(obs.smooth_wavelength_nm))
