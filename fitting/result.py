"""``FitResult``: what every fit of this package reports (values, errors, identifiability, strict JSON).

One result type for the fits of a series (through the master curves, :mod:`fitting.master_fit`;
through the simulator with a viscoplastic τ, :mod:`fitting.viscoplastic`) and for the simulator
fitted to measured lines (:mod:`fitting.profile`). The two kinds write the JSON keys their
commands always wrote: a series fit (``layout="series"``) its rows, optimiser record and onset
report; a profile fit (``layout="profile"``) the measured statistics and the model's.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from rippljax.json_values import strict_json


@dataclasses.dataclass
class FitResult:
    """Fitted parameters (physical units), 1σ errors and what the data determine.

    values/errors: by full parameter name; ``errors[name]`` and ``values[name]`` are None for a
    parameter the data cannot determine. identifiable: name → bool (fixed parameters count as
    identifiable). derived: name → (value, err, unit), e.g. N0_over_k and the onset.
    head: the first JSON keys (what was fitted, from where). extra: further JSON keys of one fit
    only. details: objects a plot of the fit needs (not JSON).
    """

    names: tuple
    values: dict
    errors: dict
    fixed: dict
    identifiable: dict
    derived: dict
    chi2: float
    dof: int
    free: tuple
    optimiser: dict
    raw_values: dict  # every parameter at the optimum, including an arbitrary split of a degenerate pair
    head: dict
    layout: str = "series"
    correlation: np.ndarray = None
    singular_values: np.ndarray = None
    rows: dict = None  # per row of a series: the data's regime and the model's values
    logp: np.ndarray = None
    onset: dict = dataclasses.field(default_factory=dict)  # Γ_c, whether the model respects each row's regime
    extra: dict = dataclasses.field(default_factory=dict)
    details: dict = dataclasses.field(default_factory=dict)

    @property
    def model(self) -> str:
        """The series model ("one_load", "load_series") of a series fit."""
        return self.head.get("model")

    @property
    def pileup(self) -> str:
        return self.head.get("pileup")

    @property
    def source(self) -> str:
        return self.head.get("source", self.head.get("file", ""))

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
        """The JSON object of ``rippljax fit --json`` or ``rippljax fit-profile --json`` (strict: no NaN)."""
        out = dict(self.head)
        for n in self.names:
            out[n] = {"value": self.values[n], "err": self.errors[n], "fixed": n in self.fixed}
        for n, (value, err, unit) in self.derived.items():
            out[n] = {"value": value, "err": err, "unit": unit}
        out.update(self._series_json() if self.layout == "series" else self._profile_json())
        return strict_json(out)

    def _series_json(self) -> dict:
        out = {"chi2": self.chi2, "dof": int(self.dof), "chi2_dof": self.chi2_dof,
               "identifiable": dict(self.identifiable), "fixed": dict(self.fixed),
               "correlation": {"parameters": list(self.free), "matrix": self.correlation},
               "singular_values": self.singular_values, "optimizer": dict(self.optimiser),
               "onset": dict(self.onset)}
        out.update(self.extra)
        out["rows"] = [{k: (bool(v[i]) if isinstance(v[i], (bool, np.bool_)) else v[i]) for k, v in self.rows.items()}
                       for i in range(len(self.rows["F_N_nN"]))]
        return out

    def _profile_json(self) -> dict:
        out = {"identifiable": dict(self.identifiable), "fixed": dict(self.fixed), "free": list(self.free)}
        out.update(self.extra)
        out.update({"chi2": self.chi2, "dof": int(self.dof), "iterations": int(self.optimiser["iterations"]),
                    "converged": bool(self.optimiser["converged"]),
                    "convergence": {k: self.optimiser[k] for k in ("predicted_chi2_decrease", "criterion", "stop")}})
        return out
