"""Levelling as Gwyddion users do it, and the steady part of each line.

- ``plane_level``: subtract the least-squares plane of the whole image.
- ``line_level``: subtract from every scan line its own least-squares
  polynomial (degree 1 by default: offset and tilt), fitted over the columns
  given (by default the steady part, because the start and stop pits at the
  line's ends would tilt a fit over the whole line).
- ``steady_columns``: the steady part of docs/model.md section 5, the line without
  its first and last ``trim`` (20 %) of the scanned extent, as in the
  simulator's observables (there the extent is [0, L]; here it is the first
  to the last pixel of the line).
"""

from __future__ import annotations

import numpy as np

from ..model.steady import steady_columns  # noqa: F401 - one definition, re-exported here

#: docs/model.md section 5: the steady part drops this fraction at each end
STEADY_TRIM = 0.2


def plane_level(height: np.ndarray) -> np.ndarray:
    """``height`` minus its least-squares plane a + b·column + c·row."""
    rows, cols = np.indices(height.shape, dtype=float)
    design = np.column_stack([np.ones(height.size), cols.ravel(), rows.ravel()])
    coef, *_ = np.linalg.lstsq(design, height.ravel(), rcond=None)
    return height - (design @ coef).reshape(height.shape)


def line_level(height: np.ndarray, degree: int = 1, columns: slice | None = None) -> np.ndarray:
    """Every row minus its own least-squares polynomial of ``degree``, fitted over ``columns``."""
    if degree < 0:
        raise ValueError(f"--line-degree: must be 0 or more, got {degree}")
    n = height.shape[1]
    columns = slice(0, n) if columns is None else columns
    t = np.linspace(-1.0, 1.0, n)  # scaled positions keep the fit well conditioned
    used = t[columns]
    if used.size <= degree:
        raise ValueError(f"--line-degree: {used.size} columns cannot fix a polynomial of degree {degree}")
    coef = np.polynomial.polynomial.polyfit(used, height[:, columns].T, degree)  # (degree + 1, rows)
    return height - np.polynomial.polynomial.polyval(t, coef)


def level(height: np.ndarray, *, degree: int | None = 1, plane: bool = False, trim: float = STEADY_TRIM) -> np.ndarray:
    """Optional plane levelling, then per-line levelling over the steady part (degree None: none)."""
    out = np.asarray(height, dtype=float)
    if plane and out.shape[0] > 1:
        out = plane_level(out)
    if degree is not None:
        out = line_level(out, degree, steady_columns(out.shape[1], trim))
    return out
