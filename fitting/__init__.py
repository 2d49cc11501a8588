"""The fitting layer: recover N, N0/k, k and σ (or the load laws) from measured λ and A, with errors.

    import fitting
    series = fitting.read_series("data/synthetic_velocity_series.csv")
    result = fitting.fit(series, fix={"k_N_m": 2.0})
    result.to_json()

Every fit is a residual problem on one driver (:mod:`fitting.driver`): the master-curve fit of a
series (:mod:`fitting.problem`, :mod:`fitting.master_fit`; predictions from
``rippljax.master_curves``), the fit through the simulator with a viscoplastic τ
(``fit(series, tau=5.0)`` or ``tau="free"``: :mod:`fitting.viscoplastic`) and the simulator
fitted to phase-free statistics of measured lines (``fit_profile_data``, ``rippljax
fit-profile``; ``rippljax.afm`` computes the statistics). One module does uncertainty,
identifiability and the convergence test (:mod:`fitting.uncertainty`); one :class:`FitResult`
reports every fit. ``simulate_series`` runs a whole series through the simulator itself (one
vmap); ``plot_fit`` draws a fit in the manner of the paper's figure 5. See
docs/sections/fitting.md.
"""

from .driver import METHODS, adam, central_difference, lbfgs, optimistix_lm, solve, solve_host
from .fit_series import fit
from .measurements import COLUMNS, REQUIRED, MeasurementError, Series, parse_series, read_series, series_from_arrays, write_series
from .models import LoadSeries, OneLoad, model_for
from .plot import plot_fit
from .profile import ProfileData, fit_profile_data
from .result import FitResult
from .simulator import simulate_series, simulator_check
from .viscoplastic import fit_viscoplastic

__all__ = [
    "COLUMNS",
    "FitResult",
    "LoadSeries",
    "METHODS",
    "MeasurementError",
    "OneLoad",
    "ProfileData",
    "REQUIRED",
    "Series",
    "adam",
    "central_difference",
    "fit",
    "fit_profile_data",
    "fit_viscoplastic",
    "lbfgs",
    "model_for",
    "optimistix_lm",
    "parse_series",
    "plot_fit",
    "read_series",
    "series_from_arrays",
    "simulate_series",
    "simulator_check",
    "solve",
    "solve_host",
    "write_series",
]
