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

- Optional **raster columns** say how the imaged lines were patterned, for a
  row whose λ and A come from an image of lines that interact (``rippljax
  measure DIR`` writes them from its conditions table): ``spacing_nm`` the
  patterning spacing Δy (nm, > 0; not the imaging scan's pixel spacing),
  ``pattern`` ``raster`` (every line forwards) or ``zigzag`` (odd lines
  backwards), ``retrace`` ``0`` or ``1`` (each line also ploughed back at
  once) and ``lines`` the number of lines patterned (a whole number ≥ 2). A
  row with a ``spacing_nm`` carries the image observables' λ and A (the
  definitions ``rippljax.raster`` reports); ``pattern``, ``retrace`` and
  ``lines`` go with a ``spacing_nm`` and are refused without one; a row
  without one is an independent line. :func:`refuse_raster_rows` is the fit's
  check that no raster row is fitted with the model of independent lines.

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
#: the optional raster columns (any subset; each row's cells may be empty)
RASTER = ("spacing_nm", "pattern", "retrace", "lines")
PATTERNS = ("raster", "zigzag")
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
    "spacing_nm": LENGTH_RANGE_NM,
}


class MeasurementError(ValueError):
    """A measurement file that cannot be read; the message names file, line and column."""


class Series(NamedTuple):
    """A series of measured rows (NumPy arrays, one entry per row; NaN where a cell is empty).

    rippled: whether ripples were seen (a wavelength is given); the other rows are
    censored (no ripples: the model must put them below the onset). has_amplitude,
    has_force: whether that row's A or F_L,max enters the fit (rippled rows only). lines: the file
    line of each row (for messages). source: the file name. The raster columns (None when
    the series has none): spacing_nm (nm, NaN where empty), pattern (a tuple, "" where empty),
    retrace (1.0, 0.0, NaN where empty) and patterned_lines (the ``lines`` column, NaN where empty).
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
    spacing_nm: np.ndarray | None = None
    pattern: tuple | None = None
    retrace: np.ndarray | None = None
    patterned_lines: np.ndarray | None = None

    @property
    def raster_rows(self) -> np.ndarray:
        """Which rows were measured on an image of interacting lines (a ``spacing_nm`` is given)."""
        if self.spacing_nm is None:
            return np.zeros(self.n_rows, bool)
        return np.isfinite(self.spacing_nm)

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


class RasterCellError(ValueError):
    """A bad raster cell; ``column`` names its column."""

    def __init__(self, column: str, message: str):
        super().__init__(f"column {column!r}: {message}")
        self.column, self.reason = column, message


def raster_cell(column: str, cell: str):
    """The value of a non-empty raster cell (``spacing_nm``: nm > 0, ``pattern``: raster | zigzag,
    ``retrace``: 0 | 1, ``lines``: a whole number ≥ 2), or :class:`RasterCellError` naming ``column``."""
    if column == "pattern":
        if cell not in PATTERNS:
            raise RasterCellError(column, f"expected {' or '.join(PATTERNS)}, got {cell!r}")
        return cell
    if column == "retrace":
        if cell not in ("0", "1"):
            raise RasterCellError(column, f"expected 0 or 1, got {cell!r}")
        return float(cell)
    if column == "lines":
        if not re.fullmatch(r"[0-9]+", cell) or int(cell) < 2:
            raise RasterCellError(column, f"expected a whole number of lines >= 2, got {cell!r}")
        return float(cell)
    if _NOT_FINITE.fullmatch(cell) or not _NUMBER.fullmatch(cell):
        raise RasterCellError(column, f"expected a finite number of nm, got {cell!r}")
    lo, hi, unit = VALUE_RANGES[column]
    if not lo <= float(cell) <= hi:
        raise RasterCellError(column, f"must be in [{lo:g}, {hi:g}] {unit} (> 0), got {cell!r}")
    return float(cell)


def raster_cells(cells: dict) -> dict:
    """The checked raster cells of one row ({column: text}, empty cells left out or ''): values by
    :func:`raster_cell`; :class:`RasterCellError` naming the column of the first bad cell, or of a ``pattern``, ``retrace``
    or ``lines`` given without ``spacing_nm``."""
    out = {c: raster_cell(c, cells[c]) for c in RASTER if cells.get(c, "") != ""}
    if "spacing_nm" not in out:
        for c in RASTER[1:]:
            if c in out:
                raise RasterCellError(c, "given without spacing_nm (it says how the lines "
                                 "spacing_nm apart were patterned)")
    return out


@arg.accepts("fitting.measurements.refuse_raster_rows", series=arg.Instance(("fitting.measurements:Series",)))
def refuse_raster_rows(series: Series) -> None:
    """ValueError naming ``series`` when a row has a ``spacing_nm``: its λ and A are an image's of
    interacting lines, which the model of independent lines would fit silently wrong."""
    raster = series.raster_rows
    if np.any(raster):
        lines = ", ".join(str(n) for n in series.lines[raster])
        raise ValueError(f"series: {series.source}: rows with spacing_nm (line{'s' if raster.sum() > 1 else ''} "
                         f"{lines}) were measured on raster images, which need the raster model; this version "
                         "does not fit it yet. To fit them as independent lines at your own risk, drop the "
                         "spacing_nm, pattern, retrace and lines columns")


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
            header = _checked_header(number, cells, fail)
            continue
        if len(cells) != len(header):
            fail(number, min(len(cells), len(header)) + 1, f"expected {len(header)} cells, got {len(cells)}")
        rows.append((number, cells))
    if header is None:
        fail(last, 1, "no header line (expected " + ",".join(REQUIRED) + ")")
    if not rows:
        fail(last, 1, "no data rows after the header")

    columns = {c: np.full(len(rows), np.nan) for c in COLUMNS}
    raster = _raster_columns(rows, header, fail)
    index = {c: header.index(c) for c in header if c not in RASTER}
    for r, (number, cells) in enumerate(rows):
        values = {}
        for c, i in index.items():
            cell = cells[i]
            if cell != "":
                values[c] = _number_cell(cell, c, lambda message, i=i: fail(number, i + 1, message))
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
        **raster,
    )


def _checked_header(number, cells, fail) -> list:
    """The header line's cells, checked: known columns, each once, the required ones, both force columns or neither."""
    for col, cell in enumerate(cells, 1):
        if cell not in COLUMNS + RASTER:
            fail(number, col, f"unknown column {cell!r} (expected {', '.join(COLUMNS + RASTER)})")
        if cells.index(cell) != col - 1:
            fail(number, col, f"column {cell!r} appears twice")
    for required in REQUIRED:
        if required not in cells:
            fail(number, len(cells) + 1, f"missing column {required!r} (the header must name {', '.join(REQUIRED)})")
    present = [c for c in OPTIONAL if c in cells]
    if len(present) == 1:
        other = OPTIONAL[1 - OPTIONAL.index(present[0])]
        fail(number, len(cells) + 1, f"missing column {other!r} (it goes with {present[0]!r})")
    return cells


