"""Fitting with a viscoplastic τ (fitting/viscoplastic.py): a SYNTHETIC velocity series with finite τ fitted back.

data/synthetic_viscoplastic_series{,_noisefree}.csv: N = 80 nm/s, N0 = 0.5e-12 J/s,
k = 2.5 N/m, σ = 45 nm, τ = 0.08 s, 13 velocities 0.1-9 µm/s (made by
data/make_synthetic_series.py; SYNTHETIC, truth in the file's comments). Each fit runs
the rows through the simulator: minutes on the shared 2-core CPU, hence ``slow``.
"""

import json
import pathlib

import numpy as np
import pytest

import fitting

DATA = pathlib.Path(__file__).resolve().parent.parent / "data"
TRUTH = {"N_nm_s": 80.0, "N0_J_s": 0.5e-12, "k_N_m": 2.5, "sigma_nm": 45.0, "indentation_tau_s": 0.08}


def test_truth_is_in_the_file():
    series = fitting.read_series(DATA / "synthetic_viscoplastic_series.csv")
    text = " ".join(series.comments)
    assert "SYNTHETIC" in text and "indentation_tau_s = 0.08" in text
    assert series.one_load and series.n_rows == 13 and series.rippled.sum() == 12


def test_tau_arguments_are_checked():
    series = fitting.read_series(DATA / "synthetic_viscoplastic_series.csv")
    with pytest.raises(ValueError, match="^method: "):
        fitting.fit(series, tau="free", method="adam")
    with pytest.raises(ValueError, match="^tau: "):
        fitting.fit(series, tau="sometimes")
    with pytest.raises(ValueError, match="^tau: "):
        fitting.fit(series, tau=1e9)
    for kwargs, name in (({"n_starts": 0}, "n_starts"), ({"max_iter": 0}, "max_iter"),
                         ({"length_over_sigma": -1.0}, "length_over_sigma"), ({"pileup": "2d"}, "pileup")):
        with pytest.raises(ValueError, match=f"^{name}: "):
            fitting.fit_viscoplastic(series, **kwargs)


def test_cli_fit_tau_flags(capsys):
    from rippljax.cli.main import main

    path = str(DATA / "synthetic_viscoplastic_series.csv")
    for args, message in ((["--tau", "abc"], "--tau: expected a number of seconds or 'free'"),
                          (["--tau", "-1"], "--tau: must be a positive number"),
                          (["--tau", "free", "--method", "adam"], "--method: a fit with --tau"),
                          (["--tau", "1", "--tau", "2"], "--tau: given more than once")):
        with pytest.raises(SystemExit) as info:
            raise SystemExit(main(["fit", path, "--quiet", *args]))
        assert info.value.code == 2
        err = capsys.readouterr().err.strip()
        assert message in err and "\n" not in err


@pytest.mark.slow
def test_velocity_series_with_finite_tau_fitted_back():
    """Noise-free: every parameter and τ within 0.01 % (docs/sections/viscoplastic.md)."""
    series = fitting.read_series(DATA / "synthetic_viscoplastic_series_noisefree.csv")
    result = fitting.fit(series, tau="free")
    assert result.converged
    assert result.identifiable["indentation_tau_s"]
    for name, truth in TRUTH.items():
        assert result.values[name] == pytest.approx(truth, rel=1e-4), name
    assert result.onset["respected"]
    out = result.to_json()
    json.dumps(out)
    assert out["indentation_tau_s"]["fixed"] is False and out["indentation_tau_s"]["err"] > 0
    assert out["predictions"].startswith("simulator")


@pytest.mark.slow
def test_noisy_series_truth_within_errors():
    series = fitting.read_series(DATA / "synthetic_viscoplastic_series.csv")
    result = fitting.fit(series, tau="free")
    assert result.identifiable["indentation_tau_s"]
    # docs/sections/viscoplastic.md: the fitted values and errors to their three printed digits, every
    # parameter within 2σ of the truth, χ²/dof 0.65
    printed = {"N_nm_s": (81.2, 1.03), "N0_J_s": (4.98e-13, 7.93e-15), "k_N_m": (2.49, 0.0340),
               "sigma_nm": (44.6, 0.631), "indentation_tau_s": (0.0784, 0.000944)}
    for name, truth in TRUTH.items():
        value, err = printed[name]
        assert float(f"{result.values[name]:.3g}") == pytest.approx(value, rel=1e-9), name
        assert float(f"{result.errors[name]:.3g}") == pytest.approx(err, rel=1e-9), name
        assert abs(result.values[name] - truth) < 2.0 * result.errors[name], name
    assert round(result.chi2 / result.dof, 2) == 0.65


@pytest.mark.slow
def test_tau_not_identifiable_from_fast_rows():
    """The τ = ∞ SYNTHETIC velocity series (2.8-9 µm/s) cannot tell τ from ∞: a lower bound instead."""
    series = fitting.read_series(DATA / "synthetic_velocity_series_noisefree.csv")
    result = fitting.fit(series, tau="free")
    assert not result.identifiable["indentation_tau_s"]
    assert result.values["indentation_tau_s"] is None
    bound = result.extra["tau_lower_bound_s"]
    assert bound is not None and bound > 1.0  # seconds: the rows are at vτ/σ > 60 for any τ above it
    for name in ("N_nm_s", "sigma_nm"):
        assert result.values[name] == pytest.approx({"N_nm_s": 80.0, "sigma_nm": 45.0}[name], rel=0.02)
