"""No-ripple rows are censored data: read with any amplitude (zero too) and zero errors, fitted as "below
the onset", never as a zero to fit. A SYNTHETIC load series made by the simulator (fitting.simulate_series)
at known parameters, its lowest loads below the onset written as no-ripple rows with A = 0 ± 0.05 nm, is
fitted back: the truth within the errors, the onset respected."""

import json

import jax
import numpy as np
import pytest

import fitting
from fitting.measurements import MeasurementError, parse_series
from rippljax.cli import main
from rippljax.master import master_curves

HEADER = "F_N_nN,v_um_s,wavelength_nm,wavelength_err_nm,amplitude_nm,amplitude_err_nm"
TRUTH = {"n_F_nm_s_per_nN": 0.2, "u_F_J_s_per_nN": 1.2e-15, "k_N_m": 3.0, "sigma_nm": 40.0}
V_UM_S = 10.0
#: Γ = u_F F_N / (k σ v) = F_N / 1000 nN: four loads below the onset Γ_c = 0.5580 (F_c = 558 nN), the
#: highest 1.1 % below it, and six above
LOADS = np.array([300.0, 450.0, 540.0, 552.0, 600.0, 700.0, 800.0, 900.0, 1000.0, 1200.0])
NOISE = 0.03


@pytest.mark.parametrize("row", ["530,12,,,0,0", "530,12,,,0.000,0.000", "530,12,,,0.05,0.1", "530,12,,,3.2,0.1",
                                 "530,12,,0,0,", "530,12,,,,"])
def test_no_ripple_rows_accept_any_amplitude_and_zero_errors(row):
    s = parse_series(f"{HEADER}\n{row}\n530,10,232,0.01,1.26,0.002\n")
    assert s.rippled.tolist() == [False, True]
    assert s.has_amplitude.tolist() == [False, True] and s.n_data == 2  # the censored amplitude is not fitted


@pytest.mark.parametrize("row, where, words", [
    ("530,10,232,0.01,0,0.002", ":2:5:", "must be positive in a rippled row"),
    ("530,10,232,0.01,1.2,0", ":2:6:", "infinite weight"),
    ("530,10,232,0,1.2,0.1", ":2:4:", "must be positive in a rippled row"),
    ("530,12,,,-0.1,0.1", ":2:5:", "must not be negative"),
    ("0,12,,,0,0", ":2:1:", "must be positive"),
])
def test_rippled_rows_still_need_positive_values_and_errors(row, where, words):
    with pytest.raises(MeasurementError) as info:
        parse_series(f"{HEADER}\n{row}\n530,10,232,0.01,1.26,0.002\n", "f.csv")
    assert str(info.value).startswith(f"f.csv{where}") and words in str(info.value)


@pytest.fixture(scope="module")
def simulated():
    """One vmapped simulation of the series at the truth (float64, 400 σ lines)."""
    with jax.enable_x64(True):
        sim = fitting.simulate_series(TRUTH["n_F_nm_s_per_nN"] * LOADS, TRUTH["u_F_J_s_per_nN"] * LOADS,
                                      TRUTH["k_N_m"], TRUTH["sigma_nm"], np.full(LOADS.shape, V_UM_S),
                                      length_over_sigma=400.0)
    assert sim.rippled.tolist() == [False] * 4 + [True] * 6  # the simulator's own regimes
    return sim


def censored_series(sim, seed):
    """3 % noise on λ and A of the rippled rows (seed None: 3 % errors, no noise); no-ripple rows as measure
    writes them: A = 0 ± 0.05 nm."""
    r = sim.rippled
    if seed is None:
        lam = np.where(r, sim.wavelength_nm, np.nan)
        amp = np.where(r, sim.amplitude_nm, 0.0)
    else:
        rng = np.random.default_rng(seed)
        lam = np.where(r, sim.wavelength_nm * (1 + NOISE * rng.standard_normal(r.size)), np.nan)
        amp = np.where(r, sim.amplitude_nm * (1 + NOISE * rng.standard_normal(r.size)), 0.0)
    return fitting.series_from_arrays(
        F_N_nN=LOADS, v_um_s=V_UM_S, wavelength_nm=lam, wavelength_err_nm=np.where(r, NOISE * sim.wavelength_nm, np.nan),
        amplitude_nm=amp, amplitude_err_nm=np.where(r, NOISE * sim.amplitude_nm, 0.05))


@pytest.mark.parametrize("seed", [3, 5])  # noise that pulls the onset down onto the 552 nN row (it binds)
def test_simulated_series_with_censored_loads_fits_back(simulated, seed):
    series = censored_series(simulated, seed)
    assert series.rippled.tolist() == simulated.rippled.tolist()
    r = fitting.fit(series, fix={"k": TRUTH["k_N_m"]})
    assert r.converged and r.onset_respected and r.onset["no_ripple_rows"] == 4
    Gc = master_curves("1d").Gamma_c
    assert np.all(r.rows["Gamma"][:4] < Gc) and np.all(r.rows["Gamma"][4:] > Gc)
    assert not np.any(r.rows["rippled_model"][:4])
    for name in ("n_F_nm_s_per_nN", "u_F_J_s_per_nN", "sigma_nm"):
        assert r.identifiable[name]
        assert 0 < r.errors[name] < 0.05 * r.values[name]
        assert abs(r.values[name] - TRUTH[name]) < 3 * r.errors[name], (name, r.values[name], r.errors[name])
    # the censored 552 nN row binds: the model keeps it just below the onset, which it puts just above it
    assert r.rows["Gamma"][3] == pytest.approx(Gc, rel=0.003)
    assert 552.0 < r.derived["F_c_nN"][0] < 600.0
    assert 0.3 < r.chi2_dof < 3.0


