"""rippljax fit's robustness: conflicting fixes, honest convergence of every optimiser, outputs validated
before any computation and written only on success, no library noise on stderr."""

import json
import logging
import os
import pathlib
import re
import warnings

import pytest

import fitting
from rippljax.cli import fit as fit_command
from rippljax.cli import main

DATA = pathlib.Path(__file__).resolve().parent.parent / "data"
VELOCITY = DATA / "synthetic_velocity_series.csv"
LOAD_NOISEFREE = DATA / "synthetic_load_series_noisefree.csv"


def run(capsys, *argv):
    code = main(["fit", *map(str, argv)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


# ---------------------------------------------------------------- fixes
@pytest.mark.parametrize("fixes, named", [
    (["k=2", "k_N_m=3"], ("k=2", "k_N_m=3")),
    (["k_N_m=3", "k=2"], ("k_N_m=3", "k=2")),
    (["k=2", "k=2"], ("k=2", "k=2")),
    (["sigma=40", "sigma_nm=40"], ("sigma=40", "sigma_nm=40")),
    (["u_F=1e-15", "u_F_J_s_per_nN=2e-15"], ("u_F=1e-15", "u_F_J_s_per_nN=2e-15")),
])
def test_a_parameter_fixed_twice_exits_2_naming_both(capsys, monkeypatch, fixes, named):
    monkeypatch.setattr(fitting.master_fit, "solve", lambda *a, **k: pytest.fail("computed"))
    argv = [LOAD_NOISEFREE, "--quiet"] + [x for f in fixes for x in ("--fix", f)]
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert "given twice" in err and all(n in err for n in named), err


def test_library_refuses_a_parameter_fixed_twice():
    series = fitting.read_series(LOAD_NOISEFREE)
    for fix in ({"k": 2.0, "k_N_m": 2.0}, [("k_N_m", 3.0), ("k", 2.0)]):
        with pytest.raises(ValueError, match="k_N_m given twice"):
            fitting.fit(series, fix=fix)


def test_fit_profile_library_refuses_a_parameter_fixed_twice():
    import rippljax.afm as afm  # the project's own package: a failed import must fail, not skip

    with pytest.raises(ValueError, match=r"k_N_m given twice: k=2 and k_N_m=3"):
        afm.fit_profile(None, v_um_s=10.0, fix={"k": 2.0, "k_N_m": 3.0})


@pytest.mark.parametrize("kwargs, name", [({"method": "newton"}, "method"), ({"n_starts": 0}, "n_starts"),
                                          ({"n_starts": True}, "n_starts"), ({"n_starts": 2.0}, "n_starts"),
                                          ({"pileup": "2d"}, "pileup"), ({"offset": "yes"}, "offset"),
                                          ({"progress": 1}, "progress"), ({"fix": {"k": float("nan")}}, "fix"),
                                          ({"fix": {"k": -2.0}}, "fix"), ({"fix": {"k": True}}, "fix"),
                                          ({"fix": "k=2"}, "fix"), ({"fix": [("k", 2.0, 3.0)]}, "fix"),
                                          ({"fix": {"k": 1e9}}, "fix"), ({"fix": {"q": 1.0}}, "fix"),
                                          ({"curves": "1d"}, "curves"), ({"tau": "sometimes"}, "tau"),
                                          ({"tau": 1e9}, "tau"), ({"tau": True}, "tau"),
                                          ({"tau": "free", "method": "adam"}, "method")])
def test_library_validates_its_arguments(kwargs, name):
    """The library names its parameter (``n_starts``), never a command-line flag (``--starts``)."""
    with pytest.raises(ValueError, match=f"^{name}: ") as info:
        fitting.fit(fitting.read_series(LOAD_NOISEFREE), **kwargs)
    assert "--" not in str(info.value)


def test_library_refuses_what_is_not_a_series():
    with pytest.raises(ValueError, match="^series: expected a fitting.Series"):
        fitting.fit({"F_N_nN": [1.0]})


@pytest.mark.parametrize("argv, flag", [(["--fix", "q=1"], "--fix: unknown parameter 'q'"),
                                        (["--fix", "k=1e9"], "--fix: k_N_m = 1e+09 is outside its range"),
                                        (["--starts", "0"], "--starts: must be 1 to"),
                                        (["--offset-load", "--fix", "F_0=1e9"], "--fix: F_0_nN")])
def test_command_line_spells_the_library_parameters_as_flags(capsys, argv, flag):
    code, out, err = run(capsys, LOAD_NOISEFREE, "--quiet", *argv)
    assert code == 2 and out == "" and err.count("\n") == 1 and flag in err, err


def test_no_library_error_of_the_fitting_layer_names_a_flag():
    """Flags are the command line's: no ``ValueError("--...")`` in fitting/."""
    import pathlib

    for path in sorted((pathlib.Path(fitting.__file__).parent).glob("*.py")):
        text = path.read_text()
        assert not re.search(r"ValueError\(f?[\"']--", text), path.name


# ---------------------------------------------------------------- convergence
@pytest.mark.parametrize("method", ["lm", "lbfgs", "optimistix"])
def test_optimisers_that_reach_the_optimum_say_so(method):
    r = fitting.fit(fitting.read_series(LOAD_NOISEFREE), fix={"k": 3.0}, method=method, n_starts=4)
    o = r.optimiser
    assert r.converged and o["converged"] is True and 1 <= o["starts_converged"] <= 4
    assert 0 <= o["predicted_chi2_decrease"] <= 1e-2
    assert r.values["u_F_J_s_per_nN"] == pytest.approx(1.2e-15, rel=0.01)


def test_adam_that_stalls_exits_3_unless_kept(capsys, tmp_path):
    png = tmp_path / "fit.png"
    code, out, err = run(capsys, VELOCITY, "--method", "adam", "--json", "--quiet", "--plot", png)
    assert code == 3 and out == "" and err.count("\n") == 1
    assert "did not converge" in err and "--allow-unconverged" in err and "adam" in err
    assert not png.exists() and os.listdir(tmp_path) == []  # nothing written, no temporary left
    code, out, err = run(capsys, VELOCITY, "--method", "adam", "--json", "--quiet", "--plot", png,
                         "--allow-unconverged")
    assert code == 0 and err.count("\n") == 1 and "did not converge" in err
    result = json.loads(out)
    assert result["optimizer"]["converged"] is False and result["optimizer"]["predicted_chi2_decrease"] > 1
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and os.listdir(tmp_path) == ["fit.png"]


# ---------------------------------------------------------------- outputs
@pytest.mark.parametrize("case", ["exists", "directory", "suffix", "no_suffix", "missing_dir"])
def test_plot_path_is_checked_before_any_computation(capsys, monkeypatch, tmp_path, case):
    monkeypatch.setattr(fit_command, "fit", lambda *a, **k: pytest.fail("computed before checking --plot"))
    path = {"exists": tmp_path / "old.png", "directory": tmp_path, "suffix": tmp_path / "fit.xyz",
            "no_suffix": tmp_path / "fit", "missing_dir": tmp_path / "nowhere" / "fit.png"}[case]
    if case == "exists":
        path.write_bytes(b"keep me")
    code, out, err = run(capsys, LOAD_NOISEFREE, "--plot", path, "--quiet")
    assert code == 2 and out == "" and err.count("\n") == 1 and "--plot" in err, err
    if case == "exists":
        assert path.read_bytes() == b"keep me"


def test_plot_not_written_when_a_later_step_fails(capsys, monkeypatch, tmp_path):
    def broken(*a, **k):
        raise ValueError("simulator check failed")

    monkeypatch.setattr(fit_command, "simulator_check", broken)
    png = tmp_path / "fit.png"
    code, out, err = run(capsys, LOAD_NOISEFREE, "--fix", "k=3", "--plot", png, "--simulate-check", "--quiet")
    assert code == 2 and "simulator check failed" in err and out == ""
    assert os.listdir(tmp_path) == []


def test_library_warnings_and_logs_stay_off_stderr(capsys, monkeypatch):
    real = fit_command.fit

    def noisy(*a, **k):
        warnings.warn("overflow encountered in exp", RuntimeWarning)
        logging.getLogger("jax._src.xla_bridge").warning("An NVIDIA GPU may be present on this machine")
        return real(*a, **k)

    monkeypatch.setattr(fit_command, "fit", noisy)
    code, out, err = run(capsys, LOAD_NOISEFREE, "--fix", "k=3", "--json")
    assert code == 0
    assert "overflow" not in err and "NVIDIA" not in err
    assert all(line.startswith("fit: ") for line in err.splitlines()), err  # progress lines only
    assert json.loads(out)["warnings"] == ["RuntimeWarning: overflow encountered in exp"]
    code, out, err = run(capsys, LOAD_NOISEFREE, "--fix", "k=3", "--quiet")
    assert code == 0 and err == "" and "numerical warnings: 1" in out and "converged" in out


def test_the_named_case_where_optimistix_does_not_converge():
    """docs/sections/fitting.md: on the load series with an offset load (k fixed, F_0 at its lower bound)
    optimistix's Levenberg-Marquardt stops after its 256 steps with a Gauss-Newton step still worth 0.40
    in χ²; the driver's converges, at the same optimum to 1e-6 where both agree (F_0 at the bound)."""
    series = fitting.read_series(DATA / "synthetic_load_series.csv")
    ours = fitting.fit(series, fix={"k": 3.0}, offset=True)
    theirs = fitting.fit(series, fix={"k": 3.0}, offset=True, method="optimistix")
    assert ours.converged and ours.optimiser["predicted_chi2_decrease"] < 1e-10
    assert not theirs.converged and theirs.optimiser["iterations"] == 256
    assert abs(theirs.optimiser["predicted_chi2_decrease"] - 0.40) <= 0.005
    lo = 1e-3 * float(series.F_N_nN.min())
    assert lo == pytest.approx(0.4)
    assert ours.values["F_0_nN"] == pytest.approx(lo, rel=1e-9)


@pytest.mark.parametrize("library, flag", [("fix: k_N_m must be positive", "--fix: k_N_m must be positive"),
                                           ("v_um_s: the scan velocity", "--v: the scan velocity"),
                                           ("pileup: expected 1d or 3d", "--pileup: expected 1d or 3d")])
def test_fit_profile_spells_the_library_parameters_as_flags(capsys, monkeypatch, library, flag):
    import rippljax.cli.measure as measure_cli

    def refuses(*args, **kwargs):
        raise ValueError(library)

    monkeypatch.setattr(measure_cli, "fit_profile", refuses)
    code = main(["fit-profile", str(DATA / "afm" / "ripples_3a_SYNTHETIC.gwy"), "--v", "10", "--fix", "k=2"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and flag in err, err
