"""``Topography``: heights in nm on a regular grid, lines along the fast-scan axis."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..model.limits import MAX_ABS_HEIGHT_NM, MAX_IMAGE_PIXELS, MAX_LINE_PIXELS, PIXEL_NM_RANGE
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
    x_start_nm: the first pixel's position along the line as the file gives it (nm; 0 when the file has
    no x, or keeps it as offsets only, as images do); :attr:`x_nm` counts from the first pixel.
    """

    height_nm: np.ndarray
    pixel_nm: float
    line_spacing_nm: float | None = None
    source: str = ""
    channel: str = ""
    units_note: str = ""
    x_start_nm: float = 0.0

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


def check_size(path, shape) -> None:
    """AfmFileError when an image of ``shape`` (a profile: one number) exceeds the pixel bounds."""
    shape = tuple(int(n) for n in shape)
    pixels = math.prod(shape)
    if pixels > MAX_IMAGE_PIXELS:
        raise AfmFileError(path, f"holds {' x '.join(map(str, shape))} = {pixels} heights, more than the "
                                 f"{MAX_IMAGE_PIXELS} accepted (4096 x 4096)")
    if shape and shape[-1] > MAX_LINE_PIXELS:
        raise AfmFileError(path, f"has lines of {shape[-1]} pixels, more than the {MAX_LINE_PIXELS} accepted")


def check_pixel(path, value, what: str = "pixel size") -> float:
    """``value`` as a float when it is a plausible pixel size in nm, else AfmFileError naming ``what``."""
    lo, hi = PIXEL_NM_RANGE
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise AfmFileError(path, f"{what} must be a number of nm, got {_short(value)}") from None
    if not (math.isfinite(number) and lo <= number <= hi):
        raise AfmFileError(path, f"{what} must be a number of nm in [{lo:g}, {hi:g}], got {number:g}")
    return number


def _short(value, limit: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "...'"


def make_topography(path, height, pixel_nm, *, line_spacing_nm=None, channel="", units_note="",
                    x_start_nm: float = 0.0) -> Topography:
    """Check and wrap a height array already in nm: finite, a profile (1-D) or an image (2-D)."""
    height = np.asarray(height)
    if height.dtype.kind not in "iuf":
        raise AfmFileError(path, f"holds {height.dtype} values, not real numbers")
    if height.size == 0:
        raise AfmFileError(path, "contains no height data (empty)")
    if height.ndim == 1:
        height = height[None, :]
    if height.ndim != 2:
        raise AfmFileError(path, f"expected a profile or an image, got an array of shape {height.shape}")
    check_size(path, height.shape)
    height = np.asarray(height, dtype=float)
    bad = int(np.count_nonzero(~np.isfinite(height)))
    if bad:
        raise AfmFileError(path, f"{bad} of {height.size} heights are not finite numbers (NaN or inf)")
    biggest = float(np.max(np.abs(height)))
    if biggest > MAX_ABS_HEIGHT_NM:
        raise AfmFileError(path, f"holds a height of {biggest:.3g} nm, beyond the {MAX_ABS_HEIGHT_NM:g} nm "
                                 "(1 m) accepted; check the height unit")
    pixel_nm = check_pixel(path, pixel_nm)
    if line_spacing_nm is not None:
        line_spacing_nm = check_pixel(path, line_spacing_nm, "line spacing")
    return Topography(height_nm=height, pixel_nm=pixel_nm, line_spacing_nm=line_spacing_nm,
                      source=str(path), channel=channel, units_note=units_note, x_start_nm=float(x_start_nm))
