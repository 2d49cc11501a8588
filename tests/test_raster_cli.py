"""``rippljax raster``: the image written as .gwy (readable by ``rippljax measure``), the figure, the JSON,
an initial profile, and bad input (exit code 2, one stderr line naming the flag, nothing written)."""

import json

import numpy as np
import pytest

import rippljax as rj
from rippljax.afm import list_channels, read_gwy
from rippljax.cli import main

SMALL = ["--lines", "6", "--spacing-nm", "40", "--length", "3"]


def run(args):
    """main's exit code (argparse's own errors exit through SystemExit)."""
    try:
        return main(args)
    except SystemExit as stop:
        return stop.code


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    folder = tmp_path_factory.mktemp("raster")
    gwy, png = folder / "image.gwy", folder / "image.png"
    code = main(["raster", *SMALL, "--gwy", str(gwy), "--plot", str(png), "--lateral-force", "--json"])
    return code, gwy, png, folder


def test_image_file_figure_and_json(written, capsys):
    code, gwy, png, _ = written
    assert code == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    channels = list_channels(str(gwy))
    assert channels == [(0, "Topography", "m"), (1, "Lateral force", "N")]  # topography first
    topo = read_gwy(str(gwy))
    assert topo.channel == "Topography" and topo.height_nm.shape == (6, 301)
    assert topo.pixel_nm == pytest.approx(10.0) and topo.line_spacing_nm == pytest.approx(40.0)
    image = rj.raster(rj.figure_3("a", length_um=3.0), 6, 40.0)
    np.testing.assert_allclose(topo.height_nm, np.asarray(image.height_nm), rtol=0, atol=1e-9)


def test_json_and_measure_of_the_written_file_agree(written, capsys):
    _, gwy, _, folder = written
    capsys.readouterr()
    # the module fixture printed the JSON before this test's capture began: run the JSON again
    code = main(["raster", *SMALL, "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    for key in ("image_observables", "strokes", "single_line", "pixel_nm", "spacing_nm", "inputs", "wavelength_nm",
                "amplitude_nm", "rippled", "n_lines"):
        assert key in out
    assert main(["measure", str(gwy), "--json"]) == 0
    measured = json.loads(capsys.readouterr().out)
    # raster's JSON holds measure's keys with measure's numbers (the file stores the heights in float64 metres)
    for key, value in measured.items():
        if key in ("file", "channel", "units", "axis", "levelling", "acf_peak_median"):
            continue  # about the file read, not the image
        if key == "image_observables":
            for name, v in value.items():
                if isinstance(v, list):
                    np.testing.assert_allclose(np.array(out[key][name], float), np.array(v, float), rtol=1e-9, atol=1e-12)
                else:
                    assert out[key][name] == pytest.approx(v, rel=1e-9, abs=1e-12), name
        elif isinstance(value, float):
            assert out[key] == pytest.approx(value, rel=1e-9), key
        else:
            assert out[key] == value, key
    # the first line ploughs a flat surface: the 1-D model
    line = rj.observables(rj.simulate(rj.figure_3("a", length_um=3.0)))
    assert out["single_line"]["wavelength_nm"] == pytest.approx(float(line.wavelength_nm), rel=1e-6)
    assert len(out["strokes"]["wavelength_nm"]) == 6


def test_scan_over_a_given_profile(tmp_path, capsys):
    line = rj.simulate(rj.figure_3("a", length_um=3.0))
    profile = tmp_path / "h0.csv"
    np.savetxt(profile, np.column_stack([np.asarray(line.x_nm), np.asarray(line.height_nm)]), delimiter=",",
               header="x_nm,height_nm", comments="", fmt="%.9g")
    assert main(["raster", "--lines", "1", "--length", "3", "--initial-profile", str(profile), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["single_line"] is None
    x, h = np.loadtxt(profile, delimiter=",", skiprows=1).T
    scene = rj.figure_3("a", length_um=3.0, initial_surface=(x, h))  # the file's x, its origin kept
    second = rj.observables(rj.simulate(scene))
    assert out["strokes"]["n_slips"][0] == int(second.n_slips)
    assert out["strokes"]["amplitude_nm"][0] == pytest.approx(float(second.amplitude_nm), rel=1e-5)


@pytest.mark.parametrize("args, flag", [
    (["--spacing-nm", "0"], "--spacing-nm"),
    (["--spacing-nm", "-40"], "--spacing-nm"),
    (["--spacing-nm", "nan"], "--spacing-nm"),
    (["--spacing-nm", "abc"], "--spacing-nm"),
    (["--lines", "0"], "--lines"),
    (["--lines", "-3"], "--lines"),
    (["--lines", "2.5"], "--lines"),
    (["--lines", "1000000"], "--lines"),
    (["--passes", "0"], "--passes"),
    (["--frames", "0"], "--frames"),
    (["--jitter-nm", "-1"], "--jitter-nm"),
    (["--solver", "dynamic", "--damping", "1e-4"], "--solver"),
    (["--pattern", "spiral"], "--pattern"),
    (["--sigma", "0"], "--sigma"),
    (["--lines", "3", "--lines", "4"], "--lines"),
    (["--gwy", "image.txt"], "--gwy"),
    (["--exposure", "kept"], "--exposure"),
    (["--tau", "0.1", "--exposure", "Carried"], "--exposure"),
])
def test_bad_input_exits_2_with_one_line(args, flag, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert run(["raster", "--length", "3", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and flag in err
    assert list(tmp_path.iterdir()) == []


def test_bad_profiles_exit_2(tmp_path, capsys):
    nan = tmp_path / "nan.csv"
    nan.write_text("x_nm,height_nm\n0,0\n10,0.5\n20,nan\n30,0.1\n")
    image = tmp_path / "image.csv"
    image.write_text("0,1,2\n3,4,5\n")
    for path, extra in ((nan, []), (image, []), (tmp_path / "missing.csv", [])):
        out = tmp_path / "out.gwy"
        assert main(["raster", "--lines", "2", "--length", "3", "--initial-profile", str(path), "--gwy", str(out),
                     *extra]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--initial-profile" in err, err
        assert not out.exists()


def test_existing_output_needs_force(written, capsys):
    _, gwy, _, _ = written
    assert main(["raster", *SMALL, "--gwy", str(gwy)]) == 2
    assert "--force" in capsys.readouterr().err


def test_carried_exposure_flag(capsys):
    # --exposure carried is rj.raster(..., exposure="carried"); the inputs record it
    tau = 20.0 * 50.0 / 1e4
    assert main(["raster", "--lines", "2", "--spacing-nm", "50", "--length", "3", "--tau", str(tau),
                 "--exposure", "carried", "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["inputs"]["exposure"] == "carried"
    image = rj.raster(rj.figure_3("a", length_um=3.0, indentation_tau_s=tau), 2, 50.0, exposure="carried")
    assert out["strokes"]["amplitude_nm"] == pytest.approx(
        np.asarray(image.strokes.observables.amplitude_nm, float).tolist(), rel=1e-5)
