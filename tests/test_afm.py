"""rippljax.afm: readers (.gwy round trip, text, .npy), measurement of simulated images against the
simulator's own observables, the ``rippljax measure`` command line and its bad-input errors."""

import json
import os

import gwyfile  # a core dependency (pyproject): missing, it must fail here, not skip the module
import numpy as np
import pytest

from rippljax import afm
from rippljax.cli import main

# The optional `afm` extra (AFMReader: Bruker .spm, Asylum .ibw, JPK .jpk) is not needed by any test
# here: the vendor test below simulates its absence. A test that reads a real vendor file would
# check `importlib.util.find_spec("AFMReader")` and skip with that reason, alone.

LENGTH_NM = 10_000.0  # the scenes' line, 10 µm


@pytest.fixture(scope="module")
def simulated(rj):
    """Three simulated lines with their observables: 3(a) ripples, 3(c)-like bumps, 3(b) no ripples."""
    scenes = {
        "a": rj.figure_3("a"),
        "c": rj.make_scene(N_nm_s=250.0, N0_J_s=6e-6 * 250.0 * 1e-9),
        "b": rj.figure_3("b"),
    }
    out = {}
    for name, scene in scenes.items():
        assert float(scene.length_um) * 1e3 == LENGTH_NM
        # a 2 nm grid (0.04σ): images are sampled finer than the simulator's default 10 nm
        sim = rj.simulate(scene, rj.SmoothTracker(support_step=0.02, grid_step=0.04))
        obs = rj.observables(sim)
        out[name] = (np.asarray(sim.x_nm, float), np.asarray(sim.height_nm, float), obs)
    return out


def synthetic(simulated, name, noise_nm, n_lines=32, n_pixels=512, seed=1):
    """The simulated line as an image with per-line shifts, a tilted plane, line offsets and pixel noise."""
    x, h, _ = simulated[name]
    image, pixel, spacing = afm.image_from_line(
        x, h, length_nm=LENGTH_NM, n_pixels=n_pixels, n_lines=n_lines, shift_nm=300.0,
        tilt_nm_per_um=(4.0, -2.5), offset_nm=5.0, noise_nm=noise_nm, seed=seed)
    return image, pixel, spacing


# ---------------------------------------------------------------- .gwy files


def test_gwy_round_trip_written_with_gwyfile(tmp_path):
    from gwyfile.objects import GwyContainer, GwyDataField

    rng = np.random.default_rng(0)
    height_m = rng.normal(0, 2e-9, (6, 40))  # SI metres, as Gwyddion stores heights
    phase = rng.normal(0, 5, (6, 40))
    c = GwyContainer()
    c["/0/data"] = GwyDataField(phase, xreal=8e-6, yreal=3e-6, si_unit_xy="m", si_unit_z="deg")
    c["/0/data/title"] = "Phase"
    c["/3/data"] = GwyDataField(height_m, xreal=8e-6, yreal=3e-6, si_unit_xy="m", si_unit_z="m")
    c["/3/data/title"] = "Height"
    path = tmp_path / "scan.gwy"
    c.tofile(str(path))

    topo = afm.read_gwy(path)  # default: the first channel in a length unit
    assert topo.channel == "Height"
    assert topo.height_nm.shape == (6, 40)
    np.testing.assert_allclose(topo.height_nm, height_m * 1e9, rtol=1e-12)
    assert topo.pixel_nm == pytest.approx(8e-6 / 40 * 1e9) and topo.line_spacing_nm == pytest.approx(3e-6 / 6 * 1e9)
    assert "m" in topo.units_note
    assert afm.read_gwy(path, "3").channel == afm.read_gwy(path, "height").channel == "Height"
    assert afm.list_channels(path) == [(0, "Phase", "deg"), (3, "Height", "m")]
    with pytest.raises(afm.AfmFileError, match="unit 'deg', not a height"):
        afm.read_gwy(path, "Phase")

    # and back through write_gwy: nm in, metres in the file, nm out
    again = tmp_path / "again.gwy"
    afm.write_gwy(again, {"Z": topo.height_nm}, topo.pixel_nm, topo.line_spacing_nm)
    field = gwyfile.load(str(again))["/0/data"]
    assert field["si_unit_z"]["unitstr"] == "m" and field["si_unit_xy"]["unitstr"] == "m"
    assert field["xreal"] == pytest.approx(8e-6) and field["yreal"] == pytest.approx(3e-6)
    back = afm.read_gwy(again)
    assert back.channel == "Z"
    np.testing.assert_allclose(back.height_nm, topo.height_nm, rtol=1e-12)


