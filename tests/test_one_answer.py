"""One scene, one answer: every entry point gives the same λ and A for the same scene (1e-4, or both null).

The entry points: rj.simulate, `rippljax simulate --json`, rj.sweep, `rippljax sweep --json`,
the master-curve tabulation, fitting.simulate_series (what `fit --simulate-check` runs),
rj.elasticities' values and fit-profile's model. The points sit at both sides of the onset
of ripples (Γ_c ≈ 0.558 on the 10 µm line), in the ripple regime and in bumps, and use
other σ, k, v and N than figure 3(a), so only the dimensionless answer can make them agree.
The default step's Γ_c is checked against the converged value of the same definition
(a slip: a jump of more than 1σ from the fold), from the quasistatic tracker at a fine step.
"""

import contextlib
import io
import json

import numpy as np
import pytest

import fitting
import rippljax as rj
from fitting.profile import Model
from rippljax.cli import main
from rippljax.master import tabulate

#: (Γ, k N/m, v µm/s, σ nm, N nm/s); L = 10 µm. Γ 0.552 and 0.556 lie below the default's onset, 0.5585
#: and 0.562 just above (within ±1 % of it), 0.7 and 1.3 in ripples and bumps.
POINTS = [(0.552, 1.5, 8.0, 60.0, 90.0), (0.556, 2.0, 10.0, 50.0, 100.0), (0.5585, 3.0, 12.0, 45.0, 80.0),
          (0.562, 2.5, 6.0, 55.0, 120.0), (0.7, 2.0, 10.0, 50.0, 100.0), (1.3, 1.2, 15.0, 40.0, 60.0)]
LENGTH_UM = 10.0


def scene_of(point, **extra):
    G, k, v, sigma, N = point
    return rj.make_scene(N0_J_s=G * k * sigma * v * 1e-15, k_N_m=k, v_um_s=v, sigma_nm=sigma, N_nm_s=N,
                         length_um=LENGTH_UM, **extra)


def same(a, b, what):
    if a is None or b is None or not np.isfinite(a) or not np.isfinite(b):
        assert (a is None or not np.isfinite(a)) and (b is None or not np.isfinite(b)), what
    else:
        assert a == pytest.approx(b, rel=1e-4), what


@pytest.fixture(scope="module")
def single():
    """rj.simulate of each point: (λ or None, A)."""
    out = []
    for p in POINTS:
        o = rj.observables(rj.simulate(scene_of(p)))
        out.append((float(o.wavelength_nm) if bool(o.rippled) else None, float(o.amplitude_nm)))
    return out


def cli_json(*args):
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main(list(args)) == 0, args
    return json.loads(buffer.getvalue())


def test_the_points_straddle_the_onset(single):
    rippled = [lam is not None for lam, _ in single]
    assert rippled == [False, False, True, True, True, True]


def test_simulate_command(single):
    for p, (lam, amp) in zip(POINTS, single):
        G, k, v, sigma, N = p
        out = cli_json("simulate", "--json", "--N0", repr(G * k * sigma * v * 1e-15), "--k", repr(k), "--v", repr(v),
                       "--sigma", repr(sigma), "--N", repr(N), "--length", repr(LENGTH_UM))
        same(out["wavelength_nm"], lam, ("simulate", p))
        same(out["amplitude_nm"], amp, ("simulate", p))


def test_sweep_library_and_command():
    # one sweep over k at the scene of the first point's σ, v, N: Γ = N0/(kσv) takes each point's value
    base = scene_of(POINTS[1])
    G = np.array([p[0] for p in POINTS])
    k = float(base.N0_J_s) * 1e15 / (G * float(base.sigma_nm) * float(base.v_um_s))
    result = rj.sweep(base, {"k_N_m": k})
    cli = cli_json("sweep", "--json", "--param", "k", "--from", repr(float(k[0])), "--to", repr(float(k[0])), "--num", "2",
                   "--N0", repr(float(base.N0_J_s)), "--length", repr(LENGTH_UM))
    for i, p in enumerate(POINTS):
        expected = rj.observables(rj.simulate(base.replace(k_N_m=float(k[i]))))
        lam = float(expected.wavelength_nm) if bool(expected.rippled) else None
        same(result.observables.wavelength_nm[i] if result.observables.rippled[i] else None, lam, ("sweep", p))
        same(float(result.observables.amplitude_nm[i]), float(expected.amplitude_nm), ("sweep", p))
    same(cli[0]["wavelength_nm"], float(result.observables.wavelength_nm[0]) if result.observables.rippled[0] else None,
         "sweep command")
    same(cli[0]["amplitude_nm"], float(result.observables.amplitude_nm[0]), "sweep command")


