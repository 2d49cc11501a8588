"""Regenerate the SYNTHETIC series in data/ with the simulator (known parameters, 3 % noise).

    python data/make_synthetic_series.py [--force]

Each series is one vmapped simulation (fitting.simulate_series: every row a
scene, rippljax.simulate, SmoothTracker, float64, lines of 16 λ and at least
400 σ). Files (each says SYNTHETIC in its comment lines, with the truth):

- synthetic_load_series_noisefree.csv / synthetic_load_series.csv:
  10 loads at v = 10 µm/s, N = n_F·F_N, N0 = u_F·F_N, no lateral force.
- synthetic_velocity_series_noisefree.csv / synthetic_velocity_series.csv:
  one load, 10 velocities, with the lateral force maximum.
- synthetic_viscoplastic_series_noisefree.csv / synthetic_viscoplastic_series.csv:
  one load, 13 velocities from 0.1 to 9 µm/s with a viscoplastic τ = 0.08 s
  (vτ/σ = 0.18 … 16), with the lateral force maximum: the slow rows sit in
  the saturated regime (λ ≈ 370 nm, A ≈ 4.07 nm ≈ 0.64 Nτ), which is what lets a fit
  identify τ (``rippljax fit FILE --tau free``; docs/sections/viscoplastic.md).

Noise: Gaussian, 3 % of each true value (seed 2015; the viscoplastic series 2016); the error columns are
3 % of the true value in both versions (the noise-free file keeps them as weights).
Takes about 2 minutes on a 2-core CPU (``--only NAME`` makes one series).
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import fitting  # noqa: E402
from fitting.simulator import line_length_over_sigma, simulate_series  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
NOISE = 0.03
SEED = 2015

LOAD_TRUTH = {"n_F_nm_s_per_nN": 0.2, "u_F_J_s_per_nN": 1.2e-15, "k_N_m": 3.0, "sigma_nm": 40.0}
LOAD_ROWS = {"F_N_nN": np.array([400.0, 500, 600, 700, 800, 900, 1000, 1100, 1200, 1300]), "v_um_s": 10.0}
VELOCITY_TRUTH = {"N_nm_s": 80.0, "N0_J_s": 0.5e-12, "k_N_m": 2.5, "sigma_nm": 45.0}
VELOCITY_ROWS = {"F_N_nN": 500.0, "v_um_s": np.array([2.8, 3.0, 3.5, 4.0, 4.5, 5.0, 6.0, 7.0, 7.5, 9.0])}
#: the viscoplastic series: the velocity series' material with τ = 0.08 s, down to 0.1 µm/s
VISCOPLASTIC_TRUTH = VELOCITY_TRUTH | {"indentation_tau_s": 0.08}
VISCOPLASTIC_ROWS = {"F_N_nN": 500.0,
                     "v_um_s": np.array([0.1, 0.2, 0.4, 0.7, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 9.0])}
SERIES = ("synthetic_load_series", "synthetic_velocity_series", "synthetic_viscoplastic_series")


def make(name, truth, rows, with_force, rng, force, seed=SEED):
    F = np.broadcast_to(rows["F_N_nN"], np.broadcast(rows["F_N_nN"], rows["v_um_s"]).shape).astype(float)
    v = np.broadcast_to(rows["v_um_s"], F.shape).astype(float)
    if "n_F_nm_s_per_nN" in truth:
        N, N0 = truth["n_F_nm_s_per_nN"] * F, truth["u_F_J_s_per_nN"] * F
    else:
        N, N0 = np.full(F.shape, truth["N_nm_s"]), np.full(F.shape, truth["N0_J_s"])
    k, sigma = truth["k_N_m"], truth["sigma_nm"]
    tau = truth.get("indentation_tau_s")
    Gamma = N0 * 1e15 / (k * sigma * v)
    # a first pass on 400 σ lines gives λ, then the line is made long enough for 16 λ
    first = simulate_series(N, N0, k, sigma, v, length_over_sigma=400.0, tau_s=tau)
    L = line_length_over_sigma(first.wavelength_nm / sigma)
    sim = first if L == 400.0 else simulate_series(N, N0, k, sigma, v, length_over_sigma=L, tau_s=tau)
    print(f"{name}: Gamma {Gamma.min():.3f}..{Gamma.max():.3f}, lines of {L:.0f} sigma, rippled {sim.rippled.tolist()}",
          file=sys.stderr)
    truth_text = ", ".join(f"{key} = {value:g}" for key, value in truth.items())
    for noisy in (False, True):
        lam = np.where(sim.rippled, sim.wavelength_nm, np.nan)
        amp = np.where(sim.rippled, sim.amplitude_nm, np.nan)
        fl = np.where(sim.rippled, sim.lateral_force_max_nN, np.nan)
        errs = [NOISE * lam, NOISE * amp, NOISE * fl]
        if noisy:
            lam = lam * (1 + NOISE * rng.standard_normal(lam.shape))
            amp = amp * (1 + NOISE * rng.standard_normal(amp.shape))
            fl = fl * (1 + NOISE * rng.standard_normal(fl.shape))
        series = fitting.series_from_arrays(
            F_N_nN=F, v_um_s=v, wavelength_nm=lam, wavelength_err_nm=errs[0], amplitude_nm=amp,
            amplitude_err_nm=errs[1], lateral_force_max_nN=fl if with_force else None,
            lateral_force_max_err_nN=errs[2] if with_force else None)
        comments = [
            "SYNTHETIC DATA, NOT A MEASUREMENT: made by data/make_synthetic_series.py with rippljax.simulate",
            f"truth: {truth_text}; pile-up 1d; "
            + ("N = n_F F_N, N0 = u_F F_N" if "n_F_nm_s_per_nN" in truth else "N, N0 constant (one load)")
            + ("" if tau is None else "; viscoplastic rate exp(-e(x0)/tau) (docs/model.md section 8)"),
            f"Gamma per row: {', '.join(f'{g:.4f}' for g in Gamma)}",
        ] + ([] if tau is None else [
            f"v tau/sigma per row: {', '.join(f'{t:.4g}' for t in v * tau * 1e3 / sigma)}",
        ]) + [
            f"SmoothTracker, float64, lines of {L:.0f} sigma; errors = 3 % of the true value; "
            + (f"values with 3 % Gaussian noise (seed {seed})" if noisy else "values noise-free"),
            "empty wavelength = no ripples on the simulated line",
        ]
        path = HERE / f"{name}{'' if noisy else '_noisefree'}.csv"
        fitting.write_series(path, series, comments, force=force)
        print(f"wrote {path}", file=sys.stderr)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--force", action="store_true", help="overwrite existing files")
    p.add_argument("--only", choices=SERIES, help="make this series alone")
    args = p.parse_args()
    rng = np.random.default_rng(SEED)
    # one generator in this order, so the first two files stay what they were
    for name, truth, rows, with_force in (("synthetic_load_series", LOAD_TRUTH, LOAD_ROWS, False),
                                          ("synthetic_velocity_series", VELOCITY_TRUTH, VELOCITY_ROWS, True)):
        if args.only in (None, name):
            make(name, truth, rows, with_force, rng, args.force)
    if args.only in (None, "synthetic_viscoplastic_series"):
        # its own generator (seed 2016), so it does not depend on which series were made before it
        make("synthetic_viscoplastic_series", VISCOPLASTIC_TRUTH, VISCOPLASTIC_ROWS, True,
             np.random.default_rng(SEED + 1), args.force, seed=SEED + 1)


if __name__ == "__main__":
    main()
