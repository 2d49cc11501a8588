"""Command line: ``rippljax sweep``, ``rippljax critical``, ``rippljax regimes``."""

from __future__ import annotations

import contextlib
import math

import jax
import numpy as np

import rippljax as rj

from .. import distributed, regimes
from ..model.limits import MAX_SWEEP_POINTS, check_batch
from ..model.scene import validate_scene
from ..plotting import plot_sweeps
from ..sweeps import sweep
from .common import (InputError, add_scene_flags, check_output_path, finite_float, flag_message, int_flag, json_text,
                     observables_record, scene_and_solver, write_outputs)

#: --param name -> (Scene field, unit, figure-4 range around figure 3(a) used by ``--param all``)
SWEEP_PARAMS = {
    "N": ("N_nm_s", "nm/s", (50.0, 250.0)),
    "v": ("v_um_s", "µm/s", (4.0, 15.0)),
    "k": ("k_N_m", "N/m", (0.8, 3.0)),
}


def add_parser(sub):
    p = sub.add_parser("sweep", help="observables against N, v or k (the paper's figure 4)")
    add_scene_flags(p)
    p.add_argument("--param", choices=[*SWEEP_PARAMS, "all"], required=True,
                   help="swept parameter; 'all' runs the three panels of figure 4 over default ranges")
    p.add_argument("--from", dest="start", type=finite_float("--from"), help="first value (unit of --param)")
    p.add_argument("--to", dest="stop", type=finite_float("--to"), help="last value (unit of --param)")
    p.add_argument("--num", type=int_flag("--num"), default=64,
                   help=f"number of points, 2 to {MAX_SWEEP_POINTS} [64]")
    p.add_argument("--fixed-N0", action="store_true",
                   help="keep N0 fixed while N varies (default: N0/N fixed, as in the paper's figure 4(a))")
    p.add_argument("--chunk-size", type=int_flag("--chunk-size"), default=64, help="lines per compiled batch [64]")
    p.add_argument("--json", action="store_true", help="print a JSON list, one object per point")
    p.add_argument("--plot", metavar="FILE.png", help="write a figure 4-style plot")
    p.add_argument("--force", action="store_true", help="overwrite an existing --plot file")
    _add_process_flags(p)

    c = sub.add_parser("critical", help="numeric critical N, v or k beside the analytic criterion")
    add_scene_flags(c)
    c.add_argument("--param", choices=list(SWEEP_PARAMS), required=True, help="N (N0/N kept), v or k")
    c.add_argument("--rtol", type=finite_float("--rtol"), default=1e-3,
                   help=f"relative bracket width, {MIN_RTOL:g} to 0.5 [1e-3]")
    c.add_argument("--json", action="store_true", help="print one JSON object")

    r = sub.add_parser("regimes", help="critical Γ of ripples (Γ_c), bumps (Γ_b) and permanent stick (Γ_u)")
    law = r.add_mutually_exclusive_group()
    law.add_argument("--pileup", choices=["1d", "3d"], default="1d", help="pile-up law [1d]")
    law.add_argument("--alpha", type=finite_float("--alpha"), default=None, help="pile-up factor α")
    r.add_argument("--x64", action="store_true", help="compute in float64")
    r.add_argument("--json", action="store_true", help="print one JSON object")


#: The names of rippljax.distributed's arguments as the sweep's flags.
PROCESS_FLAGS = {"coordinator_address": "--coordinator", "num_processes": "--num-processes",
                 "process_id": "--process-id", "timeout_s": "--process-timeout"}


def _add_process_flags(p):
    group = p.add_argument_group("one sweep run by several processes (jax.distributed; docs/sections/sweeps.md)")
    group.add_argument("--coordinator", metavar="HOST:PORT",
                       help="process 0's address and a free port, the same in every process")
    group.add_argument("--num-processes", type=int_flag("--num-processes"), help="processes running this sweep")
    group.add_argument("--process-id", type=int_flag("--process-id"),
                       help="this process, 0 to --num-processes - 1; process 0 prints and writes the results")
    group.add_argument("--process-timeout", type=int_flag("--process-timeout"), default=distributed.DEFAULT_TIMEOUT_S,
                       help=f"seconds to wait for the other processes before failing [{distributed.DEFAULT_TIMEOUT_S}]")


def _process_group(args):
    """(coordinator, processes, this process) when the sweep is shared by processes, else None; checked."""
    given = (args.coordinator, args.num_processes, args.process_id)
    if all(value is None for value in given):
        return None
    if any(value is None for value in given):
        raise InputError("--coordinator, --num-processes, --process-id: give all three to share the sweep")
    try:
        distributed.check_arguments(*given, args.process_timeout)
    except ValueError as error:
        raise InputError(flag_message(error, PROCESS_FLAGS)) from None
    return given


def run(args) -> int:
    if getattr(args, "x64", False):
        jax.config.update("jax_enable_x64", True)
    return {"sweep": _sweep, "critical": _critical, "regimes": _regimes_command}[args.command](args)