# ---------------------------------------------------------------- accuracy against the simulator


# afm.md: "a simulated image with tilt, offsets and noise measures back within 0.02 % (λ) and
# 1.3 % (A)" (ripples, pixels ≤ 20 nm, noise ≤ 0.3 nm); bumps: λ within 0.4 % (spectrum), 0.04 % (ACF),
# A within 0.5 %. Per case: the claimed bounds (%) on |error| of λ, λ_ACF, A, and the errors measured on
# this very image (seeded noise, %), pinned to ±0.005 % (λ) and ±0.02 % (A).
MEASURE_CASES = {
    ("a", 0.1): dict(bounds=(0.02, 0.04, 1.3), measured=(-0.0006, +0.0320, -0.232)),
    ("c", 0.3): dict(bounds=(0.4, 0.04, 0.5), measured=(+0.3866, +0.0344, -0.381)),
}


@pytest.mark.parametrize("name, noise_nm", sorted(MEASURE_CASES))
def test_simulated_image_measures_the_simulators_wavelength_and_amplitude(simulated, name, noise_nm):
    _, _, obs = simulated[name]
    assert bool(obs.rippled)
    image, pixel, spacing = synthetic(simulated, name, noise_nm)
    m = afm.measure_image(afm.make_topography("sim", image, pixel, line_spacing_nm=spacing))
    assert m.rippled and m.n_rippled_lines == m.n_lines == 32
    case = MEASURE_CASES[(name, noise_nm)]
    got = (100 * (m.wavelength_nm / float(obs.wavelength_nm) - 1),
           100 * (m.wavelength_acf_nm / float(obs.wavelength_nm) - 1),
           100 * (m.amplitude_nm / float(obs.amplitude_nm) - 1))
    for what, err, bound, measured, margin in zip(("λ", "λ_ACF", "A"), got, case["bounds"], case["measured"],
                                                   (0.005, 0.005, 0.02)):
        assert abs(err) <= bound, (what, err, bound)
        assert abs(err - measured) <= margin, (what, f"{err:+.4f} %, pinned {measured:+.4f} %")
    # the errors are standard errors over the lines, and the truth lies within a few of them plus the bias above
    assert 0 < m.wavelength_err_nm < 0.01 * m.wavelength_nm and 0 < m.amplitude_err_nm < 0.05 * m.amplitude_nm
    assert m.wavelength_std_nm == pytest.approx(m.wavelength_err_nm * np.sqrt(32))


def test_no_ripple_line_is_not_rippled(simulated):
    _, _, obs = simulated["b"]
    assert not bool(obs.rippled)
    image, pixel, spacing = synthetic(simulated, "b", 0.1)
    m = afm.measure_image(afm.make_topography("sim", image, pixel, line_spacing_nm=spacing))
    assert m.rippled is False and m.wavelength_nm is None and m.n_rippled_lines == 0
    # what is left is the noise: half the peak-to-valley of the lightly smoothed steady part
    assert 0 < m.amplitude_nm < 0.5


def test_amplitude_fit_is_unbiased_without_noise(simulated):
    """The fitted extrema themselves (no noise, one line): within 0.5 % of the simulator's A."""
    for name in ("a", "c"):
        image, pixel, _ = synthetic(simulated, name, 0.0, n_lines=1)
        m = afm.measure_image(afm.make_topography("sim", image[0], pixel))
        assert m.amplitude_nm == pytest.approx(float(simulated[name][2].amplitude_nm), rel=0.005)
        assert m.n_lines == 1 and "one line" in m.error_basis


