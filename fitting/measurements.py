"""Measurement files: the CSV schema of a series of scan lines and its reader.

One row per condition (load and velocity), header names carry their units::

    # comment lines start with '#'
    F_N_nN,v_um_s,wavelength_nm,wavelength_err_nm,amplitude_nm,amplitude_err_nm[,lateral_force_max_nN,lateral_force_max_err_nN]

- ``F_N_nN`` normal load (nN, > 0); ``v_um_s`` scan velocity (µm/s, > 0);
- ``wavelength_nm`` ripple wavelength λ (nm, > 0) with its 1σ error
  ``wavelength_err_nm`` (> 0). An **empty** ``wavelength_nm`` means no ripples
  were seen at that row; its other measurement cells may then be empty too.
- ``amplitude_nm`` A, half the peak-to-valley corrugation (nm, > 0), with
  ``amplitude_err_nm`` (> 0); may be empty in a rippled row (then λ alone is used).
- optional ``lateral_force_max_nN`` F_L,max (nN, > 0) with
  ``lateral_force_max_err_nN``; either both columns or neither; cells may be empty.

Every problem is reported as one line ``FILE:LINE:COLUMN: message`` (lines and
columns counted from 1) by :class:`MeasurementError`, a ``ValueError``.
"""

from __future__ import annotations

import math
import pathlib
from typing import NamedTuple

import numpy as np

REQUIRED = ("F_N_nN", "v_um_s", "wavelength_nm", "wavelength_err_nm", "amplitude_nm", "amplitude_err_nm")
OPTIONAL = ("lateral_force_max_nN", "lateral_force_max_err_nN")
COLUMNS = REQUIRED + OPTIONAL
#: value column -> its error column
ERRORS = {
    "wavelength_nm": "wavelength_err_nm",
    "amplitude_nm": "amplitude_err_nm",
    "lateral_force_max_nN": "lateral_force_max_err_nN",
}


class MeasurementError(ValueError):
    """A measurement file that cannot be read; the message names file, line and column."""


class Series(NamedTuple):
    """A series of measured rows (NumPy arrays, one entry per row; NaN where a cell is empty).

    rippled: whether ripples were seen (a wavelength is given). has_amplitude,
    has_force: whether that row's A or F_L,max enters the fit. lines: the file
    line of each row (for messages). source: the file name.
    """

    F_N_nN: np.ndarray
    v_um_s: np.ndarray
    wavelength_nm: np.ndarray
    wavelength_err_nm: np.ndarray
    amplitude_nm: np.ndarray
    amplitude_err_nm: np.ndarray
    lateral_force_max_nN: np.ndarray
    lateral_force_max_err_nN: np.ndarray
    rippled: np.ndarray
    has_amplitude: np.ndarray
    has_force: np.ndarray
    lines: np.ndarray
    comments: tuple = ()
    source: str = "<memory>"

    @property
    def n_rows(self) -> int:
        return int(self.F_N_nN.size)

    @property
    def one_load(self) -> bool:
        """All rows at the same load (then N and N0 are constants of the series)."""
        return bool(np.all(self.F_N_nN == self.F_N_nN[0]))

    @property
    def has_lateral_force(self) -> bool:
        return bool(np.any(self.has_force))

    @property
    def n_data(self) -> int:
        """Number of measured values that enter the least squares (λ, A, F_L,max)."""
        return int(np.sum(self.rippled) + np.sum(self.has_amplitude) + np.sum(self.has_force))


