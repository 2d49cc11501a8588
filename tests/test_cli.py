"""The command line: JSON keys, files, timings, and bad input (exit code 2, one line naming the parameter)."""

import json
import subprocess
import sys

import pytest

from rippljax.cli import main


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "rippljax", *args], capture_output=True, text=True, timeout=600)


def test_json_defaults_are_figure_3a(capsys):
    assert main(["simulate", "--json", "--repeat", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("wavelength_nm", "amplitude_nm", "max_height_nm", "rippled", "n_slips", "Gamma", "inputs", "timing"):
        assert key in out
    assert out["wavelength_nm"] == pytest.approx(231.0, rel=0.02)
    assert out["inputs"]["sigma_nm"] == 50.0 and out["inputs"]["k_N_m"] == 2.0
    assert out["timing"]["warm_median_s"] > 0


def test_no_ripples_gives_null_wavelength(capsys):
    assert main(["simulate", "--json", "--N", "10", "--N0", "0.06e-12"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["wavelength_nm"] is None and out["rippled"] is False and out["n_slips"] == 0


def test_csv_and_plot_files(tmp_path, capsys):
    csv, png = tmp_path / "line.csv", tmp_path / "line.png"
    assert main(["simulate", "--length", "3", "--csv", str(csv), "--plot", str(png)]) == 0
    lines = csv.read_text().splitlines()
    assert lines[0] == "x_nm,height_nm"
    assert len(lines) > 100
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # existing files are not overwritten without --force
    assert main(["simulate", "--length", "3", "--csv", str(csv)]) == 2
    assert "--csv" in capsys.readouterr().err
    assert main(["simulate", "--length", "3", "--csv", str(csv), "--force"]) == 0


@pytest.mark.parametrize(
    "args, name",
    [
        (["--sigma", "0"], "--sigma"),
        (["--k", "-2"], "--k"),
        (["--v", "0"], "--v"),
        (["--length", "-1"], "--length"),
        (["--N", "-5"], "--N"),
        (["--N0", "-1e-12"], "--N0"),
        (["--k", "nan"], "--k"),
        (["--N0", "inf"], "--N0"),
        (["--v", "abc"], "--v"),
        (["--grid-step", "25"], "--grid-step"),
        (["--sigma", "2", "--grid-step", "1"], "--grid-step"),  # 1 nm is coarser than 0.4σ
        (["--bogus"], "--bogus"),
        (["--pileup", "2d"], "--pileup"),
        (["--solver", "fast"], "--solver"),
    ],
)
def test_bad_input(args, name, capsys):
    with pytest.raises(SystemExit) as info:
        code = main(["simulate", *args])
        raise SystemExit(code)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert name in err
    assert "Traceback" not in err


def test_module_entry_point_exit_code():
    done = run_cli("simulate", "--sigma", "-3")
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "--sigma" in done.stderr


def test_dynamic_tip_with_small_damping_approaches_the_tracker(capsys):
    # ε = γv/(kσ) = 1e-3: λ within 0.3 %, A within 1 % of the exact tracker (docs/sections/dynamic.md)
    common = ["simulate", "--json", "--length", "2"]
    assert main([*common, "--solver", "dynamic", "--damping", "1e-5"]) == 0
    dynamic = json.loads(capsys.readouterr().out)
    assert main([*common, "--solver", "quasistatic"]) == 0
    exact = json.loads(capsys.readouterr().out)
    assert dynamic["inputs"]["damping_N_s_m"] == 1e-5
    assert dynamic["wavelength_nm"] == pytest.approx(exact["wavelength_nm"], rel=0.01)
    assert dynamic["amplitude_nm"] == pytest.approx(exact["amplitude_nm"], rel=0.03)


@pytest.mark.parametrize("args, flag", [
    (["--solver", "dynamic"], "--damping"),
    (["--damping", "1e-4"], "--damping/--mass"),
    (["--solver", "dynamic", "--damping", "1e-4", "--mass", "-1"], "--mass"),
])
def test_bad_dynamic_tip_flags(args, flag):
    result = run_cli("simulate", *args)
    assert result.returncode == 2 and result.stderr.startswith(f"rippljax: error: {flag}:")


def test_accuracy_presets_set_the_resolution_and_agree():
    runs = {}
    for preset in ("fast", "default", "precise"):  # in subprocesses: precise switches the process to float64
        result = run_cli("simulate", "--json", "--length", "4", "--accuracy", preset)
        assert result.returncode == 0, result.stderr
        runs[preset] = json.loads(result.stdout)
    assert runs["fast"]["inputs"]["grid_step_nm"] == pytest.approx(20.0)  # 0.4σ
    assert runs["fast"]["inputs"]["support_step_nm"] == pytest.approx(10.0)  # 0.2σ
    assert runs["default"]["inputs"]["grid_step_nm"] == pytest.approx(10.0)  # 0.2σ
    assert runs["default"]["inputs"]["support_step_nm"] == pytest.approx(10.0)  # 0.2σ
    assert runs["precise"]["inputs"]["grid_step_nm"] == pytest.approx(2.0)  # 0.04σ
    assert runs["precise"]["inputs"]["x64"] is True
    # measured worst errors (benchmarks/bench_accuracy.py, over figure 3(a), near Γ_c and bumps):
    # fast ≈ 0.5 %, default ≈ 0.35 % (both ≈ 0.06 % at figure 3(a)), precise at the reference's floor
    for preset, rel in (("fast", 5e-3), ("default", 3e-3)):
        for key in ("wavelength_nm", "amplitude_nm"):
            assert runs[preset][key] == pytest.approx(runs["precise"][key], rel=rel)


