"""Measurement files: the CSV schema of a series of scan lines and its reader.

One row per condition (load and velocity), header names carry their units::

    # comment lines start with '#'
    F_N_nN,v_um_s,wavelength_nm,wavelength_err_nm,amplitude_nm,amplitude_err_nm[,lateral_force_max_nN,lateral_force_max_err_nN]

- ``F_N_nN`` normal load (nN, > 0) and ``v_um_s`` scan velocity (µm/s, > 0), in every row.
- A **rippled row** has a ``wavelength_nm`` λ (nm, > 0) with its 1σ error
  ``wavelength_err_nm`` (> 0); ``amplitude_nm`` A, half the peak-to-valley
  corrugation (nm, > 0), with ``amplitude_err_nm`` (> 0), may be empty (then
  λ alone is used); the optional ``lateral_force_max_nN`` F_L,max (nN, > 0)
  with ``lateral_force_max_err_nN`` (> 0) likewise (either both columns or
  neither in the header).
- A **no-ripple row** has an **empty** ``wavelength_nm``: no ripples were seen
  there. It is a censored observation, not a value to fit: the model must put
  that row below the onset (Γ < Γ_c). Its other cells may be empty or any
  number ≥ 0 — an amplitude of zero, or within its error of zero, with zero
  errors, as ``rippljax measure`` writes for a flat image — and are not fitted.

Numbers are plain decimals (``12``, ``-0.5``, ``1.2e-15``). Every problem is
reported as one line ``FILE:LINE:COLUMN: message`` (lines and columns counted
from 1; lines end at ``\\n``, ``\\r\\n`` or ``\\r``) by :class:`MeasurementError`,
a ``ValueError``; the reader raises nothing else.
"""

from __future__ import annotations

import math
import pathlib
import re
from typing import NamedTuple

import numpy as np

from rippljax import arguments as arg
from rippljax.model.limits import MAX_ABS_HEIGHT_NM, PIXEL_NM_RANGE
from rippljax.model.scene import PARAMETER_RANGES

REQUIRED = ("F_N_nN", "v_um_s", "wavelength_nm", "wavelength_err_nm", "amplitude_nm", "amplitude_err_nm")
OPTIONAL = ("lateral_force_max_nN", "lateral_force_max_err_nN")
COLUMNS = REQUIRED + OPTIONAL
#: value column -> its error column
ERRORS = {
    "wavelength_nm": "wavelength_err_nm",
    "amplitude_nm": "amplitude_err_nm",
    "lateral_force_max_nN": "lateral_force_max_err_nN",
}


#: The plausible magnitude of each column's nonzero values, in its unit (the AFM readers' bounds: lengths
#: from 1 fm to 1 m; loads and forces from 1 fN to 1 N; the simulator's velocities): a value outside is a
#: unit mistake or a typo, and in a fit it would overflow the χ² rather than be fitted.
LENGTH_RANGE_NM = (PIXEL_NM_RANGE[0], MAX_ABS_HEIGHT_NM, "nm")
FORCE_RANGE_NN = (1e-6, 1e9, "nN")
VALUE_RANGES = {
    "F_N_nN": FORCE_RANGE_NN,
    "v_um_s": (*PARAMETER_RANGES["v_um_s"], "um/s"),
    "wavelength_nm": LENGTH_RANGE_NM,
    "wavelength_err_nm": LENGTH_RANGE_NM,
    "amplitude_nm": LENGTH_RANGE_NM,
    "amplitude_err_nm": LENGTH_RANGE_NM,
    "lateral_force_max_nN": FORCE_RANGE_NN,
    "lateral_force_max_err_nN": FORCE_RANGE_NN,
}


class MeasurementError(ValueError):
    """A measurement file that cannot be read; the message names file, line and column."""


class Series(NamedTuple):
    """A series of measured rows (NumPy arrays, one entry per row; NaN where a cell is empty).

    rippled: whether ripples were seen (a wavelength is given); the other rows are
    censored (no ripples: the model must put them below the onset). has_amplitude,
    has_force: whether that row's A or F_L,max enters the fit (rippled rows only). lines: the file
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


@arg.accepts("fitting.measurements.read_series", path=arg.Path())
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


_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_NOT_FINITE = re.compile(r"[+-]?(?:inf|infinity|nan)", re.IGNORECASE)


def _lines(text: str):
    """The file's lines, split at \\n, \\r\\n or \\r only (the line numbers an editor shows)."""
    if text.startswith("\ufeff"):
        text = text[1:]
    return re.split(r"\r\n|\r|\n", text)


