"""Models of a series: which parameters a series has and how each row's scene follows from them.

- :class:`OneLoad`: every row at the same load, so N and N0 are constants of the
  series; parameters N (nm/s), N0 (J/s), k (N/m), σ (nm). Rows differ in v.
- :class:`LoadSeries`: several loads, with the linear indentation law of the
  paper's section 4, N = n_F·(F_N − F_0) and N0 = u_F·(F_N − F_0); parameters
  n_F (nm/s per nN), u_F (J/s per nN), k, σ and, with ``offset=True``, the
  offset load F_0 (nN; otherwise F_0 = 0).

σ and k are global. Every parameter is positive and lives in a bounded log
space (:data:`BOUNDS`): the optimisers see z with ln p = ln lo + (ln hi − ln lo)·sigmoid(z).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from rippljax import arguments as arg

from . import accepted

#: Physical bounds of every parameter (generous: they only keep the optimiser in a sane box).
BOUNDS = {
    "N_nm_s": (1e-3, 1e6),
    "N0_J_s": (1e-19, 1e-7),
    "k_N_m": (1e-4, 1e4),
    "sigma_nm": (0.1, 1e4),
    "n_F_nm_s_per_nN": (1e-7, 1e4),
    "u_F_J_s_per_nN": (1e-22, 1e-9),
    "F_0_nN": (1e-3, 1e5),
}
UNITS = {
    "N_nm_s": "nm/s",
    "N0_J_s": "J/s",
    "k_N_m": "N/m",
    "sigma_nm": "nm",
    "n_F_nm_s_per_nN": "nm/s per nN",
    "u_F_J_s_per_nN": "J/s per nN",
    "F_0_nN": "nN",
}
#: ``fix`` accepts these short names as well
ALIASES = {"N": "N_nm_s", "N0": "N0_J_s", "k": "k_N_m", "sigma": "sigma_nm", "n_F": "n_F_nm_s_per_nN",
           "u_F": "u_F_J_s_per_nN", "F_0": "F_0_nN"}


class _ByValue:
    """Models compare and hash by their parameter names, so jit caches one compilation per model shape."""

    def __eq__(self, other):
        return type(self) is type(other) and self.names == other.names

    def __hash__(self):
        return hash((type(self).__name__, self.names))


class OneLoad(_ByValue):
    """All rows at one load: N, N0 constants; k, σ global."""

    names = ("N_nm_s", "N0_J_s", "k_N_m", "sigma_nm")
    kind = "one_load"
    #: the pair whose ratio alone the λ/A data fix (docs/model.md section 2)
    ratio_pair = ("N0_J_s", "k_N_m")

    def row_parameters(self, p, F_N_nN, v_um_s):
        """(N, N0, k, σ) of each row from the parameter dict ``p``."""
        one = jnp.ones_like(v_um_s)
        return p["N_nm_s"] * one, p["N0_J_s"] * one, p["k_N_m"] * one, p["sigma_nm"] * one

    def bounds(self, series):
        return {n: BOUNDS[n] for n in self.names}


class LoadSeries(_ByValue):
    """Several loads: N = n_F·(F_N − F_0), N0 = u_F·(F_N − F_0) (F_0 = 0 unless ``offset``)."""

    kind = "load_series"
    ratio_pair = ("u_F_J_s_per_nN", "k_N_m")

    def __init__(self, offset: bool = False):
        self.offset = offset
        self.names = ("n_F_nm_s_per_nN", "u_F_J_s_per_nN", "k_N_m", "sigma_nm") + (("F_0_nN",) if offset else ())

    def row_parameters(self, p, F_N_nN, v_um_s):
        load = F_N_nN - p["F_0_nN"] if self.offset else F_N_nN
        one = jnp.ones_like(v_um_s)
        return p["n_F_nm_s_per_nN"] * load, p["u_F_J_s_per_nN"] * load, p["k_N_m"] * one, p["sigma_nm"] * one

    def bounds(self, series):
        b = {n: BOUNDS[n] for n in self.names}
        if self.offset:
            b["F_0_nN"] = (1e-3 * float(series.F_N_nN.min()), 0.999 * float(series.F_N_nN.min()))
        return b


@arg.accepts("fitting.model_for", series=accepted.SERIES, offset=arg.Flag())
def model_for(series, offset: bool = False):
    """:class:`OneLoad` if every row has the same load, else :class:`LoadSeries`."""
    if series.one_load:
        if offset:
            raise ValueError("offset: a series at one load has no load law to offset")
        return OneLoad()
    return LoadSeries(offset=offset)


def canonical_name(name: str, model) -> str:
    """The parameter's full name (``k`` → ``k_N_m``); ValueError if the model has no such parameter."""
    full = ALIASES.get(name, name)
    if full not in model.names:
        raise ValueError(f"fix: unknown parameter {name!r} for a {model.kind.replace('_', ' ')} "
                         f"(expected one of {', '.join(model.names)})")
    return full


def check_within_bounds(fixed: dict, bounds: dict) -> None:
    """ValueError naming ``fix`` for a fixed value outside its parameter's range."""
    for n, value in fixed.items():
        lo, hi = bounds[n]
        if not (lo <= value <= hi):
            raise ValueError(f"fix: {n} = {value:g} is outside its range [{lo:g}, {hi:g}]")


def canonical_fixes(fix, canonical) -> dict:
    """``fix`` values {full name: float} from a dict or (name, value) pairs; ``canonical`` maps a name to its
    full name (ValueError for an unknown one).

    A parameter fixed twice, under the same or another spelling (``k=2`` and ``k_N_m=3``), is a ValueError
    naming both, even when the values agree: one of them would be silently ignored.
    """
    items = fix.items() if isinstance(fix, dict) else (fix or ())
    items = list(items)
    for item in items:
        if isinstance(fix, (list, tuple)) and not (isinstance(item, (list, tuple)) and len(item) == 2):
            raise ValueError(f"fix: expected (name, value) pairs, got {item!r}")
    out, given = {}, {}
    for name, value in items:
        full = canonical(str(name))
        try:
            if isinstance(value, (bool, np.bool_)):
                raise TypeError
            number = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"fix: {name}: expected a number, got {value!r}") from None
        if not math.isfinite(number) or number <= 0:
            raise ValueError(f"fix: {full} must be a positive finite number, got {value!r}")
        if full in out:
            raise ValueError(f"fix: {full} given twice: {given[full]} and {name}={number:g} "
                             "(fix each parameter once)")
        out[full], given[full] = number, f"{name}={number:g}"
    return out
