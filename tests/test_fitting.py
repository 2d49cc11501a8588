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


def assert_printed(value, printed, unit):
    """value rounds to the figure a document prints: |value - printed| <= half a unit of its last digit."""
    assert abs(value - printed) <= 0.5 * unit * (1 + 1e-9), (value, printed, unit)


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


# fitting.md (in brief): "noise-free SYNTHETIC series within 0.01 % (load, k fixed) and 0.03 % (velocity)";
# docs/sections/fitting.md: load (k fixed) < 0.01 %, velocity "all within 0.03 %". Measured: load ≤ 4.6e-5
# (n_F +0.0046 %, u_F +0.0027 %, σ −0.0012 %), velocity ≤ 2.5e-4 (N −0.0249 %, N0 +0.0033 %, k −0.0105 %,
# σ +0.0185 %): the series were made with the default SmoothTracker, the master tables with a finer one,
# and the default's own ~0.02 % error is what the velocity fit sees.
NOISE_FREE_RTOL = {"load": 1e-4, "velocity": 3e-4}


def test_noise_free_load_series_recovered_within_0p01_percent_with_k_fixed(load_noisefree):
    r = fitting.fit(load_noisefree, fix={"k": LOAD_TRUTH["k_N_m"]})
    for name in ("n_F_nm_s_per_nN", "u_F_J_s_per_nN", "sigma_nm"):
        assert r.identifiable[name]
        assert r.values[name] == pytest.approx(LOAD_TRUTH[name], rel=NOISE_FREE_RTOL["load"]), name
    assert r.values["k_N_m"] == LOAD_TRUTH["k_N_m"] and r.errors["k_N_m"] == 0.0
    # the onset load: Γ_c k σ v / u_F with the truth
    F_c_true = r.derived["F_c_nN"][0] * 0 + master_curves("1d").Gamma_c * 3.0 * 40.0 * 10.0 / 1.2
    assert r.derived["F_c_nN"][0] == pytest.approx(F_c_true, rel=NOISE_FREE_RTOL["load"])
    # docs/sections/fitting.md: F_c = 558.0 ± 3.6 nN
    assert abs(r.derived["F_c_nN"][0] - 558.0) <= 0.05 and abs(r.derived["F_c_nN"][1] - 3.6) <= 0.05
    assert np.all(r.rows["rippled_model"] == load_noisefree.rippled)


def test_noise_free_velocity_series_with_lateral_force_recovers_everything(velocity_noisefree):
    r = fitting.fit(velocity_noisefree)
    for name, true in VELOCITY_TRUTH.items():
        assert r.identifiable[name], name
        assert r.values[name] == pytest.approx(true, rel=NOISE_FREE_RTOL["velocity"]), name
    assert r.chi2_dof < 0.05  # noise-free: only surrogate-vs-simulator error is left
    # docs/sections/fitting.md: N 79.980, N0 5.0002e-13, k 2.4997, σ 45.008, v_c = 7.964 ± 0.018 µm/s
    for name, printed, unit in (("N_nm_s", 79.980, 1e-3), ("N0_J_s", 5.0002e-13, 1e-17), ("k_N_m", 2.4997, 1e-4),
                                ("sigma_nm", 45.008, 1e-3)):
        assert_printed(r.values[name], printed, unit)
    v_c, v_c_err, _ = r.derived["v_c_um_s"]
    assert_printed(v_c, 7.964, 1e-3)
    assert_printed(v_c_err, 0.018, 1e-3)


def test_load_series_without_lateral_force_is_degenerate_in_N0_and_k(load_noisefree):
    r = fitting.fit(load_noisefree)
    assert not r.identifiable["u_F_J_s_per_nN"] and not r.identifiable["k_N_m"]
    assert r.values["k_N_m"] is None and r.errors["k_N_m"] is None
    assert r.identifiable["n_F_nm_s_per_nN"] and r.identifiable["sigma_nm"] and r.identifiable["N0_over_k"]
    ratio, err, _ = r.derived["N0_over_k"]
    # fitting.md: N0/k = 4.00011e-16 ± 0.045e-16 (+0.003 %)
    assert ratio == pytest.approx(LOAD_TRUTH["u_F_J_s_per_nN"] / LOAD_TRUTH["k_N_m"], rel=NOISE_FREE_RTOL["load"])
    assert_printed(ratio, 4.00011e-16, 1e-21)
    assert_printed(err, 0.045e-16, 1e-19)
    assert_printed(100 * (ratio / (LOAD_TRUTH["u_F_J_s_per_nN"] / LOAD_TRUTH["k_N_m"]) - 1), 0.003, 1e-3)
    assert 0 < err < 0.05 * ratio
    s = r.singular_values
    assert s.min() < 1e-9 * s.max()  # the exact symmetry (N0, k) -> (cN0, ck)