def read_series(path) -> Series:
    """Read and check a measurement CSV (schema in the module docstring)."""
    path = pathlib.Path(path)
    name = str(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise MeasurementError(f"{name}:1:1: file not found") from None
    except (OSError, UnicodeDecodeError) as error:
        raise MeasurementError(f"{name}:1:1: cannot read the file ({error})") from None
    return parse_series(text, name)


def parse_series(text: str, name: str = "<string>") -> Series:
    """Parse the text of a measurement CSV; ``name`` is used in the messages."""

    def fail(line, col, message):
        raise MeasurementError(f"{name}:{line}:{col}: {message}")

    header, header_line, rows, comments = None, 0, [], []
    last = 1
    for number, raw in enumerate(text.splitlines(), 1):
        last = number
        stripped = raw.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            comments.append(stripped[1:].strip())
            continue
        cells = [c.strip() for c in raw.split(",")]
        if header is None:
            header, header_line = cells, number
            for col, cell in enumerate(cells, 1):
                if cell not in COLUMNS:
                    fail(number, col, f"unknown column {cell!r} (expected {', '.join(COLUMNS)})")
                if cells.index(cell) != col - 1:
                    fail(number, col, f"column {cell!r} appears twice")
            for required in REQUIRED:
                if required not in cells:
                    fail(number, len(cells) + 1, f"missing column {required!r} (the header must name {', '.join(REQUIRED)})")
            present = [c for c in OPTIONAL if c in cells]
            if len(present) == 1:
                other = OPTIONAL[1 - OPTIONAL.index(present[0])]
                fail(number, len(cells) + 1, f"missing column {other!r} (it goes with {present[0]!r})")
            continue
        if len(cells) != len(header):
            fail(number, min(len(cells), len(header)) + 1, f"expected {len(header)} cells, got {len(cells)}")
        rows.append((number, cells))
    if header is None:
        fail(last, 1, "no header line (expected " + ",".join(REQUIRED) + ")")
    if not rows:
        fail(last, 1, "no data rows after the header")

    columns = {c: np.full(len(rows), np.nan) for c in COLUMNS}
    index = {c: header.index(c) for c in header}
    for r, (number, cells) in enumerate(rows):
        for c, i in index.items():
            cell = cells[i]
            if cell == "":
                continue
            try:
                value = float(cell)
            except ValueError:
                fail(number, i + 1, f"column {c!r}: expected a number, got {cell!r}")
            if not math.isfinite(value):
                fail(number, i + 1, f"column {c!r}: must be a finite number, got {cell!r}")
            if value <= 0:
                fail(number, i + 1, f"column {c!r}: must be positive, got {cell!r}")
            columns[c][r] = value
        for c in ("F_N_nN", "v_um_s"):
            if math.isnan(columns[c][r]):
                fail(number, index[c] + 1, f"column {c!r}: empty cell (a value is required in every row)")
        rippled = not math.isnan(columns["wavelength_nm"][r])
        for value_col, err_col in ERRORS.items():
            if value_col not in index:
                continue
            if value_col == "wavelength_nm" or rippled:
                has_value = not math.isnan(columns[value_col][r])
                has_err = not math.isnan(columns[err_col][r])
                if has_value and not has_err:
                    fail(number, index[err_col] + 1, f"column {err_col!r}: empty cell (the error of {value_col!r} is required)")
    rippled = np.isfinite(columns["wavelength_nm"])
    has_amplitude = rippled & np.isfinite(columns["amplitude_nm"])
    has_force = rippled & np.isfinite(columns["lateral_force_max_nN"])
    if not np.any(rippled):
        fail(rows[0][0], index["wavelength_nm"] + 1, "no row has a wavelength: a fit needs at least one rippled row")
    return Series(
        **{c: columns[c] for c in COLUMNS},
        rippled=rippled,
        has_amplitude=has_amplitude,
        has_force=has_force,
        lines=np.array([n for n, _ in rows]),
        comments=tuple(comments),
        source=name,
    )


def series_from_arrays(*, F_N_nN, v_um_s, wavelength_nm, wavelength_err_nm, amplitude_nm=None, amplitude_err_nm=None,
                       lateral_force_max_nN=None, lateral_force_max_err_nN=None, source="<arrays>") -> Series:
    """A :class:`Series` from arrays (NaN wavelength = no ripples), checked like a file."""
    n = max(np.size(x) for x in (F_N_nN, v_um_s, wavelength_nm) if x is not None)

    def arr(x):
        return np.full(n, np.nan) if x is None else np.broadcast_to(np.asarray(x, float), (n,)).copy()

    cols = [arr(F_N_nN), arr(v_um_s), arr(wavelength_nm), arr(wavelength_err_nm), arr(amplitude_nm),
            arr(amplitude_err_nm)]
    names = list(REQUIRED)
    if lateral_force_max_nN is not None:
        cols += [arr(lateral_force_max_nN), arr(lateral_force_max_err_nN)]
        names += list(OPTIONAL)
    lines = [",".join(names)]
    for row in zip(*cols):
        lines.append(",".join("" if math.isnan(x) else repr(float(x)) for x in row))
    return parse_series("\n".join(lines) + "\n", source)


def write_series(path, series: Series, comments=(), *, force=False) -> None:
    """Write a series as a measurement CSV (``comments`` become ``#`` lines); refuses to overwrite without ``force``."""
    path = pathlib.Path(path)
    if path.exists() and not force:
        raise FileExistsError(f"{path}: exists; pass force=True to overwrite it")
    names = list(REQUIRED) + (list(OPTIONAL) if series.has_lateral_force else [])
    lines = [f"# {c}" for c in comments] + [",".join(names)]
    for r in range(series.n_rows):
        cells = []
        for c in names:
            x = getattr(series, c)[r]
            cells.append("" if math.isnan(x) else f"{x:.6g}")
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n")
