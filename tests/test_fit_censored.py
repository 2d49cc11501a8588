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
#: Γ = u_F F_N / (k σ v) = F_N / 1000 nN: four loads below the onset Γ_c = 0.5552 (F_c = 555 nN), the
#: highest 0.6 % below it, and six above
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
    """3 % noise on λ and A of the rippled rows; no-ripple rows as measure writes them: A = 0 ± 0.05 nm."""
    rng = np.random.default_rng(seed)
    r = sim.rippled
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
