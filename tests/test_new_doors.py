"""Inputs a new user tries on the scan programs, the image observables, critical values and fits: each refused or answered right.

Python API: a ``ValueError`` naming the parameter. Command line: exit code 2 and
one line naming the flag or the file:line:column, nothing written, or the right
answer; JSON strict (no NaN/Infinity). The image observables say "no ripples"
(null λ) for an image without a spectral peak worth the name, and keep λ of
every image that ripples; ``critical`` brackets the onset from below.
"""

from __future__ import annotations

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

import rippljax as rj
from rippljax import image_observables as imobs
from rippljax.cli import main


def run(capsys, *argv):
    """(exit code, stdout, stderr) of ``rippljax argv`` in this process."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exit_:
        code = exit_.code
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def refused(capsys, argv, *names, folder=None):
    """Exit code 2, one stderr line naming each of ``names``, no traceback, nothing on stdout or in ``folder``."""
    before = sorted(p.name for p in folder.iterdir()) if folder is not None else None
    code, out, err = run(capsys, *argv)
    assert code == 2, (argv, code, out, err)
    assert err.count("\n") == 1 and err.startswith("rippljax: error: ") and out == "", (err, out)
    for name in names:
        assert name in err, (name, err)
    if folder is not None:
        assert sorted(p.name for p in folder.iterdir()) == before
    return err


def strict_json(text):
    """json.loads that refuses NaN and Infinity (Python's own reader accepts them)."""
    def refuse(constant):
        raise AssertionError(f"{constant} is not JSON")

    return json.loads(text, parse_constant=refuse)


# ----------------------------------------------------------------------------- the Python API

RIPPLES = np.sin(2 * np.pi * np.arange(306) * 10.0 / 200.0)[None, :].repeat(6, axis=0)  # λ = 200 nm, 10 nm pixels


@pytest.mark.parametrize("pixel, spacing, name", [
    (-10.0, 40.0, "pixel_nm"),  # was λ −1968 nm and −180°
    (10.0, -40.0, "line_spacing_nm"),  # was accepted
    (0.0, 40.0, "pixel_nm"),  # was ZeroDivisionError
    (10.0, 0.0, "line_spacing_nm"),
    (math.nan, 40.0, "pixel_nm"),
    (10.0, math.inf, "line_spacing_nm"),
])
def test_observe_image_refuses_spacings(pixel, spacing, name):
    with pytest.raises(ValueError, match=f"^{name}: "):
        rj.observe_image(RIPPLES, pixel, spacing)


def test_observe_image_refuses_a_nan_pixel_and_an_empty_image():
    holed = RIPPLES.copy()
    holed[2, 100] = np.nan  # was every output NaN, and a clean row's λ 27 307 nm
    with pytest.raises(ValueError, match="^height: .*row 2, column 100"):
        rj.observe_image(holed, 10.0, 40.0)
    for empty in (np.zeros((0, 0)), np.zeros((3, 0)), np.zeros((0, 300))):  # was numpy's "argmax of an empty sequence"
        with pytest.raises(ValueError, match="^height: "):
            rj.observe_image(empty, 10.0)


def test_raster_retrace_is_a_bool():
    scene = rj.figure_3("a", length_um=1.0)
    for value in ("no", "yes", 0, 1, None):  # "no" ran a retrace
        with pytest.raises(ValueError, match="^retrace: "):
            rj.raster(scene, 2, 40.0, retrace=value)


@pytest.mark.parametrize("tau", [-1.0, 0.0, math.nan, math.inf, "5"])
def test_make_scene_refuses_a_bad_tau_at_once(tau):
    with pytest.raises(ValueError, match="^indentation_tau_s: "):  # was a Scene, refused only at simulate
        rj.make_scene(indentation_tau_s=tau)


def test_jitter_longer_than_the_line_is_refused():
    scene = rj.figure_3("a", length_um=1.0)
    with pytest.raises(ValueError, match="^offsets_nm: .*more than the line"):
        rj.raster(scene, 2, 40.0, offsets_nm=[0.0, 1e7])  # was a 302 424-pixel image, λ 911 805 nm


@pytest.mark.parametrize("start", [-5000.0, 1e6, 400.0])
def test_an_initial_surface_beside_the_line_is_refused(start):
    x = start + np.arange(301) * 10.0  # 3000 nm of profile
    with pytest.raises(ValueError, match="^initial_surface: .*does not cover the line"):
        rj.make_scene(length_um=3.0, initial_surface=(x, np.sin(x / 50.0)))
    covering = np.arange(-100.0, 3101.0, 10.0)
    rj.make_scene(length_um=3.0, initial_surface=(covering, np.sin(covering / 50.0)))  # accepted


# ----------------------------------------------------------------------------- "no ripples" in the image observables

def _wavelengths(image, pixel=10.0, spacing=40.0):
    """λ of NumPy and of jit-compiled JAX (float32) observables of one image."""
    numpy = float(rj.observe_image(np.asarray(image, float), pixel, spacing).wavelength_nm)
    traced = float(imobs.jit_observe_image(jnp.asarray(image, jnp.float32), pixel, spacing).wavelength_nm)
    return numpy, traced


def test_rounding_relief_has_no_ripples():
    # relief 1e-25 of a height of 0.01 nm (what a carried exposure of τ = 1e-4 s leaves): rounding, not ripples
    image = np.zeros((4, 301))
    image[:, :20] = 0.01
    image[:, 60:240] += 1e-25 * RIPPLES[:4, :180]
    assert all(math.isnan(w) for w in _wavelengths(image))
    assert all(math.isnan(w) for w in _wavelengths(np.full((4, 301), 3.0)))  # constant: as before


def test_rows_of_an_image_without_ripples_have_no_wavelength_either():
    # the rows' λ are searched near the image's peak: without one, no row has a λ (not the lowest bin's)
    rng = np.random.default_rng(3)
    for image in (np.full((4, 301), 3.0), rng.normal(size=(8, 154))):
        for obs in (rj.observe_image(image, 10.0, 40.0), imobs.jit_observe_image(jnp.asarray(image, jnp.float32), 10.0, 40.0)):
            assert np.all(np.isnan(np.asarray(obs.row_wavelength_nm)))
    rippled = rj.observe_image(RIPPLES[:4], 10.0, 40.0)
    assert np.asarray(rippled.row_wavelength_nm) == pytest.approx(200.0, rel=0.01)


def test_white_noise_has_no_ripples():
    rng = np.random.default_rng(21)
    for shape in ((1, 306), (8, 154), (64, 600)):
        assert all(math.isnan(w) for w in _wavelengths(rng.normal(size=shape))), shape


def test_ripples_confined_to_a_few_columns_of_a_flat_image_are_none():
    image = np.zeros((4, 30000))
    image[:, 15000:15100] = np.sin(2 * np.pi * np.arange(100) / 20.0)  # one patch of 1 µm in 300 µm
    assert math.isnan(float(rj.observe_image(image, 10.0, 40.0).wavelength_nm))


def test_ripples_in_noise_keep_their_wavelength():
    rng = np.random.default_rng(5)
    for amplitude in (1.0, 3.0):
        image = amplitude * RIPPLES[:, :] + rng.normal(size=RIPPLES.shape)
        numpy, traced = _wavelengths(image)
        assert numpy == pytest.approx(200.0, rel=0.01) and traced == pytest.approx(200.0, rel=0.01)


def test_a_raster_with_a_carried_exposure_that_never_slips_has_no_wavelength(capsys):
    code, out, err = run(capsys, "raster", "--length", "3", "--lines", "4", "--tau", "1e-4", "--exposure", "carried",
                         "--passes", "3", "--json", "--quiet")
    assert code == 0, err
    result = strict_json(out)
    assert result["strokes"]["n_slips"] == [0] * 12  # every stroke slides: no ripples anywhere
    assert result["image_observables"]["wavelength_nm"] is None  # was 886.5 nm
    assert result["image_observables"]["orientation_deg"] is None


# ----------------------------------------------------------------------------- critical: bracketed from below

def test_critical_brackets_the_onset_of_a_short_line_from_below():
    """On 60σ the top of the bracket (Γ = 1.6) slips once; the onset is found below it, and independent
    single-line simulations agree: no ripples at the bracket's low end, ripples at its high end."""
    scene = rj.figure_3("a", length_um=3.0)
    lo, hi = rj.critical_gamma(scene, rtol=1e-2)  # was "no ripples up to Γ = 1.6 on a line of 60σ"
    assert 0.2 < lo < hi < 1.6 and hi / lo - 1 <= 1e-2
    for Gamma, rippled in ((lo, False), (hi, True)):
        at = scene.replace(N0_J_s=float(scene.N0_J_s) * Gamma / float(scene.Gamma))
        assert bool(rj.observables(rj.simulate(at)).rippled) is rippled, Gamma


def test_critical_velocity_of_a_short_line_from_the_command_line(capsys):
    code, out, err = run(capsys, "critical", "--param", "v", "--length", "3", "--tau", "1e9", "--rtol", "1e-2",
                         "--json")
    assert code == 0, err  # was "--tau: no ripples up to Γ = 1.6 on a line of 60σ at this τ"
    result = strict_json(out)
    assert 0.2 < result["Gamma_c"] < 1.6


def test_critical_refuses_a_line_that_never_ripples_naming_the_length(capsys):
    refused(capsys, ["critical", "--param", "k", "--length", "0.25", "--rtol", "0.1"], "--length", "longer line",
            "from 0.2 to 6.4")  # the bracket grown twice, 1.6 -> 6.4


# ----------------------------------------------------------------------------- the command line's messages

@pytest.fixture
def profile_at(tmp_path):
    """A text profile x_nm,height_nm of 3 µm starting at ``start`` nm."""
    def write(start, name="h0.csv"):
        x = start + np.arange(301) * 10.0
        path = tmp_path / name
        path.write_text("x_nm,height_nm\n" + "".join(f"{a:.6g},{np.sin(a / 40):.6f}\n" for a in x))
        return path

    return write


@pytest.mark.parametrize("start", [-5000.0, 1e6])
def test_raster_keeps_the_x_origin_of_the_initial_profile(start, profile_at, capsys, tmp_path):
    # was the same image as x from 0: the file's x origin silently dropped
    refused(capsys, ["raster", "--length", "3", "--lines", "2", "--initial-profile", profile_at(start)],
            "--initial-profile", "does not cover the line", folder=tmp_path)


@pytest.mark.parametrize("argv, names", [
    (["--jitter-nm", "1e7", "--seed", "3"], ("--jitter-nm", "more than the line")),
    (["--seed", "-1"], ("--seed",)),  # was numpy's "expected non-negative integer"
])
def test_raster_scan_flags_are_refused_by_name(argv, names, capsys, tmp_path):
    refused(capsys, ["raster", "--length", "1", "--lines", "2", *argv], *names, folder=tmp_path)


def test_raster_initial_profile_without_positions_or_a_directory(capsys, tmp_path):
    heights = tmp_path / "h0.npy"
    np.save(heights, np.zeros(300))
    err = refused(capsys, ["raster", "--length", "3", "--lines", "2", "--initial-profile", heights],
                  "--initial-profile", "x_nm,height_nm")
    assert "--pixel-nm" not in err  # raster has no --pixel-nm
    folder = tmp_path / "profiles"
    folder.mkdir()
    refused(capsys, ["raster", "--length", "3", "--lines", "2", "--initial-profile", folder],
            "--initial-profile", "is a directory")  # was "unknown file type '(no suffix)'"


SERIES_HEADER = "F_N_nN,v_um_s,wavelength_nm,wavelength_err_nm,amplitude_nm,amplitude_err_nm\n"


@pytest.mark.parametrize("row, column", [
    ("100,10,1e300,5,1.0,0.1", 3),  # was exit 3 "did not converge ... lower χ² by inf"
    ("100,10,200,5,1e300,0.1", 5),
    ("100,10,200,1e-300,1.0,0.1", 4),
    ("1e300,10,200,5,1.0,0.1", 1),
    ("100,1e300,200,5,1.0,0.1", 2),
])
def test_fit_refuses_an_absurd_value_naming_file_line_and_column(row, column, capsys, tmp_path):
    path = tmp_path / "series.csv"
    path.write_text(SERIES_HEADER + "100,5,300,5,1.2,0.1\n" + row + "\n")
    refused(capsys, ["fit", path, "--json"], f"{path}:3:{column}:", "plausible")


def test_fit_json_is_strict(capsys, tmp_path, monkeypatch):
    """What the optimiser reports non-finite is written null: the command's JSON is strict whatever it holds."""
    from rippljax.cli import fit as fit_command

    real = fit_command.fit

    def with_infinities(*args, **kwargs):
        result = real(*args, **kwargs)
        original = result.to_json
        monkeypatch.setattr(type(result), "to_json",
                            lambda self: original() | {"chi2_drop": math.inf, "nan_value": math.nan})
        return result

    monkeypatch.setattr(fit_command, "fit", with_infinities)
    path = tmp_path / "series.csv"
    rows = "".join(f"{F},{v},{lam:.4f},{0.02 * lam:.4f},{amp:.4f},0.02\n" for F, v, lam, amp in
                   ((100, 2, 300.0, 1.5), (100, 5, 260.0, 1.2), (100, 10, 230.0, 1.0), (100, 20, 205.0, 0.8)))
    path.write_text(SERIES_HEADER + rows)
    code, out, err = run(capsys, "fit", path, "--json", "--allow-unconverged", "--quiet", "--fix", "k_N_m=2")
    assert code == 0, err
    result = strict_json(out)
    assert result["chi2_drop"] is None and result["nan_value"] is None


def test_every_command_writes_json_through_the_strict_helper():
    """One writer of JSON for the library and every command (``rippljax.json_values.json_text``: non-finite numbers as null, ``allow_nan=False``)."""
    import pathlib

    from rippljax.cli.common import json_text

    root = pathlib.Path(rj.__file__).parent.parent
    writers = {path.relative_to(root).as_posix() for folder in ("rippljax", "fitting")
               for path in (root / folder).rglob("*.py") if "json.dump" in path.read_text(encoding="utf-8")}
    assert writers == {"rippljax/json_values.py"}, writers
    assert strict_json(json_text({"a": math.inf, "b": [math.nan, 1.0], "c": np.float32("nan")})) == \
        {"a": None, "b": [None, 1.0], "c": None}
