"""``Topography``: heights in nm on a regular grid, lines along the fast-scan axis."""

from __future__ import annotations

import dataclasses

import numpy as np

from ._errors import AfmFileError


@dataclasses.dataclass(frozen=True)
class Topography:
    """A height image (or a single profile) in nanometres.

    height_nm: array (n_lines, n_pixels); row i is scan line i, columns run along
    the fast-scan axis (Gwyddion's x). A profile is one row.
    pixel_nm: spacing along the lines (nm). line_spacing_nm: spacing between
    lines (nm; ``None`` for a profile or when unknown).
    source: the file it came from; channel: the channel's name in that file;
    units_note: where the units came from (the file, or an assumption/flag).
    """

    height_nm: np.ndarray
    pixel_nm: float
    line_spacing_nm: float | None = None
    source: str = ""
    channel: str = ""
    units_note: str = ""

    @property
    def n_lines(self) -> int:
        return int(self.height_nm.shape[0])

    @property
    def n_pixels(self) -> int:
        return int(self.height_nm.shape[1])

    @property
    def x_nm(self) -> np.ndarray:
        """Positions along a line, from 0 (nm)."""
        return np.arange(self.n_pixels) * self.pixel_nm

    def along(self, axis: str) -> "Topography":
        """The same image with its lines along ``axis`` ('x': rows as stored; 'y': columns)."""
        if axis == "x":
            return self
        if axis != "y":
            raise ValueError(f"axis: expected 'x' or 'y', got {axis!r}")
        if self.line_spacing_nm is None:
            raise AfmFileError(self.source, "--axis y needs an image with a known line spacing, this is a single profile")
        return dataclasses.replace(
            self, height_nm=np.ascontiguousarray(self.height_nm.T), pixel_nm=self.line_spacing_nm,
            line_spacing_nm=self.pixel_nm,
        )


def make_topography(path, height, pixel_nm, *, line_spacing_nm=None, channel="", units_note="") -> Topography:
    """Check and wrap a height array already in nm: finite, a profile (1-D) or an image (2-D)."""
    height = np.asarray(height, dtype=float)
    if height.size == 0:
        raise AfmFileError(path, "contains no height data (empty)")
    if height.ndim == 1:
        height = height[None, :]
    if height.ndim != 2:
        raise AfmFileError(path, f"expected a profile or an image, got an array of shape {height.shape}")
    bad = int(np.count_nonzero(~np.isfinite(height)))
    if bad:
        raise AfmFileError(path, f"{bad} of {height.size} heights are not finite numbers (NaN or inf)")
    if not (np.isfinite(pixel_nm) and pixel_nm > 0):
        raise AfmFileError(path, f"pixel size must be a positive number of nm, got {pixel_nm}")
    if line_spacing_nm is not None and not (np.isfinite(line_spacing_nm) and line_spacing_nm > 0):
        raise AfmFileError(path, f"line spacing must be a positive number of nm, got {line_spacing_nm}")
    return Topography(height_nm=height, pixel_nm=float(pixel_nm),
                      line_spacing_nm=None if line_spacing_nm is None else float(line_spacing_nm),
                      source=str(path), channel=channel, units_note=units_note)
