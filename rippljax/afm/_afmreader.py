"""Vendor formats (Bruker .spm, Asylum .ibw, JPK .jpk) through the optional AFMReader package.

``pip install "rippljax[afm]"`` installs it; it is imported only when such a
file is read. AFMReader returns heights in nm and a square pixel size in nm.
"""

from __future__ import annotations

from ._errors import AfmFileError
from ._topography import Topography, make_topography

#: suffix -> (AFMReader module, loader, default channel)
VENDOR_FORMATS = {
    ".spm": ("spm", "load_spm", "Height"),
    ".ibw": ("ibw", "load_ibw", "HeightTracee"),
    ".jpk": ("jpk", "load_jpk", "height_trace"),
}


def read_vendor(path, channel: str | None = None) -> Topography:
    """Read a vendor file with AFMReader (heights and pixel size in nm, as AFMReader returns them)."""
    import importlib
    import pathlib

    suffix = pathlib.Path(path).suffix.lower()
    module_name, loader_name, default = VENDOR_FORMATS[suffix]
    try:
        module = importlib.import_module(f"AFMReader.{module_name}")
    except ImportError:
        raise AfmFileError(path, f"{suffix} files need the optional AFMReader package: "
                                 'pip install "rippljax[afm]"') from None
    channel = default if channel is None else str(channel)
    if not pathlib.Path(path).is_file():
        raise AfmFileError(path, "does not exist")
    try:
        image, pixel_nm = getattr(module, loader_name)(path, channel)
    except Exception as error:  # AFMReader raises many kinds; report them in one line
        raise AfmFileError(path, f"AFMReader could not read channel {channel!r} ({type(error).__name__}: {error})") \
            from None
    return make_topography(path, image, float(pixel_nm), line_spacing_nm=float(pixel_nm), channel=channel,
                           units_note="from AFMReader: heights and pixel size in nm")
