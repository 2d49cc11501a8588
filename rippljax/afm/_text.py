"""Plain-text profiles and height matrices (.csv, .txt, .dat, .asc).

Two layouts, ``#`` lines are comments:

- a header ``x_<unit>,height_<unit>`` (e.g. ``x_nm,height_nm``, as written by
  ``rippljax simulate --csv``; units m, mm, um, nm, pm): one profile, its
  units from the header. x must increase; an unevenly sampled x (spacing
  varying by more than 1 %) is resampled linearly onto an even grid.
- no header: a bare column (one profile) or a matrix (one scan line per row,
  as Gwyddion's ASCII export writes it), comma, semicolon, tab or space
  separated. The pixel size must be given (``pixel_nm``); heights are taken in
  ``height_unit`` (default nm).
"""

from __future__ import annotations

import re

import numpy as np

from ._errors import AfmFileError
from ._topography import Topography, make_topography
from ._units import nm_per

_SPLIT = re.compile(r"[,;\t ]+")
_HEADER = re.compile(r"^(x|position|distance)_(?P<xu>\w+)$", re.IGNORECASE)
_HEIGHT = re.compile(r"^(height|h|z)_(?P<zu>\w+)$", re.IGNORECASE)


def _rows(path):
    try:
        with open(path, encoding="utf-8-sig") as f:
            text = f.read()
    except UnicodeDecodeError:
        raise AfmFileError(path, "is not a text file (it is not valid UTF-8)") from None
    except OSError as error:
        raise AfmFileError(path, f"cannot be read ({error.strerror or error})") from None
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if line and not line.startswith("#"):
            rows.append((number, [c for c in _SPLIT.split(line) if c]))
    if not rows:
        raise AfmFileError(path, "is empty (no data lines)")
    return rows


def _numbers(path, rows):
    width = len(rows[0][1])
    out = np.empty((len(rows), width))
    for i, (number, cells) in enumerate(rows):
        if len(cells) != width:
            raise AfmFileError(path, f"line {number}: {len(cells)} values, expected {width} like the first data line")
        try:
            out[i] = [float(c) for c in cells]
        except ValueError:
            bad = next(c for c in cells if not _is_number(c))
            raise AfmFileError(path, f"line {number}: {bad!r} is not a number") from None
    return out


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_text(path, pixel_nm: float | None = None, height_unit: str = "nm") -> Topography:
    """Read a text profile or matrix as a :class:`Topography` in nm (see the module notes)."""
    rows = _rows(path)
    first = rows[0][1]
    if not all(_is_number(c) for c in first):
        return _with_header(path, rows[0], rows[1:], pixel_nm)
    z_nm = nm_per(height_unit)
    if z_nm is None:
        raise AfmFileError(path, f"--height-unit {height_unit!r} is not a length unit")
    if pixel_nm is None:
        raise AfmFileError(path, "has no x_<unit>,height_<unit> header; give the pixel size with --pixel-nm")
    data = _numbers(path, rows)
    height = data[:, 0] if data.shape[1] == 1 else data
    note = f"no units in the file: pixel {pixel_nm:g} nm from --pixel-nm, heights taken in {height_unit}"
    return make_topography(path, height * z_nm, pixel_nm, line_spacing_nm=None if height.ndim == 1 else pixel_nm,
                           units_note=note)


def _with_header(path, header, rows, pixel_nm):
    number, names = header
    if len(names) != 2:
        raise AfmFileError(path, f"line {number}: expected a header x_nm,height_nm (two columns), got {names}")
    mx, mz = _HEADER.match(names[0]), _HEIGHT.match(names[1])
    if not mx or not mz:
        raise AfmFileError(path, f"line {number}: header {','.join(names)!r} is not x_<unit>,height_<unit> "
                                 "(e.g. x_nm,height_nm)")
    x_nm, z_nm = nm_per(mx.group("xu")), nm_per(mz.group("zu"))
    for name, factor in ((names[0], x_nm), (names[1], z_nm)):
        if factor is None:
            raise AfmFileError(path, f"line {number}: column {name!r} has no length unit (use m, um, nm, pm)")
    if pixel_nm is not None:
        raise AfmFileError(path, "has an x column; --pixel-nm applies only to files without one")
    if not rows:
        raise AfmFileError(path, "is empty (a header and no data lines)")
    data = _numbers(path, rows)
    x, h = data[:, 0] * x_nm, data[:, 1] * z_nm
    if x.size < 2 or not np.all(np.isfinite(x)) or np.any(np.diff(x) <= 0):
        raise AfmFileError(path, f"column {names[0]!r} must increase strictly from line to line")
    steps = np.diff(x)
    pixel = float(np.median(steps))
    note = f"from the header: x in {mx.group('xu')}, heights in {mz.group('zu')}, converted to nm"
    if np.max(np.abs(steps - pixel)) > 0.01 * pixel:
        grid = x[0] + pixel * np.arange(int(np.floor((x[-1] - x[0]) / pixel)) + 1)
        h = np.interp(grid, x, h)
        note += f"; uneven x resampled linearly to {pixel:g} nm"
    return make_topography(path, h, pixel, units_note=note)