def _number_cell(cell: str, c: str, fail) -> float:
    """A number cell of column ``c``: a finite plain decimal of plausible magnitude; ``fail(message)`` otherwise."""
    if _NOT_FINITE.fullmatch(cell):
        fail(f"column {c!r}: must be a finite number, got {cell!r}")
    if not _NUMBER.fullmatch(cell):
        fail(f"column {c!r}: expected a number, got {cell!r}")
    value = float(cell)
    if not math.isfinite(value):
        fail(f"column {c!r}: must be a finite number, got {cell!r}")
    lo, hi, unit = VALUE_RANGES[c]
    if value != 0 and not lo <= abs(value) <= hi:
        fail(f"column {c!r}: {cell} is outside the plausible [{lo:g}, {hi:g}] {unit}; check the unit")
    return value


def _raster_columns(rows, header, fail) -> dict:
    """The Series' raster fields from the rows' raster cells (all None without raster columns)."""
    present = [c for c in RASTER if c in header]
    if not present:
        return {}
    n = len(rows)
    out = {"spacing_nm": np.full(n, np.nan), "pattern": [""] * n, "retrace": np.full(n, np.nan),
           "patterned_lines": np.full(n, np.nan)}
    for r, (number, cells) in enumerate(rows):
        try:
            values = raster_cells({c: cells[header.index(c)] for c in present})
        except RasterCellError as error:
            fail(number, header.index(error.column) + 1, str(error))
        for c, value in values.items():
            out["patterned_lines" if c == "lines" else c][r] = value
    out["pattern"] = tuple(out["pattern"])
    return out


