"""Gwyddion ``.gwy`` files: read by a small bounded parser of our own, written through ``gwyfile``.

Gwyddion stores each channel as ``/N/data`` (a GwyDataField, values in the
SI unit ``si_unit_z``, the lateral size ``xreal``/``yreal`` in ``si_unit_xy``,
normally metres) with its title at ``/N/data/title``. Heights and sizes are
converted to nm explicitly from those units; a channel whose value unit is not
a length (V, A, deg, N, ...) is not a height channel.

Why not ``gwyfile`` for reading: its parser looks for each string's NUL and,
when a corrupted byte removes it, re-reads the same component for ever (one
flipped byte made ``rippljax measure`` hang). The parser here follows the
format (gwyddion.net, "Gwyddion native file format"): an object is its name,
NUL, a 32-bit size and its components; a component is its name, NUL, a type
byte and its value. Every read is checked against the bytes left in the
enclosing object before it is made, every component consumes at least two
bytes, arrays are sized from the bytes that hold them before anything is
allocated, and nesting is limited, so a parse ends after at most one pass over
the file and raises :class:`AfmFileError` on any inconsistency.
"""

from __future__ import annotations

import os
import struct

import numpy as np

from .. import arguments as arg
from ..model.limits import MAX_FILE_BYTES, MAX_IMAGE_PIXELS
from ._errors import AfmFileError
from ._topography import Topography, make_topography
from ._units import nm_per

MAGIC = b"GWYP"
#: deepest nesting of objects accepted (Gwyddion's own files nest 3-4 deep)
MAX_DEPTH = 32

_SCALARS = {"b": ("<B", 1), "c": ("<B", 1), "i": ("<i", 4), "q": ("<q", 8), "d": ("<d", 8)}
_ARRAYS = {"C": np.dtype("u1"), "I": np.dtype("<i4"), "Q": np.dtype("<i8"), "D": np.dtype("<f8")}


class GwyObject(dict):
    """A parsed Gwyddion object: its components by name, and its type ``name`` (e.g. 'GwyDataField')."""

    def __init__(self, name: str, items: dict):
        super().__init__(items)
        self.name = name


class _Corrupt(Exception):
    """An inconsistency found while parsing; becomes an AfmFileError naming the file."""


def _string(buf, pos, end, what):
    nul = buf.find(b"\0", pos, end)
    if nul < 0:
        raise _Corrupt(f"{what} at byte {pos + 4} has no terminating NUL inside its object")
    try:
        return buf[pos:nul].decode("utf-8"), nul + 1
    except UnicodeDecodeError:
        raise _Corrupt(f"{what} at byte {pos + 4} is not valid UTF-8") from None


def _object(buf, pos, end, depth):
    """(GwyObject, position after it) of the object serialised at ``buf[pos:end]``."""
    if depth > MAX_DEPTH:
        raise _Corrupt(f"objects are nested more than {MAX_DEPTH} deep")
    name, pos = _string(buf, pos, end, "an object name")
    if end - pos < 4:
        raise _Corrupt(f"is truncated: object {name!r} ends before its size")
    (size,) = struct.unpack_from("<I", buf, pos)
    pos += 4
    if size > end - pos:
        where = "the file holds" if depth == 0 else "its enclosing object holds"
        raise _Corrupt(f"is truncated: object {name!r} declares {size} bytes, {where} {end - pos}")
    stop = pos + size
    items = {}
    while pos < stop:  # every component consumes at least its name's NUL and its type byte
        key, pos = _string(buf, pos, stop, f"a component name of {name!r}")
        if pos >= stop:
            raise _Corrupt(f"component {key!r} of {name!r} has no type byte")
        code = chr(buf[pos])
        pos += 1
        items[key], pos = _value(buf, pos, stop, code, f"{name}.{key}", depth)
    return GwyObject(name, items), stop


def _count(buf, pos, stop, what):
    if stop - pos < 4:
        raise _Corrupt(f"array {what!r} ends before its length")
    (n,) = struct.unpack_from("<I", buf, pos)
    return n, pos + 4


def _value(buf, pos, stop, code, what, depth):
    if code in _SCALARS:
        fmt, size = _SCALARS[code]
        if stop - pos < size:
            raise _Corrupt(f"value {what!r} runs past the end of its object")
        (value,) = struct.unpack_from(fmt, buf, pos)
        if code == "b":
            value = value != 0
        elif code == "c":
            value = chr(value)
        return value, pos + size
    if code == "s":
        return _string(buf, pos, stop, f"string {what!r}")
    if code == "o":
        return _object(buf, pos, stop, depth + 1)
    if code in _ARRAYS:
        n, pos = _count(buf, pos, stop, what)
        dtype = _ARRAYS[code]
        if n * dtype.itemsize > stop - pos:
            raise _Corrupt(f"array {what!r} declares {n} items of {dtype.itemsize} bytes, "
                           f"its object holds {stop - pos} bytes")
        return np.frombuffer(buf, dtype=dtype, count=n, offset=pos), pos + n * dtype.itemsize
    if code == "S":
        n, pos = _count(buf, pos, stop, what)
        if n > stop - pos:  # each string takes at least its NUL
            raise _Corrupt(f"array {what!r} declares {n} strings, its object holds {stop - pos} bytes")
        out = []
        for _ in range(n):
            text, pos = _string(buf, pos, stop, f"a string of {what!r}")
            out.append(text)
        return out, pos
    if code == "O":
        n, pos = _count(buf, pos, stop, what)
        if 5 * n > stop - pos:  # each object takes at least a NUL and its size
            raise _Corrupt(f"array {what!r} declares {n} objects, its object holds {stop - pos} bytes")
        out = []
        for _ in range(n):
            obj, pos = _object(buf, pos, stop, depth + 1)
            out.append(obj)
        return out, pos
    raise _Corrupt(f"component {what!r} has an unknown type byte {code!r}")


