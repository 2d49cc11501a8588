"""NumPy ``.npy`` / ``.npz`` height arrays.

A 1-D array is one profile, a 2-D array an image with one scan line per row.
Arrays carry no units: the pixel size comes from ``pixel_nm`` (or, in an .npz,
a scalar entry ``pixel_nm``), the heights are taken in ``height_unit``
(default nm). In an .npz, ``channel`` names the array; by default the only
array other than ``pixel_nm``, or the one called ``height_nm`` / ``height``.

Bounded reading: each array's header (dtype, shape) is parsed first and
checked against the pixel bounds and against the bytes that hold it (the
file's size; an .npz member's size in the archive's directory, itself bounded)
before the array is read, so a corrupted header cannot make the reader
allocate more than the file holds. Format versions 1.0 and 2.0 (what
``numpy.save`` writes for real-number arrays).
"""

from __future__ import annotations

import math
import os
import zipfile
import zlib

import numpy as np

from .. import arguments as arg
from ..model.limits import PIXEL_NM_RANGE
from ..model.limits import MAX_FILE_BYTES
from ._errors import AfmFileError, MissingPixelSize
from ._topography import Topography, check_pixel, check_size, make_topography
from ._units import nm_per


def _file_size(path) -> int:
    try:
        size = os.stat(path).st_size
    except OSError as error:
        raise AfmFileError(path, f"cannot be read ({error.strerror or error})") from None
    if size > MAX_FILE_BYTES:
        raise AfmFileError(path, f"is {size} bytes, more than the {MAX_FILE_BYTES} bytes accepted")
    if size == 0:
        raise AfmFileError(path, "is empty (0 bytes)")
    return size


def _unreadable(path, error):
    text = str(error) or type(error).__name__
    return AfmFileError(path, f"is not a readable NumPy file ({text[:200]})")


def _check_array_header(path, name, shape, dtype):
    """Refuse what cannot be a height array (or the pixel size) before a byte of it is read."""
    if dtype.hasobject or dtype.kind not in "biufc" or dtype.fields is not None:
        raise AfmFileError(path, f"array {name!r} holds {dtype}, not real numbers")
    if name == "pixel_nm":
        if math.prod(shape) != 1:
            raise AfmFileError(path, f"entry 'pixel_nm' must be one number of nm, got an array of shape {shape}")
        return
    if dtype.kind in "bc":
        raise AfmFileError(path, f"array {name!r} holds {dtype}, not real numbers")
    if len(shape) > 2:
        raise AfmFileError(path, f"expected a profile or an image, got an array of shape {shape}")
    check_size(path, shape)


def _header(path, name, stream, available: int):
    """(shape, fortran order, dtype) of the .npy header at the start of ``stream``, checked against the
    bounds and against the ``available`` bytes that follow the header, before a byte of data is read."""
    version = np.lib.format.read_magic(stream)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(stream)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(stream)
    else:
        raise ValueError(f"unsupported .npy format version {version}")
    _check_array_header(path, name, shape, dtype)
    held = available - stream.tell()
    if math.prod(shape) * dtype.itemsize > held:
        raise ValueError(f"array {name!r} declares shape {shape} of {dtype}, more than the {max(held, 0)} bytes "
                         "that hold it")
    return shape, fortran, dtype


def _array(data, shape, fortran, dtype):
    array = np.frombuffer(data, dtype=dtype, count=math.prod(shape), offset=0)
    return array.reshape(shape, order="F" if fortran else "C")


def _load_npy(path):
    size = _file_size(path)
    try:
        with open(path, "rb") as f:
            if f.read(2) == b"PK":
                raise AfmFileError(path, "is an .npz archive, not an .npy array; rename it to .npz")
            f.seek(0)
            shape, fortran, dtype = _header(path, "array", f, size)
            return _array(f.read(), shape, fortran, dtype)
    except AfmFileError:
        raise
    except (ValueError, EOFError, OSError, SyntaxError) as error:
        raise _unreadable(path, error) from None


