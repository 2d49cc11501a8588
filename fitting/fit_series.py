"""``fit``: a measured series in, fitted parameters with errors and an identifiability report out.

The entry point of the fitting layer: without τ the series is fitted through the master curves
(:mod:`fitting.master_fit`), with a viscoplastic τ through the simulator
(:mod:`fitting.viscoplastic`); both return a :class:`FitResult`. Every argument is checked here,
before any computation, and a bad one is a ValueError naming the parameter.
"""

from __future__ import annotations

from rippljax import arguments as arg

from . import accepted
from .driver import METHODS
from .master_fit import check_arguments, fit_master
from .measurements import Series, refuse_raster_rows
from .result import FitResult
from .viscoplastic import fit_viscoplastic

__all__ = ["FitResult", "fit"]


@arg.accepts("fitting.fit", series=accepted.SERIES, pileup=accepted.PILEUP, fix=accepted.FIX, offset=arg.Flag(),
             method=arg.Choice(METHODS), n_starts=arg.Whole(1, optional=True), progress=arg.Flag(),
             curves=accepted.CURVES, tau=accepted.TAU_OR_NONE)
def fit(series: Series, *, pileup="1d", fix=None, offset=False, method="lm", n_starts=None,
        progress=False, curves=None, tau=None) -> FitResult:
    """Fit a series (see the module docstring and docs/sections/fitting.md).

    fix: {name: value} in the parameters' units (short names k, N0, sigma, ... accepted).
    method: "lm" (the driver's Levenberg-Marquardt, default), "optimistix" (optimistix's), "adam" or
    "lbfgs" (optax's), all on the same residual problem (:mod:`fitting.driver`).
    n_starts: starting points (default 12; with τ, the τ starts: default 3).
    tau: None for the paper's constant rate (the master curves); a viscoplastic τ in
    seconds, held fixed, or "free" to fit it: then the series goes through the
    simulator (:func:`fitting.viscoplastic.fit_viscoplastic`; only ``method="lm"``).
    Runs in float64 (``jax.enable_x64`` inside, the global setting is left alone),
    so the exact N0/k symmetry shows as a singular value at rounding level.
    Rows measured on raster images (a ``spacing_nm``) are refused (:func:`refuse_raster_rows`).
    """
    check_arguments(series, method, curves, tau)
    refuse_raster_rows(series)
    if tau is not None:
        return fit_viscoplastic(series, tau=tau, pileup=pileup, fix=fix, offset=offset,
                                n_starts=3 if n_starts is None else n_starts, progress=progress)
    return fit_master(series, pileup=pileup, fix=fix, offset=offset, method=method,
                      n_starts=12 if n_starts is None else n_starts, progress=progress, curves=curves)
