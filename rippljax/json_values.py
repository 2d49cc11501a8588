"""Values as strict JSON takes them: every output of the library and the command line goes through here.

JSON has no NaN or Infinity (``json.dumps`` writes them as bare words that
strict readers refuse), and NumPy and JAX scalars are not JSON types. A
non-finite number becomes null: the same "no value" as a wavelength of a line
without ripples.
"""

from __future__ import annotations

import json
import math

import numpy as np


def finite_or_none(x):
    """A float, or None for a missing or non-finite number."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def strict_json(value):
    """``value`` with every non-finite float replaced by None, NumPy/JAX scalars and arrays made plain, recursively."""
    if isinstance(value, dict):
        return {key: strict_json(item) for key, item in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [strict_json(item) for item in value]
    if hasattr(value, "dtype") and hasattr(value, "shape"):  # a JAX array or NumPy scalar
        array = np.asarray(value)
        return strict_json(array.item() if array.shape == () else array)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return finite_or_none(value)
    return value


def json_text(value) -> str:
    """One line of strict JSON (non-finite numbers as null)."""
    return json.dumps(strict_json(value), allow_nan=False)
