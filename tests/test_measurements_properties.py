"""Property-based tests of the measurement CSV reader (fitting.parse_series / read_series / write_series).

Random valid files round-trip exactly through write_series/read_series (any column order, comments, rows
without ripples with zero amplitudes and errors); random corruptions of them, and random text or bytes,
give either a Series or a MeasurementError whose message names FILE:LINE:COLUMN inside the file, never
another exception."""

import math
import re

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fitting
from fitting.measurements import COLUMNS, ERRORS, OPTIONAL, REQUIRED, MeasurementError, parse_series

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
MESSAGE = re.compile(r"^(?P<name>.+):(?P<line>\d+):(?P<col>\d+): \S")

# plausible values of every column (VALUE_RANGES: lengths and forces from 1e-6 to 1e9, velocities to 1e6)
positive = st.floats(min_value=1e-6, max_value=1e6, allow_nan=False, allow_infinity=False, exclude_min=False)
non_negative = st.one_of(st.just(0.0), positive)


@st.composite
def rows(draw, with_force, rippled=None):
    rippled = draw(st.booleans()) if rippled is None else rippled
    row = {"F_N_nN": draw(positive), "v_um_s": draw(positive)}
    if rippled:
        row["wavelength_nm"], row["wavelength_err_nm"] = draw(positive), draw(positive)
        if draw(st.booleans()):
            row["amplitude_nm"], row["amplitude_err_nm"] = draw(positive), draw(positive)
        if with_force and draw(st.booleans()):
            row["lateral_force_max_nN"], row["lateral_force_max_err_nN"] = draw(positive), draw(positive)
    else:  # no ripples: anything >= 0 or empty, zeros included (a flat image: A = 0 with a zero error)
        for c in ("wavelength_err_nm", "amplitude_nm", "amplitude_err_nm") + (OPTIONAL if with_force else ()):
            if draw(st.booleans()):
                row[c] = draw(non_negative)
    return row


comment_text = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\r\n"), max_size=30)


@st.composite
def valid_files(draw):
    """(text, rows, header, comments) of a valid measurement file."""
    with_force = draw(st.booleans())
    body = draw(st.lists(rows(with_force), min_size=1, max_size=8))
    if not any("wavelength_nm" in r for r in body):  # a fit needs one rippled row
        body[draw(st.integers(0, len(body) - 1))] = draw(rows(with_force, rippled=True))
    header = list(draw(st.permutations(list(REQUIRED) + (list(OPTIONAL) if with_force else []))))
    comments = draw(st.lists(comment_text, max_size=3))
    lines = [f"#{c}" for c in comments] + [",".join(header)]
    for r in body:
        lines.append(",".join(repr(r[c]) if c in r else "" for c in header))
        if draw(st.integers(0, 5)) == 0:
            lines.append(draw(st.sampled_from(["", "   ", "# between rows"])))
    newline = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    return newline.join(lines) + draw(st.sampled_from(["", newline])), body, header, comments


def same(a, b):
    return np.array_equal(np.asarray(a, float), np.asarray(b, float), equal_nan=True)


@SETTINGS
@given(valid_files())
def test_valid_files_parse_to_their_values(case):
    text, body, _, _ = case
    s = parse_series(text, "f.csv")
    assert s.n_rows == len(body)
    for c in COLUMNS:
        assert same(getattr(s, c), [r.get(c, math.nan) for r in body]), c
    assert s.rippled.tolist() == ["wavelength_nm" in r for r in body]
    assert s.has_amplitude.tolist() == ["wavelength_nm" in r and "amplitude_nm" in r for r in body]


@SETTINGS
@given(valid_files())
def test_valid_files_round_trip_through_write_and_read(tmp_path_factory, case):
    text, _, _, comments = case
    s = parse_series(text, "f.csv")
    path = tmp_path_factory.mktemp("rt") / "series.csv"
    fitting.write_series(path, s, comments=s.comments)
    back = fitting.read_series(path)
    for c in COLUMNS:
        assert same(getattr(back, c), getattr(s, c)), c
    for flag in ("rippled", "has_amplitude", "has_force"):
        assert getattr(back, flag).tolist() == getattr(s, flag).tolist()
    assert list(back.comments) == list(s.comments)
    assert list(s.comments[:len(comments)]) == [c.strip() for c in comments]


def check_error(error, text, name="f.csv"):
    """The message is one line FILE:LINE:COLUMN: ... with the line inside the text and a column >= 1."""
    message = str(error)
    assert "\n" not in message
    m = MESSAGE.match(message)
    assert m and m["name"] == name, message
    n_lines = max(1, len(re.split(r"\r\n|\r|\n", text)))
    assert 1 <= int(m["line"]) <= n_lines and int(m["col"]) >= 1, message
    return int(m["line"]), int(m["col"]), message


def parse_or_error(text):
    try:
        return parse_series(text, "f.csv"), None
    except MeasurementError as error:  # anything else fails the test
        return None, check_error(error, text)


junk = st.one_of(st.text(st.characters(blacklist_characters="\r\n"), max_size=8), st.sampled_from(["nan", "inf", "-inf", "1e400", "-1", "0", "1_0", "0x10",
                                                       "1,2", '"3"', " ", "1e", ".", "+.5", "١٢", "\x00", "\x0c"]))


