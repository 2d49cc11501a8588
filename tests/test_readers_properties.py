"""Property tests of the profile readers (text/CSV, .npy/.npz, .gwy).

- Random valid inputs read back: the heights in nm and the pixel size, for
  every unit, separator and layout the readers accept.
- Random corruptions of valid files (truncation, byte flips and deletions,
  NaN/inf and absurd cells, non-monotone or absurd x, wrong shapes) either read
  as a sane topography (finite heights within 1 m, a plausible pixel, within
  the size bounds) or raise AfmFileError, and through the command line exit
  with 0 or with 2 and one stderr line naming the file; never another
  exception, never a hang (each example runs under an alarm).
"""

import contextlib
import io
import os
import signal
import time
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from rippljax import afm
from rippljax.cli import main
from rippljax.model.limits import MAX_ABS_HEIGHT_NM, MAX_IMAGE_PIXELS, PIXEL_NM_RANGE

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])
#: Longest a read (and measure) of one of these small files may take.
SECONDS = 20

UNITS = {"nm": 1.0, "um": 1e3, "pm": 1e-3, "m": 1e9, "mm": 1e6}


@contextlib.contextmanager
def within(seconds=SECONDS):
    """Fail (instead of hanging) when the block runs longer than ``seconds``."""
    def expired(signum, frame):
        raise TimeoutError(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("readers")


_counter = iter(range(10**9))


def _path(folder, suffix):
    return folder / f"f{next(_counter)}{suffix}"


heights = hnp.arrays(np.float64, st.tuples(st.integers(1, 4), st.integers(2, 120)),
                     elements=st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False))
pixels = st.floats(1e-2, 1e4)


def sane(topo):
    """The invariants every topography a reader returns must hold."""
    assert topo.height_nm.ndim == 2 and 0 < topo.height_nm.size <= MAX_IMAGE_PIXELS
    assert np.all(np.isfinite(topo.height_nm)) and np.max(np.abs(topo.height_nm)) <= MAX_ABS_HEIGHT_NM
    assert PIXEL_NM_RANGE[0] <= topo.pixel_nm <= PIXEL_NM_RANGE[1]
    if topo.line_spacing_nm is not None:
        assert PIXEL_NM_RANGE[0] <= topo.line_spacing_nm <= PIXEL_NM_RANGE[1]


def read_or_refuse(path, **flags):
    """read_topography (and measure_image) of ``path``: a sane result or AfmFileError, nothing else, in time."""
    with within():
        try:
            topo = afm.read_topography(path, **flags)
        except afm.AfmFileError as error:
            assert str(error).startswith(str(path)) and "\n" not in str(error)
            return None
        sane(topo)
        try:
            m = afm.measure_image(topo)
        except afm.AfmFileError:
            return topo
        assert np.isfinite(m.amplitude_nm)
        return topo


def cli_exits_cleanly(path, *flags):
    """``rippljax measure path --json``: exit 0, or 2 with one stderr line naming the file."""
    err = io.StringIO()
    with within(), contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["measure", str(path), "--json", *flags])
    text = err.getvalue()
    assert code in (0, 2), text
    if code == 2:
        assert text.count("\n") == 1 and str(path) in text and "Traceback" not in text, text
    else:
        assert text == "", text


# ----------------------------------------------------------------------------- valid inputs read back


@SETTINGS
@given(h=heights, pixel=pixels, xu=st.sampled_from(sorted(UNITS)), zu=st.sampled_from(sorted(UNITS)),
       sep=st.sampled_from([",", ";", "\t", " ", ", "]), comment=st.booleans())
def test_text_profile_reads_back(folder, h, pixel, xu, zu, sep, comment):
    line = h[0]
    path = _path(folder, ".csv")
    rows = [f"{i * pixel / UNITS[xu]!r}{sep}{float(v) / UNITS[zu]!r}" for i, v in enumerate(line)]
    path.write_text(("# a comment\n" if comment else "") + f"x_{xu}{sep}height_{zu}\n" + "\n".join(rows) + "\n")
    topo = afm.read_topography(path)
    np.testing.assert_allclose(topo.height_nm[0], line, rtol=1e-9, atol=1e-9)
    assert topo.pixel_nm == pytest.approx(pixel, rel=1e-9)


@SETTINGS
@given(h=heights, pixel=pixels, zu=st.sampled_from(["nm", "um", "pm"]), sep=st.sampled_from([",", ";", "\t", " "]))
def test_text_matrix_reads_back(folder, h, pixel, zu, sep):
    path = _path(folder, ".txt")
    factor = {"nm": 1.0, "um": 1e3, "pm": 1e-3}[zu]
    path.write_text("\n".join(sep.join(repr(float(v) / factor) for v in row) for row in h) + "\n")
    topo = afm.read_topography(path, pixel_nm=pixel, height_unit=zu)
    np.testing.assert_allclose(topo.height_nm, h, rtol=1e-12, atol=1e-12)
    assert topo.pixel_nm == pixel


@SETTINGS
@given(h=heights, pixel=pixels, kind=st.sampled_from(["npy", "npz", "npz_pixel", "npz_named"]),
       dtype=st.sampled_from(["<f8", ">f8", "<f4", "<i4"]), fortran=st.booleans())
