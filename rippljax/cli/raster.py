"""``rippljax raster``: an image of parallel lines (the paper's figure 2), written as Gwyddion .gwy, a figure, JSON.

The image is :func:`rippljax.raster` (one row per scan line, the final surface
along each line's axis unless ``--image as-scanned``). The JSON is first what
``rippljax measure`` reports of the written image (its keys and numbers, the
image observables of :mod:`rippljax.image_observables` included: computed from
the same heights, so ``rippljax measure FILE.gwy --json`` gives the same), then
what only the simulator knows (every stroke's observables, the first line's,
the inputs).
"""

from __future__ import annotations

import math
import os

import jax
import numpy as np

from .. import scans
from ..afm import AfmFileError, MissingPixelSize, Topography, measure_image, read_topography
from ..afm import write_gwy as write_gwy_file
from ..plotting import plot_raster
from ..model.scene import Surface, validate_scene
from .common import (FLAGS, InputError, add_scene_flags, check_distinct_outputs, check_output_path, finite_float,
                     flag_message, int_flag, json_text, scene_and_solver, write_outputs)

#: the library's argument names as this command's flags
RASTER_FLAGS = FLAGS | {"n_lines": "--lines", "spacing_nm": "--spacing-nm", "passes": "--passes", "frames": "--frames",
                        "offsets_nm": "--jitter-nm", "pattern": "--pattern", "initial_surface": "--initial-profile",
                        "exposure": "--exposure"}
#: progress on stderr for images of more strokes than this (unless --quiet)
PROGRESS_STROKES = 32


def add_parser(sub):
    p = sub.add_parser("raster", help="simulate an image of parallel scan lines (the paper's figure 2)",
                       description="Scan n parallel lines Delta-y apart (raster: every line a trace; zigzag: "
                                   "directions alternate), each starting from the surface the earlier lines left "
                                   "(a transverse Gaussian of half-width sigma), and write the image.")
    add_scene_flags(p)
    p.add_argument("--lines", type=int_flag("--lines"), default=250, metavar="N", help="scan lines [250]")
    p.add_argument("--spacing-nm", type=finite_float("--spacing-nm"), default=40.0, metavar="NM",
                   help="line spacing Delta-y (nm) [40]")
    p.add_argument("--pattern", choices=list(scans.PATTERNS), default="raster",
                   help="raster (every line forwards) or zigzag (alternate directions) [raster]")
    p.add_argument("--retrace", action="store_true", help="plough every line back at once (trace and retrace)")
    p.add_argument("--passes", type=int_flag("--passes"), default=1, metavar="P",
                   help="strokes (trace, or trace and retrace) per line before the next line [1]")
    p.add_argument("--frames", type=int_flag("--frames"), default=1, metavar="F",
                   help="scan the whole image F times, each from the surface the last left [1]")
    p.add_argument("--jitter-nm", type=finite_float("--jitter-nm"), default=0.0, metavar="NM",
                   help="random start offset of each line, uniform in +-NM (rounded to the grid) [0]")
    p.add_argument("--seed", type=int_flag("--seed"), default=0, help="seed of --jitter-nm [0]")
    p.add_argument("--exposure", default="reset", metavar="reset|carried",
                   help="with --tau, the viscoplastic exposure between strokes and lines: reset (every stroke on "
                        "fresh material) or carried (from what the earlier strokes and lines left, spread across "
                        "lines like the deposit) [reset]")
    p.add_argument("--initial-profile", metavar="FILE", default=None,
                   help="start from this height profile h0(x) under every line (x_nm,height_nm text, or any "
                        "topography file of one line)")
    p.add_argument("--image", choices=["final", "as-scanned"], default="final",
                   help="the image written: the final surface along each line's axis, or each line's surface "
                        "just after it was scanned [final]")
    p.add_argument("--gwy", metavar="FILE.gwy", default=None, help="write the image as a Gwyddion file")
    p.add_argument("--plot", metavar="FILE.png", default=None, help="write a figure 2-style plot")
    p.add_argument("--lateral-force", action="store_true",
                   help="record the lateral force: a force map in the plot and a second .gwy channel")
    p.add_argument("--json", action="store_true", help="print the results as one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--force", action="store_true", help="overwrite existing --gwy/--plot files")


