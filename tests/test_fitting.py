"""The fitting layer: recovery of known parameters from SYNTHETIC series (data/), errors, identifiability, CLI.

The synthetic series were made by the simulator itself (data/make_synthetic_series.py);
the fits use the master curves, so recovery also tests surrogate against simulator.
"""

import json
import pathlib
import re

import numpy as np
import pytest

import fitting
from fitting.measurements import MeasurementError, parse_series
from rippljax import cli
from rippljax.master import master_curves

DATA = pathlib.Path(__file__).resolve().parent.parent / "data"
LOAD_TRUTH = {"n_F_nm_s_per_nN": 0.2, "u_F_J_s_per_nN": 1.2e-15, "k_N_m": 3.0, "sigma_nm": 40.0}
VELOCITY_TRUTH = {"N_nm_s": 80.0, "N0_J_s": 0.5e-12, "k_N_m": 2.5, "sigma_nm": 45.0}


def truth_in_comments(series):
    """The truth as the synthetic file states it (so the test checks the file, not a copy)."""
    line = next(c for c in series.comments if c.startswith("truth:"))
    return {k: float(v) for k, v in re.findall(r"(\w+) = ([0-9.eE+-]+)", line.split(";")[0])}


@pytest.fixture(scope="module")
def load_noisefree():
    return fitting.read_series(DATA / "synthetic_load_series_noisefree.csv")


@pytest.fixture(scope="module")
def velocity_noisefree():
    return fitting.read_series(DATA / "synthetic_velocity_series_noisefree.csv")


def test_files_state_the_truth_used_here(load_noisefree, velocity_noisefree):
    assert truth_in_comments(load_noisefree) == pytest.approx(LOAD_TRUTH)
    assert truth_in_comments(velocity_noisefree) == pytest.approx(VELOCITY_TRUTH)
    assert any("SYNTHETIC" in c for c in load_noisefree.comments)


# README: "noise-free SYNTHETIC series within 0.01 %"; docs/sections/fitting.md: load (k fixed) < 0.01 %,
# velocity "all within 0.005 %". Measured: load ≤ 1.7e-5, velocity ≤ 3.3e-5.
NOISE_FREE_RTOL = {"load": 1e-4, "velocity": 5e-5}


def test_noise_free_load_series_recovered_within_0p01_percent_with_k_fixed(load_noisefree):
    r = fitting.fit(load_noisefree, fix={"k": LOAD_TRUTH["k_N_m"]})
    for name in ("n_F_nm_s_per_nN", "u_F_J_s_per_nN", "sigma_nm"):
        assert r.identifiable[name]
        assert r.values[name] == pytest.approx(LOAD_TRUTH[name], rel=NOISE_FREE_RTOL["load"]), name
    assert r.values["k_N_m"] == LOAD_TRUTH["k_N_m"] and r.errors["k_N_m"] == 0.0
    # the onset load: Γ_c k σ v / u_F with the truth
    F_c_true = r.derived["F_c_nN"][0] * 0 + master_curves("1d").Gamma_c * 3.0 * 40.0 * 10.0 / 1.2
    assert r.derived["F_c_nN"][0] == pytest.approx(F_c_true, rel=NOISE_FREE_RTOL["load"])
    # docs/sections/fitting.md: F_c = 555.2 ± 3.6 nN
    assert abs(r.derived["F_c_nN"][0] - 555.2) <= 0.05 and abs(r.derived["F_c_nN"][1] - 3.6) <= 0.05
    assert np.all(r.rows["rippled_model"] == load_noisefree.rippled)


def test_noise_free_velocity_series_with_lateral_force_recovers_everything(velocity_noisefree):
    r = fitting.fit(velocity_noisefree)
    for name, true in VELOCITY_TRUTH.items():
        assert r.identifiable[name], name
        assert r.values[name] == pytest.approx(true, rel=NOISE_FREE_RTOL["velocity"]), name
    assert r.chi2_dof < 0.05  # noise-free: only surrogate-vs-simulator error is left


def test_load_series_without_lateral_force_is_degenerate_in_N0_and_k(load_noisefree):
    r = fitting.fit(load_noisefree)
    assert not r.identifiable["u_F_J_s_per_nN"] and not r.identifiable["k_N_m"]
    assert r.values["k_N_m"] is None and r.errors["k_N_m"] is None
    assert r.identifiable["n_F_nm_s_per_nN"] and r.identifiable["sigma_nm"] and r.identifiable["N0_over_k"]
    ratio, err, _ = r.derived["N0_over_k"]
    # fitting.md: 4.00003e-16 (+0.0007 %; the doc prints +0.007 %)
    assert ratio == pytest.approx(LOAD_TRUTH["u_F_J_s_per_nN"] / LOAD_TRUTH["k_N_m"], rel=NOISE_FREE_RTOL["load"])
    assert 0 < err < 0.05 * ratio
    s = r.singular_values
    assert s.min() < 1e-9 * s.max()  # the exact symmetry (N0, k) -> (cN0, ck)


