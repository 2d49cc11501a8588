"""NumPy ``.npy`` / ``.npz`` height arrays.

A 1-D array is one profile, a 2-D array an image with one scan line per row.
Arrays carry no units: the pixel size comes from ``pixel_nm`` (or, in an .npz,
a scalar entry ``pixel_nm``), the heights are taken in ``height_unit``
(default nm). In an .npz, ``channel`` names the array; by default the only
array other than ``pixel_nm``, or the one called ``height_nm`` / ``height``.
"""

from __future__ import annotations

import zipfile

import numpy as np

from ._errors import AfmFileError
from ._topography import Topography, make_topography
from ._units import nm_per


def _load(path):
    try:
        return np.load(path, allow_pickle=False)
    except (ValueError, EOFError, OSError, zipfile.BadZipFile) as error:
        text = str(error) or type(error).__name__
        raise AfmFileError(path, f"is not a readable NumPy file ({text})") from None


def read_npy(path, channel: str | None = None, pixel_nm: float | None = None,
             height_unit: str = "nm") -> Topography:
    """Read a .npy/.npz height array as a :class:`Topography` in nm (see the module notes)."""
    z_nm = nm_per(height_unit)
    if z_nm is None:
        raise AfmFileError(path, f"--height-unit {height_unit!r} is not a length unit")
    loaded = _load(path)
    name = "array"
    if isinstance(loaded, np.lib.npyio.NpzFile):
        with loaded:
            names = [n for n in loaded.files if n != "pixel_nm"]
            if pixel_nm is None and "pixel_nm" in loaded.files:
                pixel_nm = float(np.asarray(loaded["pixel_nm"]).reshape(()))
            if channel is not None:
                if channel not in names:
                    raise AfmFileError(path, f"has no array {channel!r}; arrays: {', '.join(names) or 'none'}")
                name = channel
            elif len(names) == 1:
                name = names[0]
            else:
                name = next((n for n in ("height_nm", "height") if n in names), None)
                if name is None:
                    raise AfmFileError(path, f"holds {len(names)} arrays ({', '.join(names) or 'none'}); "
                                             "choose one with --channel NAME")
            array = loaded[name]
    else:
        if channel is not None:
            raise AfmFileError(path, "--channel applies to .npz archives and multi-channel files, not to .npy")
        array = loaded
    if not np.issubdtype(array.dtype, np.number) or np.issubdtype(array.dtype, np.complexfloating):
        raise AfmFileError(path, f"array {name!r} holds {array.dtype}, not real numbers")
    if pixel_nm is None:
        raise AfmFileError(path, "arrays carry no pixel size; give it with --pixel-nm")
    note = f"no units in the file: pixel {pixel_nm:g} nm, heights taken in {height_unit}"
    return make_topography(path, array * z_nm, pixel_nm, line_spacing_nm=pixel_nm if array.ndim == 2 else None,
                           channel=name, units_note=note)