def _check_scan_flags(args):
    if args.lines < 1:
        raise InputError(f"--lines: an image needs at least one line, got {args.lines}")
    if not (math.isfinite(args.spacing_nm) and args.spacing_nm > 0):
        raise InputError(f"--spacing-nm: the line spacing must be a positive number of nm, got {args.spacing_nm}")
    for flag, value in (("--passes", args.passes), ("--frames", args.frames)):
        if value < 1:
            raise InputError(f"{flag}: must be 1 or more, got {value}")
    if not (math.isfinite(args.jitter_nm) and args.jitter_nm >= 0):
        raise InputError(f"--jitter-nm: must be a number of nm >= 0, got {args.jitter_nm}")
    if args.seed < 0:
        raise InputError(f"--seed: expected a whole number >= 0, got {args.seed}")
    if args.solver == "dynamic":
        raise InputError("--solver: raster runs the quasi-static trackers (smooth, quasistatic)")
    if args.gwy is not None and os.path.splitext(args.gwy)[1].lower() != ".gwy":
        raise InputError(f"--gwy: {args.gwy!r}: the file is written in Gwyddion's format; name it *.gwy")


def _initial_profile(path):
    """(x_nm, height_nm) of a one-line profile file, x as the file gives it; InputError naming --initial-profile."""
    if os.path.isdir(path):
        raise InputError(f"--initial-profile: {path!r} is a directory; give one profile file (x_nm,height_nm)")
    try:
        topo = read_topography(path)
    except MissingPixelSize:
        raise InputError(f"--initial-profile: {path!r} holds heights without their positions along the line; "
                         "give the profile as x_nm,height_nm text (or a .gwy with its pixel size)") from None
    except AfmFileError as error:
        raise InputError(f"--initial-profile: {error}") from None
    if topo.n_lines != 1:
        raise InputError(f"--initial-profile: {path!r} holds {topo.n_lines} lines; give one profile h0(x)")
    height = np.asarray(topo.height_nm[0], float)
    if not np.all(np.isfinite(height)):
        raise InputError(f"--initial-profile: {path!r}: a height is not finite (NaN or inf at pixel "
                         f"{int(np.argmax(~np.isfinite(height)))})")
    return topo.x_start_nm + topo.x_nm, height


def _force_map(image, n_pixels):
    """Each line's first stroke (last frame): F_L (nN) on the image's pixels, by the support's position."""
    st = image.strokes
    x = np.asarray(image.x_nm, float)
    force = np.asarray(st.lateral_force_nN, float)
    support = np.asarray(st.support_nm, float)
    rows = []
    last_frame = st.frame == st.frame.max()
    for m in range(image.height_nm.shape[0]):
        i = int(np.flatnonzero(last_frame & (st.line == m))[0])
        s, f = support[i], force[i]
        order = np.argsort(s, kind="stable")
        rows.append(np.interp(x, s[order], f[order], left=np.nan, right=np.nan))
    return np.stack(rows)