def test_numpy_arrays_read_back(folder, h, pixel, kind, dtype, fortran):
    array = np.asarray(np.round(h) if dtype == "<i4" else h, dtype=dtype)
    array = np.asfortranarray(array) if fortran else array
    path = _path(folder, ".npy" if kind == "npy" else ".npz")
    flags = {"pixel_nm": pixel}
    if kind == "npy":
        np.save(path, array)
    elif kind == "npz":
        np.savez(path, array)
    elif kind == "npz_pixel":
        np.savez_compressed(path, height_nm=array, pixel_nm=np.array(pixel))
        flags = {}
    else:
        np.savez(path, other=np.zeros(3), scan=array)
        flags["channel"] = "scan"
    topo = afm.read_topography(path, **flags)
    np.testing.assert_array_equal(topo.height_nm, np.atleast_2d(array.astype(float)))
    assert topo.pixel_nm == pixel


@SETTINGS
@given(h=heights, pixel=pixels, spacing=pixels)
def test_gwy_reads_back(folder, h, pixel, spacing):
    path = _path(folder, ".gwy")
    afm.write_gwy(path, [("Phase", np.zeros_like(h), "deg"), ("Height", h, "m")], pixel, spacing)
    topo = afm.read_topography(path)
    assert topo.channel == "Height"
    np.testing.assert_allclose(topo.height_nm, h, rtol=1e-12, atol=1e-12)
    assert topo.pixel_nm == pytest.approx(pixel, rel=1e-12)
    assert topo.line_spacing_nm == pytest.approx(spacing, rel=1e-12)


# ----------------------------------------------------------------------------- corruptions


def _profile_text(n=200, pixel=5.0):
    x = np.arange(n) * pixel
    return "x_nm,height_nm\n" + "".join(f"{a:g},{np.sin(a / 30.0):.6f}\n" for a in x)


def _valid_bytes(kind, folder):
    rng = np.random.default_rng(0)
    image = np.sin(np.arange(128) / 4.0)[None, :] + rng.normal(0, 0.05, (6, 128))
    if kind == "csv":
        return _profile_text().encode()
    if kind == "txt":
        return "\n".join(" ".join(f"{v:.5f}" for v in row) for row in image).encode() + b"\n"
    path = _path(folder, "." + kind)
    if kind == "npy":
        np.save(path, image)
    elif kind == "npz":
        np.savez(path, height_nm=image, pixel_nm=np.array(5.0))
    elif kind == "npzc":
        path = path.with_suffix(".npz")
        np.savez_compressed(path, height_nm=image, pixel_nm=np.array(5.0))
    else:
        afm.write_gwy(path, {"Height": image}, 5.0, 10.0)
    return path.read_bytes()


KINDS = ["csv", "txt", "npy", "npz", "npzc", "gwy"]

byte_edits = st.lists(
    st.one_of(
        st.tuples(st.just("truncate"), st.floats(0, 1)),
        st.tuples(st.just("flip"), st.floats(0, 1), st.integers(0, 255)),
        st.tuples(st.just("delete"), st.floats(0, 1), st.integers(1, 16)),
        st.tuples(st.just("insert"), st.floats(0, 1), st.binary(min_size=1, max_size=16)),
        st.tuples(st.just("zero_nul"), st.floats(0, 1)),  # a NUL turned into a letter (a string loses its end)
    ),
    min_size=1, max_size=4)


def _apply(raw: bytes, edits) -> bytes:
    b = bytearray(raw)
    for edit in edits:
        where = int(edit[1] * max(len(b) - 1, 0))
        if edit[0] == "truncate":
            del b[where:]
        elif edit[0] == "flip" and b:
            b[where] = edit[2]
        elif edit[0] == "delete":
            del b[where:where + edit[2]]
        elif edit[0] == "insert":
            b[where:where] = edit[2]
        elif edit[0] == "zero_nul":
            nuls = [i for i, c in enumerate(b) if c == 0]
            if nuls:
                b[nuls[int(edit[1] * (len(nuls) - 1))]] = ord("X")
    return bytes(b)


@SETTINGS
@given(kind=st.sampled_from(KINDS), edits=byte_edits)
def test_byte_corruptions_are_refused_or_read_sanely(folder, kind, edits):
    raw = _apply(_valid_bytes(kind, folder), edits)
    suffix = {"npzc": ".npz"}.get(kind, "." + kind)
    path = _path(folder, suffix)
    path.write_bytes(raw)
    flags = {"pixel_nm": 5.0} if kind in ("txt", "npy") else {}
    read_or_refuse(path, **flags)
    cli_exits_cleanly(path, *(["--pixel-nm", "5"] if flags else []))


BAD_CELLS = ["nan", "inf", "-inf", "1e400", "-1e400", "1e15", "-1e15", "abc", "", "0x1p3", "1,5", "1e-400",
             "NaN", "--1", "1e9", "1e10", "\u0661", "1_0"]

