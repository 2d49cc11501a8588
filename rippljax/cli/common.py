"""What every command shares: the parser that exits with code 2, the scene flags, input and output checks.

Bad input raises :class:`InputError` (or the library's ``ValueError``); ``main``
turns either into exit code 2 and one line on stderr naming the flag.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import sys

import rippljax as rj

from ..simulation import layout_for as layout_checked
from ..model.scene import PARAMETER_RANGES, validate_scene
from ..json_values import json_text, strict_json  # noqa: F401 - the commands' one JSON writer
from ..presets import ACCURACY_PRESETS, DYNAMIC_ACCURACY_PRESETS
from ..simulation import MIN_LENGTH_OVER_SIGMA

#: Coarsest resolutions accepted, in units of σ: beyond them the kernel (width σ)
#: is not resolved and λ, A are off by more than a few per cent.
MAX_GRID_STEP = 0.4
MAX_SUPPORT_STEP = 0.2

#: The library names parameters by their field; the command line by its flag.
FLAGS = {
    "sigma_nm": "--sigma", "N_nm_s": "--N", "N0_J_s": "--N0", "k_N_m": "--k", "v_um_s": "--v",
    "length_um": "--length", "alpha": "--alpha", "support_step": "--support-step", "grid_step": "--grid-step",
    "chunk_size": "--chunk-size", "num": "--num", "rtol": "--rtol", "gamma_N_s_m": "--damping", "mass_kg": "--mass",
    "indentation_tau_s": "--tau",
}
_LEADING_NAME = re.compile(r"^(?P<name>[A-Za-z_][A-Za-z0-9_]*): ")


class InputError(Exception):
    """A user input that cannot be simulated; the message names the parameter."""


def flag_message(error, flags=FLAGS) -> str:
    """The message of a library ValueError, its leading parameter name ('length_um: ...') spelled as the flag."""
    text = " ".join(str(error).split())  # one line, whatever the library wrote
    match = _LEADING_NAME.match(text)
    if match and match.group("name") in flags:
        return flags[match.group("name")] + text[match.end("name"):]
    return text


class _StoreOnce(argparse._StoreAction):
    """Store a flag's value, refusing a second occurrence (argparse would silently keep the last)."""

    def __call__(self, parser, namespace, values, option_string=None):
        seen = namespace.__dict__.setdefault("_given_once", set())
        if self.dest in seen:
            flag = option_string or "/".join(self.option_strings) or self.dest
            parser.error(f"{flag}: given more than once; give it once")
        seen.add(self.dest)
        super().__call__(parser, namespace, values, option_string)


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit code 2, no usage dump) and single-valued flags given once."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.register("action", None, _StoreOnce)
        self.register("action", "store", _StoreOnce)

    def error(self, message):
        sys.stderr.write(f"rippljax: error: {' '.join(str(message).split())}\n")
        sys.exit(2)

    def parse_known_args(self, args=None, namespace=None):
        namespace, extras = super().parse_known_args(args, namespace)
        namespace.__dict__.pop("_given_once", None)
        return namespace, extras


def finite_float(name):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            shown = text if len(text) <= 40 else text[:40] + "..."
            raise argparse.ArgumentTypeError(f"{name}: expected a number, got {shown!r}") from None
        return value

    return parse


def int_flag(name):
    """An integer flag whose error names it ('3.5', '1e9', 'abc' are refused, as argparse's int would)."""
    def parse(text):
        try:
            return int(text.strip())
        except ValueError:
            shown = text if len(text) <= 40 else text[:40] + "..."
            raise argparse.ArgumentTypeError(f"{name}: expected a whole number, got {shown!r}") from None

    return parse


