"""``FitResult``: what a fit of a measured series reports (values, errors, identifiability, JSON).

One result type for both fits of a series, through the master curves
(:mod:`fitting.master_fit`) and through the simulator with a viscoplastic τ
(:mod:`fitting.viscoplastic`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass
class FitResult:
    """Fitted parameters (physical units), 1σ errors and what the data determine.

    values/errors: by full parameter name; ``errors[name]`` and ``values[name]``
    are None for a parameter the data cannot determine. identifiable: name → bool
    (fixed parameters count as identifiable). derived: name → (value, err) for
    N0_over_k, F_c_nN (load series) or v_c_um_s (one load).
    """

    model: str
    pileup: str
    names: tuple
    values: dict
    errors: dict
    fixed: dict
    identifiable: dict
    derived: dict
    chi2: float
    dof: int
    correlation: np.ndarray
    free: tuple
    singular_values: np.ndarray
    optimiser: dict
    rows: dict
    source: str
    raw_values: dict  # every parameter at the optimum, including an arbitrary split of a degenerate pair
    logp: np.ndarray = None
    onset: dict = dataclasses.field(default_factory=dict)  # Γ_c, whether the model respects each row's regime
    extra: dict = dataclasses.field(default_factory=dict)  # further JSON keys (the viscoplastic fit's, see below)

    @property
    def converged(self) -> bool:
        """Whether the optimiser reached the optimum (the Gauss-Newton test of :mod:`fitting.uncertainty`)."""
        return bool(self.optimiser.get("converged", False))

    @property
    def onset_respected(self) -> bool:
        """Whether the fitted model puts every no-ripple row below the onset and every rippled row above it."""
        return bool(np.all(np.asarray(self.rows["rippled_model"]) == np.asarray(self.rows["rippled_data"])))

    @property
    def chi2_dof(self):
        return self.chi2 / self.dof if self.dof > 0 else float("nan")

    def to_json(self) -> dict:
        """The JSON object of ``rippljax fit --json`` (see docs/sections/fitting.md)."""

        def num(x):
            return None if x is None or not math.isfinite(float(x)) else float(x)

        out = {"model": self.model, "pileup": self.pileup, "source": self.source}
        for n in self.names:
            out[n] = {"value": num(self.values[n]), "err": num(self.errors[n]), "fixed": n in self.fixed}
        for n, (value, err, unit) in self.derived.items():
            out[n] = {"value": num(value), "err": num(err), "unit": unit}
        out["chi2"] = num(self.chi2)
        out["dof"] = int(self.dof)
        out["chi2_dof"] = num(self.chi2_dof)
        out["identifiable"] = dict(self.identifiable)
        out["fixed"] = dict(self.fixed)
        out["correlation"] = {
            "parameters": list(self.free),
            "matrix": [[num(x) for x in row] for row in self.correlation],
        }
        out["singular_values"] = [float(s) for s in self.singular_values]
        out["optimizer"] = dict(self.optimiser)
        out["onset"] = dict(self.onset)
        for key, value in self.extra.items():  # only the fit with τ has them (fitting/viscoplastic.py)
            out[key] = value
        out["rows"] = [{k: (num(v[i]) if not isinstance(v[i], (bool, np.bool_)) else bool(v[i]))
                        for k, v in self.rows.items()} for i in range(len(self.rows["F_N_nN"]))]
        return out
