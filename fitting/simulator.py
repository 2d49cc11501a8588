"""A whole series as one batched simulation: every row becomes a line of the batch driver (``rippljax.batch``).

Used to check a fit through the real simulator (not the master-curve
surrogate): :func:`simulator_check` simulates each row at the fitted
parameters and reports χ² and the relative deviation of λ, A (and F_L,max)
from the surrogate's predictions. It is also how the synthetic series in
``data/`` are made.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

import rippljax as rj
from rippljax import arguments as arg
from rippljax.batch import run_lines
from rippljax.model import groups

from . import accepted
from .models import LoadSeries, OneLoad


class SeriesSimulation(NamedTuple):
    wavelength_nm: np.ndarray  # NaN where the line has no ripples
    amplitude_nm: np.ndarray
    lateral_force_max_nN: np.ndarray
    rippled: np.ndarray
    Gamma: np.ndarray
    length_over_sigma: float


def line_length_over_sigma(wavelength_over_sigma, minimum=400.0, maximum=6400.0):
    """A line long enough for ≥ 8 spacings in its steady part (16 λ), in powers of 2 times 400 σ."""
    need = max(minimum, 16.0 * float(np.nanmax(wavelength_over_sigma)) if np.any(np.isfinite(wavelength_over_sigma)) else minimum)
    L = minimum
    while L < need and L < maximum:
        L *= 2
    return L


def _check_rows(**columns):
    """ValueError naming the column unless every one broadcasts to the rows of v (each holds positive finite
    numbers: checked at the door)."""
    n = np.size(columns["v_um_s"])
    for name, x in columns.items():
        a = np.asarray(x)
        if a.dtype == bool:
            raise ValueError(f"{name}: expected numbers, got booleans")
        if a.ndim > 1 or a.size not in (1, n):
            raise ValueError(f"{name}: expected one value or one per row ({n}), got shape {a.shape}")


#: a positive finite value or one per row
ROW_VALUES = {unit: arg.Number(0.0, lo_open=True, unit=unit, array=True)
              for unit in ("nm/s", "J s", "N/m", "nm", "um/s")}


@arg.accepts("fitting.simulate_series", N_nm_s=ROW_VALUES["nm/s"], N0_J_s=ROW_VALUES["J s"], k_N_m=ROW_VALUES["N/m"],
             sigma_nm=ROW_VALUES["nm"], v_um_s=ROW_VALUES["um/s"], pileup=accepted.PILEUP,
             length_over_sigma=dataclasses.replace(accepted.LENGTH_OVER_SIGMA, optional=False), solver=arg.SOLVER,
             progress=arg.Callback(), tau_s=arg.Number(0.0, lo_open=True, unit="s", optional=True))
def simulate_series(N_nm_s, N0_J_s, k_N_m, sigma_nm, v_um_s, *, pileup="1d", length_over_sigma=400.0,
                    solver=None, progress=False, tau_s=None) -> SeriesSimulation:
    """Simulate one line per row (arrays of equal length; σ must be one value) through the batch driver.

    tau_s: a viscoplastic τ (s) for every row (each row's vτ/σ then follows its v), or None.
    """
    _check_rows(N_nm_s=N_nm_s, N0_J_s=N0_J_s, k_N_m=k_N_m, sigma_nm=sigma_nm, v_um_s=v_um_s)
    if np.unique(np.asarray(sigma_nm, float)).size != 1:
        raise ValueError(f"sigma_nm: one value for the whole series, got {np.unique(np.asarray(sigma_nm, float))}")
    sigma = float(np.asarray(sigma_nm).reshape(-1)[0])
    n = np.size(v_um_s)

    def col(x):
        return np.broadcast_to(np.asarray(x, np.float64), (n,))

    N, N0, k, v = col(N_nm_s), col(N0_J_s), col(k_N_m), col(v_um_s)
    Gamma = groups.gamma(N0, k, sigma, v)
    scene = rj.make_scene(sigma_nm=sigma, pileup=pileup, lateral_force=True,
                          indentation_tau_s=None if tau_s is None else float(tau_s))
    tau_hat = None if tau_s is None else groups.tau_over_transit(float(tau_s), v, sigma)
    out = run_lines(scene, Gamma, np.full(n, float(length_over_sigma)), tau_over_transit=tau_hat, solver=solver,
                    progress=progress, label="series")
    rippled = out["rippled"].astype(bool)
    return SeriesSimulation(
        wavelength_nm=np.where(rippled, out["wavelength_over_sigma"] * sigma, np.nan),
        amplitude_nm=out["amplitude_scaled"] * groups.height_scale_nm(N, sigma, v),
        lateral_force_max_nN=out["lateral_force_max_over_k_sigma"] * groups.force_scale_nN(k, sigma),
        rippled=rippled,
        Gamma=Gamma,
        length_over_sigma=float(length_over_sigma),
    )


@arg.accepts("fitting.simulator_check", result=accepted.RESULT, series=accepted.SERIES,
             length_over_sigma=accepted.LENGTH_OVER_SIGMA)
def simulator_check(result, series, *, length_over_sigma=None) -> dict:
    """Simulate the series at the fit's parameters; χ² and deviations against data and surrogate.

    Uses the optimum's raw parameter values (a degenerate N0/k split changes
    nothing: the simulator sees only Γ). Returns a JSON-ready dict.
    """
    p = result.raw_values
    model = OneLoad() if result.model == "one_load" else LoadSeries(offset="F_0_nN" in result.names)
    N, N0, k, sigma = (np.asarray(x) for x in model.row_parameters(p, jnp.asarray(series.F_N_nN), jnp.asarray(series.v_um_s)))
    lam_model = result.rows["wavelength_model_nm"] / p["sigma_nm"]
    if length_over_sigma is None:
        length_over_sigma = line_length_over_sigma(np.where(result.rows["rippled_model"], lam_model, np.nan))
    tau = p.get("indentation_tau_s")  # a fit with a viscoplastic τ (fitting/viscoplastic.py)
    sim = simulate_series(N, N0, k, sigma, series.v_um_s, pileup=result.pileup, length_over_sigma=length_over_sigma,
                          tau_s=tau)
    out = {"length_over_sigma": sim.length_over_sigma, "rows": []}
    chi2, n = 0.0, 0
    worst = {"wavelength": 0.0, "amplitude": 0.0, "lateral_force_max": 0.0}
    for i in range(series.n_rows):
        row = {"F_N_nN": float(series.F_N_nN[i]), "v_um_s": float(series.v_um_s[i]),
               "rippled_simulated": bool(sim.rippled[i]), "rippled_data": bool(series.rippled[i])}
        for key, data, err, has, simulated, model_value in (
            ("wavelength", series.wavelength_nm, series.wavelength_err_nm, series.rippled, sim.wavelength_nm,
             result.rows["wavelength_model_nm"]),
            ("amplitude", series.amplitude_nm, series.amplitude_err_nm, series.has_amplitude, sim.amplitude_nm,
             result.rows["amplitude_model_nm"]),
            ("lateral_force_max", series.lateral_force_max_nN, series.lateral_force_max_err_nN, series.has_force,
             sim.lateral_force_max_nN, result.rows["lateral_force_max_model_nN"]),
        ):
            unit = "nN" if key == "lateral_force_max" else "nm"
            value = float(simulated[i])
            row[f"{key}_simulated_{unit}"] = value if math.isfinite(value) else None
            if has[i] and sim.rippled[i] and math.isfinite(value):
                chi2 += ((value - data[i]) / err[i]) ** 2
                n += 1
                dev = (value - model_value[i]) / value
                row[f"{key}_surrogate_minus_simulated_rel"] = dev
                worst[key] = max(worst[key], abs(dev))
        out["rows"].append(row)
    out["chi2_simulated"] = chi2
    out["n_values"] = n
    out["regime_mismatches"] = int(np.sum(sim.rippled != series.rippled))
    out["max_relative_deviation_surrogate_vs_simulator"] = worst
    return out
