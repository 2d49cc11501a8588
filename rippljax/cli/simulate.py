"""``rippljax simulate``: one line, its observables as text or JSON, a figure-3 plot, the profile as CSV."""

from __future__ import annotations

import json
import statistics
import time

import jax
import numpy as np

import rippljax as rj

from ..plotting import plot_line
from ..regimes import ONSET_BAND, THRESHOLD_TRACKER
from ..simulation import ended_short_message
from .common import (MAX_NODES, InputError, add_scene_flags, check_output_path, observables_record, scene_and_solver,
                     steps_set_by_hand)


def add_parser(sub):
    sim = sub.add_parser("simulate", help="simulate one scan line (defaults: the paper's figure 3(a))")
    add_scene_flags(sim)
    sim.add_argument("--json", action="store_true", help="print the observables as one JSON object")
    sim.add_argument("--plot", metavar="FILE.png", help="write a figure 3-style plot")
    sim.add_argument("--csv", metavar="FILE", help="write the profile x_nm,height_nm")
    sim.add_argument("--repeat", type=int, default=0, metavar="R", help="run R more times and report timings")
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


def _onset_refinement(args, scene):
    """What ``simulate`` needs to re-run a line near the onset of slips, or None (resolution set by hand)."""
    if steps_set_by_hand(args) or args.accuracy not in (None, "default"):
        return None
    layout = rj.layout_for(scene.length_over_sigma, THRESHOLD_TRACKER)
    if layout.n_nodes > MAX_NODES:
        return None
    criterion = 1.0 / rj.kernel_curvature_at_centre(float(scene.alpha))  # the criterion Γ = 1/S''(0)
    sigma = float(scene.sigma_nm)
    return {"line": _line_program(THRESHOLD_TRACKER, layout), "band": (ONSET_BAND[0] * criterion, ONSET_BAND[1] * criterion),
            "grid_nm": THRESHOLD_TRACKER.grid_step * sigma, "step_nm": THRESHOLD_TRACKER.support_step * sigma}


def _simulate_command(args):
    if args.repeat < 0:
        raise InputError(f"--repeat: must be >= 0, got {args.repeat}")
    check_output_path("--plot", args.plot, args.force)
    check_output_path("--csv", args.csv, args.force)
    if args.x64:
        jax.config.update("jax_enable_x64", True)
    scene, solver, layout, grid_nm, step_nm = scene_and_solver(args, record=args.plot is not None)

    line = _line_program(solver, layout)

    def run():
        sim, obs = line(scene)
        jax.block_until_ready(obs)
        return sim, obs

    refine = _onset_refinement(args, scene)

    def run_refined():
        """The line, and again at the onset tracker's step if it ended without ripples near the onset."""
        sim, obs = run()
        if refine is not None and not bool(obs.rippled) and refine["band"][0] <= float(obs.Gamma) <= refine["band"][1]:
            sim, obs = refine["line"](scene)
            jax.block_until_ready(obs)
            return sim, obs, True
        return sim, obs, False

    t0 = time.perf_counter()
    sim, obs, refined = run_refined()
    first = time.perf_counter() - t0
    if not bool(sim.complete):
        raise InputError(f"--length: {ended_short_message(f'the {args.length:g} µm line')}")
    warm = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        run_refined()
        warm.append(time.perf_counter() - t0)

    inputs = {"N_nm_s": args.N, "N0_J_s": args.N0, "k_N_m": args.k, "v_um_s": args.v, "sigma_nm": args.sigma}
    if refined:
        grid_nm, step_nm = refine["grid_nm"], refine["step_nm"]
    result = observables_record(obs, inputs | _run_settings(args, scene, grid_nm, step_nm))
    if refine is not None:
        result["onset_refined"] = refined
    rippled = result["rippled"]
    if args.repeat:
        result["timing"] = {"first_s": first, "warm_median_s": statistics.median(warm), "repeats": args.repeat}
    if args.csv:
        data = np.column_stack([np.asarray(sim.x_nm, float), np.asarray(sim.height_nm, float)])
        np.savetxt(args.csv, data, delimiter=",", header="x_nm,height_nm", comments="", fmt="%.9g")
    if args.plot:
        plot_line(sim, obs, args.plot)
    if args.json:
        print(json.dumps(result))
    else:
        lam = f"{result['wavelength_nm']:.2f} nm" if rippled else "none (no ripples)"
        print(f"Gamma = {result['Gamma']:.4f}  wavelength = {lam}  amplitude = {result['amplitude_nm']:.4f} nm  "
              f"max height = {result['max_height_nm']:.4f} nm  slips = {result['n_slips']}")
        if args.repeat:
            print(f"first run {first:.3f} s (with compile), warm median {result['timing']['warm_median_s'] * 1e3:.1f} ms")
    return 0