def test_levelling_removes_plane_offsets_and_tilt():
    rng = np.random.default_rng(3)
    rows, cols = np.indices((20, 100), dtype=float)
    ripple = np.sin(2 * np.pi * cols / 10.0)
    tilted = ripple + 0.3 * cols - 0.2 * rows + rng.normal(0, 4, (20, 1))
    flat = afm.level(tilted, degree=1)
    # offsets and tilts are removed exactly: what is left is the ripple levelled the same way
    np.testing.assert_allclose(flat, afm.level(np.broadcast_to(ripple, tilted.shape), degree=1), atol=1e-9)
    # and that differs from the ripple by the ripple's own small linear trend over the steady part
    steady = afm.steady_columns(100)
    assert np.max(np.abs(flat[:, steady] - ripple[:, steady])) < 0.2
    assert np.max(np.abs(afm.plane_level(0.3 * cols - 0.2 * rows + 7))) < 1e-9


def test_axis_y_transposes(simulated):
    image, pixel, _ = synthetic(simulated, "a", 0.1, n_lines=8)
    along_x = afm.measure_image(afm.make_topography("x", image, pixel, line_spacing_nm=pixel))
    along_y = afm.measure_image(afm.make_topography("y", image.T, pixel, line_spacing_nm=pixel), axis="y")
    assert along_y.wavelength_nm == pytest.approx(along_x.wavelength_nm, rel=1e-12)
    with pytest.raises(afm.AfmFileError, match="--axis y"):
        afm.make_topography("p", image[0], pixel).along("y")


# ---------------------------------------------------------------- command line


@pytest.fixture(scope="module")
def files(simulated, tmp_path_factory):
    d = tmp_path_factory.mktemp("afm")
    image, pixel, spacing = synthetic(simulated, "a", 0.1)
    afm.write_gwy(d / "ripples.gwy", [("Phase", np.zeros_like(image), "deg"), ("Height", image, "m")], pixel, spacing)
    x, h, _ = simulated["a"]
    keep = (x >= 0) & (x <= LENGTH_NM)
    np.savetxt(d / "line.csv", np.column_stack([x[keep], h[keep] + 0.05 * np.random.default_rng(2).standard_normal(keep.sum())]),
               delimiter=",", header="x_nm,height_nm", comments="", fmt="%.9g")
    np.save(d / "image_um.npy", image / 1e3)
    return d


