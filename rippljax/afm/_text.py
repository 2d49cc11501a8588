"""Plain-text profiles and height matrices (.csv, .txt, .dat, .asc).

Two layouts, ``#`` lines are comments:

- a header ``x_<unit>,height_<unit>`` (e.g. ``x_nm,height_nm``, as written by
  ``rippljax simulate --csv``; units m, mm, um, nm, pm): one profile, its
  units from the header. x must increase; an unevenly sampled x (spacing
  varying by more than 1 %, no step above 4 times the median) is resampled
  linearly onto an even grid.
- no header: a bare column (one profile) or a matrix (one scan line per row,
  as Gwyddion's ASCII export writes it), comma, semicolon, tab or space
  separated. The pixel size must be given (``pixel_nm``); heights are taken in
  ``height_unit`` (default nm).

Bounded reading: a file of more than ``MAX_FILE_BYTES``, more than
``MAX_IMAGE_PIXELS`` values or NUL bytes is refused while it is read; an x
step of more than ``MAX_PROFILE_GAP`` times the median (missing data or a
typo such as a last x of 1e15) is refused instead of resampled.
"""

from __future__ import annotations

import os
import re

import numpy as np

from .. import arguments as arg
from ..model.limits import PIXEL_NM_RANGE
from ..model.limits import MAX_FILE_BYTES, MAX_IMAGE_PIXELS, MAX_PROFILE_GAP
from ._errors import AfmFileError, MissingPixelSize
from ._topography import Topography, check_size, make_topography
from ._units import nm_per

_SPLIT = re.compile(r"[,;\t ]+")
_HEADER = re.compile(r"^(x|position|distance)_(?P<xu>\w+)$", re.IGNORECASE)
_HEIGHT = re.compile(r"^(height|h|z)_(?P<zu>\w+)$", re.IGNORECASE)


def _short(text: str, limit: int = 40) -> str:
    """repr of a cell or header for a one-line message, cut at ``limit`` characters."""
    return repr(text) if len(text) <= limit else repr(text[:limit]) + "..."


def _rows(path):
    """[(line number, cells)] of the data lines (comments and blank lines dropped), size-bounded."""
    rows, values = [], 0
    try:
        with open(path, encoding="utf-8-sig", newline=None) as f:
            size = os.fstat(f.fileno()).st_size
            if size > MAX_FILE_BYTES:
                raise AfmFileError(path, f"is {size} bytes, more than the {MAX_FILE_BYTES} bytes accepted")
            for number, line in enumerate(f, start=1):
                if "\0" in line:
                    raise AfmFileError(path, f"is not a text file (line {number} holds NUL bytes)")
                line = line.strip()
                if not line or line.startswith("#"):
                    continue
                cells = [c for c in _SPLIT.split(line) if c]
                values += len(cells)
                if values > MAX_IMAGE_PIXELS + 2:  # + a two-column header
                    raise AfmFileError(path, f"line {number}: more than {MAX_IMAGE_PIXELS} values, the most accepted "
                                             "(4096 x 4096)")
                rows.append((number, cells))
    except UnicodeDecodeError:
        raise AfmFileError(path, "is not a text file (it is not valid UTF-8)") from None
    except OSError as error:
        raise AfmFileError(path, f"cannot be read ({error.strerror or error})") from None
    if not rows:
        raise AfmFileError(path, "is empty (no data lines)")
    return rows


def _numbers(path, rows):
    width = len(rows[0][1])
    check_size(path, (len(rows), width))
    out = np.empty((len(rows), width))
    for i, (number, cells) in enumerate(rows):
        if len(cells) != width:
            raise AfmFileError(path, f"line {number}: {len(cells)} values, expected {width} like the first data line")
        try:
            out[i] = [float(c) for c in cells]
        except ValueError:
            bad = next(c for c in cells if not _is_number(c))
            raise AfmFileError(path, f"line {number}: {_short(bad)} is not a number") from None
    return out


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


@arg.accepts("rippljax.afm.read_text", path=arg.Path(), pixel_nm=arg.Number(*PIXEL_NM_RANGE, unit="nm", optional=True), height_unit=arg.Text())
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
        raise MissingPixelSize(path, "has no x_<unit>,height_<unit> header; give the pixel size with --pixel-nm")
    data = _numbers(path, rows)
    height = data[:, 0] if data.shape[1] == 1 else data
    note = f"no units in the file: pixel {pixel_nm:g} nm from --pixel-nm, heights taken in {height_unit}"
    with np.errstate(over="ignore", invalid="ignore"):
        height = height * z_nm
    return make_topography(path, height, pixel_nm, line_spacing_nm=None if height.ndim == 1 else pixel_nm,
                           units_note=note)


def _with_header(path, header, rows, pixel_nm):
    number, names = header
    if len(names) != 2:
        shown = ",".join(names[:3]) + (",..." if len(names) > 3 else "")
        raise AfmFileError(path, f"line {number}: expected a header x_nm,height_nm (two columns), got "
                                 f"{len(names)} columns {_short(shown)}")
    mx, mz = _HEADER.match(names[0]), _HEIGHT.match(names[1])
    if not mx or not mz:
        raise AfmFileError(path, f"line {number}: header {_short(','.join(names))} is not x_<unit>,height_<unit> "
                                 "(e.g. x_nm,height_nm)")
    x_nm, z_nm = nm_per(mx.group("xu")), nm_per(mz.group("zu"))
    for name, factor in ((names[0], x_nm), (names[1], z_nm)):
        if factor is None:
            raise AfmFileError(path, f"line {number}: column {_short(name)} has no length unit (use m, um, nm, pm)")
    if pixel_nm is not None:
        raise AfmFileError(path, "has an x column; --pixel-nm applies only to files without one")
    if not rows:
        raise AfmFileError(path, "is empty (a header and no data lines)")
    data = _numbers(path, rows)
    lines = [n for n, _ in rows]
    with np.errstate(over="ignore", invalid="ignore"):
        x, h = data[:, 0] * x_nm, data[:, 1] * z_nm
    if x.size < 2:
        raise AfmFileError(path, f"column {names[0]!r} holds one value; a profile needs at least two")
    finite = np.isfinite(x)
    if not finite.all():
        i = int(np.argmin(finite))
        raise AfmFileError(path, f"line {lines[i]}: column {names[0]!r} is not a finite number")
    steps = np.diff(x)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0))
        raise AfmFileError(path, f"line {lines[i + 1]}: column {names[0]!r} must increase strictly from line to "
                                 f"line ({data[i + 1, 0]:g} after {data[i, 0]:g})")
    pixel = float(np.median(steps))
    note = f"from the header: x in {mx.group('xu')}, heights in {mz.group('zu')}, converted to nm"
    if np.max(np.abs(steps - pixel)) > 0.01 * pixel:
        i = int(np.argmax(steps))
        if steps[i] > MAX_PROFILE_GAP * pixel:
            raise AfmFileError(path, f"line {lines[i + 1]}: column {names[0]!r} jumps by {steps[i] / x_nm:g} "
                                     f"({data[i + 1, 0]:g} after {data[i, 0]:g}), more than {MAX_PROFILE_GAP:g} times "
                                     f"the median step {pixel / x_nm:g}; a gap or a typo cannot be resampled")
        count = int(np.floor((x[-1] - x[0]) / pixel)) + 1
        check_size(path, (count,))
        grid = x[0] + pixel * np.arange(count)
        h = np.interp(grid, x, h)
        note += f"; uneven x resampled linearly to {pixel:g} nm"
    return make_topography(path, h, pixel, units_note=note, x_start_nm=float(x[0]))