def test_censored_series_through_the_command_line(simulated, tmp_path, capsys):
    path = tmp_path / "censored.csv"
    fitting.write_series(path, censored_series(simulated, 3), comments=["SYNTHETIC: fitting.simulate_series"])
    text = path.read_text()
    assert "\n300.0,10.0,,,0.0,0.05\n" in text  # the no-ripple rows carry A = 0 with an error
    assert main(["fit", str(path), "--fix", "k=3", "--json", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    out = json.loads(captured.out)
    assert [row["rippled_data"] for row in out["rows"]] == [False] * 4 + [True] * 6
    assert [row["rippled_model"] for row in out["rows"]] == [False] * 4 + [True] * 6
    assert out["onset"]["respected"] is True and out["onset"]["mismatched_lines"] == []
    assert out["optimizer"]["converged"] is True
    u = out["u_F_J_s_per_nN"]
    assert abs(u["value"] - TRUTH["u_F_J_s_per_nN"]) < 3 * u["err"]


def percent(value, true):
    return 100 * (value / true - 1)


def assert_printed(value, printed, unit):
    """value rounds to the figure docs/sections/fitting.md prints (half a unit of its last digit)."""
    assert abs(value - printed) <= 0.5 * unit * (1 + 1e-9), (value, printed, unit)


NAMES = ("n_F_nm_s_per_nN", "u_F_J_s_per_nN", "sigma_nm")


def test_documented_noise_free_fit_and_ten_seeds(simulated):
    """docs/sections/fitting.md, "No-ripple rows": 552 nN is 1.1 % below the onset, F_c = 558.0 nN; noise-free
    n_F +0.005 %, u_F +0.003 %, σ −0.002 %, F_c = 558.0 ± 5.2 nN; seeds 0–9 at 3 %: all converged, the onset
    respected in all 10, the 552 nN row binds in 2 (seeds 3 and 5) 0.14–0.16 % below Γ_c, the truth within
    2.3σ everywhere, χ²/dof 0.25 … 1.9 (9 dof)."""
    Gc = master_curves("1d").Gamma_c
    F_c = Gc * TRUTH["k_N_m"] * TRUTH["sigma_nm"] * V_UM_S / (TRUTH["u_F_J_s_per_nN"] * 1e15)
    assert_printed(F_c, 558.0, 0.1)
    assert_printed(-percent(552.0, F_c), 1.1, 0.1)
    r = fitting.fit(censored_series(simulated, None), fix={"k": TRUTH["k_N_m"]})
    assert r.converged and r.onset_respected and r.dof == 9
    for name, printed in zip(NAMES, (+0.005, +0.003, -0.002)):
        assert_printed(percent(r.values[name], TRUTH[name]), printed, 1e-3)
    assert_printed(r.derived["F_c_nN"][0], 558.0, 0.1)
    assert_printed(r.derived["F_c_nN"][1], 5.2, 0.1)

    bound, chi2_dof, binding = [], [], {}
    for seed in range(10):
        r = fitting.fit(censored_series(simulated, seed), fix={"k": TRUTH["k_N_m"]})
        assert r.converged and r.onset_respected and r.dof == 9, seed
        bound.append(max(abs(r.values[n] - TRUTH[n]) / r.errors[n] for n in NAMES))
        chi2_dof.append(r.chi2_dof)
        gap = percent(r.rows["Gamma"][3], Gc)
        assert gap < 0, seed
        if gap > -0.2:  # at the hinge: the row held just below the onset
            binding[seed] = gap
    assert sorted(binding) == [3, 5]
    assert_printed(-max(binding.values()), 0.14, 0.01)
    assert_printed(-min(binding.values()), 0.16, 0.01)
    assert 2.2 < max(bound) <= 2.3
    assert_printed(min(chi2_dof), 0.25, 0.01)
    assert_printed(max(chi2_dof), 1.9, 0.1)


def test_a_soft_hinge_lets_the_censored_row_above_the_onset(simulated, monkeypatch):
    """docs/sections/fitting.md: a soft hinge (ε 0.002, τ 0.01, no margin) puts the 552 nN row 0.015–0.17 %
    above the onset in 2 of 12 seeds (0–11): why the hinge is stiff."""
    import fitting.problem

    monkeypatch.setattr(fitting.problem, "ONSET_EPS", 2e-3)
    monkeypatch.setattr(fitting.problem, "ONSET_TAU", 1e-2)
    monkeypatch.setattr(fitting.problem, "ONSET_MARGIN", 0.0)
    Gc = master_curves("1d").Gamma_c
    above = {}
    for seed in range(12):
        r = fitting.fit(censored_series(simulated, seed), fix={"k": TRUTH["k_N_m"]})
        gap = percent(r.rows["Gamma"][3], Gc)
        if gap > 0:
            above[seed] = gap
            assert not r.onset_respected
    assert len(above) == 2
    assert_printed(min(above.values()), 0.015, 1e-3)
    assert_printed(max(above.values()), 0.17, 0.01)
