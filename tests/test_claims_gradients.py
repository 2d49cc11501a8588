"""The gradient table (docs/sections/gradients.md), pinned entry by entry: AD (jacfwd) against converged central FD.

docs/sections/gradients.md shows the table benchmarks/bench_gradients.py wrote
to benchmarks/results/gradients.json (tests/test_readme_tables.py ties the documents to that file):
float64, figure 3(a) on the paper's 10 µm line (200σ), Γ set through N0, the default SmoothTracker
(Δs σ/5, Δx σ/5, one Newton iteration); derivatives of smooth λ and A with respect to ln p; central FD
with h = 1e-2, 3e-3, 1e-3 in ln p, the table showing FD at 3e-3. Each stated entry is recomputed here
and checked three ways:

- AD and FD themselves to the digits the table prints (plus 1e-4 relative);
- the signed AD/FD − 1 within the printed % ± (0.05 % rounding + MARGIN_PCT), so a bias of the
  gradient of either sign larger than ≈ 0.1 % fails;
- the "FD spread (3 steps)" column: the largest |FD(h) − FD(3e-3)| / |FD(3e-3)| over λ, A and
  N0, k, v, σ, within its printed % ± the same.

FD is the forward map only (no custom JVP, no tangent code), so it is independent of AD.
Also here: ``vmap(jacfwd)`` over lanes with different Γ equals the per-lane jacfwd.
"""

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rippljax as rj

PARAMS = ("N_nm_s", "N0_J_s", "k_N_m", "v_um_s", "sigma_nm")
FD_STEPS = (1e-2, 3e-3, 1e-3)  # in ln p; the table shows the middle one
LINE_UM = 10.0  # the paper's line: 200σ
#: allowed deviation from a printed %, beyond its rounding to 0.1 % (float64: deterministic, and
#: the FD quotient at h = 3e-3 is insensitive to last-digit rounding of the forward map)
MARGIN_PCT = 0.03

RESULTS = json.loads((Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "gradients.json").read_text())
# the stated table: Γ -> ([(AD, FD, AD/FD − 1 in %) per entry], FD spread in %), as printed
ENTRIES = (("λ", "N0_J_s"), ("A", "N0_J_s"), ("A", "v_um_s"), ("λ", "sigma_nm"), ("A", "sigma_nm"))
TABLE = {
    row["Gamma"]: ([(float(e["ad_printed"]), float(e["fd_printed"]), float(e["err_printed_pct"])) for e in row["entries"]],
                   float(row["fd_spread_printed_pct"]))
    for row in RESULTS["data"]["rows"]
}
assert [(e["observable"], e["param"]) for e in RESULTS["data"]["rows"][0]["entries"]] == list(ENTRIES)
#: gradients.md: AD within 1 % of converged FD at the default (the table's worst entry), 0.1 % at Γ 0.75
WORST_PCT = {None: 1.0, 0.75: 0.1}


def _line_observables(log_params):
    solver = rj.SmoothTracker()
    layout = rj.layout_for(LINE_UM * 1e3 / 50.0, solver)
    p = {name: jnp.exp(value) for name, value in zip(PARAMS, log_params)}
    obs = rj.observables(rj.simulate(rj.make_scene(length_um=LINE_UM, **p), solver, layout=layout))
    return jnp.stack([obs.smooth_wavelength_nm, obs.smooth_amplitude_nm])


_forward = jax.jit(_line_observables)
_jacfwd = jax.jit(jax.jacfwd(_line_observables))


def _log_params(Gamma):
    # at the figure-3 values kσv = 1e-12 J/s, so N0 = Γ·1e-12 J/s
    return jnp.log(jnp.array([100.0, Gamma * 1e-12, 2.0, 10.0, 50.0], dtype=jnp.float64))


@pytest.fixture(scope="module")
def ad_and_fd():
    """Memoised Γ -> (value [2], AD [2, 5], FD [3 steps, 2, 5]) in float64."""
    cache = {}

    def compute(Gamma):
        if Gamma not in cache:
            with jax.enable_x64(True):
                x = _log_params(Gamma)
                value = np.asarray(_forward(x))
                ad = np.asarray(_jacfwd(x))
                fd = np.array([[np.asarray(_forward(x + h * e) - _forward(x - h * e)) / (2 * h) for e in np.eye(5)]
                               for h in FD_STEPS]).transpose(0, 2, 1)  # [step, observable, parameter]
            assert ad.dtype == np.float64 and np.all(np.isfinite(ad)) and np.all(np.isfinite(fd))
            cache[Gamma] = (value, ad, fd)
        return cache[Gamma]

    return compute


