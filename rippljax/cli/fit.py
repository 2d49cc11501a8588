"""``rippljax fit FILE.csv``: fit a measured series (schema in fitting/measurements.py).

Everything the user gives is checked before any computation (the file, the
``--fix`` values, the ``--plot`` path); the outputs are written only when the
whole fit succeeded. Exit codes: 0 done, 2 bad input (one line on stderr),
3 the optimiser did not converge (one line on stderr; ``--allow-unconverged``
prints the result anyway, flagged). Warnings of the numerical libraries are
collected into the result (``warnings`` in ``--json``), never printed as noise.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import os
import sys
import tempfile
import warnings

from fitting import MeasurementError, fit, read_series, simulator_check
from fitting.plot import plot_fit

from .common import InputError, check_output_path, fix_argument, flag_message, json_text, strict_json


#: the fit's parameters (fitting.fit) spelled as this command's flags
FIT_FLAGS = {"fix": "--fix", "pileup": "--pileup", "offset": "--offset-load", "method": "--method",
             "n_starts": "--starts", "tau": "--tau"}

#: Starting points of a fit, at most: each is optimised at once (vmap); 1000 already take minutes.
MAX_STARTS = 1000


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
                   help="optimiser: Levenberg-Marquardt (the fitting driver's, default), optimistix's "
                        "Levenberg-Marquardt, optax Adam or L-BFGS")
    p.add_argument("--starts", type=int, default=None,
                   help="number of starting points [12; with --tau free: 3 starts of τ]")
    p.add_argument("--tau", type=_tau_argument, default=None, metavar="S|free",
                   help="viscoplastic rate: hold τ at S seconds, or 'free' to fit it; the series then goes "
                        "through the simulator instead of the master curves (minutes; "
                        "docs/sections/viscoplastic.md) [none: the paper's constant rate]")
    p.add_argument("--simulate-check", action="store_true",
                   help="also simulate every row at the fitted parameters (one vmapped simulation) and report it")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="write data and model curves (like the paper's figure 5)")
    p.add_argument("--force", action="store_true", help="overwrite an existing --plot file")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--allow-unconverged", action="store_true",
                   help="print (and plot) a fit whose optimiser did not converge, flagged, with exit code 0; "
                        "without it such a fit exits 3 with one line saying so")


def _tau_argument(text):
    """--tau: 'free' or a positive number of seconds (the range is checked by the fit)."""
    if text.strip().lower() == "free":
        return "free"
    try:
        value = float(text)
    except ValueError:
        shown = text if len(text) <= 40 else text[:40] + "..."
        raise argparse.ArgumentTypeError(f"--tau: expected a number of seconds or 'free', got {shown!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"--tau: must be a positive number of seconds or 'free', got {text!r}")
    return value


def _fmt(value, err):
    if value is None:
        return "not identifiable"
    if err is None:
        return f"{value:.6g}"
    return f"{value:.6g} ± {err:.2g}"


#: exit code of a fit whose optimiser did not converge (without --allow-unconverged)
NOT_CONVERGED = 3


def _check_plot_path(path, force):
    """--plot: not a directory, not an existing file without --force, a writable directory, a known format."""
    check_output_path("--plot", path, force)
    if path is None:
        return
    from matplotlib.backend_bases import FigureCanvasBase

    suffix = os.path.splitext(path)[1].lower().lstrip(".")
    formats = FigureCanvasBase.get_supported_filetypes()
    if suffix not in formats:
        raise InputError(f"--plot: {path!r} needs a picture suffix ({', '.join('.' + f for f in sorted(formats))})")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.access(parent, os.W_OK):
        raise InputError(f"--plot: directory {parent!r} is not writable")


def _write_plot(result, series, path):
    """Draw into a temporary file beside ``path``, then move it there: ``path`` holds a whole plot or is untouched."""
    parent, name = os.path.split(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=os.path.splitext(name)[1], dir=parent)
    os.close(fd)
    try:
        plot_fit(result, series, tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


@contextlib.contextmanager
def _quiet_libraries(caught):
    """Collect Python warnings into ``caught`` (text, once each) and keep JAX's log warnings off stderr."""
    jax_log = logging.getLogger("jax")
    level = jax_log.level
    jax_log.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings(record=True) as records:
            warnings.simplefilter("always")
            try:
                yield
            finally:
                for w in records:
                    text = f"{w.category.__name__}: {w.message}"
                    if text not in caught:
                        caught.append(text)
    finally:
        jax_log.setLevel(level)


