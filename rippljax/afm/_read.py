"""``read_topography``: pick the reader by the file's suffix."""

from __future__ import annotations

import pathlib

from .. import arguments as arg
from ..model.limits import PIXEL_NM_RANGE
from ._afmreader import VENDOR_FORMATS, read_vendor
from ._errors import AfmFileError
from ._gwy import read_gwy
from ._npy import read_npy
from ._text import read_text
from ._topography import Topography

TEXT_SUFFIXES = (".csv", ".txt", ".dat", ".asc", ".tsv")
#: every suffix ``read_topography`` knows
SUFFIXES = (".gwy", ".npy", ".npz", *TEXT_SUFFIXES, *VENDOR_FORMATS)


@arg.accepts("rippljax.afm.read_topography", path=arg.Path(), channel=arg.Instance(("builtins:str", "builtins:int"), optional=True),
             pixel_nm=arg.Number(*PIXEL_NM_RANGE, unit="nm", optional=True), height_unit=arg.Text(optional=True))
def read_topography(path, *, channel=None, pixel_nm: float | None = None, height_unit: str | None = None) -> Topography:
    """Read a topography file as heights in nm.

    .gwy (units from the file), text (.csv .txt .dat .asc .tsv), .npy/.npz
    (pixel_nm and height_unit, default nm) and, with the ``afm`` extra, .spm
    .ibw .jpk. Raises :class:`AfmFileError` naming the file and the problem,
    and nothing else (a reader's unexpected exception is reported the same way).
    """
    if not str(path).strip():
        raise AfmFileError("''", "the file name is empty")
    p = pathlib.Path(path)
    if p.is_dir():
        raise AfmFileError(path, "is a directory")
    suffix = p.suffix.lower()
    if suffix not in SUFFIXES:
        raise AfmFileError(path, f"unknown file type {suffix or '(no suffix)'!r}; known: {' '.join(SUFFIXES)}")
    if not p.exists():
        raise AfmFileError(path, "does not exist")
    if not p.is_file():  # a FIFO or a device would block the reader or never end
        raise AfmFileError(path, "is not a regular file")
    try:
        return _read(p, path, suffix, channel, pixel_nm, height_unit)
    except AfmFileError:
        raise
    except MemoryError:
        raise AfmFileError(path, "does not fit in memory") from None
    except Exception as error:  # a reader's unforeseen failure on odd bytes: still one line naming the file
        raise AfmFileError(path, f"could not be read ({type(error).__name__}: {str(error)[:200]})") from None


def _read(p, path, suffix, channel, pixel_nm, height_unit):
    if suffix in (".gwy", *VENDOR_FORMATS):
        for flag, value in (("--pixel-nm", pixel_nm), ("--height-unit", height_unit)):
            if value is not None:
                raise AfmFileError(path, f"{flag} applies only to files without units; {suffix} files carry their own")
        if suffix == ".gwy":
            return read_gwy(path, channel)
        return read_vendor(path, channel)
    height_unit = "nm" if height_unit is None else height_unit
    if suffix in (".npy", ".npz"):
        return read_npy(path, channel, pixel_nm, height_unit)
    if channel is not None:
        raise AfmFileError(path, "--channel does not apply to text files")
    return read_text(path, pixel_nm, height_unit)
