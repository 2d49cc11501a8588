"""What every command shares: the parser that exits with code 2, the scene flags, input and output checks.

Bad input raises :class:`InputError` (or the library's ``ValueError``); ``main``
turns either into exit code 2 and one line on stderr naming the flag.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import rippljax as rj

from ..presets import ACCURACY_PRESETS, DYNAMIC_ACCURACY_PRESETS
from ..simulation import MIN_LENGTH_OVER_SIGMA

#: Coarsest resolutions accepted, in units of σ: beyond them the kernel (width σ)
#: is not resolved and λ, A are off by more than a few per cent.
MAX_GRID_STEP = 0.4
MAX_SUPPORT_STEP = 0.2
#: Largest grid accepted (nodes): a line of 2e6 nodes is 16 MB per field.
MAX_NODES = 2_000_000


class InputError(Exception):
    """A user input that cannot be simulated; the message names the parameter."""


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit code 2, no usage dump
        sys.stderr.write(f"rippljax: error: {message}\n")
        sys.exit(2)


def finite_float(name):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: expected a number, got {text!r}") from None
        return value

    return parse


def add_scene_flags(p):
    p.add_argument("--N", type=finite_float("--N"), default=100.0, help="indentation rate N (nm/s) [100]")
    p.add_argument("--N0", type=finite_float("--N0"), default=0.6e-12, help="potential growth rate N0 (J/s) [0.6e-12]")
    p.add_argument("--k", type=finite_float("--k"), default=2.0, help="lateral stiffness k (N/m) [2]")
    p.add_argument("--v", type=finite_float("--v"), default=10.0, help="scan velocity v (µm/s) [10]")
    p.add_argument("--sigma", type=finite_float("--sigma"), default=50.0, help="tip half-width σ (nm) [50]")
    p.add_argument("--length", type=finite_float("--length"), default=10.0, help="line length (µm) [10]")
    law = p.add_mutually_exclusive_group()
    law.add_argument("--pileup", choices=["1d", "3d"], default="1d", help="pile-up law: 1d (α = 1/2) or 3d (eq. 4)")
    law.add_argument("--alpha", type=finite_float("--alpha"), default=None, help="pile-up factor α (dimensionless)")
    p.add_argument("--solver", choices=["smooth", "quasistatic", "dynamic"], default="smooth",
                   help="tip model: smooth or quasistatic tracker, or dynamic (diffrax; needs --damping) [smooth]")
    p.add_argument("--damping", type=finite_float("--damping"), default=None,
                   help="dynamic tip: damping γ (N·s/m); dimensionless ε = γv/(kσ)")
    p.add_argument("--mass", type=finite_float("--mass"), default=None,
                   help="dynamic tip: effective mass m (kg); omitted: overdamped")
    p.add_argument("--grid-step", type=finite_float("--grid-step"), default=None,
                   help="grid spacing (nm) [σ/5 smooth, σ/25 quasistatic and dynamic]")
    p.add_argument("--support-step", type=finite_float("--support-step"), default=None,
                   help="support step per time step (nm) [σ/5 smooth, σ/50 dynamic, σ/200 quasistatic]")
    p.add_argument("--accuracy", choices=["fast", "default", "precise"], default=None,
                   help="resolution preset of the smooth tracker and the dynamic tip (worst error of λ and A "
                        "measured over ripples, the onset and bumps: default Δs σ/5, Δx σ/5: 0.35 %%, 0.06 %% on "
                        "figure 3(a), gradients to 1.5 %%; fast: grid σ/2.5, 0.5 %%, forward runs only; precise: "
                        "Δs σ/50, Δx σ/25 in float64, 0.01 %%); --grid-step/--support-step override it")
    p.add_argument("--x64", action="store_true", help="compute in float64")


def check_output_path(flag, path, force):
    if path is None:
        return
    if os.path.isdir(path):
        raise InputError(f"{flag}: {path!r} is a directory")
    if os.path.exists(path) and not force:
        raise InputError(f"{flag}: {path!r} exists; pass --force to overwrite it")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise InputError(f"{flag}: directory {parent!r} does not exist")


def scene_and_solver(args, *, record=False):
    values = {"--N": args.N, "--N0": args.N0, "--k": args.k, "--v": args.v, "--sigma": args.sigma,
              "--length": args.length}
    if args.alpha is not None:
        values["--alpha"] = args.alpha
    for flag, value in values.items():
        if not math.isfinite(value):
            raise InputError(f"{flag}: must be a finite number, got {value}")
    for flag in ("--k", "--v", "--sigma", "--length"):
        if values[flag] <= 0:
            raise InputError(f"{flag}: must be positive, got {values[flag]}")
    for flag in ("--N", "--N0"):
        if values[flag] < 0:
            raise InputError(f"{flag}: must not be negative, got {values[flag]}")
    if args.alpha is not None and args.alpha < 0:
        raise InputError(f"--alpha: must not be negative, got {args.alpha}")

    sigma = args.sigma
    if args.length * 1e3 / sigma < MIN_LENGTH_OVER_SIGMA:
        raise InputError(
            f"--length: {args.length:g} µm is shorter than {MIN_LENGTH_OVER_SIGMA:g}σ = "
            f"{MIN_LENGTH_OVER_SIGMA * sigma * 1e-3:g} µm; the line needs a steady part (its middle 60 %)"
        )
    dynamic = args.solver == "dynamic"
    if dynamic and args.damping is None:
        raise InputError("--damping: the dynamic tip needs a damping γ in N·s/m (e.g. --damping 1e-4)")
    if not dynamic and (args.damping is not None or args.mass is not None):
        raise InputError("--damping/--mass: only with --solver dynamic")
    if dynamic and not (math.isfinite(args.damping) and args.damping > 0):
        raise InputError(f"--damping: must be a positive number of N·s/m, got {args.damping}")
    if dynamic and args.mass is not None and not (math.isfinite(args.mass) and args.mass > 0):
        raise InputError(f"--mass: must be a positive number of kg, got {args.mass}")
    cls = rj.DynamicTip if dynamic else rj.SOLVERS[args.solver]
    preset = getattr(args, "accuracy", None)
    if preset is not None and args.solver == "quasistatic":
        raise InputError("--accuracy: presets are for the smooth tracker and the dynamic tip; "
                         "give the quasistatic tracker --support-step/--grid-step")
    if dynamic:
        default = DYNAMIC_ACCURACY_PRESETS[preset or "default"]
    elif preset is not None:
        default = ACCURACY_PRESETS[preset]
    else:
        default = cls()
    grid_nm = default.grid_step * sigma if args.grid_step is None else args.grid_step
    step_nm = default.support_step * sigma if args.support_step is None else args.support_step
    for flag, value, limit in (("--grid-step", grid_nm, MAX_GRID_STEP), ("--support-step", step_nm, MAX_SUPPORT_STEP)):
        if not math.isfinite(value) or value <= 0:
            raise InputError(f"{flag}: must be a positive number of nm, got {value}")
        if value > limit * sigma:
            raise InputError(
                f"{flag}: {value:g} nm is too coarse for sigma = {sigma:g} nm (at most {limit:g}·σ = {limit * sigma:g} nm)"
            )
    resolution = dict(support_step=step_nm / sigma, grid_step=grid_nm / sigma)
    if dynamic:
        solver = rj.DynamicTip(gamma_N_s_m=args.damping, mass_kg=args.mass, **resolution)
    else:
        newton = getattr(default, "newton_iterations", None)
        solver = cls(**resolution) if newton is None else cls(**resolution, newton_iterations=newton)
    scene = rj.make_scene(
        sigma_nm=sigma, N_nm_s=args.N, N0_J_s=args.N0, k_N_m=args.k, v_um_s=args.v, length_um=args.length,
        pileup=args.pileup if args.alpha is None else "custom", alpha=args.alpha,
        trajectory=record, lateral_force=record,
    )
    layout = rj.layout_for(scene.length_over_sigma, solver)
    if layout.n_nodes > MAX_NODES:
        raise InputError(
            f"--length: a {args.length:g} µm line at grid step {grid_nm:g} nm needs {layout.n_nodes} grid nodes "
            f"(limit {MAX_NODES}); use a shorter line or a coarser --grid-step"
        )
    return scene, solver, layout, grid_nm, step_nm


def fix_argument(text):
    """``--fix NAME=VALUE`` -> (name, positive finite value); shared by ``fit`` and ``fit-profile``."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"--fix: expected NAME=VALUE (e.g. k_N_m=2), got {text!r}")
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--fix: {name.strip()}: expected a number, got {value!r}") from None
    if not math.isfinite(number) or number <= 0:
        raise argparse.ArgumentTypeError(f"--fix: {name.strip()}: must be a positive finite number, got {value!r}")
    return name.strip(), number