#: docs/sections/fitting.md, 3 % noise: name -> (value, error, unit of the last printed digit)
NOISY_PRINTED = {
    "synthetic_load_series": {"n_F_nm_s_per_nN": (0.1951, 0.0030, 1e-4), "u_F_J_s_per_nN": (1.194e-15, 0.013e-15, 1e-18),
                              "sigma_nm": (39.57, 0.58, 1e-2)},
    "synthetic_velocity_series": {"N_nm_s": (81.5, 1.2, 0.1), "N0_J_s": (4.98e-13, 0.06e-13, 1e-15),
                                  "k_N_m": (2.53, 0.04, 1e-2), "sigma_nm": (44.1, 0.5, 0.1)},
}


@pytest.mark.parametrize("name,fix,chi2_dof,dof", [("synthetic_load_series", {"k_N_m": 3.0}, 0.72, 13),
                                                  ("synthetic_velocity_series", {}, 1.16, 23)])
def test_three_percent_noise_truth_within_two_sigma(name, fix, chi2_dof, dof):
    """fitting.md (in brief): "with 3 % noise the truth lies within 2σ of the reported errors (χ²/dof 0.72 and 1.16)"."""
    series = fitting.read_series(DATA / f"{name}.csv")
    truth = LOAD_TRUTH if "load" in name else VELOCITY_TRUTH
    r = fitting.fit(series, fix=fix)
    for key, true in truth.items():
        if key in fix:
            continue
        assert r.errors[key] > 0
        assert abs(r.values[key] - true) < 2 * r.errors[key], (key, r.values[key], r.errors[key], true)
    assert_printed(r.chi2_dof, chi2_dof, 1e-2)
    assert r.dof == dof
    for key, (value, error, unit) in NOISY_PRINTED[name].items():
        assert_printed(r.values[key], value, unit)
        assert_printed(r.errors[key], error, unit)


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


def test_paper_figure_2_fits_as_documented():
    """docs/sections/fitting.md, "Figure 2": one row (λ, A, F_L,max; errors assumed) fitted alone, with k = 2,
    with k = 2 and σ = 50, and with σ = 50 alone; every printed figure at its printed precision."""
    series = fitting.read_series(DATA / "paper_figure2.csv")
    alone = fitting.fit(series)
    assert not any(alone.identifiable[name] for name in ("N_nm_s", "N0_J_s", "k_N_m", "sigma_nm"))

    r = fitting.fit(series, fix={"k": 2.0})  # σ = 11.8 ± 8.1 nm, N = 207 ± 53 nm/s, N0 = (3.3 ± 1.8)e-13, Γ = 1.41
    assert r.dof == 0 and r.chi2 < 1e-6
    for name, value, error, unit in (("sigma_nm", 11.8, 8.1, 0.1), ("N_nm_s", 207.0, 53.0, 1.0),
                                     ("N0_J_s", 3.3e-13, 1.8e-13, 1e-14)):
        assert r.identifiable[name]
        assert_printed(r.values[name], value, unit)
        assert_printed(r.errors[name], error, unit)
    assert_printed(r.rows["Gamma"][0], 1.41, 1e-2)

    r = fitting.fit(series, fix={"k": 2.0, "sigma": 50.0})  # χ² = 30.9 for 1 dof
    assert r.dof == 1
    assert_printed(r.chi2, 30.9, 0.1)

    # σ = 50 alone: k = 5.4 ± 1.4, N = 194 ± 72, N0 = (1.50 ± 0.30)e-12, Γ = 0.559 (at the onset), χ² = 1.35 (0 dof)
    r = fitting.fit(series, fix={"sigma": 50.0})
    assert r.dof == 0
    assert_printed(r.chi2, 1.35, 1e-2)
    for name, value, error, unit in (("k_N_m", 5.4, 1.4, 0.1), ("N_nm_s", 194.0, 72.0, 1.0),
                                     ("N0_J_s", 1.50e-12, 0.30e-12, 1e-14)):
        assert r.identifiable[name]
        assert_printed(r.values[name], value, unit)
        assert_printed(r.errors[name], error, unit)
    assert_printed(r.rows["Gamma"][0], 0.559, 1e-3)
    assert 0 < r.rows["Gamma"][0] / master_curves("1d").Gamma_c - 1 < 0.005  # just above the onset