@SETTINGS
@given(valid_files(), st.data())
def test_a_corrupted_cell_is_named_by_line_and_column(case, data):
    text, body, header, _ = case
    lines = re.split(r"\r\n|\r|\n", text)
    data_lines = [i for i, line in enumerate(lines) if line.strip() and not line.lstrip().startswith("#")][1:]
    i = data.draw(st.sampled_from(data_lines))
    cells = lines[i].split(",")
    j = data.draw(st.integers(0, len(cells) - 1))
    cells[j] = data.draw(junk)
    lines[i] = ",".join(cells)
    corrupted = "\n".join(lines)
    series, error = parse_or_error(corrupted)
    if error is not None:
        line, col, message = error
        if "no row has a wavelength" not in message and "no data rows" not in message:
            assert line == i + 1, message


@SETTINGS
@given(valid_files(), st.data())
def test_random_edits_give_a_series_or_a_located_error(case, data):
    text = case[0]
    for _ in range(data.draw(st.integers(1, 3))):
        kind = data.draw(st.sampled_from(["delete", "insert", "truncate", "duplicate_line", "drop_line", "header"]))
        lines = re.split(r"\r\n|\r|\n", text)
        if kind == "delete" and text:
            k = data.draw(st.integers(0, len(text) - 1))
            text = text[:k] + text[k + 1:]
        elif kind == "insert":
            k = data.draw(st.integers(0, len(text)))
            text = text[:k] + data.draw(st.text(min_size=1, max_size=4)) + text[k:]
        elif kind == "truncate":
            text = text[:data.draw(st.integers(0, len(text)))]
        elif kind == "duplicate_line":
            k = data.draw(st.integers(0, len(lines) - 1))
            text = "\n".join(lines[:k + 1] + lines[k:])
        elif kind == "drop_line":
            k = data.draw(st.integers(0, len(lines) - 1))
            text = "\n".join(lines[:k] + lines[k + 1:])
        else:
            names = data.draw(st.lists(st.sampled_from(list(COLUMNS) + ["x", "F_N_nN ", "lambda_nm"]), max_size=9))
            header_at = next((k for k, line in enumerate(lines) if line.strip() and not line.strip().startswith("#")), 0)
            lines[header_at] = ",".join(names)
            text = "\n".join(lines)
    parse_or_error(text)


@SETTINGS
@given(st.text(max_size=200))
def test_any_text_gives_a_series_or_a_located_error(text):
    parse_or_error(text)


@SETTINGS
@given(st.binary(max_size=200))
def test_any_bytes_on_disk_give_a_series_or_a_located_error(tmp_path_factory, blob):
    path = tmp_path_factory.mktemp("bytes") / "blob.csv"
    path.write_bytes(blob)
    try:
        fitting.read_series(path)
    except MeasurementError as error:
        text = blob.decode("utf-8-sig", errors="replace")
        check_error(error, text, name=str(path))


def test_errors_name_the_value_column_when_the_error_is_missing():
    header = ",".join(REQUIRED)
    for value, err in ERRORS.items():
        if value not in REQUIRED:
            continue
        cells = {"F_N_nN": "1", "v_um_s": "1", "wavelength_nm": "200", "wavelength_err_nm": "5", "amplitude_nm": "1",
                 "amplitude_err_nm": "0.1"}
        cells[err] = ""
        text = header + "\n" + ",".join(cells[c] for c in REQUIRED) + "\n"
        try:
            parse_series(text, "f.csv")
        except MeasurementError as error:
            line, col, message = check_error(error, text)
            assert (line, col) == (2, REQUIRED.index(err) + 1) and value in message
        else:
            raise AssertionError(f"missing {err} accepted")


@SETTINGS
@given(valid_files(), st.data())
def test_an_implausible_value_is_named_by_line_and_column(case, data):
    """A value beyond its column's plausible range (a unit mistake: λ = 1e300 nm, v = 1e-9 µm/s) is refused
    naming its line and column, not fitted to an overflowing χ²."""
    from fitting.measurements import VALUE_RANGES

    text, body, header, _ = case
    lines = re.split(r"\r\n|\r|\n", text)
    data_lines = [i for i, line in enumerate(lines) if line.strip() and not line.lstrip().startswith("#")][1:]
    i = data.draw(st.sampled_from(data_lines))
    cells = lines[i].split(",")
    filled = [j for j, cell in enumerate(cells) if cell.strip() and float(cell) != 0]
    if not filled:
        return
    j = data.draw(st.sampled_from(filled))
    lo, hi, _ = VALUE_RANGES[header[j]]
    cells[j] = repr(data.draw(st.one_of(st.floats(min_value=hi, exclude_min=True, allow_infinity=False),
                                        st.floats(min_value=1e-300, max_value=lo, exclude_max=True))))
    lines[i] = ",".join(cells)
    series, error = parse_or_error("\n".join(lines))
    assert error is not None, cells[j]
    line, col, message = error
    assert (line, col) == (i + 1, j + 1) and "plausible" in message, message
