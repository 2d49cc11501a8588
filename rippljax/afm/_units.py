"""Length units to nanometres: the one table the readers share."""

from __future__ import annotations

#: nanometres per unit, for the unit strings files and flags use (exact spelling;
#: "A" is left out on purpose: in Gwyddion files it is the ampere of a current channel)
NM_PER_UNIT = {
    "m": 1e9,
    "mm": 1e6,
    "um": 1e3,
    "µm": 1e3,  # micro sign
    "μm": 1e3,  # Greek mu
    "nm": 1.0,
    "pm": 1e-3,
    "Å": 0.1,
    "angstrom": 0.1,
}


def nm_per(unit: str | None) -> float | None:
    """nm per ``unit`` ('m', 'um', 'nm', ...), or None when it is not a length unit."""
    if unit is None:
        return None
    return NM_PER_UNIT.get(unit.strip())
