"""``rippljax fit FILE.csv``: fit a measured series (schema in fitting/measurements.py)."""

from __future__ import annotations

import json
import os
import sys

from fitting import MeasurementError, fit, read_series, simulator_check
from fitting.plot import plot_fit

from .common import InputError, check_output_path, fix_argument


def add_parser(subparsers):
    p = subparsers.add_parser(
        "fit",
        help="fit N, N0/k, k, sigma (or the load laws) to a measured series of wavelengths and amplitudes",
        description="Fit a series of measured ripple wavelengths and amplitudes (CSV with unit-carrying headers: "
                    "F_N_nN,v_um_s,wavelength_nm,wavelength_err_nm,amplitude_nm,amplitude_err_nm"
                    "[,lateral_force_max_nN,lateral_force_max_err_nN]) with the simulator's master curves.",
    )
    p.add_argument("file", metavar="FILE.csv", help="measurement file")
    p.add_argument("--fix", action="append", type=fix_argument, default=[], metavar="NAME=VALUE",
                   help="hold a parameter at a value in its unit (k_N_m=2, sigma_nm=50, N0_J_s=..., or k=2)")
    p.add_argument("--pileup", choices=["1d", "3d"], default="1d", help="pile-up law of the model [1d]")
    p.add_argument("--offset-load", action="store_true",
                   help="load series: fit an offset load F_0 (N = n_F (F_N - F_0), N0 = u_F (F_N - F_0))")
    p.add_argument("--method", choices=["lm", "optimistix", "adam", "lbfgs"], default="lm",
                   help="optimiser: Levenberg-Marquardt (own, default), optimistix LM, optax Adam or L-BFGS")
    p.add_argument("--starts", type=int, default=12, help="number of starting points [12]")
    p.add_argument("--simulate-check", action="store_true",
                   help="also simulate every row at the fitted parameters (one vmapped simulation) and report it")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="write data and model curves (like the paper's figure 5)")
    p.add_argument("--force", action="store_true", help="overwrite an existing --plot file")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _fmt(value, err):
    if value is None:
        return "not identifiable"
    if err is None:
        return f"{value:.6g}"
    return f"{value:.6g} ± {err:.2g}"


def run(args) -> int:
    check_output_path("--plot", args.plot, args.force)
    if args.starts < 1:
        raise InputError(f"--starts: must be >= 1, got {args.starts}")
    try:
        series = read_series(args.file)
    except MeasurementError as error:
        raise InputError(str(error)) from None
    fixes = {}
    for name, value in args.fix:
        if name in fixes:
            raise InputError(f"--fix: {name} given twice")
        fixes[name] = value
    result = fit(series, pileup=args.pileup, fix=fixes, offset=args.offset_load, method=args.method,
                 n_starts=args.starts, progress=not args.quiet)
    out = result.to_json()
    if args.simulate_check:
        if not args.quiet:
            sys.stderr.write("fit: simulating every row at the fitted parameters (one vmapped simulation) ...\n")
        out["simulator_check"] = simulator_check(result, series)
    if args.plot:
        plot_fit(result, series, args.plot)
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{os.path.basename(args.file)}: {result.model.replace('_', ' ')}, {series.n_rows} rows, pile-up {args.pileup}")
    for n in result.names:
        tag = " (fixed)" if n in result.fixed else ""
        print(f"  {n:18s} {_fmt(result.values[n], result.errors[n])}{tag}")
    for n, (value, err, unit) in result.derived.items():
        print(f"  {n:18s} {_fmt(value, err) if result.identifiable[n] else 'not identifiable'}  [{unit}]")
    print(f"  chi2/dof = {result.chi2:.4g}/{result.dof} = {result.chi2_dof:.4g}")
    bad = [n for n, ok in result.identifiable.items() if not ok]
    if bad:
        print(f"  not identifiable from these data: {', '.join(bad)} "
              "(only N0/k is: fix one, e.g. --fix k_N_m=2, or add lateral_force_max_nN)")
    if args.simulate_check:
        c = out["simulator_check"]
        print(f"  simulator check: chi2 = {c['chi2_simulated']:.4g} over {c['n_values']} values, "
              f"max |surrogate - simulator|/simulator = {c['max_relative_deviation_surrogate_vs_simulator']}")
    return 0
