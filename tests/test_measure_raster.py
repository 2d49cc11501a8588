"""``rippljax measure`` on raster images: the image rule (the 2-D spectrum's peak) where the per-line rule
fails on skipped ripples, the raster columns of the conditions table and the series, and the fit's refusal."""

import json

import numpy as np
import pytest

import fitting
import rippljax as rj
from fitting.measurements import parse_series, read_series, series_from_arrays, write_series
from rippljax.cli import main
from rippljax.afm import make_topography, measure_image

HEADER = "F_N_nN,v_um_s,wavelength_nm,wavelength_err_nm,amplitude_nm,amplitude_err_nm"


def _image(v_um_s, spacing_nm, sigma_nm, n_lines, seed=0):
    """A raster image of 5 µm lines (k 2 N/m, N 150 nm/s, N0 0.65e-12 J/s) with 0.05 nm white noise."""
    scene = rj.make_scene(sigma_nm=sigma_nm, N_nm_s=150.0, N0_J_s=0.65e-12, k_N_m=2.0, v_um_s=v_um_s, length_um=5.0)
    image = rj.raster(scene, n_lines, spacing_nm)
    height = np.asarray(image.height_nm, float) + 0.05 * np.random.default_rng(seed).standard_normal(image.height_nm.shape)
    return height, float(image.pixel_nm)


@pytest.fixture(scope="module")
def skipped():
    """Δy 70 nm, σ 45 nm, v 6 µm/s: strongly rippled, the tip skips ripples, most lines fail the per-line rule."""
    return _image(6.0, 70.0, 45.0, 24)


def test_skipped_ripples_are_rippled_by_the_image_rule(skipped):
    height, pixel = skipped
    m = measure_image(make_topography("skipped", height, pixel, line_spacing_nm=70.0))
    assert 2 * m.n_rippled_lines < m.n_lines  # the per-line rule alone would say no ripples
    assert m.rippled and m.ripple_rule == "image spectrum"
    obs = m.image_observables
    # λ and A are the image observables', the errors the standard errors of the per-row values
    assert m.wavelength_nm == pytest.approx(float(obs.wavelength_nm), rel=1e-12)
    assert m.amplitude_nm == pytest.approx(float(obs.amplitude_nm), rel=1e-12)
    rows = np.asarray(obs.row_amplitude_nm, float)
    assert m.amplitude_err_nm == pytest.approx(np.std(rows, ddof=1) / np.sqrt(rows.size), rel=1e-12)
    lam_rows = np.asarray(obs.row_wavelength_nm, float)
    assert m.wavelength_err_nm == pytest.approx(np.std(lam_rows, ddof=1) / np.sqrt(lam_rows.size), rel=1e-12)
    # the ripples are real: the amplitude is a hundred times the noise
    assert m.amplitude_nm > 100 * 0.05


def test_the_paper_spacing_is_rippled():
    height, pixel = _image(10.0, 40.0, 50.0, 12)
    m = measure_image(make_topography("paper", height, pixel, line_spacing_nm=40.0))
    assert m.rippled
    assert m.summary()["ripple_rule"] in ("per-line", "image spectrum")


def test_noise_is_not_rippled_by_either_rule():
    height = 0.05 * np.random.default_rng(3).standard_normal((24, 500))
    m = measure_image(make_topography("noise", height, 10.0))
    assert not m.rippled and m.ripple_rule == "image spectrum" and m.wavelength_nm is None


def test_independent_lines_keep_the_per_line_rule_and_numbers():
    x = np.arange(600) * 5.0
    height = np.array([np.sin(2 * np.pi * (x + 13.0 * i) / 200.0) for i in range(6)])
    m = measure_image(make_topography("lines", height, 5.0))
    assert m.rippled and m.ripple_rule == "per-line"
    assert m.wavelength_nm == pytest.approx(np.mean([line.wavelength_nm for line in m.lines]), rel=1e-12)
    one = measure_image(make_topography("line", height[:1], 5.0))
    assert one.ripple_rule == "per-line" and one.wavelength_nm == pytest.approx(200.0, rel=0.01)