def number(x):
    x = float(x)
    return x if math.isfinite(x) else None


def observables_record(obs, inputs) -> dict:
    """One line's observables as the JSON object of ``simulate --json`` (``sweep --json`` lists them)."""
    rippled = bool(obs.rippled)
    return {
        "wavelength_nm": number(obs.wavelength_nm) if rippled else None,
        "amplitude_nm": number(obs.amplitude_nm),
        "max_height_nm": number(obs.max_height_nm),
        "rippled": rippled,
        "n_slips": int(obs.n_slips),
        "Gamma": number(obs.Gamma),
        "smooth_wavelength_nm": number(obs.smooth_wavelength_nm) if rippled else None,
        "smooth_amplitude_nm": number(obs.smooth_amplitude_nm),
        "inputs": inputs,
    }


def steps_set_by_hand(args) -> bool:
    """Whether the command line chose the tracker's steps itself (another solver, or a step flag)."""
    return args.solver != "smooth" or args.support_step is not None or args.grid_step is not None



def use_every_cpu_core() -> None:
    """Make each CPU core a JAX device, unless XLA_FLAGS already sets a count.

    Batches are sharded over the local devices, but XLA:CPU shows one device for
    the whole host and runs these small per-step operations on one core; with a
    device per core the batch runs on all of them (a fast-preset sweep of 256
    lines on this project's 2 cores: 467 → 913 lines/s). XLA reads the flag when
    the backend starts, so this must run before the first computation, and it
    does nothing in a process that has already computed. Other backends ignore it.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" in flags:
        return
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if cores > 1:
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={cores}".strip()


