"""``rippljax simulate``: one line, its observables as text or JSON, a figure-3 plot, the profile as CSV."""

from __future__ import annotations

import statistics
import time

import jax
import numpy as np

import rippljax as rj

from ..plotting import plot_line
from ..model.limits import MAX_REPEAT
from ..simulation import ended_short_message
from .common import (InputError, add_scene_flags, check_distinct_outputs, check_output_path, int_flag, json_text,
                     observables_record, scene_and_solver, tau_inputs, write_outputs)


def add_parser(sub):
    sim = sub.add_parser("simulate", help="simulate one scan line (defaults: the paper's figure 3(a))")
    add_scene_flags(sim)
    sim.add_argument("--json", action="store_true", help="print the observables as one JSON object")
    sim.add_argument("--plot", metavar="FILE.png", help="write a figure 3-style plot")
    sim.add_argument("--csv", metavar="FILE", help="write the profile x_nm,height_nm")
    sim.add_argument("--repeat", type=int_flag("--repeat"), default=0, metavar="R",
                     help=f"run R more times and report timings (0 to {MAX_REPEAT})")
    sim.add_argument("--force", action="store_true", help="overwrite existing --plot/--csv files")


def run(args) -> int:
    return _simulate_command(args)


def _run_settings(args, scene, grid_nm, step_nm) -> dict:
    return {
        "length_um": args.length, "pileup": scene.pileup, "alpha": float(scene.alpha), "solver": args.solver,
        "grid_step_nm": grid_nm, "support_step_nm": step_nm, "x64": bool(args.x64),
        "accuracy": args.accuracy or "default",
    } | ({"damping_N_s_m": args.damping, "mass_kg": args.mass} if args.solver == "dynamic" else {})


def _line_program(solver, layout):
    """One line and its observables, as one jitted program (the completeness check comes after)."""

    def line(scene):
        sim = rj.simulate(scene, solver, layout=layout, throw=False)
        return sim, rj.observables(sim)

    return jax.jit(line)


def _simulate_command(args):
    if not 0 <= args.repeat <= MAX_REPEAT:
        raise InputError(f"--repeat: must be 0 to {MAX_REPEAT}, got {args.repeat}")
    check_output_path("--plot", args.plot, args.force)
    check_output_path("--csv", args.csv, args.force, figure=False)
    check_distinct_outputs(("--csv", args.csv), ("--plot", args.plot))
    if args.x64:
        jax.config.update("jax_enable_x64", True)
    scene, solver, layout, grid_nm, step_nm = scene_and_solver(args, record=args.plot is not None)

    line = _line_program(solver, layout)

    def run():
        sim, obs = line(scene)
        jax.block_until_ready(obs)
        return sim, obs

    t0 = time.perf_counter()
    try:
        sim, obs = run()
    except Exception as error:  # noqa: BLE001 - diffrax's step budget, raised from inside the compiled line
        if "maximum number of solver steps" not in str(error):
            raise
        remedy = ("a larger --damping" if args.mass is None else "a larger --mass, a smaller --damping")
        raise InputError(f"--damping/--mass: the dynamic tip's ODE needed more than {solver.max_ode_steps} steps in "
                         f"a support step (too stiff here: the pit's curvature grows with Γ); use {remedy} or a "
                         "smaller --support-step") from None
    first = time.perf_counter() - t0
    if not bool(sim.complete):
        raise InputError(f"--length: {ended_short_message(f'the {args.length:g} µm line')}")
    warm = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        run()
        warm.append(time.perf_counter() - t0)

    inputs = {"N_nm_s": args.N, "N0_J_s": args.N0, "k_N_m": args.k, "v_um_s": args.v, "sigma_nm": args.sigma}
    inputs |= tau_inputs(scene)
    result = observables_record(obs, inputs | _run_settings(args, scene, grid_nm, step_nm))
    rippled = result["rippled"]
    if args.repeat:
        result["timing"] = {"first_s": first, "warm_median_s": statistics.median(warm), "repeats": args.repeat}
    for key in ("amplitude_nm", "max_height_nm", "Gamma"):
        if result[key] is None:
            raise InputError(f"--N/--N0/--k/--v/--sigma: the line's {key} came out non-finite at these inputs; "
                             "nothing was written")
    data = np.column_stack([np.asarray(sim.x_nm, float), np.asarray(sim.height_nm, float)])
    if args.csv and not np.all(np.isfinite(data)):
        raise InputError("--csv: the profile holds non-finite values at these inputs; nothing was written")

    def write_csv(path):
        np.savetxt(path, data, delimiter=",", header="x_nm,height_nm", comments="", fmt="%.9g")

    # computed first, written last: both files or neither, each through a temporary file
    write_outputs([("--csv", args.csv, write_csv), ("--plot", args.plot, lambda path: plot_line(sim, obs, path))])
    if args.json:
        print(json_text(result))
    else:
        lam = f"{result['wavelength_nm']:.2f} nm" if rippled else "none (no ripples)"
        print(f"Gamma = {result['Gamma']:.4f}  wavelength = {lam}  amplitude = {result['amplitude_nm']:.4f} nm  "
              f"max height = {result['max_height_nm']:.4f} nm  slips = {result['n_slips']}")
        if args.repeat:
            print(f"first run {first:.3f} s (with compile), warm median {result['timing']['warm_median_s'] * 1e3:.1f} ms")
    return 0