@arg.accepts(
    "fitting.measurements.series_from_arrays",
    **{c: arg.Number(0.0, math.inf, lo_open=True, array=True) for c in ("F_N_nN", "v_um_s")},
    **{c: arg.Number(0.0, math.inf, array=True, nan_ok=True, optional=c not in REQUIRED[:4])
       for c in COLUMNS[2:]}, source=arg.Text(),
    spacing_nm=arg.Number(0.0, math.inf, lo_open=True, array=True, nan_ok=True, optional=True),
    pattern=arg.Instance(("builtins:tuple", "builtins:list", "numpy:ndarray"), optional=True),
    retrace=arg.Number(0.0, 1.0, array=True, nan_ok=True, optional=True),
    lines=arg.Number(2.0, math.inf, array=True, nan_ok=True, optional=True),
)
def series_from_arrays(*, F_N_nN, v_um_s, wavelength_nm, wavelength_err_nm, amplitude_nm=None, amplitude_err_nm=None,
                       lateral_force_max_nN=None, lateral_force_max_err_nN=None, source="<arrays>",
                       spacing_nm=None, pattern=None, retrace=None, lines=None) -> Series:
    """A :class:`Series` from arrays (NaN wavelength = no ripples), checked like a file.

    The raster columns (the module notes): ``spacing_nm``, ``retrace`` (0 or 1) and ``lines`` arrays with
    NaN for an empty cell, ``pattern`` a sequence of "raster", "zigzag" or "" (empty).
    """
    n = max(np.size(x) for x in (F_N_nN, v_um_s, wavelength_nm) if x is not None)

    def arr(x):
        return np.full(n, np.nan) if x is None else np.broadcast_to(np.asarray(x, float), (n,)).copy()

    cols = [arr(F_N_nN), arr(v_um_s), arr(wavelength_nm), arr(wavelength_err_nm), arr(amplitude_nm),
            arr(amplitude_err_nm)]
    names = list(REQUIRED)
    if lateral_force_max_nN is not None:
        cols += [arr(lateral_force_max_nN), arr(lateral_force_max_err_nN)]
        names += list(OPTIONAL)
    cells = [["" if math.isnan(x) else repr(float(x)) for x in col] for col in cols]
    for name, values in zip(RASTER, (spacing_nm, pattern, retrace, lines)):
        if values is not None:
            names.append(name)
            cells.append([str(x) for x in np.broadcast_to(np.asarray(values, object), (n,))] if name == "pattern"
                         else [_raster_text(name, x) for x in arr(values)])
    text = [",".join(names)] + [",".join(row) for row in zip(*cells)]
    return parse_series("\n".join(text) + "\n", source)


def _raster_text(column: str, value: float) -> str:
    """A raster column's cell for a number (NaN: empty): whole numbers as integers where the column counts."""
    if math.isnan(value):
        return ""
    if column in ("retrace", "lines") and float(value).is_integer():
        return str(int(value))
    return repr(float(value))


@arg.accepts("fitting.measurements.write_series", path=arg.Path(), series=arg.Instance(("fitting.measurements:Series",)),
             comments=arg.Instance(("builtins:tuple", "builtins:list")), force=arg.Flag())
def write_series(path, series: Series, comments=(), *, force=False) -> None:
    """Write a series as a measurement CSV (``comments`` become ``#`` lines); refuses to overwrite without ``force``.

    Values are written exactly (``repr``), so :func:`read_series` gives the same numbers back; the
    lateral-force columns are written when any row has a value in them, the raster columns when the
    series has them.
    """
    path = pathlib.Path(path)
    if path.exists() and not force:
        raise FileExistsError(f"{path}: exists; pass force=True to overwrite it")
    with_force = any(np.any(np.isfinite(getattr(series, c))) for c in OPTIONAL)
    names = list(REQUIRED) + (list(OPTIONAL) if with_force else [])
    raster = list(RASTER) if series.spacing_nm is not None else []
    lines = [f"# {line}".rstrip() for c in comments for line in _lines(str(c))] + [",".join(names + raster)]
    for r in range(series.n_rows):
        cells = []
        for c in names:
            x = float(getattr(series, c)[r])
            cells.append("" if math.isnan(x) else repr(x))
        if raster:
            cells += [_raster_text("spacing_nm", series.spacing_nm[r]), series.pattern[r],
                      _raster_text("retrace", series.retrace[r]), _raster_text("lines", series.patterned_lines[r])]
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