def run(args) -> int:
    _check_scan_flags(args)
    inputs = [("the initial profile", args.initial_profile)]
    check_output_path("--gwy", args.gwy, args.force, figure=False, inputs=inputs)
    check_output_path("--plot", args.plot, args.force, inputs=inputs)
    check_distinct_outputs(("--gwy", args.gwy), ("--plot", args.plot))
    if args.x64:
        jax.config.update("jax_enable_x64", True)
    scene, solver, layout, grid_nm, step_nm = scene_and_solver(args, record=args.lateral_force)
    if args.lateral_force:  # the force only: no tip trajectory kept
        scene = scene.replace(outputs=scene.outputs.__class__(trajectory=False, lateral_force=True))
    if args.initial_profile is not None:
        x, h = _initial_profile(args.initial_profile)
        scene = scene.replace(initial_surface=Surface(np.asarray(x), np.asarray(h)))
    offsets = None
    if args.jitter_nm > 0:
        offsets = np.random.default_rng(args.seed).uniform(-args.jitter_nm, args.jitter_nm, args.lines)
    strokes = args.lines * args.passes * (2 if args.retrace else 1) * args.frames
    progress = not args.quiet and strokes > PROGRESS_STROKES
    try:
        validate_scene(scene)
        scans.plan_scan(scene, layout, args.lines, args.spacing_nm, pattern=args.pattern, retrace=args.retrace,
                        passes=args.passes, frames=args.frames, offsets_nm=offsets,
                        length_over_sigma=float(scene.length_over_sigma), exposure=args.exposure)
        image = scans.raster(scene, args.lines, args.spacing_nm, pattern=args.pattern, retrace=args.retrace,
                             passes=args.passes, frames=args.frames, offsets_nm=offsets, solver=solver,
                             layout=layout, exposure=args.exposure, progress=progress)
        jax.block_until_ready(image.height_nm)
    except ValueError as error:
        raise InputError(flag_message(error, RASTER_FLAGS)) from None
    which = "final" if args.image == "final" else "as_scanned"
    heights = np.asarray(image.height_nm if which == "final" else image.as_scanned_nm, float)
    if not np.all(np.isfinite(heights)):
        raise InputError("--N/--N0/--k/--v/--sigma: the image holds non-finite heights at these inputs; "
                         "nothing was written")
    pixel_nm, spacing = float(image.pixel_nm), float(args.spacing_nm)
    result = _result(args, scene, image, heights, which, pixel_nm, grid_nm, step_nm)
    force = _force_map(image, heights.shape[1]) if args.lateral_force else None

    def write_gwy(path):
        channels = [("Topography", heights, "m")]
        if force is not None:
            channels.append(("Lateral force", np.nan_to_num(force) * 1e-9, "N"))
        write_gwy_file(path, channels, pixel_nm, spacing)

    def write_plot(path):
        plot_raster(image, path, which=which, force_map=force)

    write_outputs([("--gwy", args.gwy, write_gwy), ("--plot", args.plot, write_plot)])
    if args.json:
        print(json_text(result))
    else:
        im, first = result["image_observables"], result["single_line"]
        lam = f"{im['wavelength_nm']:.1f} nm" if im["wavelength_nm"] is not None else "none"
        angle = "-" if im["orientation_deg"] is None else f"{im['orientation_deg']:.1f} deg"
        order = "-" if im["adjacent_correlation"] is None else f"{im['adjacent_correlation']:.3f}"
        print(f"{args.lines} lines, spacing {spacing:g} nm, {args.pattern}: wavelength (2-D spectrum) = {lam}  "
              f"amplitude (sqrt2 RMS) = {im['amplitude_nm']:.3f} nm  ridges = {angle}  adjacent correlation = {order}"
              + (f"  (first line: wavelength {first['wavelength_nm']:.1f} nm, amplitude {first['amplitude_nm']:.3f} nm)"
                 if first and first["wavelength_nm"] is not None else ""))
    return 0


def _result(args, scene, image, heights, which, pixel_nm, grid_nm, step_nm) -> dict:
    """The JSON: ``rippljax measure``'s of the written image (its keys and numbers, image observables included),
    then what only the simulator knows: every stroke, the first line's 1-D values, the inputs."""
    spacing = float(args.spacing_nm)
    measured = measure_image(Topography(height_nm=heights, pixel_nm=pixel_nm, line_spacing_nm=spacing,
                                        source="the simulated image"))
    st = image.strokes
    o = st.observables
    per_stroke = {
        "line": st.line.tolist(), "frame": st.frame.tolist(), "backward": st.backward.tolist(),
        "wavelength_nm": [None if not r else float(v) for v, r in zip(np.asarray(o.wavelength_nm), np.asarray(o.rippled))],
        "amplitude_nm": np.asarray(o.amplitude_nm, float).tolist(),
        "max_height_nm": np.asarray(o.max_height_nm, float).tolist(),
        "n_slips": np.asarray(o.n_slips).tolist(), "rippled": np.asarray(o.rippled).tolist(),
    }
    single = None
    if scene.initial_surface is None:  # the first stroke ploughs a flat surface: the 1-D model's line
        single = {"wavelength_nm": per_stroke["wavelength_nm"][0], "amplitude_nm": per_stroke["amplitude_nm"][0]}
    return measured.summary() | {
        "image_definition": "final surface along each line's axis" if which == "final"
        else "each line's surface just after its last stroke",
        "strokes": per_stroke,
        "single_line": single,
        "n_pixels": int(heights.shape[1]), "spacing_nm": spacing,
        "offsets_nm": np.asarray(image.offsets_nm, float).tolist(),
        "complete": bool(image.complete),
        "inputs": {"N_nm_s": args.N, "N0_J_s": args.N0, "k_N_m": args.k, "v_um_s": args.v, "sigma_nm": args.sigma,
                   "length_um": args.length, "pileup": scene.pileup, "alpha": float(scene.alpha),
                   "Gamma": float(scene.Gamma), "solver": args.solver, "grid_step_nm": grid_nm,
                   "support_step_nm": step_nm, "x64": bool(args.x64), "lines": args.lines,
                   "pattern": args.pattern, "retrace": bool(args.retrace), "passes": args.passes,
                   "frames": args.frames, "jitter_nm": args.jitter_nm, "seed": args.seed,
                   "initial_profile": args.initial_profile, "image": args.image, "exposure": args.exposure},
    }