def _not_converged_line(result):
    o = result.optimiser
    return (f"fit: the optimiser did not converge (method {o['method']}, best of {o['starts']} starts: a "
            f"Gauss-Newton step would still lower chi2 by {o['predicted_chi2_decrease']:.3g}, "
            f"{o['starts_converged']} starts converged); try --method lm or more --starts, "
            "or pass --allow-unconverged to keep the result")


def run(args) -> int:
    _check_plot_path(args.plot, args.force)
    if args.starts is not None and not 1 <= args.starts <= MAX_STARTS:
        raise InputError(f"--starts: must be 1 to {MAX_STARTS}, got {args.starts}")
    if args.tau is not None and args.method != "lm":
        raise InputError(f"--method: a fit with --tau runs its own Levenberg-Marquardt through the simulator; "
                         f"drop --method {args.method}")
    try:
        series = read_series(args.file)
    except MeasurementError as error:
        raise InputError(str(error)) from None
    caught = []
    with _quiet_libraries(caught):
        try:
            result = fit(series, pileup=args.pileup, fix=list(args.fix), offset=args.offset_load, method=args.method,
                         n_starts=args.starts, progress=not args.quiet, tau=args.tau)
        except ValueError as error:
            raise InputError(flag_message(error, FIT_FLAGS | {"series": args.file})) from None
        if not result.converged and not args.allow_unconverged:
            sys.stderr.write(f"rippljax: error: {_not_converged_line(result)}\n")
            return NOT_CONVERGED
        out = result.to_json()
        if args.simulate_check:
            if not args.quiet:
                sys.stderr.write("fit: simulating every row at the fitted parameters (one vmapped simulation) ...\n")
            out["simulator_check"] = strict_json(simulator_check(result, series))
        if args.plot:
            _write_plot(result, series, args.plot)
    out["warnings"] = caught
    if not result.converged:
        sys.stderr.write("rippljax: warning: the optimiser did not converge; result kept (--allow-unconverged)\n")
    if args.json:
        print(json_text(out))
        return 0
    print(f"{os.path.basename(args.file)}: {result.model.replace('_', ' ')}, {series.n_rows} rows, pile-up {args.pileup}"
          + (f", {out['onset']['no_ripple_rows']} without ripples" if out["onset"]["no_ripple_rows"] else ""))
    for n in result.names:
        tag = " (fixed)" if n in result.fixed else ""
        print(f"  {n:18s} {_fmt(result.values[n], result.errors[n])}{tag}")
    for n, (value, err, unit) in result.derived.items():
        print(f"  {n:18s} {_fmt(value, err) if result.identifiable[n] else 'not identifiable'}  [{unit}]")
    print(f"  chi2/dof = {result.chi2:.4g}/{result.dof} = {result.chi2_dof:.4g}")
    o = result.optimiser
    print(f"  optimiser {o['method']}: {'converged' if o['converged'] else 'NOT CONVERGED'} "
          f"({o['iterations']} iterations, {o['starts_converged']}/{o['starts']} starts converged)")
    if not result.onset["respected"]:
        print(f"  onset not respected: the model puts the rows of lines {result.onset['mismatched_lines']} "
              f"on the other side of Gamma_c = {result.onset['Gamma_c']:.4g} than the data")
    if "tau_lower_bound_s" in out:
        print(f"  through the simulator: vτ/σ = {out['tau_over_transit_range'][0]:.3g} … "
              f"{out['tau_over_transit_range'][1]:.3g} over the rows")
        if not result.identifiable.get("indentation_tau_s", True) and out["tau_lower_bound_s"] is not None:
            print(f"  tau: the data do not tell it from infinity; tau > {out['tau_lower_bound_s']:.4g} s "
                  "(2-sigma lower bound); slower rows would pin it")
    bad = [n for n, ok in result.identifiable.items() if not ok and n not in ("indentation_tau_s", "v_c_um_s")]
    if bad:
        print(f"  not identifiable from these data: {', '.join(bad)} "
              "(only N0/k is: fix one, e.g. --fix k_N_m=2, or add lateral_force_max_nN)")
    if args.simulate_check:
        c = out["simulator_check"]
        print(f"  simulator check: chi2 = {c['chi2_simulated']:.4g} over {c['n_values']} values, "
              f"max |surrogate - simulator|/simulator = {c['max_relative_deviation_surrogate_vs_simulator']}")
    if caught:
        print(f"  numerical warnings: {len(caught)} (listed under 'warnings' in --json)")
    return 0