def parse_gwy(path, raw: bytes) -> GwyObject:
    """The top-level object of the bytes of a .gwy file (magic included); AfmFileError when corrupt."""
    if len(raw) == 0:
        raise AfmFileError(path, "is empty (0 bytes)")
    if raw[:4] != MAGIC:
        raise AfmFileError(path, "is not a Gwyddion .gwy file (it does not start with 'GWYP')")
    body = raw[4:]
    try:
        obj, _ = _object(body, 0, len(body), 0)
    except _Corrupt as error:
        text = str(error)
        raise AfmFileError(path, text if text.startswith("is truncated") else f"is a corrupt .gwy file: {text}") \
            from None
    return obj


def _read_bytes(path) -> bytes:
    try:
        with open(path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            if size > MAX_FILE_BYTES:
                raise AfmFileError(path, f"is {size} bytes, more than the {MAX_FILE_BYTES} bytes accepted")
            return f.read(MAX_FILE_BYTES + 1)
    except OSError as error:
        raise AfmFileError(path, f"cannot be read ({error.strerror or error})") from None


def _unit(field, key):
    unit = field.get(key)
    if isinstance(unit, dict):
        unit = unit.get("unitstr")
    return unit if isinstance(unit, str) else None


def list_channels(path, container=None):
    """[(id, title, z unit)] of the data fields in a .gwy file, sorted by id."""
    container = load_container(path) if container is None else container
    out = []
    for key, value in container.items():
        parts = key.split("/")
        if len(parts) == 3 and parts[0] == "" and parts[2] == "data" and parts[1].isdigit() and len(parts[1]) < 10:
            if getattr(value, "name", None) != "GwyDataField":
                continue
            ident = int(parts[1])
            title = container.get(f"/{ident}/data/title", f"channel {ident}")
            out.append((ident, title if isinstance(title, str) else f"channel {ident}", _unit(value, "si_unit_z")))
    return sorted(out)


def load_container(path):
    """The file's GwyContainer; AfmFileError for a file that is not a complete .gwy."""
    container = parse_gwy(path, _read_bytes(path))
    if getattr(container, "name", None) != "GwyContainer":
        raise AfmFileError(path, f"holds a {getattr(container, 'name', '?')!r}, not a GwyContainer of channels")
    return container


def _select(path, channels, channel):
    if not channels:
        raise AfmFileError(path, "holds no data channels")
    if channel is None:
        for ident, title, zunit in channels:
            if nm_per(zunit) is not None:
                return ident, title, zunit
        listing = ", ".join(f"{i}:{t!r} [{u or 'no unit'}]" for i, t, u in channels[:20])
        raise AfmFileError(path, f"has no height channel (no channel in a length unit); channels: {listing}")
    text = str(channel).strip()
    for ident, title, zunit in channels:
        if (text.isdigit() and int(text) == ident) or title.lower() == text.lower():
            return ident, title, zunit
    listing = ", ".join(f"{i}:{t!r}" for i, t, _ in channels[:20])
    raise AfmFileError(path, f"has no channel {text!r} (by id or title); channels: {listing}")


def _field_number(path, field, key, kind, label):
    value = field.get(key)
    if kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool) and value > 0
    else:
        ok = isinstance(value, float) and np.isfinite(value) and value > 0
    if not ok:
        what = "missing" if value is None else f"{value!r}"
        raise AfmFileError(path, f"channel {label}: {key} must be a positive {'integer' if kind is int else 'number'}, "
                                 f"got {what}")
    return value


@arg.accepts("rippljax.afm.read_gwy", path=arg.Path(), channel=arg.Instance(("builtins:str", "builtins:int"), optional=True))
def read_gwy(path, channel: str | int | None = None) -> Topography:
    """Read one channel of a .gwy file as a :class:`Topography` in nm.

    channel: the Gwyddion channel id (``/N/data``) or its title
    (case-insensitive); default the first channel whose value unit is a length.
    """
    container = load_container(path)
    channels = list_channels(path, container)
    ident, title, zunit = _select(path, channels, channel)
    label = f"{ident}:{title!r}"
    z_nm = nm_per(zunit)
    if z_nm is None:
        raise AfmFileError(path, f"channel {label} has unit {zunit or 'none'!r}, not a height (length)")
    field = container[f"/{ident}/data"]
    xyunit = _unit(field, "si_unit_xy")
    xy_nm = nm_per(xyunit)
    if xy_nm is None:
        raise AfmFileError(path, f"channel {label} has lateral unit {xyunit or 'none'!r}, not a length")
    xres, yres = (_field_number(path, field, key, int, label) for key in ("xres", "yres"))
    xreal, yreal = (_field_number(path, field, key, float, label) for key in ("xreal", "yreal"))
    if xres * yres > MAX_IMAGE_PIXELS:
        raise AfmFileError(path, f"channel {label} is {xres} x {yres} pixels, more than the "
                                 f"{MAX_IMAGE_PIXELS} accepted")
    data = field.get("data")
    if not isinstance(data, np.ndarray) or data.dtype != np.dtype("<f8"):
        raise AfmFileError(path, f"channel {label}: data is missing or not an array of doubles")
    if data.size != xres * yres:
        raise AfmFileError(path, f"channel {label} holds {data.size} values, its size says {xres} x {yres}")
    note = f"from the file: heights in {zunit}, sizes in {xyunit}, converted to nm"
    with np.errstate(over="ignore", invalid="ignore"):
        height = data.reshape(yres, xres) * z_nm
    return make_topography(path, height, xreal * xy_nm / xres, line_spacing_nm=yreal * xy_nm / yres,
                           channel=title, units_note=note)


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