@pytest.mark.parametrize("name,fix,chi2_dof", [("synthetic_load_series", {"k_N_m": 3.0}, 0.72),
                                              ("synthetic_velocity_series", {}, 1.15)])
def test_three_percent_noise_truth_within_two_sigma(name, fix, chi2_dof):
    """README: "with 3 % noise the truth lies within 2σ of the reported errors (χ²/dof 0.72 and 1.15)"."""
    series = fitting.read_series(DATA / f"{name}.csv")
    truth = LOAD_TRUTH if "load" in name else VELOCITY_TRUTH
    r = fitting.fit(series, fix=fix)
    for key, true in truth.items():
        if key in fix:
            continue
        assert r.errors[key] > 0
        assert abs(r.values[key] - true) < 2 * r.errors[key], (key, r.values[key], r.errors[key], true)
    assert abs(r.chi2_dof - chi2_dof) <= 0.005 + 1e-3


def test_optimisers_agree_on_the_same_data(velocity_noisefree):
    chi2 = {m: fitting.fit(velocity_noisefree, fix={"k": 2.5}, method=m, n_starts=4).chi2 for m in ("lm", "lbfgs")}
    assert chi2["lbfgs"] == pytest.approx(chi2["lm"], rel=0.05, abs=1e-3)


def run_cli(capsys, *argv):
    code = cli.main(["fit", *map(str, argv), "--quiet"])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_json_keys_and_fix(capsys, tmp_path):
    code, out, _ = run_cli(capsys, DATA / "synthetic_velocity_series_noisefree.csv", "--json", "--fix", "k_N_m=2.5")
    assert code == 0
    result = json.loads(out)
    for key in ("N_nm_s", "N0_J_s", "k_N_m", "sigma_nm", "chi2_dof", "identifiable", "N0_over_k"):
        assert key in result
    assert result["k_N_m"] == {"value": 2.5, "err": 0.0, "fixed": True}
    assert result["N0_J_s"]["value"] == pytest.approx(VELOCITY_TRUTH["N0_J_s"], rel=NOISE_FREE_RTOL["velocity"])
    assert result["identifiable"]["N0_J_s"] is True

    code, out, _ = run_cli(capsys, DATA / "synthetic_load_series_noisefree.csv", "--json")
    result = json.loads(out)
    for key in ("n_F_nm_s_per_nN", "u_F_J_s_per_nN", "k_N_m", "sigma_nm", "F_c_nN"):
        assert key in result
    assert result["identifiable"]["k_N_m"] is False and result["identifiable"]["u_F_J_s_per_nN"] is False
    assert result["k_N_m"]["value"] is None
    assert result["N0_over_k"]["value"] == pytest.approx(1.2e-15 / 3.0, rel=NOISE_FREE_RTOL["load"])


def test_cli_bad_fix_and_existing_plot_exit_2(capsys, tmp_path):
    csv = DATA / "synthetic_load_series_noisefree.csv"
    code, out, err = run_cli(capsys, csv, "--fix", "spring=2")
    assert code == 2 and "spring" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    plot = tmp_path / "fit.png"
    plot.write_text("keep me")
    code, _, err = run_cli(capsys, csv, "--plot", plot)
    assert code == 2 and "--force" in err and plot.read_text() == "keep me"


HEADER = "F_N_nN,v_um_s,wavelength_nm,wavelength_err_nm,amplitude_nm,amplitude_err_nm"


@pytest.mark.parametrize("text,where,words", [
    ("F_N_nN,v_um_s,wavelength_nm,wavelength_err_nm,amplitude_nm\n500,10,200,5,1\n", ":1:6:", "amplitude_err_nm"),
    (f"# c\n{HEADER}\n500,10,abc,5,1,0.1\n", ":3:3:", "expected a number"),
    (f"{HEADER}\n500,10,200,5,1,0.1\n500,-10,200,5,1,0.1\n", ":3:2:", "positive"),
    (f"{HEADER}\n500,10,200,0,1,0.1\n", ":2:4:", "positive"),
    (f"{HEADER}\n# only comments\n", ":2:1:", "no data rows"),
    ("", ":1:1:", "no header"),
    (f"{HEADER}\n500,10,200,5,1\n", ":2:6:", "expected 6 cells"),
    (f"{HEADER}\n500,10,200,,1,0.1\n", ":2:4:", "wavelength_err_nm"),
    (f"{HEADER},wavelength_um\n", ":1:7:", "unknown column"),
    (f"{HEADER}\n500,10,,,,\n", ":2:3:", "no row has a wavelength"),
])
def test_bad_csv_errors_name_file_line_and_column(tmp_path, capsys, text, where, words):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(MeasurementError) as info:
        fitting.read_series(path)
    message = str(info.value)
    assert message.startswith(f"{path}{where}") and words in message, message
    code, _, err = run_cli(capsys, path)
    assert code == 2 and err.strip() == f"rippljax: error: {message}"


def test_empty_wavelength_means_no_ripples():
    s = parse_series(f"{HEADER}\n500,10,200,5,1,0.1\n300,10,,,,\n")
    assert s.rippled.tolist() == [True, False] and s.n_data == 2
