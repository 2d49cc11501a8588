"""Whatever ``rippljax measure`` writes, ``rippljax fit`` reads: single files with --csv-row and directories
with conditions tables, with and without the lateral force, and images without ripples (flat ones too),
piped into the fit on the SYNTHETIC files of data/afm/ (truth in data/afm/truth.csv)."""

import json
import pathlib
import shutil

import numpy as np
import pytest

import fitting
import gwyfile  # noqa: F401  (a core dependency: a failed import fails the run, never skips it)
import rippljax.afm as afm
from rippljax.cli import main

AFM = pathlib.Path(__file__).resolve().parent.parent / "data" / "afm"
SERIES = AFM / "series"
#: the scene every series file was simulated from (data/afm/truth.csv): v = 6, 8, 10, 12 µm/s
TRUTH = {"N_nm_s": 100.0, "N0_J_s": 6e-13, "k_N_m": 2.0, "sigma_nm": 50.0}
#: k σ p(Γ) of the master curves at the truth, rounded: a lateral force consistent with the images
FORCE_NN = {6: 401.7, 8: 241.8, 10: 159.4}


def truth_rows():
    """data/afm/truth.csv: file -> its row (the simulator's own observables of each file's line)."""
    import csv
    lines = [line for line in (AFM / "truth.csv").read_text().splitlines() if not line.startswith("#")]
    return {row["file"]: row for row in csv.DictReader(lines)}


