"""Benchmark: fit a 10-row series on this machine (first call with compile, warm median), every optimiser.

    python benchmarks/bench_fit.py            # both series, every optimiser
    python benchmarks/bench_fit.py --quick    # the velocity series, lm and adam, one warm call

Series: data/synthetic_velocity_series.csv (one load, 10 velocities, λ, A, F_L,max,
3 % noise; nothing fixed) and data/synthetic_load_series.csv (10 loads, λ and A,
k fixed). 12 starts each. Baseline beside it, in the same run: one forward
evaluation of the same 10 rows through the simulator itself
(``fitting.simulate_series``: one batch through ``rippljax.batch.run_lines``,
float32), which a fit through the simulator would need tens to hundreds of times
(plus gradients). Writes benchmarks/results/fit.json and fit.md (table ``fit``).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

import benchlib
import fitting
from fitting.simulator import line_length_over_sigma, simulate_series

DATA = Path(__file__).resolve().parent.parent / "data"
CASES = [("synthetic_velocity_series.csv", {}), ("synthetic_load_series.csv", {"k_N_m": 3.0})]
METHODS = ("lm", "optimistix", "lbfgs", "adam")


def time_fit(series, fix, method, warm_calls):
    t0 = time.perf_counter()
    r = fitting.fit(series, fix=fix, method=method)
    first = time.perf_counter() - t0
    warm = []
    for _ in range(warm_calls):
        t0 = time.perf_counter()
        r = fitting.fit(series, fix=fix, method=method)
        warm.append(time.perf_counter() - t0)
    return r, first, warm


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="one series, two optimisers, one warm call")
    parser.add_argument("--output-dir", type=Path, default=benchlib.RESULTS, help="[benchmarks/results]")
    args = parser.parse_args(argv)
    cases = CASES[:1] if args.quick else CASES
    methods = ("lm", "adam") if args.quick else METHODS
    warm_calls = 1 if args.quick else 3
    machine = benchlib.machine_info()

    fits = []
    for name, fix in cases:
        series = fitting.read_series(DATA / name)
        for method in methods:
            r, first, warm = time_fit(series, fix, method, warm_calls)
            o = r.optimiser
            fits.append({"series": name, "fix": fix, "method": method, "iterations": o["iterations"],
                         "starts": o["starts"], "first_s": first, "warm_s": warm,
                         "warm_median_s": statistics.median(warm), "chi2": float(r.chi2), "dof": int(r.dof),
                         "converged": bool(o["converged"]),
                         "predicted_chi2_decrease": float(o["predicted_chi2_decrease"])})
            print(f"{name} {method}: first {first:.2f} s, warm {statistics.median(warm):.3f} s, chi2 {r.chi2:.4f}",
                  flush=True)

    # baseline: one pass of the simulator itself over the velocity series' rows, at the fitted values
    series = fitting.read_series(DATA / "synthetic_velocity_series.csv")
    r = fitting.fit(series)
    p = r.raw_values
    L = line_length_over_sigma(np.where(r.rows["rippled_model"], r.rows["wavelength_model_nm"] / p["sigma_nm"], np.nan))
    n = series.n_rows
    sim_args = (np.full(n, p["N_nm_s"]), np.full(n, p["N0_J_s"]), np.full(n, p["k_N_m"]), p["sigma_nm"], series.v_um_s)
    sim_first, sim_median, sim_warm = benchlib.first_and_warm(
        lambda: simulate_series(*sim_args, length_over_sigma=L), 1 if args.quick else 2)
    baseline = {"rows": n, "length_over_sigma": L, "first_s": sim_first, "warm_s": sim_warm,
                "warm_median_s": sim_median}

    header = ("series (10 rows)", "fixed", "optimiser", "iterations (best start)", "first fit incl. compile (s)",
              f"warm fit, median of {warm_calls} (s)", "final χ²", "dof", "converged (predicted χ² decrease)")
    rows = []
    for f in fits:
        fixed = ", ".join(f"{k}={v:g}" for k, v in f["fix"].items()) or "—"
        rows.append((f["series"], fixed, f["method"], f["iterations"], f"{f['first_s']:.2f}",
                     f"{f['warm_median_s']:.3f}", f"{f['chi2']:.4f}", f["dof"],
                     f"{'yes' if f['converged'] else 'no'} ({f['predicted_chi2_decrease']:.1e})"))
    rows.append((f"baseline: one simulator pass over the velocity series' {n} rows ({L:.0f} σ lines, float32)",
                 "", "", "", f"{baseline['first_s']:.2f}", f"{baseline['warm_median_s']:.2f}", "", "", ""))
    what = ("`fitting.fit` on the SYNTHETIC 10-row series in data/, 12 starts, float64; first call including "
            "compilation, then warm calls; one pass of the simulator itself over the rows beside it. Measured by")
    tables = {"fit": benchlib.caption("bench_fit.py", machine, args.quick, what) + "\n\n"
              + benchlib.markdown_table(header, rows)}
    print()
    print(tables["fit"])
    benchlib.write_results("fit", title="Fitting a 10-row series (benchmarks/bench_fit.py)", tables=tables,
                           data={"fits": fits, "simulator_baseline": baseline}, machine=machine, quick=args.quick,
                           out_dir=args.output_dir)


if __name__ == "__main__":
    main()