def _base(args):
    scene, solver, layout, _, _ = scene_and_solver(args)
    return scene, solver, layout


def _needs_positive_N(args, param):
    """--param N with N0/N kept takes the ratio from --N0/--N: --N must be positive."""
    if param == "N" and not getattr(args, "fixed_N0", False) and not args.N > 0:
        raise InputError(f"--N: must be positive for --param N (N0 follows N at the ratio --N0/--N), got {args.N:g}; "
                         "give a positive --N" + (" or --fixed-N0" if args.command == "sweep" else ""))


def _check_points(args, scene, param, values):
    """Every point of the sweep is a valid scene: its ends are (Γ and Nσ/v are monotone along the axis)."""
    field = SWEEP_PARAMS[param][0]
    ratio = float(scene.N0_J_s) / float(scene.N_nm_s) if param == "N" and not args.fixed_N0 else None
    for flag, value in (("--from", values[0]), ("--to", values[-1])):
        changes = {field: float(value)} | ({"N0_J_s": float(value) * ratio} if ratio is not None else {})
        try:
            validate_scene(scene.replace(**changes))
        except ValueError as error:
            flag = flag if args.param != "all" else f"--param all ({param} = {value:g})"
            raise InputError(f"{flag}: at {param} = {value:g}, {flag_message(error)}") from None


def _values(args, param):
    if args.param == "all":
        if args.start is not None or args.stop is not None:
            raise InputError("--from/--to: not used with --param all (it runs figure 4's ranges)")
        start, stop = SWEEP_PARAMS[param][2]
    else:
        if args.start is None or args.stop is None:
            raise InputError(f"--from/--to: give the range of --param {param} ({SWEEP_PARAMS[param][1]})")
        start, stop = args.start, args.stop
    positive = param != "N"
    for flag, value in (("--from", start), ("--to", stop)):
        if not np.isfinite(value) or value < 0 or (positive and value == 0):
            raise InputError(f"{flag}: {param} must be {'positive' if positive else 'non-negative'}, got {value}")
    return np.linspace(start, stop, args.num)


def _transition(x, rippled):
    """Midpoints between neighbouring sweep points where ``rippled`` changes."""
    return [0.5 * (x[i] + x[i + 1]) for i in range(len(x) - 1) if rippled[i] != rippled[i + 1]]


def _sweep(args):
    if not 2 <= args.num <= MAX_SWEEP_POINTS:
        raise InputError(f"--num: 2 to {MAX_SWEEP_POINTS} points, got {args.num}")
    if args.chunk_size < 1:
        raise InputError(f"--chunk-size: must be >= 1, got {args.chunk_size}")
    if args.fixed_N0 and args.param not in ("N", "all"):
        raise InputError(f"--fixed-N0: applies to --param N (or all), not to --param {args.param}")
    group = _process_group(args)
    lead = group is None or group[2] == 0  # only process 0 writes: the others' --plot is not checked
    if lead:
        check_output_path("--plot", args.plot, args.force)
    scene, solver, layout = _base(args)
    params = list(SWEEP_PARAMS) if args.param == "all" else [args.param]
    axes, lines = {}, 0
    for param in params:  # every point checked, and the whole sweep's size, before anything is compiled
        _needs_positive_N(args, param)
        x = _values(args, param)
        _check_points(args, scene, param, x)
        axes[param] = x
        lines += 1 if param == "N" and args.fixed_N0 else len(x)  # N0 fixed: Γ does not change with N
    try:
        check_batch(layout, lines, args.chunk_size, where="--num")
    except ValueError as error:
        raise InputError(flag_message(error)) from None
    if group is not None:  # last: every input is checked before this process joins the others
        try:
            distributed.start(*group, timeout_s=args.process_timeout)
        except ValueError as error:
            raise InputError(flag_message(error, PROCESS_FLAGS)) from None
    criterion_gamma = regimes.criterion_gamma(float(scene.alpha))
    records, panels = [], []
    for param in params:
        field, unit, _ = SWEEP_PARAMS[param]
        x = axes[param]
        with contextlib.nullcontext() if group is None else distributed.native_stdout_to_stderr():
            result = sweep(scene, {field: x}, solver=solver, scale_N0_with_N=not args.fixed_N0,
                           chunk_size=args.chunk_size)
        obs = result.observables
        for i in range(len(x)):
            inputs = {name: float(result.params[name][i]) for name in ("N_nm_s", "N0_J_s", "k_N_m", "v_um_s", "sigma_nm")}
            if scene.indentation_tau_s is not None:
                tau = float(result.params["indentation_tau_s"][i])
                inputs |= {"indentation_tau_s": tau, "tau_over_transit": tau * inputs["v_um_s"] * 1e3 / inputs["sigma_nm"]}
            inputs |= {"length_um": args.length, "pileup": scene.pileup, "alpha": float(scene.alpha),
                       "solver": args.solver, "swept": field}
            point = type(obs)(*(None if f is None else np.asarray(f)[i] for f in obs))
            records.append(observables_record(point, inputs))
        criterion = _criterion_value(scene, param, criterion_gamma, args.fixed_N0)
        panels.append({"param": param, "field": field, "unit": unit, "x": x, "observables": obs,
                       "numeric": _transition(x, np.asarray(obs.rippled)), "criterion": criterion})
    if not lead:
        return 0
    write_outputs([("--plot", args.plot, lambda path: plot_sweeps(panels, path))])
    if args.json:
        print(json_text(records))
    else:
        for panel in panels:
            marks = ", ".join(f"{c:.4g}" for c in panel["numeric"]) or "none in range"
            crit = "—" if panel["criterion"] is None else f"{panel['criterion']:.4g}"
            print(f"{panel['param']} ({panel['unit']}): ripples change at {marks}; criterion {crit}")
    return 0