def _npz_member(path, archive, name):
    """The array ``name`` of an open .npz, its header and declared size checked before it is read."""
    try:
        info = archive.getinfo(name + ".npy")
    except KeyError:
        raise AfmFileError(path, f"has no array {name!r}") from None
    if info.file_size > MAX_FILE_BYTES:
        raise AfmFileError(path, f"array {name!r} unpacks to {info.file_size} bytes, more than the "
                                 f"{MAX_FILE_BYTES} accepted")
    try:
        with archive.open(info) as member:
            shape, fortran, dtype = _header(path, name, member, info.file_size)
            return _array(member.read(), shape, fortran, dtype)
    except AfmFileError:
        raise
    except (ValueError, EOFError, OSError, SyntaxError, zipfile.BadZipFile, zlib.error, NotImplementedError) as error:
        raise _unreadable(path, error) from None


def _pixel_entry(path, archive):
    value = _npz_member(path, archive, "pixel_nm")
    if value.dtype.kind not in "iuf":
        raise AfmFileError(path, f"entry 'pixel_nm' must be one number of nm, got {value.dtype} {value.ravel()[:1]}")
    return check_pixel(path, value.reshape(()).item(), "entry 'pixel_nm'")


@arg.accepts("rippljax.afm.read_npy", path=arg.Path(), channel=arg.Text(optional=True), pixel_nm=arg.Number(*PIXEL_NM_RANGE, unit="nm", optional=True),
             height_unit=arg.Text())
def read_npy(path, channel: str | None = None, pixel_nm: float | None = None,
             height_unit: str = "nm") -> Topography:
    """Read a .npy/.npz height array as a :class:`Topography` in nm (see the module notes)."""
    z_nm = nm_per(height_unit)
    if z_nm is None:
        raise AfmFileError(path, f"--height-unit {height_unit!r} is not a length unit")
    name = "array"
    if str(path).lower().endswith(".npz"):
        _file_size(path)
        try:
            archive = zipfile.ZipFile(path)
        except (zipfile.BadZipFile, OSError, ValueError, EOFError) as error:
            raise _unreadable(path, error) from None
        with archive:
            files = [n[:-4] for n in archive.namelist() if n.endswith(".npy")]
            names = [n for n in files if n != "pixel_nm"]
            if "pixel_nm" in files:
                stored = _pixel_entry(path, archive)
                if pixel_nm is not None and not math.isclose(pixel_nm, stored, rel_tol=1e-9):
                    raise AfmFileError(path, f"--pixel-nm {pixel_nm:g} conflicts with the file's pixel_nm entry "
                                             f"{stored:g}; leave --pixel-nm out")
                pixel_nm = stored
            listing = ", ".join(n[:40] for n in names[:20]) or "none"
            if channel is not None:
                if channel not in names:
                    raise AfmFileError(path, f"has no array {channel[:40]!r}; arrays: {listing}")
                name = channel
            elif len(names) == 1:
                name = names[0]
            else:
                name = next((n for n in ("height_nm", "height") if n in names), None)
                if name is None:
                    raise AfmFileError(path, f"holds {len(names)} arrays ({listing}); choose one with --channel NAME")
            array = _npz_member(path, archive, name)
    else:
        if channel is not None:
            raise AfmFileError(path, "--channel applies to .npz archives and multi-channel files, not to .npy")
        array = _load_npy(path)
    if pixel_nm is None:
        raise MissingPixelSize(path, "arrays carry no pixel size; give it with --pixel-nm")
    note = f"no units in the file: pixel {pixel_nm:g} nm, heights taken in {height_unit}"
    with np.errstate(over="ignore", invalid="ignore"):
        height = np.asarray(array, dtype=float) * z_nm
    return make_topography(path, height, pixel_nm, line_spacing_nm=pixel_nm if array.ndim == 2 else None,
                           channel=name, units_note=note)
