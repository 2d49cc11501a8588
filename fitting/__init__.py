"""The fitting layer: recover N, N0/k, k and σ (or the load laws) from measured λ and A, with errors.

    import fitting
    series = fitting.read_series("data/synthetic_velocity_series.csv")
    result = fitting.fit(series, fix={"k_N_m": 2.0})
    result.to_json()

Predictions come from the simulator's master curves (``rippljax.master_curves``);
``simulate_series`` runs a whole series through the simulator itself (one vmap).
With a viscoplastic τ (``fit(series, tau=5.0)`` or ``tau="free"``) the fit goes
through the simulator (``fit_viscoplastic``): τ adds the group vτ/σ.
``fit_profile_data`` fits the simulator itself to phase-free statistics of
measured lines (``rippljax fit-profile``; ``rippljax.afm`` computes the
statistics). Optimisers, uncertainty, identifiability and the convergence test
live here, one rule for both fits. ``plot_fit`` draws a fit in the manner of
the paper's figure 5. See docs/sections/fitting.md.
"""

from .fit_series import FitResult, fit
from .measurements import COLUMNS, REQUIRED, MeasurementError, Series, parse_series, read_series, series_from_arrays, write_series
from .models import LoadSeries, OneLoad, model_for
from .plot import plot_fit
from .optimisers import METHODS, adam, lbfgs, levenberg_marquardt, levenberg_marquardt_host, optimistix_lm
from .profile import ProfileData, ProfileFit, fit_profile_data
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
    "ProfileFit",
    "REQUIRED",
    "Series",
    "adam",
    "fit",
    "fit_profile_data",
    "fit_viscoplastic",
    "lbfgs",
    "levenberg_marquardt",
    "levenberg_marquardt_host",
    "model_for",
    "optimistix_lm",
    "parse_series",
    "plot_fit",
    "read_series",
    "series_from_arrays",
    "simulate_series",
    "simulator_check",
    "write_series",
]