text_edits = st.lists(
    st.one_of(
        st.tuples(st.just("cell"), st.integers(0, 400), st.integers(0, 1), st.sampled_from(BAD_CELLS)),
        st.tuples(st.just("swap"), st.integers(0, 400), st.integers(0, 400)),
        st.tuples(st.just("duplicate"), st.integers(0, 400)),
        st.tuples(st.just("drop"), st.integers(0, 400), st.integers(1, 150)),
        st.tuples(st.just("reverse_x"),),
        st.tuples(st.just("scale_x"), st.sampled_from([0.0, -1.0, 1e-300, 1e300, 1e12])),
        st.tuples(st.just("extra_column"), st.integers(0, 400)),
        st.tuples(st.just("header"), st.sampled_from(["x_nm,height_nm,z_nm", "x,height", "x_m,height_furlong",
                                                      "height_nm,x_nm", "x_nm", "x_µm,height_Å", ""])),
    ),
    min_size=1, max_size=5)


def _apply_text(text: str, edits) -> str:
    lines = text.splitlines()
    header, rows = lines[0], [line.split(",") for line in lines[1:]]
    for edit in edits:
        if not rows:
            break
        if edit[0] == "cell":
            rows[edit[1] % len(rows)][edit[2] % len(rows[edit[1] % len(rows)])] = edit[3]
        elif edit[0] == "swap":
            i, j = edit[1] % len(rows), edit[2] % len(rows)
            rows[i], rows[j] = rows[j], rows[i]
        elif edit[0] == "duplicate":
            i = edit[1] % len(rows)
            rows.insert(i, list(rows[i]))
        elif edit[0] == "drop":
            del rows[edit[1] % len(rows):edit[1] % len(rows) + edit[2]]
        elif edit[0] == "reverse_x":
            xs = [r[0] for r in rows][::-1]
            for r, x in zip(rows, xs):
                r[0] = x
        elif edit[0] == "scale_x":
            for r in rows:
                try:
                    r[0] = repr(float(r[0]) * edit[1])
                except ValueError:
                    pass
        elif edit[0] == "extra_column":
            rows[edit[1] % len(rows)].append("1")
        elif edit[0] == "header":
            header = edit[1]
    return header + "\n" + "\n".join(",".join(r) for r in rows) + "\n"


@SETTINGS
@given(edits=text_edits)
def test_text_profile_corruptions_are_refused_or_read_sanely(folder, edits):
    path = _path(folder, ".csv")
    path.write_text(_apply_text(_profile_text(), edits), encoding="utf-8")
    read_or_refuse(path)
    cli_exits_cleanly(path)


@SETTINGS
@given(shape=st.one_of(st.tuples(), st.tuples(st.integers(0, 3)), st.tuples(st.integers(0, 3), st.integers(0, 40)),
                       st.tuples(st.integers(1, 3), st.integers(1, 3), st.integers(1, 3))),
       dtype=st.sampled_from(["<f8", "<f2", "<i8", "|b1", "<c16", "<U3", "|S2", "<M8[s]", "<m8[s]", "|V4"]),
       kind=st.sampled_from(["npy", "npz"]), fill=st.sampled_from([0.0, 1.0, np.nan, np.inf, 1e300, -1e12]))
def test_wrong_shapes_and_dtypes_are_refused_or_read_sanely(folder, shape, dtype, kind, fill):
    with np.errstate(all="ignore"):
        try:
            array = np.full(shape, fill).astype(dtype)
        except (ValueError, TypeError, OverflowError):
            array = np.zeros(shape, dtype=dtype)
    path = _path(folder, "." + kind)
    np.save(path, array) if kind == "npy" else np.savez(path, height=array)
    read_or_refuse(path, pixel_nm=2.0)
    cli_exits_cleanly(path, "--pixel-nm", "2")


@SETTINGS
@given(declared=st.tuples(st.integers(0, 2**40), st.integers(0, 2**40)), kind=st.sampled_from(["npy", "npz"]))
def test_numpy_headers_claiming_more_than_the_file_are_refused_without_allocating(folder, declared, kind):
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": declared})
    member = header.getvalue() + b"\0" * 512
    path = _path(folder, "." + kind)
    if kind == "npy":
        path.write_bytes(member)
    else:
        with zipfile.ZipFile(path, "w") as archive:
            archive.writestr("height.npy", member)
    start = time.perf_counter()
    topo = read_or_refuse(path, pixel_nm=1.0)
    assert time.perf_counter() - start < SECONDS
    if topo is not None:  # only a header that fits the 512 bytes can be read
        assert topo.height_nm.size * 8 <= 512


def test_a_gwy_with_every_nul_removed_in_turn_is_refused_quickly(folder):
    """Each NUL of a valid .gwy turned into a letter (one ended a unit string: gwyfile looped for ever)."""
    raw = _valid_bytes("gwy", folder)
    nuls = [i for i, c in enumerate(raw) if c == 0][:200]
    start = time.perf_counter()
    for i in nuls:
        path = _path(folder, ".gwy")
        path.write_bytes(raw[:i] + b"X" + raw[i + 1:])
        read_or_refuse(path)
    assert time.perf_counter() - start < 60
    assert os.path.getsize(path) == len(raw)
