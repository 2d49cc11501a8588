"""Benchmark: fit a 10-row series on this machine (first call with compile, warm median), every optimiser.

    python benchmarks/bench_fit.py

Series: data/synthetic_velocity_series.csv (one load, 10 velocities, λ, A, F_L,max,
3 % noise; nothing fixed) and data/synthetic_load_series.csv (10 loads, λ and A,
k fixed). 12 starts each. Baseline beside it: one forward evaluation of the same
10 rows through the simulator itself (one vmapped rippljax.simulate, float32),
which a fit through the simulator would need tens to hundreds of times (plus gradients).
Prints a Markdown table.
"""

from __future__ import annotations

import pathlib
import statistics
import time

import numpy as np

import fitting
from fitting.simulator import line_length_over_sigma, simulate_series

DATA = pathlib.Path(__file__).resolve().parent.parent / "data"
CASES = [("synthetic_velocity_series.csv", {}), ("synthetic_load_series.csv", {"k_N_m": 3.0})]
METHODS = ("lm", "optimistix", "lbfgs", "adam")
WARM = 3


def main():
    rows = []
    for name, fix in CASES:
        series = fitting.read_series(DATA / name)
        for method in METHODS:
            t0 = time.perf_counter()
            r = fitting.fit(series, fix=fix, method=method)
            first = time.perf_counter() - t0
            warm = []
            for _ in range(WARM):
                t0 = time.perf_counter()
                r = fitting.fit(series, fix=fix, method=method)
                warm.append(time.perf_counter() - t0)
            rows.append((name, fix, method, r.optimiser["iterations"], first, statistics.median(warm), r.chi2, r.dof))
            print(f"{name} {method}: first {first:.2f} s, warm {statistics.median(warm):.3f} s, chi2 {r.chi2:.4f}", flush=True)
    series = fitting.read_series(DATA / "synthetic_velocity_series.csv")
    r = fitting.fit(series)
    p = r.raw_values
    L = line_length_over_sigma(np.where(r.rows["rippled_model"], r.rows["wavelength_model_nm"] / p["sigma_nm"], np.nan))
    n = series.n_rows
    args = (np.full(n, p["N_nm_s"]), np.full(n, p["N0_J_s"]), np.full(n, p["k_N_m"]), p["sigma_nm"], series.v_um_s)
    t0 = time.perf_counter()
    simulate_series(*args, length_over_sigma=L)
    sim_first = time.perf_counter() - t0
    sim_warm = []
    for _ in range(2):
        t0 = time.perf_counter()
        simulate_series(*args, length_over_sigma=L)
        sim_warm.append(time.perf_counter() - t0)

    print()
    print("| series (10 rows) | fixed | optimiser | iterations (best start) | first fit incl. compile (s) | warm fit, median of 3 (s) | final χ² | dof |")
    print("|---|---|---|---|---|---|---|---|")
    for name, fix, method, it, first, warm, chi2, dof in rows:
        fixed = ", ".join(f"{k}={v:g}" for k, v in fix.items()) or "—"
        print(f"| {name} | {fixed} | {method} | {it} | {first:.2f} | {warm:.3f} | {chi2:.4f} | {dof} |")
    print(f"| baseline: one simulator pass over the 10 rows (vmap, {L:.0f} σ lines, float32) | | | | {sim_first:.2f} | {statistics.median(sim_warm):.2f} | | |")


if __name__ == "__main__":
    main()