def add_scene_flags(p):
    p.add_argument("--N", type=finite_float("--N"), default=100.0, help="indentation rate N (nm/s) [100]")
    p.add_argument("--N0", type=finite_float("--N0"), default=0.6e-12, help="potential growth rate N0 (J/s) [0.6e-12]")
    p.add_argument("--k", type=finite_float("--k"), default=2.0, help="lateral stiffness k (N/m) [2]")
    p.add_argument("--v", type=finite_float("--v"), default=10.0, help="scan velocity v (µm/s) [10]")
    p.add_argument("--sigma", type=finite_float("--sigma"), default=50.0, help="tip half-width σ (nm) [50]")
    p.add_argument("--length", type=finite_float("--length"), default=10.0, help="line length (µm) [10]")
    p.add_argument("--tau", type=finite_float("--tau"), default=None, metavar="S",
                   help="viscoplastic time constant τ (s) of the indentation rate (paper's figure 7: ≈ 5 s); "
                        "omitted: the paper's constant rate [none]")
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
                   help="resolution preset of the smooth tracker and the dynamic tip: default Δs σ/5, Δx σ/5; "
                        "fast: grid σ/2.5, for forward runs; precise: Δs σ/50, Δx σ/25 in float64 (their measured "
                        "errors: the README's accuracy table); --grid-step/--support-step override it")
    p.add_argument("--x64", action="store_true", help="compute in float64")


def figure_suffixes() -> tuple[str, ...]:
    """File suffixes matplotlib can write here ('.png', '.pdf', '.svg', ...; '.pgf' only with its TeX)."""
    import matplotlib
    from matplotlib.backend_bases import FigureCanvasBase

    names = list(FigureCanvasBase.get_supported_filetypes())
    if "pgf" in names and shutil.which(matplotlib.rcParams.get("pgf.texsystem", "xelatex")) is None:
        names.remove("pgf")  # the pgf backend runs TeX to measure the text
    return tuple("." + name for name in names)


def _same_file(a, b) -> bool:
    return os.path.normcase(os.path.realpath(a)) == os.path.normcase(os.path.realpath(b))


def check_output_path(flag, path, force, *, figure=None, inputs=()):
    """Refuse an output path before any computation: empty, a directory, not a regular file, existing
    without ``force``, in a missing or read-only directory, (``figure``, default for ``--plot``) a suffix
    matplotlib cannot write, or (``inputs``: (what, path) pairs) one of the command's own inputs."""
    if path is None:
        return
    if not str(path).strip():
        raise InputError(f"{flag}: the file name is empty")
    if figure is None:
        figure = flag == "--plot"
    if figure:
        suffix = os.path.splitext(path)[1].lower()
        known = figure_suffixes()
        if suffix not in known:
            raise InputError(f"{flag}: {path!r}: matplotlib cannot write a {suffix or 'suffix-less'!r} file; "
                             f"use one of {' '.join(known)}")
    for what, source in inputs:
        if source is not None and os.path.exists(source) and os.path.exists(path) and _same_file(path, source):
            raise InputError(f"{flag}: {path!r} is {what}; it would be overwritten")
    if os.path.isdir(path):
        raise InputError(f"{flag}: {path!r} is a directory")
    if os.path.lexists(path):
        if not os.path.isfile(path):
            raise InputError(f"{flag}: {path!r} exists and is not a regular file")
        if not force:
            raise InputError(f"{flag}: {path!r} exists; pass --force to overwrite it")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise InputError(f"{flag}: directory {parent!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{flag}: directory {parent!r} is not writable")


def check_distinct_outputs(*outputs) -> None:
    """Refuse two output flags naming one file ((flag, path) pairs; None paths are skipped)."""
    given = [(flag, path) for flag, path in outputs if path is not None]
    for i, (flag, path) in enumerate(given):
        for other, other_path in given[:i]:
            if os.path.normcase(os.path.abspath(path)) == os.path.normcase(os.path.abspath(other_path)) or (
                    os.path.exists(path) and os.path.exists(other_path) and _same_file(path, other_path)):
                raise InputError(f"{flag}: {path!r} is also the {other} file; give them different names")