def run_json(capsys, *args):
    code = main(["measure", *map(str, args), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def test_cli_measure_gwy_json(files, simulated, capsys):
    out = run_json(capsys, files / "ripples.gwy")
    for key in ("wavelength_nm", "wavelength_err_nm", "amplitude_nm", "amplitude_err_nm", "n_lines", "rippled",
                "method", "wavelength_acf_nm", "max_height_nm", "steady_nm", "channel"):
        assert key in out
    obs = simulated["a"][2]
    assert out["channel"] == "Height" and out["n_lines"] == 32 and out["rippled"] is True
    # the image of test_simulated_image_measures_...[a-0.1] through a .gwy file: afm.md's 0.02 %, 1.3 %
    assert out["wavelength_nm"] == pytest.approx(float(obs.wavelength_nm), rel=2e-4)
    assert out["amplitude_nm"] == pytest.approx(float(obs.amplitude_nm), rel=1.3e-2)


def test_cli_measure_csv_profile_and_npy(files, simulated, capsys):
    obs = simulated["a"][2]
    line = run_json(capsys, files / "line.csv")
    assert line["n_lines"] == 1 and line["rippled"] is True
    assert line["wavelength_nm"] == pytest.approx(float(obs.wavelength_nm), rel=0.01)
    assert line["amplitude_nm"] == pytest.approx(float(obs.amplitude_nm), rel=0.05)
    assert line["wavelength_err_nm"] > 0 and line["amplitude_err_nm"] > 0  # within-line errors
    # an .npy carries no units: heights in µm here, the pixel size given
    image = afm.read_gwy(files / "ripples.gwy")
    npy = run_json(capsys, files / "image_um.npy", "--pixel-nm", image.pixel_nm, "--height-unit", "um")
    gwy = run_json(capsys, files / "ripples.gwy")
    assert npy["amplitude_nm"] == pytest.approx(gwy["amplitude_nm"], rel=1e-9)
    assert npy["wavelength_nm"] == pytest.approx(gwy["wavelength_nm"], rel=1e-9)


def test_cli_csv_row_plot_and_force(files, capsys, tmp_path):
    png = tmp_path / "m.png"
    assert main(["measure", str(files / "ripples.gwy"), "--csv-row", "F_N_nN=530,v_um_s=10", "--plot", str(png)]) == 0
    row = capsys.readouterr().out.strip().split(",")
    assert len(row) == 6 and row[:2] == ["530", "10"] and 225 < float(row[2]) < 240 and 1.1 < float(row[4]) < 1.4
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["measure", str(files / "ripples.gwy"), "--plot", str(png)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["measure", str(files / "ripples.gwy"), "--csv-row", "F_N_nN=530"]) == 2
    assert "v_um_s is missing" in capsys.readouterr().err


def test_cli_directory_to_one_csv(simulated, tmp_path, capsys):
    for name, noise, F in (("a", 0.1, 530), ("b", 0.1, 100)):
        image, pixel, spacing = synthetic(simulated, name, noise, n_lines=8)
        afm.write_gwy(tmp_path / f"F{F}nN_v10ums.gwy", {"Height": image}, pixel, spacing)
    pattern = r"F(?P<F_N_nN>[0-9.]+)nN_v(?P<v_um_s>[0-9.]+)ums"
    assert main(["measure", str(tmp_path), "--name-pattern", pattern]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if not line.startswith("#")]
    assert lines[0] == "F_N_nN,v_um_s,wavelength_nm,wavelength_err_nm,amplitude_nm,amplitude_err_nm"
    rows = [r.split(",") for r in lines[1:]]
    assert [r[0] for r in rows] == ["100", "530"]  # sorted by file name
    assert rows[0][2] == "" and rows[0][3] == ""  # no ripples: empty wavelength
    assert float(rows[1][2]) == pytest.approx(float(simulated["a"][2].wavelength_nm), rel=0.01)
    # the same from a sidecar table, with the optional lateral force column, into a file
    (tmp_path / "conditions.csv").write_text(
        "file,F_N_nN,v_um_s,lateral_force_max_nN\nF100nN_v10ums.gwy,100,10,\nF530nN_v10ums.gwy,530,10,350\n")
    out = tmp_path / "series.csv"
    assert main(["measure", str(tmp_path), "--output", str(out)]) == 0
    table = [line for line in out.read_text().splitlines() if not line.startswith("#")]
    # both lateral-force columns; the force without an error gets an ASSUMED 10 % (a '#' line says so)
    assert table[0].endswith(",lateral_force_max_nN,lateral_force_max_err_nN")
    assert table[2].endswith(",350,35") and table[1].endswith(",,")
    assert "# lateral_force_max_err_nN of F530nN_v10ums.gwy ASSUMED 10 %" in out.read_text()
    # a file the table does not list
    afm.write_gwy(tmp_path / "extra.gwy", {"Height": image}, pixel, spacing)
    assert main(["measure", str(tmp_path), "--output", str(out), "--force"]) == 2
    assert "extra.gwy" in capsys.readouterr().err


# ---------------------------------------------------------------- bad input: exit 2, one line naming the file


def _gwy_bytes(tmp_path):
    image = np.random.default_rng(0).normal(0, 1, (4, 64))
    afm.write_gwy(tmp_path / "good.gwy", {"Height": image}, 10.0)
    return (tmp_path / "good.gwy").read_bytes()


BAD = {
    "not_gwy": ("fake.gwy", lambda t: b"x_nm,height_nm\n0,1\n", "not a Gwyddion .gwy file"),
    "truncated": ("cut.gwy", lambda t: _gwy_bytes(t)[:-700], "truncated"),
    "empty_gwy": ("empty.gwy", lambda t: b"", "empty"),
    "empty_csv": ("empty.csv", lambda t: b"# only a comment\n", "empty"),
    "non_numeric": ("bad.csv", lambda t: b"x_nm,height_nm\n" + b"".join(b"%d,1.5\n" % i for i in range(30)) + b"7,abc\n",
                    "'abc' is not a number"),
    "bad_header": ("hdr.csv", lambda t: b"x,height\n0,1\n", "not x_<unit>,height_<unit>"),
    "unknown_type": ("scan.xyz", lambda t: b"1 2 3\n", "unknown file type"),
    "npy_garbage": ("img.npy", lambda t: b"not numpy at all", "not a readable NumPy file"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_files_exit_2_naming_the_file(case, tmp_path, capsys):
    name, content, message = BAD[case]
    path = tmp_path / name
    path.write_bytes(content(tmp_path))
    assert main(["measure", str(path), "--json"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err and message in err, err


def test_no_height_channel_and_missing_flags(tmp_path, capsys):
    path = tmp_path / "volts.gwy"
    afm.write_gwy(path, [("Amplitude", np.ones((4, 64)), "V"), ("Phase", np.ones((4, 64)), "deg")], 10.0)
    assert main(["measure", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "no height channel" in err and "'Amplitude'" in err
    assert main(["measure", str(path), "--channel", "Topography"]) == 2
    assert "no channel 'Topography'" in capsys.readouterr().err
    np.save(tmp_path / "a.npy", np.zeros((3, 64)))
    assert main(["measure", str(tmp_path / "a.npy")]) == 2
    assert "--pixel-nm" in capsys.readouterr().err
    np.save(tmp_path / "nan.npy", np.full((3, 64), np.nan))
    assert main(["measure", str(tmp_path / "nan.npy"), "--pixel-nm", "10"]) == 2
    assert "not finite" in capsys.readouterr().err
    assert main(["measure", str(tmp_path / "missing.gwy")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["measure", str(path), "--pixel-nm", "10"]) == 2
    assert "carry their own" in capsys.readouterr().err


def test_vendor_file_without_afmreader_says_how_to_install(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "AFMReader", None)  # as if the extra were not installed
    monkeypatch.setitem(sys.modules, "AFMReader.spm", None)
    path = tmp_path / "scan.spm"
    path.write_bytes(b"\\*File list\n")
    assert main(["measure", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and 'pip install "rippljax[afm]"' in err


# ---------------------------------------------------------------- fit-profile: the simulator fitted to measured lines

FIT_TRUTH = dict(N_nm_s=130.0, N0_J_s=0.8e-12)  # with k = 2 N/m, sigma = 50 nm, v = 10 µm/s: Gamma = 0.8


@pytest.fixture(scope="module")
def fit_file(rj, tmp_path_factory):
    """A SYNTHETIC .gwy image of a line simulated at FIT_TRUTH: per-line shifts, tilt, offsets, 0.15 nm noise."""
    sim = rj.simulate(rj.make_scene(**FIT_TRUTH))
    image, pixel, spacing = afm.image_from_line(
        np.asarray(sim.x_nm, float), np.asarray(sim.height_nm, float), length_nm=LENGTH_NM, n_pixels=512,
        n_lines=24, shift_nm=300.0, tilt_nm_per_um=(3.0, -1.5), offset_nm=4.0, noise_nm=0.15, seed=11)
    path = tmp_path_factory.mktemp("fit") / "fit_me.gwy"
    afm.write_gwy(path, {"Height": image}, pixel, spacing)
    return path


def fit_json(capsys, *args):
    code = main(["fit-profile", *map(str, args), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def test_fit_profile_recovers_N_and_N0_with_k_and_sigma_fixed(fit_file, capsys, tmp_path):
    png = tmp_path / "fit.png"
    out = fit_json(capsys, fit_file, "--v", 10, "--fix", "k=2", "--fix", "sigma=50", "--plot", png)
    for key in ("N_nm_s", "N0_J_s", "N0_over_k", "sigma_nm", "Gamma", "k_N_m"):
        assert {"value", "err"} <= set(out[key]), key
    assert out["sigma_nm"] == {"value": 50.0, "err": 0.0, "fixed": True}
    assert out["identifiable"]["N0_J_s"] and out["identifiable"]["N_nm_s"] and out["identifiable"]["N0_over_k"]
    N, N0 = out["N_nm_s"], out["N0_J_s"]
    # afm.md: "N +0.024 %, N0 +0.0063 % (χ² 20.8 for 24 dof)": pinned to their printed digits
    assert 100 * (N["value"] / FIT_TRUTH["N_nm_s"] - 1) == pytest.approx(+0.024, abs=0.0005)
    assert 100 * (N0["value"] / FIT_TRUTH["N0_J_s"] - 1) == pytest.approx(+0.0063, abs=0.00005)
    assert out["dof"] == 24 and out["chi2"] == pytest.approx(20.8, abs=0.05)
    # Γ = N0/(kσv) with k, σ, v fixed: the truth's 0.8 moved exactly as N0
    assert out["Gamma"]["value"] == pytest.approx(0.8 * N0["value"] / FIT_TRUTH["N0_J_s"], rel=1e-9)
    assert out["N0_over_k"]["value"] == pytest.approx(N0["value"] / 2.0, rel=1e-9)
    # 1-sigma errors: positive, small, and the truth within a few of them plus a 0.5 % model bias
    assert 0 < N["err"] < 0.01 * N["value"] and 0 < N0["err"] < 0.005 * N0["value"]
    assert abs(N["value"] - FIT_TRUTH["N_nm_s"]) < 4 * N["err"] + 0.005 * FIT_TRUTH["N_nm_s"]
    # the fitted simulation reproduces the measurement, and its FD Jacobian is converged in the step
    assert out["model"]["wavelength_nm"] == pytest.approx(out["measured"]["wavelength_nm"], rel=2e-4)  # 5e-5
    # afm.md: "0.02 % on the test image" (2.5e-4 measured)
    assert 1.5e-4 <= out["jacobian_check"]["max_relative_change_at_half_step"] < 2.5e-4
    assert out["chi2"] / out["dof"] < 10
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["fit-profile", str(fit_file), "--v", "10", "--fix", "k=2", "--plot", str(png)]) == 2
    assert "--force" in capsys.readouterr().err


def test_fit_profile_without_k_reports_only_N0_over_k(fit_file, capsys):
    out = fit_json(capsys, fit_file, "--v", 10, "--fix", "sigma_nm=50")
    ident = out["identifiable"]
    assert ident["N0_J_s"] is False and ident["k_N_m"] is False and ident["N0_over_k"] is True
    assert out["N0_J_s"]["value"] is None and out["k_N_m"]["value"] is None
    # the same fit with k held internally (afm.md): N0/k +0.0063 %, N +0.024 %
    assert 100 * (out["N0_over_k"]["value"] / (FIT_TRUTH["N0_J_s"] / 2.0) - 1) == pytest.approx(+0.0063, abs=0.00005)
    assert 100 * (out["N_nm_s"]["value"] / FIT_TRUTH["N_nm_s"] - 1) == pytest.approx(+0.024, abs=0.0005)


@pytest.mark.parametrize("args, message", [
    (["--v", "10", "--fix", "q=2"], "unknown parameter 'q'"),
    (["--v", "10", "--fix", "k=abc"], "k: expected a number"),
    (["--v", "10", "--fix", "k=-1"], "must be a positive finite number"),
    (["--v", "10", "--fix", "k2"], "expected NAME=VALUE"),
    (["--v", "10", "--fix", "k=2", "--fix", "k_N_m=3"], "k_N_m given twice"),
    (["--v", "0"], "--v"),
    ([], "--v"),
])
def test_fit_profile_bad_flags_exit_2(fit_file, capsys, args, message):
    with pytest.raises(SystemExit) as info:  # argparse errors exit from the parser
        code = main(["fit-profile", str(fit_file), *args])
        raise SystemExit(code)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


def test_fit_profile_bad_file_and_no_ripples(tmp_path, capsys):
    bad = tmp_path / "broken.gwy"
    bad.write_bytes(b"GWYPnot really")
    assert main(["fit-profile", str(bad), "--v", "10", "--fix", "k=2"]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and err.count("\n") == 1
    flat = tmp_path / "flat.gwy"
    afm.write_gwy(flat, {"Height": np.random.default_rng(0).normal(0, 0.1, (8, 256))}, 20.0)
    assert main(["fit-profile", str(flat), "--v", "10", "--fix", "k=2"]) == 2
    assert "no ripples" in capsys.readouterr().err