@arg.accepts("fitting.measurements.parse_series", text=arg.Text(), name=arg.Text())
def parse_series(text: str, name: str = "<string>") -> Series:
    """Parse the text of a measurement CSV; ``name`` is used in the messages.

    Raises :class:`MeasurementError` (and nothing else) for any text that is not a valid file.
    """

    def fail(line, col, message):
        raise MeasurementError(f"{name}:{line}:{col}: {message}")

    if not isinstance(text, str):
        raise MeasurementError(f"{name}:1:1: expected the text of a CSV file, got {type(text).__name__}")
    header, rows, comments = None, [], []
    last = 1
    for number, raw in enumerate(_lines(text), 1):
        stripped = raw.strip()
        if not stripped:
            continue
        last = number
        if stripped.startswith("#"):
            comments.append(stripped[1:].strip())
            continue
        cells = [c.strip() for c in raw.split(",")]
        if header is None:
            header = cells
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
        values = {}
        for c, i in index.items():
            cell = cells[i]
            if cell == "":
                continue
            if _NOT_FINITE.fullmatch(cell):
                fail(number, i + 1, f"column {c!r}: must be a finite number, got {cell!r}")
            if not _NUMBER.fullmatch(cell):
                fail(number, i + 1, f"column {c!r}: expected a number, got {cell!r}")
            value = float(cell)
            if not math.isfinite(value):
                fail(number, i + 1, f"column {c!r}: must be a finite number, got {cell!r}")
            lo, hi, unit = VALUE_RANGES[c]
            if value != 0 and not lo <= abs(value) <= hi:
                fail(number, i + 1, f"column {c!r}: {cell} is outside the plausible [{lo:g}, {hi:g}] {unit}; "
                                    "check the unit")
            values[c] = value
        rippled = "wavelength_nm" in values
        for c, i in sorted(index.items(), key=lambda item: item[1]):
            if c in ("F_N_nN", "v_um_s"):
                if c not in values:
                    fail(number, i + 1, f"column {c!r}: empty cell (a value is required in every row)")
                if values[c] <= 0:
                    fail(number, i + 1, f"column {c!r}: must be positive, got {cells[i]!r}")
            elif c in values and values[c] < 0:
                fail(number, i + 1, f"column {c!r}: must not be negative, got {cells[i]!r}")
            elif rippled and c in values and values[c] == 0:
                why = ("an empty wavelength_nm marks a row without ripples" if c in ERRORS
                       else "a zero error would give its value infinite weight")
                fail(number, i + 1, f"column {c!r}: must be positive in a rippled row, got {cells[i]!r} ({why})")
        if rippled:
            for value_col, err_col in ERRORS.items():
                if value_col in values and err_col not in values:
                    fail(number, index[err_col] + 1,
                         f"column {err_col!r}: empty cell (the error of {value_col!r} is required)")
        for c, value in values.items():
            columns[c][r] = value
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


@arg.accepts(
    "fitting.measurements.series_from_arrays",
    **{c: arg.Number(0.0, math.inf, lo_open=True, array=True) for c in ("F_N_nN", "v_um_s")},
    **{c: arg.Number(0.0, math.inf, array=True, nan_ok=True, optional=c not in REQUIRED[:4])
       for c in COLUMNS[2:]}, source=arg.Text(),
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


@arg.accepts("fitting.measurements.write_series", path=arg.Path(), series=arg.Instance(("fitting.measurements:Series",)),
             comments=arg.Instance(("builtins:tuple", "builtins:list")), force=arg.Flag())
def write_series(path, series: Series, comments=(), *, force=False) -> None:
    """Write a series as a measurement CSV (``comments`` become ``#`` lines); refuses to overwrite without ``force``.

    Values are written exactly (``repr``), so :func:`read_series` gives the same numbers back; the
    lateral-force columns are written when any row has a value in them.
    """
    path = pathlib.Path(path)
    if path.exists() and not force:
        raise FileExistsError(f"{path}: exists; pass force=True to overwrite it")
    with_force = any(np.any(np.isfinite(getattr(series, c))) for c in OPTIONAL)
    names = list(REQUIRED) + (list(OPTIONAL) if with_force else [])
    lines = [f"# {line}".rstrip() for c in comments for line in _lines(str(c))] + [",".join(names)]
    for r in range(series.n_rows):
        cells = []
        for c in names:
            x = float(getattr(series, c)[r])
            cells.append("" if math.isnan(x) else repr(x))
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