def test_directory_mode_carries_the_raster_columns_and_the_image_values(tmp_path, skipped, capsys):
    height, pixel = skipped
    np.save(tmp_path / "a.npy", height)
    np.save(tmp_path / "b.npy", height)
    (tmp_path / "conditions.csv").write_text("file,F_N_nN,v_um_s,spacing_nm,pattern,retrace,lines\n"
                                             "a.npy,530,6,70,zigzag,1,24\nb.npy,530,6,,,,\n")
    out = tmp_path / "series.csv"
    assert main(["measure", str(tmp_path), "--pixel-nm", repr(pixel), "--output", str(out)]) == 0
    series = read_series(out)
    assert series.raster_rows.tolist() == [True, False]
    assert series.spacing_nm[0] == 70.0 and series.pattern == ("zigzag", "") and series.retrace[0] == 1.0
    assert series.patterned_lines[0] == 24.0
    m = measure_image(make_topography("a", height, pixel))
    assert series.wavelength_nm[0] == pytest.approx(float(m.image_observables.wavelength_nm), rel=1e-5)
    assert series.amplitude_nm[0] == pytest.approx(float(m.image_observables.amplitude_nm), rel=1e-5)
    capsys.readouterr()
    # the fit refuses the raster row: the model of independent lines would fit it silently wrong
    assert main(["fit", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "raster model" in err and "spacing_nm" in err
    with pytest.raises(ValueError, match="^series: .*raster model"):
        fitting.fit(series)


@pytest.mark.parametrize("columns,cells,column", [
    ("spacing_nm", "-70", "spacing_nm"), ("spacing_nm", "abc", "spacing_nm"), ("spacing_nm", "inf", "spacing_nm"),
    ("spacing_nm,pattern", "70,spiral", "pattern"), ("spacing_nm,retrace", "70,2", "retrace"),
    ("spacing_nm,lines", "70,1", "lines"), ("spacing_nm,lines", "70,2.5", "lines"), ("pattern", "raster", "pattern"),
])
def test_bad_raster_cells_are_refused_naming_the_table_line_and_column(tmp_path, capsys, columns, cells, column):
    np.save(tmp_path / "a.npy", np.zeros((4, 64)))
    (tmp_path / "conditions.csv").write_text(f"file,F_N_nN,v_um_s,{columns}\na.npy,530,6,{cells}\n")
    assert main(["measure", str(tmp_path), "--pixel-nm", "10"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"conditions.csv: line 2: {column}:" in err
    text = f"{HEADER},{columns}\n1,1,200,1,2,0.1,{cells}\n"
    position = 7 + columns.split(",").index(column)
    with pytest.raises(ValueError, match=f"^x.csv:2:{position}: column '{column}'"):
        parse_series(text, "x.csv")


def test_series_round_trip_of_the_raster_columns(tmp_path):
    s = series_from_arrays(F_N_nN=[530, 530], v_um_s=[10, 20], wavelength_nm=[200, 210], wavelength_err_nm=[1, 1],
                           amplitude_nm=[2, 2], amplitude_err_nm=[0.1, 0.1], spacing_nm=[70.5, np.nan],
                           pattern=["raster", ""], retrace=[0, np.nan], lines=[24, np.nan])
    write_series(tmp_path / "s.csv", s)
    back = read_series(tmp_path / "s.csv")
    np.testing.assert_array_equal(back.spacing_nm, s.spacing_nm)
    np.testing.assert_array_equal(back.retrace, [0.0, np.nan])
    assert back.pattern == ("raster", "") and back.patterned_lines[0] == 24.0
    plain = series_from_arrays(F_N_nN=[530], v_um_s=[10], wavelength_nm=[200], wavelength_err_nm=[1])
    assert plain.spacing_nm is None and not plain.raster_rows.any()


def test_one_file_names_its_rule_in_text_json_and_csv_row(tmp_path, skipped, capsys):
    height, pixel = skipped
    np.save(tmp_path / "a.npy", height)
    path = str(tmp_path / "a.npy")
    assert main(["measure", path, "--pixel-nm", repr(pixel)]) == 0
    assert "rule: image spectrum" in capsys.readouterr().out
    assert main(["measure", path, "--pixel-nm", repr(pixel), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ripple_rule"] == "image spectrum"
    assert main(["measure", path, "--pixel-nm", repr(pixel), "--csv-row",
                 "F_N_nN=530,v_um_s=6,spacing_nm=70,pattern=raster,retrace=0,lines=24"]) == 0
    row = capsys.readouterr().out.strip().splitlines()[-1].split(",")
    assert row[-4:] == ["70", "raster", "0", "24"] and float(row[2]) > 0
    # a single line is no raster image: a spacing for it is refused
    np.save(tmp_path / "one.npy", height[:1])
    assert main(["measure", str(tmp_path / "one.npy"), "--pixel-nm", repr(pixel), "--csv-row",
                 "F_N_nN=530,v_um_s=6,spacing_nm=70"]) == 2
    assert "spacing_nm" in capsys.readouterr().err
