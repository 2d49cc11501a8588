"""Every input path is robust: bad values, absurd sizes, corrupted files, repeated flags, outputs.

Each refusal is checked in-process: exit code 2, exactly one line on stderr
(``rippljax: error: ...``) naming the flag, file, line or column, no traceback,
nothing written. The refusals come before anything is compiled, so the module
runs in seconds; the few cases that do simulate use a 5σ line.
"""

import json
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

from rippljax import afm
from rippljax.cli import main
from rippljax.cli.common import InputError, write_outputs, write_text


def run(capsys, *argv):
    """(exit code, stdout, stderr) of ``rippljax argv`` run in this process."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exit_:  # argparse refuses from the parser
        code = exit_.code
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def refused(capsys, argv, *names, folder=None):
    """Assert exit code 2, one stderr line naming each of ``names``, no traceback, no new file in ``folder``."""
    before = sorted(os.listdir(folder)) if folder is not None else None
    code, out, err = run(capsys, *argv)
    assert code == 2, (argv, code, out, err)
    assert err.count("\n") == 1 and err.startswith("rippljax: error: "), err
    assert "Traceback" not in err and out == "", (err, out)
    for name in names:
        assert str(name) in err, (name, err)
    if folder is not None:
        assert sorted(os.listdir(folder)) == before, "a file was written"
    return err


@pytest.fixture
def profile(tmp_path):
    """A small rippled text profile (x_nm,height_nm) that measures."""
    x = np.arange(400) * 5.0
    path = tmp_path / "profile.csv"
    path.write_text("x_nm,height_nm\n" + "".join(f"{a:g},{np.sin(a / 40):.6f}\n" for a in x))
    return path


# ----------------------------------------------------------------------------- simulate

SIMULATE = [
    (["--support-step", "1e-6"], "--support-step"),  # was an int32 overflow inside XLA
    (["--support-step", "1e-300"], "--support-step"),
    (["--grid-step", "1e-6"], "--grid-step"),
    (["--grid-step", "0"], "--grid-step"),
    (["--support-step", "nan"], "--support-step"),
    (["--length", "1e300"], "--length"),  # was OverflowError: cannot convert float infinity to integer
    (["--length", "1e308"], "--length"),
    (["--length", "inf"], "--length"),
    (["--length", ""], "--length"),
    (["--length", "0.1"], "--length"),  # shorter than 5σ
    (["--sigma", "1e-300"], "--sigma"),  # was 'must be positive, got 0.0' (read in float32)
    (["--sigma", "1e300", "--length", "1e300"], "--sigma"),
    (["--sigma", "-0"], "--sigma"),
    (["--v", "1e-300"], "--v"),
    (["--v", "1e300"], "--v"),
    (["--k", "1e-300"], "--k"),
    (["--k", "0x10"], "--k"),
    (["--N", "1e300"], "--N"),
    (["--N", "1e-30"], "--N"),  # heights of 1e-33 nm: float32 gave a wrong smooth amplitude
    (["--N0", "1e300"], "--N0"),
    (["--N0", "2"], "--N0"),  # 2 J/s: a unit mistake
    (["--N0", "0.1", "--k", "1e-6", "--v", "1e-3"], "--N0"),  # Γ = 2e21
    (["--N0", "-inf"], "--N0"),
    (["--alpha", "5"], "--alpha"),
    (["--alpha", "-0.1"], "--alpha"),
    (["--alpha", "nan"], "--alpha"),
    (["--repeat", "-1"], "--repeat"),
    (["--repeat", "1000000000"], "--repeat"),
    (["--repeat", "1e9"], "--repeat"),
    (["--repeat", "2.5"], "--repeat"),
    (["--solver", "dynamic", "--damping", "1e300"], "--damping"),
    (["--solver", "dynamic", "--damping", "1e-300"], "--damping"),
    (["--solver", "dynamic", "--damping", "1e-4", "--mass", "1e300"], "--mass"),
    (["--solver", "dynamic", "--damping", "1e-4", "--mass", "1e-300"], "--mass"),
    (["--solver", "dynamic", "--damping", "1", "--mass", "5e-11"], "--mass"),  # ε/μ = 1e8: diffrax ran out of steps
    (["--solver", "dynamic", "--damping", "1e-2", "--mass", "5e-10"], "--mass"),  # Δs·ε/μ = 2000
    (["--solver", "quasistatic", "--accuracy", "fast"], "--accuracy"),
    (["--sigma", "5", "--length", "1000", "--solver", "quasistatic"], "--length"),  # 4e7 steps
    (["--N", "1", "--N", "2"], "--N"),  # argparse kept the last one
    (["--length=0.25", "--length=3"], "--length"),
    (["--pileup", "1d", "--pileup", "3d"], "--pileup"),
    (["--pileup", "3d", "--alpha", "0.3"], "--alpha"),
]


@pytest.mark.parametrize("args, flag", SIMULATE, ids=[" ".join(a) for a, _ in SIMULATE])
def test_simulate_refuses(args, flag, capsys, tmp_path):
    refused(capsys, ["simulate", "--length", "0.25", *args] if "--length" not in " ".join(args) else
            ["simulate", *args], flag, folder=tmp_path)


def test_outputs_are_checked_before_anything_runs(capsys, tmp_path):
    d = tmp_path
    (d / "old.csv").write_text("keep me")
    (d / "sub").mkdir()
    base = ["simulate", "--length", "0.25"]
    cases = [
        (["--csv", ""], "--csv"),
        (["--plot", ""], "--plot"),
        (["--plot", d / "f.xyz"], "--plot"),  # matplotlib cannot write it (was: computed, then refused)
        (["--plot", d / "figure"], "--plot"),
        (["--csv", d / "a.csv", "--plot", d / "f.xyz"], "--plot"),  # was: a.csv written, then exit 2
        (["--csv", d / "same.png", "--plot", d / "same.png"], "--plot"),
        (["--csv", d / "nodir" / "a.csv"], "--csv"),
        (["--csv", d / "sub"], "--csv"),
        (["--csv", d / "old.csv"], "--force"),
        (["--csv", os.devnull, "--force"], "--csv"),
        (["--plot", d / "a.png", "--plot", d / "b.png"], "--plot"),
    ]
    for args, name in cases:
        refused(capsys, [*base, *args], name, folder=d)
    assert (d / "old.csv").read_text() == "keep me"


def test_read_only_directory_is_refused(capsys, tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes into read-only directories")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        refused(capsys, ["simulate", "--length", "0.25", "--csv", ro / "a.csv"], "--csv", "not writable")
    finally:
        ro.chmod(0o700)


def test_simulate_writes_both_files_or_neither(capsys, tmp_path, monkeypatch):
    """Computed first, written last: a plot that fails leaves no CSV (and no temporary) behind."""
    import rippljax.cli.simulate as sim_cli

    def broken_plot(sim, obs, path):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(sim_cli, "plot_line", broken_plot)
    csv, png = tmp_path / "line.csv", tmp_path / "line.png"
    refused(capsys, ["simulate", "--length", "0.25", "--csv", csv, "--plot", png], "--plot", "No space left",
            folder=tmp_path)
    monkeypatch.undo()
    code, out, err = run(capsys, "simulate", "--length", "0.25", "--csv", csv, "--json")
    assert code == 0 and err == "", err
    assert csv.read_text().splitlines()[0] == "x_nm,height_nm"
    assert sorted(os.listdir(tmp_path)) == ["line.csv"]
    assert oct(csv.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_dynamic_tip_out_of_ode_steps_is_one_line(capsys, tmp_path, monkeypatch):
    """Should the ODE still run out of steps inside the compiled line, the error is one line naming the flags."""
    import rippljax.cli.simulate as sim_cli

    def out_of_steps(solver, layout):
        def line(scene):
            raise RuntimeError("The maximum number of solver steps was reached. Try increasing `max_steps`.")

        return line

    monkeypatch.setattr(sim_cli, "_line_program", out_of_steps)
    refused(capsys, ["simulate", "--length", "0.25", "--solver", "dynamic", "--damping", "1e-4", "--csv",
                     tmp_path / "a.csv"], "--damping/--mass", "256 steps", folder=tmp_path)


def test_write_outputs_is_all_or_nothing(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("old")

    def fails(path):
        raise OSError(13, "Permission denied")

    with pytest.raises(InputError, match="--second: cannot write"):
        write_outputs([("--first", str(target), write_text("new")), ("--second", str(tmp_path / "b.txt"), fails)])
    assert target.read_text() == "old" and sorted(os.listdir(tmp_path)) == ["a.txt"]
    write_outputs([("--first", str(target), write_text("new")), ("--skip", None, fails)])
    assert target.read_text() == "new" and sorted(os.listdir(tmp_path)) == ["a.txt"]


# ----------------------------------------------------------------------------- sweep, critical, regimes

BATCHED = [
    (["sweep", "--param", "N", "--from", "0", "--to", "100", "--num", "3", "--N", "0"], "--N"),  # ZeroDivisionError
    (["sweep", "--param", "all", "--N", "0"], "--N"),
    (["sweep", "--param", "N", "--from", "0", "--to", "100", "--num", "100000000"], "--num"),
    (["sweep", "--param", "N", "--from", "0", "--to", "100", "--num", "100000", "--length", "100"], "--num"),
    (["sweep", "--param", "N", "--from", "0", "--to", "100", "--num", "1"], "--num"),
    (["sweep", "--param", "N", "--from", "0", "--to", "100", "--num", "3.5"], "--num"),
    (["sweep", "--param", "N", "--from", "0", "--to", "100", "--num", ""], "--num"),
    (["sweep", "--param", "v", "--from", "0", "--to", "10"], "--from"),
    (["sweep", "--param", "v", "--from", "1e-300", "--to", "10"], "--from"),
    (["sweep", "--param", "k", "--from", "1", "--to", "1e300"], "--to"),
    (["sweep", "--param", "k", "--from", "1", "--to", "nan"], "--to"),
    (["sweep", "--param", "N", "--from", "-1", "--to", "10"], "--from"),
    (["sweep", "--param", "N", "--from", "1", "--to", "1e12"], "--to"),
    (["sweep", "--param", "k", "--from", "1", "--to", "2", "--fixed-N0"], "--fixed-N0"),
    (["sweep", "--param", "k", "--from", "1", "--to", "2", "--chunk-size", "0"], "--chunk-size"),
    (["sweep", "--param", "k", "--from", "1", "--to", "2", "--chunk-size", "x"], "--chunk-size"),
    (["sweep", "--param", "k", "--from", "1", "--to", "2", "--from", "3"], "--from"),
    (["sweep", "--param", "k", "--param", "v", "--from", "1", "--to", "2"], "--param"),
    (["sweep", "--param", "all", "--from", "1"], "--from"),
    (["sweep", "--param", "N"], "--from"),
    (["sweep", "--param", "k", "--from", "1", "--to", "2", "--plot", "fig.txt"], "--plot"),
    (["sweep", "--param", "k", "--from", "1", "--to", "2", "--sigma", "5", "--length", "1000",
      "--support-step", "0.01"], "--support-step"),
    (["critical", "--param", "N", "--N", "0"], "--N"),  # answered N_c = 0
    (["critical", "--param", "N", "--rtol", "1e-300"], "--rtol"),
    (["critical", "--param", "N", "--rtol", "0.5"], "--rtol"),
    (["critical", "--param", "N", "--rtol", "nan"], "--rtol"),
    (["critical", "--param", "k", "--N0", "0"], "--N0"),
    (["critical", "--param", "v", "--length", "1e4"], "--length"),
    (["critical", "--param", "v", "--length", "500", "--support-step", "0.5", "--grid-step", "1"],
     "--length"),  # 42 lines of 1e9 node-steps
    (["critical", "--param", "x"], "--param"),
    (["regimes", "--alpha", "1"], "--alpha"),
    (["regimes", "--alpha", "nan"], "--alpha"),
    (["regimes", "--alpha", "0.2", "--alpha", "0.3"], "--alpha"),
    (["regimes", "--pileup", "3d", "--alpha", "0.3"], "--alpha"),
]


@pytest.mark.parametrize("argv, flag", BATCHED, ids=[" ".join(a) for a, _ in BATCHED])
def test_batched_commands_refuse(argv, flag, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("XLA_FLAGS", os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=1")
    refused(capsys, argv, flag, folder=tmp_path)


# ----------------------------------------------------------------------------- measure, fit-profile: flags


def test_measure_flags_refuse(capsys, profile, tmp_path):
    d = tmp_path
    long_profile = d / "long.csv"
    long_profile.write_text("x_nm,height_nm\n" + "".join(f"{50 * i},{np.sin(i / 4):.6f}\n" for i in range(400)))
    cases = [
        (["measure", ""], "FILE|DIR"),
        (["measure", profile, "--pixel-nm", "1e300"], "--pixel-nm"),
        (["measure", profile, "--pixel-nm", "-1"], "--pixel-nm"),
        (["measure", profile, "--pixel-nm", "ten"], "--pixel-nm"),
        (["measure", profile, "--trim", "nan"], "--trim"),
        (["measure", profile, "--trim", "0.5"], "--trim"),
        (["measure", profile, "--line-degree", "1.5"], "--line-degree"),
        (["measure", profile, "--line-degree", "10"], "--line-degree"),
        (["measure", profile, "--line-degree", "-1"], "--line-degree"),
        (["measure", profile, "--no-line-level", "--line-degree", "2"], "--line-degree"),
        (["measure", profile, "--trim", "0.1", "--trim", "0.2"], "--trim"),
        (["measure", profile, "--channel", "a", "--channel", "b"], "--channel"),
        (["measure", profile, "--plot", d / "m.csv"], "--plot"),
        (["measure", profile, "--axis", "z"], "--axis"),
        (["measure", profile, "--output", d / "o.csv"], "--output"),
        (["measure", profile, "--pixel-nm", "5"], str(profile)),  # an x column carries the pixel size
        (["measure", profile, "--height-unit", "furlong"], "--height-unit"),
        (["measure", profile, "--channel", "2"], str(profile)),
        (["measure", profile, "--axis", "y"], "--axis y"),
        (["measure", profile, "--csv-row", "F_N_nN=1,v_um_s=2", "--json"], "--json"),
        (["fit-profile", profile], "--v"),
        (["fit-profile", profile, "--v", "0"], "--v"),
        (["fit-profile", profile, "--v", "1e300"], "--v"),
        (["fit-profile", profile, "--v", "abc"], "--v"),
        (["fit-profile", profile, "--v", "10", "--v", "20"], "--v"),
        (["fit-profile", profile, "--v", "10", "--fix", "sigma=1e300"], "--fix"),
        (["fit-profile", profile, "--v", "10", "--fix", "N0=5"], "--fix"),
        (["fit-profile", profile, "--v", "10", "--fix", "k=2", "--fix", "k=3"], "--fix"),
        (["fit-profile", profile, "--v", "10", "--fix", "sigma=1e5"], "--fix"),  # the line is 0.02σ
        (["fit-profile", d, "--v", "10"], str(d)),
        (["fit-profile", profile, "--v", "10", "--plot", d / "p.dat"], "--plot"),
        (["fit-profile", long_profile, "--v", "10", "--fix", "sigma=0.01"], "--fix"),  # a 2e6σ line
    ]
    for argv, name in cases:
        refused(capsys, argv, name, folder=d)


def test_measure_outputs_never_overwrite_inputs(capsys, profile, tmp_path):
    folder = tmp_path / "scans"
    folder.mkdir()
    (folder / "a.csv").write_text(profile.read_text())
    table = folder / "conditions.csv"
    table.write_text("file,F_N_nN,v_um_s\na.csv,100,10\n")
    refused(capsys, ["measure", folder, "--output", table, "--force"], "--output", "conditions table")
    refused(capsys, ["measure", folder, "--conditions", table, "--name-pattern", "(?P<F_N_nN>x)(?P<v_um_s>y)"],
            "--name-pattern", "--conditions")
    assert table.read_text() == "file,F_N_nN,v_um_s\na.csv,100,10\n"
    out = tmp_path / "rows.csv"
    code, _, err = run(capsys, "measure", folder, "--output", out)
    assert code == 0 and err == "", err
    assert out.read_text().splitlines()[2].startswith("F_N_nN,v_um_s")
    assert sorted(os.listdir(tmp_path)) == ["profile.csv", "rows.csv", "scans"]


# ----------------------------------------------------------------------------- files: what a reader is handed


def _write(path, data):
    path.write_bytes(data) if isinstance(data, bytes) else path.write_text(data)
    return path


def _gwy(tmp_path):
    image = np.random.default_rng(0).normal(0, 1, (4, 64))
    afm.write_gwy(tmp_path / "good.gwy", {"Height": image}, 10.0)
    return (tmp_path / "good.gwy").read_bytes()


def _npz(tmp_path, **arrays):
    np.savez(tmp_path / "tmp.npz", **arrays)
    return (tmp_path / "tmp.npz").read_bytes()


def _unterminated_unit(raw):
    """The .gwy with the NUL that ends the unit string 'm' replaced (gwyfile then looped for ever)."""
    at = raw.index(b"unitstr\0sm\0") + len(b"unitstr\0sm")
    return raw[:at] + b"X" + raw[at + 1:]


FILES = {
    "gwy_unterminated_unit": ("u.gwy", lambda t: _unterminated_unit(_gwy(t)), "no terminating NUL"),
    "gwy_truncated_header": ("h.gwy", lambda t: b"GWYPGwyContainer", "no terminating NUL"),
    "gwy_huge_array": ("a.gwy", lambda t: _gwy(t).replace(b"data\0D\0\1\0\0", b"data\0D\0\1\0\xff"), "declares"),
    "gwy_binary_noise": ("n.gwy", lambda t: b"GWYP" + np.random.default_rng(1).bytes(4000), ".gwy"),
    "text_typo_last_x": ("t.csv", lambda t: "x_nm,height_nm\n" + "".join(f"{i},{np.sin(i / 5):.4f}\n" for i in range(99))
                         + "1e15,0.1\n", "line 101"),  # asked for 364 TiB
    "text_x_backwards": ("b.csv", lambda t: "x_nm,height_nm\n0,1\n1,2\n3,1\n2,0\n4,1\n", "line 5"),
    "text_x_nan": ("xn.csv", lambda t: "x_nm,height_nm\n0,1\nnan,2\n3,1\n", "line 3"),
    "text_x_inf_after_unit": ("xi.csv", lambda t: "x_m,height_nm\n0,1\n1e300,2\n", "line 3"),
    "text_height_inf": ("hi.csv", lambda t: "x_nm,height_nm\n0,1\n1,1e400\n2,1\n", "not finite"),
    "text_absurd_height": ("ha.csv", lambda t: "x_nm,height_m\n0,1\n1,2e9\n2,1\n", "1 m"),
    "text_one_row": ("one.csv", lambda t: "x_nm,height_nm\n0,1\n", "at least two"),
    "text_three_columns": ("c3.csv", lambda t: "x_nm,height_nm\n0,1\n1,2,3\n", "line 3"),
    "text_binary": ("bin.txt", lambda t: bytes(range(256)) * 8, "not a text file"),
    "text_nul": ("nul.csv", lambda t: "1,2\n3,\0\n", "NUL"),
    "text_long_cell": ("long.csv", lambda t: "x_nm,height_nm\n0," + "9" * 5000 + "z\n1,2\n", "not a number"),
    "text_header_only": ("ho.csv", lambda t: "x_nm,height_nm\n", "empty"),
    "text_bad_unit": ("bu.csv", lambda t: "x_furlong,height_nm\n0,1\n1,1\n", "x_furlong"),
    "npz_pixel_text": ("p.npz", lambda t: _npz(t, height=np.zeros((2, 64)), pixel_nm=np.array("twenty")),
                       "pixel_nm"),  # was: could not convert string to float: 'twenty'
    "npz_pixel_array": ("pa.npz", lambda t: _npz(t, height=np.zeros((2, 64)), pixel_nm=np.ones(3)), "pixel_nm"),
    "npz_pixel_nan": ("pn.npz", lambda t: _npz(t, height=np.zeros((2, 64)), pixel_nm=np.array(np.nan)), "pixel_nm"),
    "npz_not_zip": ("nz.npz", lambda t: b"PK\3\4 not really a zip", "not a readable NumPy file"),
    "npz_truncated": ("tz.npz", lambda t: _npz(t, height=np.ones((8, 64)), pixel_nm=np.array(5.0))[:-60],
                      "not a readable NumPy file"),
    "npz_strings": ("s.npz", lambda t: _npz(t, height=np.array(["a", "b"]), pixel_nm=np.array(5.0)), "<U1"),
    "npz_3d": ("d3.npz", lambda t: _npz(t, height=np.zeros((2, 2, 64)), pixel_nm=np.array(5.0)), "shape"),
    "npz_empty": ("e.npz", lambda t: _npz(t, height=np.zeros((0, 64)), pixel_nm=np.array(5.0)), "empty"),
    "npy_huge_header": ("hh.npy", lambda t: _npy_header((100_000_000_000,)) + b"\0" * 64, "more than the"),
    "npy_huge_image": ("hi.npy", lambda t: _npy_header((50_000, 50_000)) + b"\0" * 64, "more than the"),
    "npy_truncated": ("tr.npy", lambda t: _npy_bytes(t, np.ones((4, 64)))[:-100], "not a readable NumPy file"),
    "npy_complex": ("cx.npy", lambda t: _npy_bytes(t, np.ones(64) * 1j), "complex"),
    "npy_bool": ("bo.npy", lambda t: _npy_bytes(t, np.ones(64, bool)), "bool"),
    "npy_scalar": ("sc.npy", lambda t: _npy_bytes(t, np.array(3.0)), "shape"),
    "npy_empty_file": ("ef.npy", lambda t: b"", "empty"),
    "unknown_suffix": ("scan.xyz", lambda t: b"1 2 3\n", "unknown file type"),
}


def _npy_header(shape):
    """The header of an .npy of float64 ``shape`` (its data left out)."""
    import io

    out = io.BytesIO()
    np.lib.format.write_array_header_1_0(out, {"descr": "<f8", "fortran_order": False, "shape": shape})
    return out.getvalue()


def _npy_bytes(tmp_path, array):
    np.save(tmp_path / "tmp.npy", array)
    return (tmp_path / "tmp.npy").read_bytes()


@pytest.mark.parametrize("case", sorted(FILES))
def test_corrupted_files_exit_2_naming_the_file(case, tmp_path, capsys):
    name, content, message = FILES[case]
    path = _write(tmp_path / name, content(tmp_path))
    args = ["--pixel-nm", "5"] if name.endswith((".npy", ".txt")) or case == "text_nul" else []
    err = refused(capsys, ["measure", path, "--json", *args], str(path))
    assert message in err, err
    refused(capsys, ["fit-profile", path, "--v", "10", *args], str(path))


def test_paths_that_are_not_regular_files(capsys, tmp_path):
    (tmp_path / "dir.csv").mkdir()
    refused(capsys, ["measure", tmp_path / "dir.csv", "--json"], "dir.csv", "directory")
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)  # reading it would block for ever
    refused(capsys, ["measure", fifo], "pipe.csv", "not a regular file")
    refused(capsys, ["measure", tmp_path / "missing.npy", "--pixel-nm", "1"], "missing.npy", "does not exist")


def test_huge_files_are_refused_before_reading(capsys, tmp_path, monkeypatch):
    import rippljax.afm._gwy as gwy
    import rippljax.afm._npy as npy
    import rippljax.afm._text as text

    for module in (gwy, npy, text):
        monkeypatch.setattr(module, "MAX_FILE_BYTES", 1000)
    _write(tmp_path / "big.csv", "x_nm,height_nm\n" + "".join(f"{i},0\n" for i in range(400)))
    _write(tmp_path / "big.gwy", _gwy(tmp_path))
    np.save(tmp_path / "big.npy", np.zeros((8, 64)))
    for name in ("big.csv", "big.gwy", "big.npy"):
        refused(capsys, ["measure", tmp_path / name, *(["--pixel-nm", "1"] if name.endswith("npy") else [])],
                name, "bytes accepted")


def test_too_many_pixels_are_refused_before_allocating(capsys, tmp_path, monkeypatch):
    import rippljax.afm._topography as topography

    monkeypatch.setattr(topography, "MAX_IMAGE_PIXELS", 1000)
    np.save(tmp_path / "wide.npy", np.zeros((40, 64)))
    refused(capsys, ["measure", tmp_path / "wide.npy", "--pixel-nm", "1"], "wide.npy", "2560 heights")
    # a header that claims more than its file holds is refused by the memory map, whatever the bound
    monkeypatch.undo()
    raw = _npy_bytes(tmp_path, np.zeros((4, 64)))
    _write(tmp_path / "claims.npy", raw.replace(b"(4, 64)", b"(4,640)"))
    refused(capsys, ["measure", tmp_path / "claims.npy", "--pixel-nm", "1"], "claims.npy")


def test_npz_pixel_flag_and_entry_must_agree(capsys, tmp_path):
    np.savez(tmp_path / "img.npz", height=np.zeros((2, 64)), pixel_nm=np.array(5.0))
    refused(capsys, ["measure", tmp_path / "img.npz", "--pixel-nm", "6"], "img.npz", "conflicts")


def test_unfinished_spm_header_does_not_hang(capsys, tmp_path):
    pytest.importorskip("AFMReader")
    path = _write(tmp_path / "cut.spm", b"\\*File list\n\\Version: 0x09300201\n\\*Ciao image list\n")
    refused(capsys, ["measure", path], "cut.spm", "File list end")  # pySPM read empty lines for ever


# ----------------------------------------------------------------------------- terminal hygiene


def test_numerical_warnings_never_reach_the_terminal(capsys, profile, monkeypatch):
    import rippljax.cli.measure as measure_cli

    real = measure_cli.measure_image

    def noisy(*args, **kwargs):
        np.log(np.zeros(1))  # a NumPy RuntimeWarning
        warnings.warn("a library's note", UserWarning)
        import logging

        logging.getLogger("jax._src.xla_bridge").warning("An NVIDIA GPU may be present on this machine ...")
        return real(*args, **kwargs)

    monkeypatch.setattr(measure_cli, "measure_image", noisy)
    code, out, err = run(capsys, "measure", profile, "--json")
    assert code == 0 and err == "", err
    assert json.loads(out)["rippled"] is True


def test_library_errors_name_the_flag(capsys, profile, monkeypatch):
    import rippljax.cli.measure as measure_cli

    def fails(*args, **kwargs):
        raise ValueError("length_um: something the library refused\nover two lines")

    monkeypatch.setattr(measure_cli, "measure_image", fails)
    err = refused(capsys, ["measure", profile], "--length: something the library refused over two lines")
    assert "length_um" not in err


def test_unforeseen_exception_is_one_line(capsys, profile, monkeypatch):
    import rippljax.cli.measure as measure_cli

    def bug(*args, **kwargs):
        raise KeyError("surprise")

    monkeypatch.setattr(measure_cli, "measure_image", bug)
    code, out, err = run(capsys, "measure", profile)
    assert code == 1 and err.count("\n") == 1 and "internal error" in err and "Traceback" not in err, err


def test_closed_stdout_pipe_ends_quietly(profile):
    """``rippljax ... | head -c 10``: no BrokenPipeError traceback when the reader has gone."""
    proc = subprocess.Popen([sys.executable, "-m", "rippljax", "measure", str(profile), "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader leaves before anything is printed
    _, err = proc.communicate(timeout=300)
    err = err.decode()
    assert "Traceback" not in err and "BrokenPipe" not in err and "Exception ignored" not in err, err
    assert proc.returncode in (0, 1)


def test_plot_suffix_needing_a_missing_tex_is_refused(capsys, tmp_path):
    import shutil

    if shutil.which("xelatex"):
        pytest.skip("TeX is installed: matplotlib writes .pgf here")
    refused(capsys, ["simulate", "--length", "0.25", "--plot", tmp_path / "f.pgf"], "--plot", ".pgf", folder=tmp_path)


# ----------------------------------------------------------------------------- the bounds are safe


def test_corners_of_the_accepted_ranges_scale_exactly():
    """At the corners of validate_scene's ranges (σ, k, v, heights Nσ/v), float32 gives figure 3(a)'s
    dimensionless answer exactly: the ranges stop where float32 would start to fail (σ = 1e-20 nm gave NaN)."""
    import rippljax as rj

    solver, L = rj.SmoothTracker(), 20.0
    layout = rj.layout_for(L, solver)

    def dimensionless(sigma, k, v, scale):
        scene = rj.make_scene(sigma_nm=sigma, k_N_m=k, v_um_s=v, N_nm_s=scale * v * 1e3 / sigma,
                              N0_J_s=0.6 * k * sigma * v * 1e-15, length_um=L * sigma * 1e-3)
        rj.validate_scene(scene)
        obs = rj.observables(rj.simulate(scene, solver, layout=layout))
        return float(obs.wavelength_nm) / sigma, float(obs.amplitude_nm) / scale, float(obs.smooth_amplitude_nm) / scale

    reference = dimensionless(50.0, 2.0, 10.0, 0.5)
    for corner in [(0.01, 1e-6, 1e-6, 1e-9), (0.01, 1e-6, 1e-6, 1e9), (0.01, 1e6, 1e6, 1e-9), (1e6, 1e-6, 1e-6, 1e-9),
                   (1e6, 1e6, 1e-6, 1e9)]:  # (σ nm, k N/m, v µm/s, Nσ/v nm) with N <= 1e9, N0 <= 1
        np.testing.assert_allclose(dimensionless(*corner), reference, rtol=1e-5, err_msg=str(corner))
    with pytest.raises(ValueError, match="sigma_nm"):
        rj.validate_scene(rj.make_scene(sigma_nm=1e-3))
    with pytest.raises(ValueError, match="N_nm_s: the height scale"):
        rj.validate_scene(rj.make_scene(N_nm_s=1e-30))


def test_validate_scene_checks_every_point_of_a_batch():
    """validate_scene on a scene whose fields are arrays (a sweep's points) names the first bad point."""
    import rippljax as rj

    scene = rj.make_scene()
    rj.validate_scene(scene.replace(k_N_m=np.linspace(0.8, 3.0, 64), N0_J_s=np.linspace(0.0, 1e-12, 64)))
    for changes, message in [
        (dict(N_nm_s=np.array([100.0, 2e9])), "N_nm_s: 2e+09 is outside"),
        (dict(k_N_m=np.array([1.0, -1.0])), "k_N_m: must be positive, got -1.0"),
        (dict(v_um_s=np.array([[10.0, np.nan]])), "v_um_s: must be a finite number"),
        (dict(N_nm_s=np.array([0.0, 1e-30])), "N_nm_s: the height scale"),
        (dict(N0_J_s=np.array([0.6e-12, 0.9]), k_N_m=np.array([2.0, 1e-6])), "N0_J_s: Γ"),
    ]:
        with pytest.raises(ValueError, match=message.replace("(", r"\(").replace("+", r"\+")):
            rj.validate_scene(scene.replace(**changes))


def test_an_absurd_sigma_is_named_before_the_length_it_spoils(capsys):
    refused(capsys, ["simulate", "--length", "0.25", "--sigma", "1e308"], "--sigma: 1e+308 is outside")
    refused(capsys, ["sweep", "--param", "k", "--from", "1", "--to", "2", "--sigma", "1e308"], "--sigma")
