"""Vendor formats (Bruker .spm, Asylum .ibw, JPK .jpk) through the optional AFMReader package.

``pip install "rippljax[afm]"`` installs it; it is imported only when such a
file is read. AFMReader returns heights in nm and a square pixel size in nm.

AFMReader's parsers are guarded before a file is handed over, because some of
them do not end on a damaged file: pySPM (under AFMReader's .spm loader) reads
header lines until ``\\*File list end`` and, at the end of a file without that
line, reads empty lines for ever; the .jpk loader loops over a slot count read
from the file. So each file is checked first, within the bytes it holds:
size (``MAX_FILE_BYTES``), magic bytes, and for .spm the header's end line and
each image's offset, length and size (all inside the file, at most
``MAX_IMAGE_PIXELS``), for .jpk the TIFF pages' sizes and the slot count.
AFMReader's own log (loguru, to stderr) is switched off.
"""

from __future__ import annotations

import importlib
import os
import pathlib
import re

from ..model.limits import MAX_FILE_BYTES, MAX_IMAGE_PIXELS
from ._errors import AfmFileError
from ._topography import Topography, make_topography

#: suffix -> (AFMReader module, loader, default channel)
VENDOR_FORMATS = {
    ".spm": ("spm", "load_spm", "Height"),
    ".ibw": ("ibw", "load_ibw", "HeightTracee"),
    ".jpk": ("jpk", "load_jpk", "height_trace"),
}
#: longest .spm header searched for its end line (Bruker headers are 10-100 kB)
MAX_SPM_HEADER = 4 << 20
#: most slots a .jpk channel may declare (JPK writes a handful)
MAX_JPK_SLOTS = 64
_SPM_INT = re.compile(rb"^\s*(-?\d+)")


def _check_spm(path, raw: bytes) -> None:
    """The checks pySPM does not make: a header that ends, images that lie inside the file."""
    header = raw[:MAX_SPM_HEADER]
    layers, end = [], False
    for line in header.split(b"\n"):
        line = line.rstrip().replace(b"\\", b"")
        if line == b"*Ciao image list":
            layers.append({})
        elif line == b"*File list end":
            end = True
            break
        elif layers:
            key, sep, value = line.partition(b": ")
            if sep:
                layers[-1][key] = value
    if not end:
        raise AfmFileError(path, "is not a complete Bruker .spm file: its header has no '\\*File list end' line "
                                 f"in the first {len(header)} bytes")
    for i, layer in enumerate(layers):
        numbers = {}
        for key in (b"Data offset", b"Data length", b"Number of lines", b"Samps/line"):
            match = _SPM_INT.match(layer.get(key, b""))
            if match is None:
                raise AfmFileError(path, f"image {i} of the .spm header has no valid {key.decode()!r}")
            numbers[key] = int(match.group(1))
        lines, samples = numbers[b"Number of lines"], numbers[b"Samps/line"]
        offset, length = numbers[b"Data offset"], numbers[b"Data length"]
        if lines <= 0 or samples <= 0 or lines * samples > MAX_IMAGE_PIXELS:
            raise AfmFileError(path, f"image {i} of the .spm header is {samples} x {lines} pixels "
                                     f"(at most {MAX_IMAGE_PIXELS} accepted)")
        if offset < 0 or length <= 0 or offset + length > len(raw):
            raise AfmFileError(path, f"image {i} of the .spm header lies at bytes {offset}-{offset + length}, "
                                     f"outside the file's {len(raw)} bytes (truncated?)")


def _check_ibw(path, raw: bytes) -> None:
    if len(raw) < 8:
        raise AfmFileError(path, f"is not an Igor .ibw file ({len(raw)} bytes)")
    little, big = int.from_bytes(raw[:2], "little"), int.from_bytes(raw[:2], "big")
    if little not in (1, 2, 3, 5) and big not in (1, 2, 3, 5):
        raise AfmFileError(path, "is not an Igor .ibw file (its version field is not 1, 2, 3 or 5)")


def _check_jpk(path, raw: bytes) -> None:
    if raw[:4] not in (b"II*\0", b"MM\0*", b"II+\0", b"MM\0+"):
        raise AfmFileError(path, "is not a JPK .jpk file (not a TIFF)")
    import tifffile

    try:
        with tifffile.TiffFile(path) as tif:
            pages = list(tif.pages)
            for page in pages[1:]:
                if page.size > MAX_IMAGE_PIXELS:
                    raise AfmFileError(path, f"holds an image of {page.shape} pixels "
                                             f"(at most {MAX_IMAGE_PIXELS} accepted)")
                tag = page.tags.get(32896)  # the slot count AFMReader loops over
                if tag is not None:
                    try:
                        slots = int(tag.value)
                    except (TypeError, ValueError):
                        raise AfmFileError(path, "declares a slot count that is not a number") from None
                    if not 0 <= slots <= MAX_JPK_SLOTS:
                        raise AfmFileError(path, f"declares {slots} slots (at most {MAX_JPK_SLOTS})")
    except AfmFileError:
        raise
    except Exception as error:  # tifffile's many kinds of refusal
        raise AfmFileError(path, f"is not a readable TIFF/.jpk file ({type(error).__name__}: "
                                 f"{str(error)[:200]})") from None


_CHECKS = {".spm": _check_spm, ".ibw": _check_ibw, ".jpk": _check_jpk}


def _read_bounded(path) -> bytes:
    try:
        with open(path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            if size > MAX_FILE_BYTES:
                raise AfmFileError(path, f"is {size} bytes, more than the {MAX_FILE_BYTES} bytes accepted")
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as error:
        raise AfmFileError(path, f"cannot be read ({error.strerror or error})") from None
    if not raw:
        raise AfmFileError(path, "is empty (0 bytes)")
    return raw


def read_vendor(path, channel: str | None = None) -> Topography:
    """Read a vendor file with AFMReader (heights and pixel size in nm, as AFMReader returns them)."""
    suffix = pathlib.Path(path).suffix.lower()
    module_name, loader_name, default = VENDOR_FORMATS[suffix]
    try:
        module = importlib.import_module(f"AFMReader.{module_name}")
    except ImportError:
        raise AfmFileError(path, f"{suffix} files need the optional AFMReader package: "
                                 'pip install "rippljax[afm]"') from None
    try:
        from loguru import logger

        logger.disable("AFMReader")  # its INFO lines on stderr
    except ImportError:
        pass
    channel = default if channel is None else str(channel)
    if not pathlib.Path(path).is_file():
        raise AfmFileError(path, "does not exist")
    _CHECKS[suffix](path, _read_bounded(path))
    try:
        image, pixel_nm = getattr(module, loader_name)(path, channel)
    except Exception as error:  # AFMReader raises many kinds; report them in one line
        text = " ".join(str(error).split())[:200]
        raise AfmFileError(path, f"AFMReader could not read channel {channel!r} ({type(error).__name__}: {text})") \
            from None
    return make_topography(path, image, float(pixel_nm), line_spacing_nm=float(pixel_nm), channel=channel,
                           units_note="from AFMReader: heights and pixel size in nm")