def _printed_tolerance(stated):
    """Half a unit of the last printed digit (the table prints 5 significant figures or 3 decimals)."""
    text = f"{stated:.2f}" if abs(stated) >= 10 else f"{stated:.3f}"
    decimals = len(text.split(".")[1])
    return 0.5 * 10.0 ** -decimals


@pytest.mark.parametrize("Gamma", sorted(TABLE), ids=[f"Γ={g}" for g in sorted(TABLE)])
def test_gradient_table_row(ad_and_fd, Gamma):
    value, ad, fd = ad_and_fd(Gamma)
    rows, spread_pct = TABLE[Gamma]
    mid = fd[1]
    errors = {}
    for (obs_name, param), (ad_stated, fd_stated, err_stated) in zip(ENTRIES, rows):
        k, j = ("λ", "A").index(obs_name), PARAMS.index(param)
        what = f"d{obs_name}/dln{param} at Γ {Gamma}"
        for got, stated, name in ((ad[k, j], ad_stated, "AD"), (mid[k, j], fd_stated, "FD")):
            assert abs(got - stated) <= _printed_tolerance(stated) + 1e-4 * abs(stated), (what, name, got, stated)
        err = 100 * (ad[k, j] / mid[k, j] - 1)
        errors[what] = err
        assert abs(err - err_stated) <= 0.05 + MARGIN_PCT, (what, f"AD/FD − 1 = {err:+.3f} %, stated {err_stated:+.1f} %")
    # the exact symmetries carry the N0 column to k (λ and A) and v (λ), in AD and FD alike:
    # their errors are the N0 column's, so the same pins cover them
    N0, k_, v = (PARAMS.index(p) for p in ("N0_J_s", "k_N_m", "v_um_s"))
    for arr in (ad, mid):
        np.testing.assert_allclose(arr[:, k_], -arr[:, N0], rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(arr[0, v], -arr[0, N0], rtol=1e-6)
    # N only scales heights: dλ/dlnN = 0, dA/dlnN = A (central FD of A·e^x: A·sinh(h)/h)
    h = FD_STEPS[1]
    assert abs(ad[0, 0]) < 1e-9 * value[0] and abs(mid[0, 0]) < 1e-9 * value[0]
    assert ad[1, 0] == pytest.approx(value[1], rel=1e-9)
    assert mid[1, 0] == pytest.approx(value[1] * np.sinh(h) / h, rel=1e-9)
    # the FD spread column
    nontrivial = [PARAMS.index(p) for p in ("N0_J_s", "k_N_m", "v_um_s", "sigma_nm")]
    spread = 100 * max(float(np.max(np.abs(fd[s][:, nontrivial] - mid[:, nontrivial]) / np.abs(mid[:, nontrivial])))
                       for s in (0, 2))
    assert abs(spread - spread_pct) <= 0.05 + MARGIN_PCT, (f"FD spread {spread:.3f} %, stated {spread_pct} %")
    worst = max(abs(e) for e in errors.values())
    assert worst <= WORST_PCT.get(Gamma, WORST_PCT[None]) + 0.05, errors


def test_vmap_of_jacfwd_over_different_gamma_equals_each_lane(ad_and_fd):
    """vmap(jacfwd) with a different Γ in every lane (ripples at 0.6 and 0.9, near bumps at 1.1) equals the
    per-lane jacfwd: nothing in the tracker's batched control flow mixes lanes."""
    gammas = (0.6, 0.9, 1.1)
    with jax.enable_x64(True):
        batched = np.asarray(jax.jit(jax.vmap(jax.jacfwd(_line_observables)))(
            jnp.stack([_log_params(g) for g in gammas])))
    for lane, Gamma in enumerate(gammas):
        _, single, _ = ad_and_fd(Gamma)
        scale = np.abs(single).max(axis=1, keepdims=True)
        np.testing.assert_allclose(batched[lane], single, rtol=1e-9, atol=1e-12 * scale.max(), err_msg=f"Γ {Gamma}")
    # and the lanes really differ (a broadcast of one lane would pass the loop above only by accident)
    assert abs(batched[0, 0, 1] / batched[1, 0, 1] - 1) > 0.3  # dλ/dlnN0: 132.9 against 247.5
