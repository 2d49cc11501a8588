"""Gwyddion ``.gwy`` files through the pure-Python ``gwyfile`` package.

Gwyddion stores each channel as ``/N/data`` (a GwyDataField, values in the
SI unit ``si_unit_z``, the lateral size ``xreal``/``yreal`` in ``si_unit_xy``,
normally metres) with its title at ``/N/data/title``. Heights and sizes are
converted to nm explicitly from those units; a channel whose value unit is not
a length (V, A, deg, N, ...) is not a height channel.
"""

from __future__ import annotations

import struct

import numpy as np

from ._errors import AfmFileError
from ._topography import Topography, make_topography
from ._units import nm_per

MAGIC = b"GWYP"


def _unit(field, key):
    unit = field.get(key)
    if unit is None:
        return None
    try:
        return unit["unitstr"]
    except (KeyError, TypeError):
        return None


def list_channels(path, container=None):
    """[(id, title, z unit)] of the data fields in a .gwy file, sorted by id."""
    container = load_container(path) if container is None else container
    out = []
    for key, value in container.items():
        parts = key.split("/")
        if len(parts) == 3 and parts[0] == "" and parts[2] == "data" and parts[1].isdigit():
            if getattr(value, "name", None) != "GwyDataField":
                continue
            ident = int(parts[1])
            title = container.get(f"/{ident}/data/title", f"channel {ident}")
            out.append((ident, str(title), _unit(value, "si_unit_z")))
    return sorted(out)


def load_container(path):
    """The file's GwyContainer; AfmFileError for a file that is not a complete .gwy."""
    import gwyfile

    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as error:
        raise AfmFileError(path, f"cannot be read ({error.strerror or error})") from None
    if len(raw) == 0:
        raise AfmFileError(path, "is empty (0 bytes)")
    if raw[:4] != MAGIC:
        raise AfmFileError(path, "is not a Gwyddion .gwy file (it does not start with 'GWYP')")
    body = raw[4:]
    end = body.find(b"\0")
    if end < 0 or len(body) < end + 5:
        raise AfmFileError(path, "is truncated: the top-level object header is incomplete")
    (size,) = struct.unpack("<I", body[end + 1:end + 5])
    if len(body) < end + 5 + size:
        raise AfmFileError(path, f"is truncated: the top-level object declares {size} bytes, "
                                 f"the file holds {len(body) - end - 5}")
    try:
        container = gwyfile.objects.GwyObject.frombuffer(body)
    except (struct.error, ValueError, IndexError, UnicodeDecodeError, NotImplementedError, KeyError) as error:
        raise AfmFileError(path, f"is a corrupt .gwy file ({type(error).__name__}: {error})") from None
    if getattr(container, "name", None) != "GwyContainer":
        raise AfmFileError(path, f"holds a {getattr(container, 'name', '?')}, not a GwyContainer of channels")
    return container


def _select(path, channels, channel):
    if not channels:
        raise AfmFileError(path, "holds no data channels")
    if channel is None:
        for ident, title, zunit in channels:
            if nm_per(zunit) is not None:
                return ident, title, zunit
        listing = ", ".join(f"{i}:{t!r} [{u or 'no unit'}]" for i, t, u in channels)
        raise AfmFileError(path, f"has no height channel (no channel in a length unit); channels: {listing}")
    text = str(channel).strip()
    for ident, title, zunit in channels:
        if (text.isdigit() and int(text) == ident) or title.lower() == text.lower():
            return ident, title, zunit
    listing = ", ".join(f"{i}:{t!r}" for i, t, _ in channels)
    raise AfmFileError(path, f"has no channel {text!r} (by id or title); channels: {listing}")


def read_gwy(path, channel: str | int | None = None) -> Topography:
    """Read one channel of a .gwy file as a :class:`Topography` in nm.

    channel: the Gwyddion channel id (``/N/data``) or its title
    (case-insensitive); default the first channel whose value unit is a length.
    """
    container = load_container(path)
    channels = list_channels(path, container)
    ident, title, zunit = _select(path, channels, channel)
    z_nm = nm_per(zunit)
    if z_nm is None:
        raise AfmFileError(path, f"channel {ident}:{title!r} has unit {zunit or 'none'!r}, not a height (length)")
    field = container[f"/{ident}/data"]
    xyunit = _unit(field, "si_unit_xy")
    xy_nm = nm_per(xyunit)
    if xy_nm is None:
        raise AfmFileError(path, f"channel {ident}:{title!r} has lateral unit {xyunit or 'none'!r}, not a length")
    try:
        xres, yres = int(field["xres"]), int(field["yres"])
        data = np.asarray(field["data"], dtype=float)
        xreal, yreal = float(field["xreal"]), float(field["yreal"])
    except (KeyError, TypeError, ValueError) as error:
        raise AfmFileError(path, f"channel {ident}:{title!r} is incomplete (missing {error})") from None
    if data.size != xres * yres:
        raise AfmFileError(path, f"channel {ident}:{title!r} holds {data.size} values, "
                                 f"its size says {xres} x {yres}")
    note = f"from the file: heights in {zunit}, sizes in {xyunit}, converted to nm"
    return make_topography(path, data.reshape(yres, xres) * z_nm, xreal * xy_nm / xres,
                           line_spacing_nm=yreal * xy_nm / yres, channel=title, units_note=note)


def write_gwy(path, channels, pixel_nm: float, line_spacing_nm: float | None = None) -> None:
    """Write height images (nm) to a .gwy file in SI metres.

    channels: {title: array (n_lines, n_pixels) in nm} or [(title, array, z unit)]
    for channels of other units (values written as given, e.g. a 'V' channel).
    """
    from gwyfile.objects import GwyContainer, GwyDataField

    items = [(t, a, "m") for t, a in channels.items()] if isinstance(channels, dict) else list(channels)
    line_spacing_nm = pixel_nm if line_spacing_nm is None else line_spacing_nm
    container = GwyContainer()
    for ident, (title, array, zunit) in enumerate(items):
        array = np.atleast_2d(np.asarray(array, dtype=float))
        values = array * 1e-9 if zunit == "m" else array
        yres, xres = array.shape
        container[f"/{ident}/data"] = GwyDataField(
            np.ascontiguousarray(values), xreal=xres * pixel_nm * 1e-9, yreal=yres * line_spacing_nm * 1e-9,
            si_unit_xy="m", si_unit_z=zunit)
        container[f"/{ident}/data/title"] = title
        container.typecodes[f"/{ident}/data/title"] = "s"  # a one-letter title would otherwise go out as a char
    container.tofile(str(path))