def _criterion_value(scene, param, Gamma_crit, fixed_N0):
    if float(scene.Gamma) <= 0 or (param == "N" and fixed_N0):
        return None  # with N0 fixed, Γ does not depend on N
    return regimes.param_at_gamma(scene, param, Gamma_crit)


MIN_RTOL = regimes.MIN_RTOL
#: Lines the bisection of regimes.critical_gamma runs: 2 ends, then `batch` per round, each
#: round cutting the bracket (0.2, 1.6) to 1/(batch + 1) of its width (more when the top does not ripple
#: and the bracket is searched from below).
CRITICAL_BATCH = 8


def _critical_lines(rtol: float) -> int:
    rounds = max(0, math.ceil(math.log(1.4 / (0.2 * rtol)) / math.log(CRITICAL_BATCH + 1)))
    return 2 + CRITICAL_BATCH * rounds


def _critical(args):
    if not (MIN_RTOL <= args.rtol < 0.5):
        raise InputError(f"--rtol: must lie in [{MIN_RTOL:g}, 0.5), got {args.rtol}")
    _needs_positive_N(args, args.param)
    scene, solver, layout = _base(args)
    if float(scene.N0_J_s) <= 0:
        raise InputError("--N0: must be positive for a critical value (Γ = 0 never ripples)")
    try:
        check_batch(layout, _critical_lines(args.rtol), CRITICAL_BATCH, where="--length")
    except ValueError as error:
        raise InputError(f"{flag_message(error)} (or a larger --rtol)") from None
    try:
        value = regimes.critical_value(scene, args.param, solver=solver, rtol=args.rtol, batch=CRITICAL_BATCH)
    except ValueError as error:
        raise InputError(flag_message(error)) from None
    out = {
        "param": value.param,
        "numeric": value.numeric,
        "criterion": value.criterion,
        "unit": value.unit,
        "numeric_bracket": list(value.numeric_bracket),
        "rtol": value.rtol,
        "Gamma_c": value.Gamma_c,
        "Gamma_c_criterion": value.Gamma_c_criterion,
        "definition": "numeric: smallest ripple-forming Γ (>= 2 slips in the steady part) on this line, mapped "
                      "to the parameter with the others fixed (N0/N kept for N); criterion: Γ = 1/S''(0)",
    }
    if args.json:
        print(json_text(out))
    else:
        print(f"{value.param}_c = {value.numeric:.4g} {value.unit} (numeric, ±{value.rtol:g} relative); "
              f"criterion k < 1.406·N0/(σv) gives {value.criterion:.4g} {value.unit}")
    return 0


def _regimes_command(args):
    if args.alpha is not None and not (0 <= args.alpha < 1):
        raise InputError(f"--alpha: must lie in [0, 1), got {args.alpha}")
    scene = rj.make_scene(pileup=args.pileup if args.alpha is None else "custom", alpha=args.alpha)
    b = regimes.regime_bounds(scene, progress=True)
    out = {
        "pileup": scene.pileup,
        "alpha": b.alpha,
        "Gamma_c": b.Gamma_c,
        "Gamma_u": b.Gamma_u,
        "Gamma_u_err": b.Gamma_u_err,
        "Gamma_b": b.Gamma_b,
        "Gamma_c_criterion": b.Gamma_c_criterion,
        "trace_width_over_sigma": b.trace_width_over_sigma,
        "definitions": {
            "Gamma_c": f"smallest Γ with >= 2 slips in the steady part of a {regimes.REGIME_LINE:g}σ line",
            "Gamma_b": "ripples -> bumps: λ equals one stick trace's width (|S| > 1 % of its peak)",
            "Gamma_u": "permanent stick, infinite line: pole of λ = C(Γ_u − Γ)^-p fitted to lines of up to "
                       f"{regimes.UPPER_EDGE_LINE:g}σ near the edge",
        },
    }
    if args.json:
        print(json_text(out))
    else:
        print(f"Γ_c = {b.Gamma_c:.4f} (criterion {b.Gamma_c_criterion:.4f}), Γ_b = {b.Gamma_b:.4f}, "
              f"Γ_u = {b.Gamma_u:.4f} ± {b.Gamma_u_err:.4f}")
    return 0