def write_outputs(outputs) -> None:
    """Write every output atomically, only once all of them have been written.

    outputs: (flag, path, write) with ``write(temporary_path)``. Each is written
    to a temporary file beside its target (same suffix, so matplotlib picks the
    format), and the temporaries are renamed onto the targets only when all
    writes succeeded: a failure leaves every target as it was, and no
    temporary behind. A failed write becomes an InputError naming the flag.
    """
    staged = []
    try:
        for flag, path, write in outputs:
            if path is None:
                continue
            folder, name = os.path.split(os.path.abspath(path))
            try:
                temporary = _new_temporary(folder, name)
                staged.append((flag, path, temporary))
                write(temporary)
            except OSError as error:
                raise InputError(f"{flag}: cannot write {path!r} ({error.strerror or error})") from None
            except Exception as error:  # noqa: BLE001 - e.g. a matplotlib backend that cannot run here
                text = " ".join(str(error).split())[:200]
                raise InputError(f"{flag}: cannot write {path!r} ({type(error).__name__}: {text})") from None
        for flag, path, temporary in staged:
            try:
                os.replace(temporary, path)
            except OSError as error:
                raise InputError(f"{flag}: cannot write {path!r} ({error.strerror or error})") from None
    finally:
        for _, _, temporary in staged:
            if os.path.lexists(temporary):
                os.remove(temporary)


def _new_temporary(folder, name) -> str:
    """An empty new file beside the target, created with the usual permissions (0666 less the umask)."""
    for _ in range(100):
        temporary = os.path.join(folder, f".{name}.{os.getpid()}.{os.urandom(4).hex()}.tmp{os.path.splitext(name)[1]}")
        try:
            os.close(os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            return temporary
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name beside {name!r}")


def write_text(text: str):
    """A writer for :func:`write_outputs` that writes ``text`` (UTF-8)."""
    def write(path):
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)

    return write


def scene_and_solver(args, *, record=False):
    """The scene, solver, layout, grid and support steps (nm) of the scene flags; InputError naming a bad flag.

    ``--tau`` is checked by the library (``validate_scene``: a positive finite number of seconds).
    """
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
    if args.alpha is not None and not 0 <= args.alpha < 1:
        raise InputError(f"--alpha: must lie in [0, 1) (1/2: 1D, 0.198: 3D), got {args.alpha}")
    for flag, field in (("--sigma", "sigma_nm"), ("--k", "k_N_m"), ("--v", "v_um_s"), ("--N", "N_nm_s"),
                        ("--N0", "N0_J_s")):
        lo, hi = PARAMETER_RANGES[field]
        if not lo <= values[flag] <= hi:  # before any quantity is formed from it
            raise InputError(f"{flag}: {values[flag]:g} is outside the accepted range [{lo:g}, {hi:g}]")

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
    tau = getattr(args, "tau", None)
    if dynamic and tau is not None:
        raise InputError("--tau: the dynamic tip has no viscoplastic rate; use --solver smooth or quasistatic")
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
        trajectory=record, lateral_force=record, indentation_tau_s=tau,
    )
    try:
        validate_scene(scene)
        solver.validate(scene)
        layout = layout_checked(args.length * 1e3 / sigma, solver, where="--length",
                                nodes_where="--grid-step" if args.grid_step is not None else "--length",
                                steps_where="--support-step" if args.support_step is not None else "--length",
                                names=FLAG_NAMES)
    except ValueError as error:
        raise InputError(flag_message(error)) from None
    return scene, solver, layout, grid_nm, step_nm


#: the flags that set the line and its steps, named in the limits' advice
FLAG_NAMES = {"length": "--length", "grid_step": "--grid-step", "support_step": "--support-step"}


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


def tau_inputs(scene) -> dict:
    """The viscoplastic entries of a record's inputs: τ (s) and vτ/σ, only when the scene has τ."""
    if scene.indentation_tau_s is None:
        return {}
    return {"indentation_tau_s": float(scene.indentation_tau_s), "tau_over_transit": float(scene.tau_over_transit)}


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


