"""Measured AFM data in: read topography files, level them, measure λ and A like the simulator does.

Readers return a :class:`Topography` (heights in nm, lines along the fast-scan
axis); :func:`measure_image` levels it and measures every line with the
definitions of :func:`rippljax.observables` (docs/model.md section 5). Command
line: ``rippljax measure``.
"""

from ._errors import AfmFileError, MissingPixelSize
from ._fit_profile import ProfileFit, fit_profile
from ._gwy import list_channels, read_gwy, write_gwy
from ._level import STEADY_TRIM, level, line_level, plane_level, steady_columns
from ._measure import ImageMeasurement, LineMeasurement, by_image_spectrum, measure_image, measure_line
from ._npy import read_npy
from ._read import SUFFIXES, read_topography
from ._synthetic import image_from_line
from ._text import read_text
from ._afmreader import read_vendor
from ._topography import Topography, make_topography
from ._wavelength import autocorrelation, line_wavelength, tapered_spectrum

__all__ = [
    "AfmFileError",
    "MissingPixelSize",
    "ImageMeasurement",
    "ProfileFit",
    "LineMeasurement",
    "STEADY_TRIM",
    "SUFFIXES",
    "Topography",
    "autocorrelation",
    "image_from_line",
    "fit_profile",
    "level",
    "line_level",
    "line_wavelength",
    "list_channels",
    "make_topography",
    "measure_image",
    "by_image_spectrum",
    "measure_line",
    "plane_level",
    "read_gwy",
    "read_npy",
    "read_text",
    "read_topography",
    "read_vendor",
    "steady_columns",
    "tapered_spectrum",
    "write_gwy",
]