def test_master_tabulation_series_and_elasticities(single):
    # the series shares one σ: every row at the first point's σ, with its own k, v, N and Γ
    sigma = POINTS[0][3]
    G, k, v, N = (np.array([p[i] for p in POINTS]) for i in (0, 1, 2, 4))
    N0 = G * k * sigma * v * 1e-15
    series = fitting.simulate_series(N, N0, k, sigma, v, length_over_sigma=LENGTH_UM * 1e3 / sigma)
    for i, p in enumerate(POINTS):
        scene = rj.make_scene(N0_J_s=N0[i], k_N_m=k[i], v_um_s=v[i], sigma_nm=sigma, N_nm_s=N[i], length_um=LENGTH_UM)
        o = rj.observables(rj.simulate(scene))
        same(series.wavelength_nm[i] if series.rippled[i] else None,
             float(o.wavelength_nm) if bool(o.rippled) else None, ("series", p))
        same(float(series.amplitude_nm[i]), float(o.amplitude_nm), ("series", p))
    # the master-curve tabulation at the default tracker, on the same lines as rj.simulate
    table = tabulate(G, "1d", LENGTH_UM * 1e3 / 50.0, solver=rj.SmoothTracker())
    for i, p in enumerate(POINTS):
        scene = rj.make_scene(N0_J_s=G[i] * 1e-12, length_um=LENGTH_UM)  # figure 3's k σ v = 1e-12 J/s
        o = rj.observables(rj.simulate(scene))
        same(table["wavelength_over_sigma"][i] if table["rippled"][i] else None,
             float(o.wavelength_nm) / 50.0 if bool(o.rippled) else None, ("table λ", p))
        same(table["amplitude_v_over_N_sigma"][i], float(o.amplitude_nm) / float(scene.height_scale_nm), ("table A", p))
    e = rj.elasticities(scene_of(POINTS[4]), {"k_N_m": [POINTS[4][1]]})
    o = rj.observables(rj.simulate(scene_of(POINTS[4])))
    same(float(e.values[0, 0]), float(o.smooth_wavelength_nm), "elasticities λ")
    same(float(e.values[0, 1]), float(o.smooth_amplitude_nm), "elasticities A")


def test_fit_profile_model_gives_the_simulator_answer(single):
    class Data:  # the little of a measurement the model needs to be built
        line_length_nm, trim, degree = LENGTH_UM * 1e3, 0.2, 1
        window_nm, levels_nm, noise_nm = (2000.0, 8000.0), np.linspace(-1.0, 1.0, 5), 0.0

    for p, (lam, amp) in zip(POINTS[2:5], single[2:5]):
        G, k, v, sigma, N = p
        model = Model(Data, v, "1d", sigma_min_nm=sigma)
        got = model.observables({"N_nm_s": N, "N0_J_s": G * k * sigma * v * 1e-15, "k_N_m": k, "sigma_nm": sigma})
        same(got["wavelength_nm"], lam, ("fit-profile", p))
        same(got["amplitude_nm"], amp, ("fit-profile", p))


def test_default_onset_against_the_converged_onset():
    """Γ_c at the default step within 0.3 % of the converged 0.5568 the issue names, and within 0.3 % of
    the same definition run converged by the exact quasistatic tracker (Δs σ/400); under vmap (a batch)."""
    scene = rj.make_scene(length_um=LENGTH_UM)
    lo, hi = rj.critical_gamma(scene, rtol=1e-3)
    default = 0.5 * (lo + hi)
    assert abs(default / 0.5568 - 1) < 3e-3
    converged = rj.sweep(scene, {"N0_J_s": np.array([default * 0.997, default * 1.003]) * 1e-12},
                         solver=rj.QuasistaticTracker(support_step=0.0025, grid_step=0.04))
    assert list(converged.observables.rippled) == [False, True]