def measure(capsys, *args):
    code = main(["measure", *map(str, args)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def fit_json(capsys, path, *args):
    code = main(["fit", str(path), "--json", "--quiet", *map(str, args)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert captured.err == ""  # no library noise on stderr
    return json.loads(captured.out)


def flat_image(path, noise_nm=0.0, seed=0):
    """A SYNTHETIC image without ripples: zeros (the measurement gives A = 0 with a zero error) or noise."""
    height = np.random.default_rng(seed).normal(0.0, noise_nm, (8, 256)) if noise_nm else np.zeros((8, 256))
    afm.write_gwy(path, {"Height": height}, 39.0)
    return path


def test_directory_with_its_conditions_table_fits_back_the_truth(capsys, tmp_path):
    out = tmp_path / "series.csv"
    code, _, err = measure(capsys, SERIES, "--output", out)
    assert code == 0 and err == ""
    series = fitting.read_series(out)
    assert series.rippled.tolist() == [True, False, True, True]  # files in name order: v = 10, 12, 6, 8
    result = fit_json(capsys, out, "--fix", "k=2")
    assert result["optimizer"]["converged"] is True and result["onset"]["respected"] is True
    rows = {r["v_um_s"]: r for r in result["rows"]}
    assert rows[12.0]["rippled_data"] is False and rows[12.0]["rippled_model"] is False
    assert {"F_N_nN", "v_um_s", "Gamma", "rippled_data", "rippled_model", "wavelength_model_nm",
            "amplitude_model_nm", "lateral_force_max_model_nN"} == set(rows[12.0])
    for name in ("N_nm_s", "N0_J_s", "sigma_nm"):
        assert result[name]["value"] == pytest.approx(TRUTH[name], rel=0.01), name
    # docs/sections/fitting.md (and afm.md): N 99.569 ± 0.064 (−0.43 %), N0 6.0001e-13 (+0.002 %),
    # σ 50.0004 ± 0.0024 (+0.0008 %), χ²/dof = 17.3/3; each at its printed precision
    for name, value, unit in (("N_nm_s", 99.569, 1e-3), ("N0_J_s", 6.0001e-13, 1e-17), ("sigma_nm", 50.0004, 1e-4)):
        assert abs(result[name]["value"] - value) <= 0.5 * unit, (name, result[name]["value"])
    assert abs(result["N_nm_s"]["err"] - 0.064) <= 0.0005 and abs(result["sigma_nm"]["err"] - 0.0024) <= 0.00005
    for name, percent, unit in (("N_nm_s", -0.43, 0.01), ("N0_J_s", +0.002, 0.001), ("sigma_nm", +0.0008, 0.0001)):
        assert abs(100 * (result[name]["value"] / TRUTH[name] - 1) - percent) <= 0.5 * unit, name
    assert result["dof"] == 3 and abs(result["chi2"] - 17.3) <= 0.05


def copy_series(tmp_path, table):
    d = tmp_path / "images"
    d.mkdir()
    for f in SERIES.glob("*.gwy"):
        shutil.copy(f, d / f.name)
    (d / "conditions.csv").write_text(table)
    return d


def force_table(with_error):
    lines = ["# SYNTHETIC velocity series; lateral forces from the master curves at the truth",
             "file,F_N_nN,v_um_s,lateral_force_max_nN" + (",lateral_force_max_err_nN" if with_error else "")]
    for v in (6, 8, 10, 12):
        force = FORCE_NN.get(v)
        cells = [f"F530nN_v{v}ums_SYNTHETIC.gwy", "530", str(v), "" if force is None else f"{force:g}"]
        if with_error:
            cells.append("" if force is None else f"{0.05 * force:g}")
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("with_error", [True, False], ids=["error-given", "error-assumed"])
def test_directory_with_lateral_force_pins_k(capsys, tmp_path, with_error):
    d = copy_series(tmp_path, force_table(with_error))
    out = tmp_path / "series.csv"
    code, _, err = measure(capsys, d, "--output", out)
    assert code == 0
    text = out.read_text()
    header = [line for line in text.splitlines() if not line.startswith("#")][0]
    assert header.endswith(",lateral_force_max_nN,lateral_force_max_err_nN")
    if with_error:
        assert err == "" and "ASSUMED" not in text
    else:
        # the assumption is stated: one line on stderr naming the table lines, a '#' line before each row
        assert err.count("\n") == 1 and "conditions.csv: lines 3, 4, 5" in err and "10 %" in err
        assert text.count("# lateral_force_max_err_nN of") == 3
    result = fit_json(capsys, out)
    assert result["optimizer"]["converged"] is True
    assert result["identifiable"]["k_N_m"] is True and result["identifiable"]["N0_J_s"] is True
    k = result["k_N_m"]
    assert abs(k["value"] - TRUTH["k_N_m"]) < 3 * k["err"] + 0.01 * TRUTH["k_N_m"]
    assert k["err"] < (0.05 if with_error else 0.1) * k["value"]
    # docs/sections/fitting.md: k = 2.00 ± 0.06 (5 % force errors given), ± 0.12 (the 10 % assumed)
    assert abs(k["value"] - 2.00) <= 0.005 and abs(k["err"] - (0.06 if with_error else 0.12)) <= 0.005
    assert [r["rippled_data"] for r in result["rows"]] == [True, False, True, True]


def test_csv_rows_of_single_files_and_flat_images_into_fit(capsys, tmp_path):
    flat = flat_image(tmp_path / "flat_zero.gwy")
    noisy = flat_image(tmp_path / "flat_noise.gwy", noise_nm=0.1)
    rows = []
    for path, v in [(SERIES / f"F530nN_v{v}ums_SYNTHETIC.gwy", v) for v in (6, 8, 10, 12)] + [(flat, 14), (noisy, 16)]:
        code, row, err = measure(capsys, path, "--csv-row", f"F_N_nN=530,v_um_s={v}")
        assert code == 0 and err == "", err
        rows.append(row.strip())
    assert rows[4] == "530,14,,,0,0"  # the flat image: no ripples, A = 0 with a zero error
    csv = tmp_path / "rows.csv"
    csv.write_text(",".join(fitting.REQUIRED) + "\n" + "\n".join(rows) + "\n")
    series = fitting.read_series(csv)
    assert series.rippled.tolist() == [True, True, True, False, False, False]
    result = fit_json(capsys, csv, "--fix", "k_N_m=2")
    assert [r["rippled_data"] for r in result["rows"]] == [True, True, True, False, False, False]
    assert [r["rippled_model"] for r in result["rows"]] == [True, True, True, False, False, False]
    assert result["optimizer"]["converged"] and result["onset"]["no_ripple_rows"] == 3
    assert result["N_nm_s"]["value"] == pytest.approx(TRUTH["N_nm_s"], rel=0.01)
    assert result["N0_J_s"]["value"] == pytest.approx(TRUTH["N0_J_s"], rel=0.01)


def test_csv_row_with_lateral_force_has_both_columns(capsys, tmp_path):
    rows = []
    for v in (6, 8, 10, 12):
        force = FORCE_NN.get(v, 44.0)
        code, row, err = measure(capsys, SERIES / f"F530nN_v{v}ums_SYNTHETIC.gwy", "--csv-row",
                                 f"F_N_nN=530,v_um_s={v},lateral_force_max_nN={force}")
        assert code == 0
        assert err.count("\n") == 1 and "ASSUMED" in err and "--csv-row" in err
        rows.append(row.strip())
    assert rows[0].startswith("# lateral_force_max_err_nN of F530nN_v6ums_SYNTHETIC.gwy ASSUMED 10 %")
    assert rows[0].splitlines()[1].endswith(",401.7,40.17")
    assert rows[3] == "530,12,,,0.151469,0.00285476,44,"  # no ripples: the force is not fitted, no error assumed
    # against the files' truth (data/afm/truth.csv): λ of the rippled images within 0.01 %, A within 1.3 %
    # (the measured A is biased low by the levelling and the noise); the 12 µm/s image has no ripples
    # in the simulator either, and what measure reports as its A is the 0.1 nm pixel noise, not ripples
    truth = truth_rows()
    amplitude_low = []
    for v, row in zip((6, 8, 10, 12), rows):
        cells = row.splitlines()[-1].split(",")
        t = truth[f"series/F530nN_v{v}ums_SYNTHETIC.gwy"]
        assert float(cells[1]) == float(t["v_um_s"]) == v
        if t["wavelength_nm"]:
            assert float(cells[2]) == pytest.approx(float(t["wavelength_nm"]), rel=1e-4), v
            assert float(cells[4]) == pytest.approx(float(t["amplitude_nm"]), rel=0.013), v
            assert float(cells[5]) > 0 and cells[-1] == f"{0.1 * FORCE_NN[v]:g}"
            amplitude_low.append(-100 * (float(cells[4]) / float(t["amplitude_nm"]) - 1))
        else:
            assert cells[2] == cells[3] == "" and cells[-1] == ""
            assert float(t["amplitude_nm"]) < float(cells[4]) < float(t["amplitude_nm"]) + 2 * float(t["noise_nm"])
    # docs/sections/fitting.md: "the measured A is 0.3–1.1 % below the simulator's"
    assert abs(min(amplitude_low) - 0.3) <= 0.05 and abs(max(amplitude_low) - 1.1) <= 0.05
    csv = tmp_path / "rows.csv"
    csv.write_text(",".join(fitting.COLUMNS) + "\n" + "\n".join(rows) + "\n")
    result = fit_json(capsys, csv)
    assert result["identifiable"]["k_N_m"] and result["optimizer"]["converged"]
    assert result["k_N_m"]["value"] == pytest.approx(TRUTH["k_N_m"], rel=0.15)


def test_csv_row_with_lateral_force_error_given(capsys):
    code, row, err = measure(capsys, SERIES / "F530nN_v10ums_SYNTHETIC.gwy", "--csv-row",
                             "F_N_nN=530,v_um_s=10,lateral_force_max_nN=159.4,lateral_force_max_err_nN=8")
    assert code == 0 and err == ""
    assert row.strip().endswith(",159.4,8") and len(row.strip().split(",")) == 8


@pytest.mark.parametrize("conditions, message", [
    ("F_N_nN=0,v_um_s=10", "F_N_nN: must be a finite number > 0"),
    ("F_N_nN=530,v_um_s=10,lateral_force_max_err_nN=3", "without lateral_force_max_nN"),
    ("F_N_nN=530,v_um_s=10,lateral_force_max_nN=0", "lateral_force_max_nN: must be a finite number > 0"),
    ("F_N_nN=530,v_um_s=10,v_um_s=12", "v_um_s given twice"),
])
def test_csv_row_refuses_what_fit_would_refuse(capsys, conditions, message):
    code, out, err = measure(capsys, SERIES / "F530nN_v10ums_SYNTHETIC.gwy", "--csv-row", conditions)
    assert code == 2 and out == "" and err.count("\n") == 1 and message in err, err


@pytest.mark.parametrize("table, message", [
    ("file,F_N_nN,v_um_s\n# note\nF530nN_v6ums_SYNTHETIC.gwy,530,6\nF530nN_v6ums_SYNTHETIC.gwy,530,7\n",
     "conditions.csv: line 4: file 'F530nN_v6ums_SYNTHETIC.gwy' already has a row (line 3)"),
    ("file,F_N_nN,v_um_s\n\nF530nN_v6ums_SYNTHETIC.gwy,-530,6\n", "conditions.csv: line 3: F_N_nN"),
    ("file,F_N_nN,v_um_s,lateral_force_max_err_nN\nF530nN_v6ums_SYNTHETIC.gwy,530,6,3\n",
     "line 2: lateral_force_max_err_nN is given without lateral_force_max_nN"),
    ("file,F_N_nN,v_um_s,v_um_s\n", "line 1: column 'v_um_s' appears twice"),
])
def test_conditions_table_errors_name_the_line(capsys, tmp_path, table, message):
    d = copy_series(tmp_path, table)
    code, out, err = measure(capsys, d)
    assert code == 2 and err.count("\n") == 1 and message in err, err


def test_zero_error_of_a_rippled_image_is_floored_and_said(capsys, tmp_path):
    """Identical noise-free lines: the scatter over lines is exactly zero; the row gets a stated assumed error."""
    import rippljax as rj

    sim = rj.simulate(rj.figure_3("a"))
    image, pixel, spacing = afm.image_from_line(np.asarray(sim.x_nm, float), np.asarray(sim.height_nm, float),
                                                length_nm=10_000.0, n_pixels=512, n_lines=4)
    path = tmp_path / "identical_lines.gwy"
    afm.write_gwy(path, {"Height": image}, pixel, spacing)
    code, out, err = measure(capsys, path, "--csv-row", "F_N_nN=530,v_um_s=10")
    assert code == 0
    lines = out.strip().splitlines()
    assert all(line.startswith("#") and "ASSUMED" in line for line in lines[:-1]) and len(lines) >= 2
    row = fitting.parse_series(",".join(fitting.REQUIRED) + "\n" + out)
    assert row.rippled[0] and row.wavelength_err_nm[0] > 0 and row.amplitude_err_nm[0] > 0
    assert err.count("ASSUMED") == len(lines) - 1