def fitting_md():
    return (DATA.parent / "docs" / "sections" / "fitting.md").read_text()


def test_master_curve_table_in_fitting_md_states_the_shipped_tables():
    """The Γ_c row and the spline-error row of the fitting.md table are read from the tables' headers and
    check files (so a regenerated table that the document does not follow fails here)."""
    import csv
    import importlib.resources

    doc = fitting_md()
    tables = importlib.resources.files("rippljax.master").joinpath("tables")
    gamma_row = next(line for line in doc.splitlines() if line.startswith("| Γ_c (bisection"))
    error_row = next(line for line in doc.splitlines() if line.startswith("| worst spline error"))
    range_row = next(line for line in doc.splitlines() if line.startswith("| table range"))
    for law in ("1d", "3d"):
        text = tables.joinpath(f"master_curves_{law}.csv").read_text()
        brackets = dict(re.findall(r"(\d+): \[[0-9.]+, ([0-9.]+)\]", next(
            line for line in text.splitlines() if line.startswith("# Gamma_c: lowest"))))
        stated = f"{float(brackets['400']):.5f} ({float(brackets['200']):.5f} / {float(brackets['800']):.5f})"
        assert stated in gamma_row, (law, stated)
        assert f"{master_curves(law).Gamma_c:.5f}" == f"{float(brackets['400']):.5f}"
        rows = list(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))
        G = [float(row["Gamma"]) for row in rows]
        lam = [float(row["wavelength_over_sigma"]) for row in rows]
        assert f"Γ = {G[0]:.3f} … {G[-1]:.3f}" in range_row and f"{len(rows)} nodes" in range_row
        assert f"{max(lam):.0f})" in range_row
        if law == "1d":
            assert f"λ/σ = {lam[0]:.2f} … {max(lam):.0f}" in range_row
        check = tables.joinpath(f"master_curves_{law}_check.csv").read_text()
        worst = {}
        for row in csv.DictReader(line for line in check.splitlines() if not line.startswith("#")):
            worst[row["quantity"]] = max(worst.get(row["quantity"], 0.0), abs(float(row["relative_error"])))
        assert len({float(row["Gamma"]) for row in csv.DictReader(
            line for line in check.splitlines() if not line.startswith("#"))}) == len(rows) - 1
        assert f"at the {len(rows) - 1} midpoints" in error_row
        cells = error_row.split("|")[2 if law == "1d" else 3]
        for q in ("wavelength_over_sigma", "amplitude_v_over_N_sigma", "max_height_v_over_N_sigma",
                  "lateral_force_max_over_k_sigma"):
            assert f"{worst[q]:.1e}" in cells, (law, q, worst[q], cells)


def test_lateral_force_curve_against_the_papers_reading_as_documented():
    """fitting.md: p(Γ) is 0.42·2πΓ at Γ = 0.6, 0.54 at 0.8, 0.64 at 1.0, 0.92 at 1.2, 1.59 at 1.4."""
    curves = master_curves("1d")
    for G, printed in ((0.6, 0.42), (0.8, 0.54), (1.0, 0.64), (1.2, 0.92), (1.4, 1.59)):
        ratio = float(curves.lateral_force_max_over_k_sigma(np.asarray(G))) / (2 * np.pi * G)
        assert_printed(ratio, printed, 1e-2)
    assert "0.42·2πΓ at Γ = 0.6, 0.54 at 0.8, 0.64 at 1.0, 0.92 at 1.2, 1.59 at 1.4" in fitting_md()
