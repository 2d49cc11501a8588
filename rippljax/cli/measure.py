"""``rippljax measure`` (λ and A of AFM topography files, as JSON, a fit-input CSV row, or a plot) and
``rippljax fit-profile`` (the simulator fitted to the measured lines; see :mod:`._fit_profile`).

Bad input raises :class:`rippljax.cli.common.InputError` (exit code 2, one line
naming the file or flag).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import re
import sys

from ..afm import AfmFileError, by_image_spectrum, fit_profile, measure_image, read_topography
from fitting.measurements import RASTER, RasterCellError, raster_cells
from fitting.profile import canonical
from ..afm._plot import plot_measurement, plot_profile_fit
from ..afm._read import SUFFIXES
from ..model.limits import PIXEL_NM_RANGE, check_batch
from ..simulation import layout_for as layout_checked
from ..model.scene import PARAMETER_RANGES
from ..simulation import MIN_LENGTH_OVER_SIGMA
from ..solvers.smooth import SmoothTracker
from .common import (InputError, check_output_path, finite_float, fix_argument, flag_message, int_flag, json_text,
                     write_outputs, write_text)

#: the fitting layer's measurement schema (fitting/measurements.py); the lateral force columns are optional
SCHEMA = ("F_N_nN", "v_um_s", "wavelength_nm", "wavelength_err_nm", "amplitude_nm", "amplitude_err_nm")
OPTIONAL = ("lateral_force_max_nN", "lateral_force_max_err_nN")
#: the sidecar table a directory may hold (columns: file, F_N_nN, v_um_s[, lateral_force_max_nN[, lateral_force_max_err_nN]]
#: [, spacing_nm, pattern, retrace, lines]: how the image's lines were patterned, fitting/measurements.py)
CONDITIONS_FILE = "conditions.csv"
#: relative 1σ error ASSUMED for a lateral force given without its error (stated in a '#' line and on stderr)
ASSUMED_FORCE_REL_ERR = 0.10
#: relative 1σ error ASSUMED where a rippled image's measurement gives none (one line with two ridges) or zero
#: (identical lines): the method's worst error on the simulated images of docs/sections/afm.md's accuracy table
NO_ERROR_FLOOR = {"wavelength_nm": 0.004, "amplitude_nm": 0.028}


def _add_measure_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "measure", help="measure ripple wavelength and amplitude of AFM topography (a file or a directory)",
        description="Read a topography file (.gwy, text/CSV, .npy/.npz; .spm/.ibw/.jpk with the 'afm' extra), "
                    "level it line by line and measure lambda and A with the simulator's definitions. "
                    "A directory gives one CSV row per file in the fitting layer's schema.")
    p.add_argument("path", metavar="FILE|DIR", help="topography file, or a directory of them")
    _add_input_flags(p)
    out = p.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print the measurement as one JSON object")
    out.add_argument("--csv-row", metavar="F_N_nN=...,v_um_s=...", default=None,
                     help="print one row F_N_nN,v_um_s,wavelength_nm,wavelength_err_nm,amplitude_nm,"
                          "amplitude_err_nm[,lateral_force_max_nN][,spacing_nm,pattern,retrace,lines] for the fitting layer "
                          "(the raster columns where spacing_nm=<nm> is given)")
    p.add_argument("--plot", metavar="FILE.png", help="write the levelled image, one line, its power spectrum")
    p.add_argument("--conditions", metavar="TABLE.csv", default=None,
                   help=f"directory mode: table file,F_N_nN,v_um_s[,lateral_force_max_nN][,spacing_nm,pattern,retrace,lines] "
                        f"[DIR/{CONDITIONS_FILE}]")
    p.add_argument("--name-pattern", metavar="REGEX", default=None,
                   help="directory mode: regex on file names with groups (?P<F_N_nN>...) and (?P<v_um_s>...)")
    p.add_argument("--output", metavar="FILE.csv", default=None, help="directory mode: write the CSV here [stdout]")
    p.add_argument("--force", action="store_true", help="overwrite existing --plot/--output files")


def _add_input_flags(p, *, no_line_level=True) -> None:
    p.add_argument("--channel", metavar="NAME|INDEX", default=None,
                   help="channel title or id (.gwy), array name (.npz), channel name (vendor files) "
                        "[the first height channel]")
    p.add_argument("--axis", choices=["x", "y"], default="x",
                   help="fast-scan axis = ripple axis: lines run along x (rows) or y (columns) [x]")
    p.add_argument("--pixel-nm", type=finite_float("--pixel-nm"), default=None, metavar="NM",
                   help="pixel size along the lines (nm), for files without units (.npy, bare text)")
    p.add_argument("--height-unit", choices=["nm", "um", "m", "pm", "angstrom"], default=None,
                   help="unit of the heights in files without units [nm]")
    level = p.add_mutually_exclusive_group()
    level.add_argument("--line-degree", type=int_flag("--line-degree"), default=1, metavar="D",
                       help="per-line polynomial levelling degree, fitted over the steady part [1]")
    if no_line_level:
        level.add_argument("--no-line-level", action="store_true", help="no per-line levelling")
    p.add_argument("--plane", action="store_true", help="subtract the image's least-squares plane first")
    p.add_argument("--trim", type=finite_float("--trim"), default=0.2, metavar="FRACTION",
                   help="fraction of each line dropped at each end; the rest is the steady part [0.2]; "
                        "0 measures whole lines")


def _fix_pair(text):
    """'k=2' -> ('k_N_m', 2.0); names as ``rippljax fit --fix`` spells them (k, sigma, N, N0 or the full names)."""
    name, number = fix_argument(text)
    try:
        return canonical(name), number
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _add_fit_profile_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "fit-profile", help="fit the simulator itself to measured ripple lines (N, N0/k, sigma, Gamma with errors)",
        description="Read and level a topography file like 'rippljax measure', then fit the simulator "
                    "(rippljax.simulate) to the rippled lines: their mean wavelength and the quantiles of their "
                    "levelled steady-part heights (phase-free), starting from lambda and A inverted through the "
                    "master curves, Levenberg-Marquardt in ln p on a finite-difference Jacobian. Without k "
                    "fixed only N0/k is determined.")
    p.add_argument("path", metavar="FILE", help="topography file (.gwy, text/CSV, .npy/.npz, vendor files)")
    p.add_argument("--v", type=finite_float("--v"), required=True, metavar="UM_S",
                   help="scan velocity v (µm/s) of the file")
    p.add_argument("--fix", action="append", type=_fix_pair, default=[], metavar="NAME=VALUE",
                   help="hold a parameter at a value in its unit: k=2 (N/m), sigma=50 (nm), N=100 (nm/s), "
                        "N0=6e-13 (J/s); full names k_N_m, sigma_nm, N_nm_s, N0_J_s too")
    p.add_argument("--pileup", choices=["1d", "3d"], default="1d", help="pile-up law of the model [1d]")
    _add_input_flags(p, no_line_level=False)
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="write measured and fitted profiles and height quantiles")
    p.add_argument("--force", action="store_true", help="overwrite an existing --plot file")


def add_parser(subparsers) -> None:
    _add_measure_parser(subparsers)
    _add_fit_profile_parser(subparsers)


def _force_note(where: str) -> None:
    sys.stderr.write(f"rippljax measure: note: {where}: lateral_force_max_nN without lateral_force_max_err_nN; "
                     f"its error is ASSUMED to be {100 * ASSUMED_FORCE_REL_ERR:g} % of the force in rows with "
                     "ripples (a '#' line before each such row says so)\n")


def _conditions_from_text(text: str, where: str) -> dict:
    """'F_N_nN=530,v_um_s=10' -> {'F_N_nN': 530.0, 'v_um_s': 10.0}, checked."""
    values = {}
    for item in text.split(","):
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in SCHEMA[:2] + OPTIONAL + RASTER:
            raise InputError(f"{where}: expected F_N_nN=<nN>,v_um_s=<µm/s>[,lateral_force_max_nN=<nN>"
                             f"[,lateral_force_max_err_nN=<nN>]][,spacing_nm=<nm>[,pattern=raster|zigzag]"
                             f"[,retrace=0|1][,lines=<n>]], got {item.strip()!r}")
        if key in values:
            raise InputError(f"{where}: {key} given twice")
        values[key] = value.strip()
    out = _checked_conditions(values, where)
    if "lateral_force_max_nN" in out and "lateral_force_max_err_nN" not in out:
        _force_note(where)
    return out


def _checked_conditions(values: dict, where: str) -> dict:
    """Load, velocity (> 0) and the optional lateral force and its error (> 0) as numbers; InputError naming
    ``where`` and the column otherwise. An error without its force is refused."""
    out = {}
    for key in SCHEMA[:2] + OPTIONAL:
        text = values.get(key)
        if text is None or str(text).strip() == "":
            if key in OPTIONAL:
                continue
            raise InputError(f"{where}: {key} is missing")
        try:
            number = float(text)
        except ValueError:
            raise InputError(f"{where}: {key}: expected a number, got {text!r}") from None
        if not math.isfinite(number) or number <= 0:
            raise InputError(f"{where}: {key}: must be a finite number > 0, got {text!r}")
        out[key] = number
    if "lateral_force_max_err_nN" in out and "lateral_force_max_nN" not in out:
        raise InputError(f"{where}: lateral_force_max_err_nN is given without lateral_force_max_nN")
    try:
        out.update(raster_cells({c: str(values.get(c) or "").strip() for c in RASTER}))
    except RasterCellError as error:
        raise InputError(f"{where}: {error.column}: {error.reason}") from None
    return out


def _fmt(value):
    return "" if value is None else f"{value:.6g}"


def csv_header(with_force: bool, with_raster: bool = False) -> str:
    """The header of the fitting layer's measurement CSV (with both lateral-force columns or neither, and the
    raster columns where any row has a patterning spacing)."""
    return ",".join(SCHEMA + (OPTIONAL if with_force else ()) + (RASTER if with_raster else ()))


def csv_row(conditions: dict, summary: dict, with_force: bool, with_raster: bool = False) -> str:
    """One row of the measurement schema, preceded by a '#' line for every error it had to assume.

    An empty wavelength means no ripples (``fit`` takes that row as censored: its amplitude, zero or not,
    and its errors are not fitted). In a rippled row an error the measurement does not give (or gives as
    zero) is ASSUMED from :data:`NO_ERROR_FLOOR`, and a lateral force without its error gets
    :data:`ASSUMED_FORCE_REL_ERR` of its value; each assumption is written as a '#' line before the row
    (and, for the floors, on stderr).
    """
    notes = []
    where = os.path.basename(str(summary.get("file", ""))) or "this row"
    lam = summary["wavelength_nm"] if summary["rippled"] else None
    errors = {"wavelength_nm": summary["wavelength_err_nm"] if lam else None,
              "amplitude_nm": summary["amplitude_err_nm"]}
    if lam:
        for key, value in (("wavelength_nm", lam), ("amplitude_nm", summary["amplitude_nm"])):
            err = errors[key]
            if value and (err is None or not math.isfinite(err) or err <= 0):
                errors[key] = NO_ERROR_FLOOR[key] * value
                text = (f"{key[:-3]}_err_nm of {where} ASSUMED {100 * NO_ERROR_FLOOR[key]:g} % of the value: the "
                        f"measurement gives {'none' if err is None else 'zero'} (one line, or identical lines)")
                notes.append(text)
                sys.stderr.write(f"rippljax measure: note: {text}\n")
    cells = [conditions["F_N_nN"], conditions["v_um_s"], lam, errors["wavelength_nm"],
             summary["amplitude_nm"], errors["amplitude_nm"]]
    if with_force:
        force = conditions.get("lateral_force_max_nN")
        force_err = conditions.get("lateral_force_max_err_nN")
        if force is not None and force_err is None and lam:  # a row without ripples is not fitted: no need
            force_err = ASSUMED_FORCE_REL_ERR * force
            notes.append(f"lateral_force_max_err_nN of {where} ASSUMED {100 * ASSUMED_FORCE_REL_ERR:g} % of "
                         "lateral_force_max_nN (not given)")
        cells += [force, force_err]
    text = [_fmt(c) for c in cells]
    if with_raster:
        text += [_fmt(conditions.get("spacing_nm")), conditions.get("pattern", "")]
        text += ["" if conditions.get(c) is None else str(int(conditions[c])) for c in ("retrace", "lines")]
    return "\n".join([f"# {n}" for n in notes] + [",".join(text)])


def _measure_file(args, path, conditions=None):
    """Measure one file; with a patterning spacing in ``conditions`` the image rule decides (its λ and A)."""
    topo = read_topography(path, channel=args.channel, pixel_nm=args.pixel_nm, height_unit=args.height_unit)
    m = measure_image(topo, axis=args.axis, degree=None if args.no_line_level else args.line_degree,
                      plane=args.plane, trim=args.trim)
    if conditions and "spacing_nm" in conditions:
        if m.n_lines < 2:
            raise InputError(f"{path}: spacing_nm is given for a file of one line; a raster image has several")
        m = by_image_spectrum(m)
    summary = m.summary()
    summary.update({
        "file": str(path), "channel": topo.channel, "units": topo.units_note, "axis": args.axis,
        "levelling": {"line_degree": None if args.no_line_level else args.line_degree, "plane": args.plane},
        "acf_peak_median": float(sorted(line.acf_peak for line in m.lines)[len(m.lines) // 2]),
    })
    return m, summary


def _check_flags(args):
    if not str(args.path).strip():
        raise InputError(f"{'FILE|DIR' if args.command == 'measure' else 'FILE'}: the path is empty")
    lo, hi = PIXEL_NM_RANGE
    if args.pixel_nm is not None and not (math.isfinite(args.pixel_nm) and lo <= args.pixel_nm <= hi):
        raise InputError(f"--pixel-nm: must be a number of nm in [{lo:g}, {hi:g}], got {args.pixel_nm}")
    if not (math.isfinite(args.trim) and 0 <= args.trim < 0.5):
        raise InputError(f"--trim: the fraction dropped at each end must be in [0, 0.5), got {args.trim}")
    if not getattr(args, "no_line_level", False) and not 0 <= args.line_degree <= 9:
        raise InputError(f"--line-degree: must be 0 to 9, got {args.line_degree}")


def _text(summary):
    if summary["rippled"]:
        return (f"{summary['file']}: wavelength = {summary['wavelength_nm']:.2f} ± {summary['wavelength_err_nm'] or 0:.2f} nm"
                f"  amplitude = {summary['amplitude_nm']:.4f} ± {summary['amplitude_err_nm'] or 0:.4f} nm"
                f"  ({summary['n_rippled_lines']}/{summary['n_lines']} lines rippled; rule: {summary['ripple_rule']})")
    return (f"{summary['file']}: no ripples ({summary['n_rippled_lines']}/{summary['n_lines']} lines rippled; "
            f"rule: {summary['ripple_rule']}); half peak-to-valley = {summary['amplitude_nm']:.4f} nm")


def _measure_one(args):
    check_output_path("--plot", args.plot, args.force, inputs=[("the input file", args.path)])
    for flag in ("--conditions", "--name-pattern", "--output"):
        if getattr(args, flag[2:].replace("-", "_")) is not None:
            raise InputError(f"{flag}: applies to a directory, {args.path!r} is a file")
    conditions = _conditions_from_text(args.csv_row, "--csv-row") if args.csv_row is not None else None
    m, summary = _measure_file(args, args.path, conditions)
    write_outputs([("--plot", args.plot,
                    lambda path: plot_measurement(m, path, title=os.path.basename(args.path)))])
    if conditions is not None:
        print(csv_row(conditions, summary, "lateral_force_max_nN" in conditions, "spacing_nm" in conditions))
    elif args.json:
        print(json_text(summary))
    else:
        print(_text(summary))
    return 0


def _read_conditions_table(path):
    """{file name: conditions} from the sidecar table; InputError naming the table and its line otherwise."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            rows = [(reader.line_num, r) for r in reader if r and "".join(r).strip()
                    and not r[0].lstrip().startswith("#")]
    except OSError as error:
        raise InputError(f"{path}: cannot be read ({error.strerror or error})") from None
    except (csv.Error, UnicodeDecodeError) as error:
        raise InputError(f"{path}: not a readable CSV table ({error})") from None
    if not rows:
        raise InputError(f"{path}: is empty; expected a header file,F_N_nN,v_um_s")
    header_line, header = rows[0][0], [c.strip() for c in rows[0][1]]
    missing = [c for c in ("file", "F_N_nN", "v_um_s") if c not in header]
    if missing:
        raise InputError(f"{path}: line {header_line}: header {','.join(header)!r} lacks {', '.join(missing)}")
    twice = sorted({c for c in header if header.count(c) > 1})
    if twice:
        raise InputError(f"{path}: line {header_line}: column {twice[0]!r} appears twice")
    table, lines, assumed = {}, {}, []
    for number, row in rows[1:]:
        where = f"{path}: line {number}"
        if len(row) != len(header):
            raise InputError(f"{where}: {len(row)} cells, the header has {len(header)}")
        record = dict(zip(header, (c.strip() for c in row)))
        name = record["file"]
        if not name:
            raise InputError(f"{where}: the file cell is empty")
        if name in table:
            raise InputError(f"{where}: file {name!r} already has a row (line {lines[name]})")
        table[name] = _checked_conditions(record, where)
        lines[name] = number
        if "lateral_force_max_nN" in table[name] and "lateral_force_max_err_nN" not in table[name]:
            assumed.append(number)
    if assumed:
        _force_note(f"{path}: line{'s' if len(assumed) > 1 else ''} {', '.join(map(str, assumed))}")
    return table


def _measure_directory(args):
    if args.plot:
        raise InputError("--plot: applies to one file; measure the files one by one to plot them")
    if args.csv_row is not None:
        raise InputError("--csv-row: applies to one file; a directory takes its conditions from "
                         "--conditions or --name-pattern")
    if args.conditions is not None and args.name_pattern is not None:
        raise InputError("--name-pattern: conflicts with --conditions (the table gives each file's conditions); "
                         "give one of them")
    table_path = args.conditions or os.path.join(args.path, CONDITIONS_FILE)
    check_output_path("--output", args.output, args.force, inputs=[("the conditions table", table_path)])
    pattern = None
    if args.name_pattern is not None:
        try:
            pattern = re.compile(args.name_pattern)
        except re.error as error:
            raise InputError(f"--name-pattern: not a regular expression ({error})") from None
        if not {"F_N_nN", "v_um_s"} <= set(pattern.groupindex):
            raise InputError("--name-pattern: needs the named groups (?P<F_N_nN>...) and (?P<v_um_s>...)")
    table = None
    if args.conditions is not None or (pattern is None and os.path.isfile(table_path)):
        table = _read_conditions_table(table_path)
    if table is None and pattern is None:
        raise InputError(f"{args.path}: a directory needs the load and velocity of each file: "
                         f"a table {CONDITIONS_FILE} there, --conditions TABLE.csv or --name-pattern REGEX")
    skip = {os.path.abspath(table_path), os.path.abspath(args.output) if args.output else None}
    names = sorted(n for n in os.listdir(args.path)
                   if os.path.splitext(n)[1].lower() in SUFFIXES and os.path.abspath(os.path.join(args.path, n)) not in skip
                   and os.path.isfile(os.path.join(args.path, n)))
    if not names:
        raise InputError(f"{args.path}: holds no topography files ({' '.join(SUFFIXES)})")
    results = []
    for name in names:
        if table is not None:
            if name not in table:
                raise InputError(f"{table_path}: no row for file {name!r}")
            conditions = table[name]
        else:
            match = pattern.search(name)
            if match is None:
                raise InputError(f"{os.path.join(args.path, name)}: the file name does not match --name-pattern")
            conditions = _checked_conditions(match.groupdict(), f"{os.path.join(args.path, name)}: file name")
        _, summary = _measure_file(args, os.path.join(args.path, name), conditions)
        results.append((name, conditions, summary))
    if args.json:
        text = json_text([{**s, "conditions": c} for _, c, s in results]) + "\n"
    else:
        with_force = any("lateral_force_max_nN" in c for _, c, _ in results)
        with_raster = any("spacing_nm" in c for _, c, _ in results)
        lines = [f"# rippljax measure {args.path}: one row per file, in this order: {', '.join(n for n, _, _ in results)}",
                 "# an empty wavelength_nm means no ripples; errors are standard errors over the lines",
                 csv_header(with_force, with_raster)]
        lines += [csv_row(c, s, with_force, with_raster) for _, c, s in results]
        text = "\n".join(lines) + "\n"
    if args.output:
        write_outputs([("--output", args.output, write_text(text))])
    else:
        print(text, end="")
    return 0


#: fit-profile's simulations (rippljax.afm._fit_profile): a batch of 2·4 + 1 lines (the FD
#: stencil of four free parameters) per Levenberg-Marquardt iteration, at most 15 of them,
#: after the starts (at most 9), at the default SmoothTracker's steps.
FIT_PROFILE_LINES = 9 + (2 * 4 + 1) * (15 + 1)


#: fit-profile's parameters (rippljax.afm.fit_profile, fitting.fit_profile_data) spelled as its flags
FIT_PROFILE_FLAGS = {"fix": "--fix", "v_um_s": "--v", "pileup": "--pileup", "degree": "--line-degree"}


def _check_fit_line(args, m, fixes):
    """With σ fixed the simulated line is the measured one in units of that σ: bound it before fitting."""
    if "sigma_nm" not in fixes:
        return  # the starts keep the line within 1000 σ
    L = m.line_length_nm / fixes["sigma_nm"]
    if L < MIN_LENGTH_OVER_SIGMA:
        raise InputError(f"--fix: sigma_nm = {fixes['sigma_nm']:g} nm makes the {m.line_length_nm:g} nm line "
                         f"{L:.3g}σ long, shorter than the {MIN_LENGTH_OVER_SIGMA:g}σ a line needs")
    try:
        layout = layout_checked(L, SmoothTracker(), where="--fix")
        check_batch(layout, FIT_PROFILE_LINES, 2 * 4 + 1, where="--fix")
    except ValueError as error:
        raise InputError(f"{flag_message(error)} (the {m.line_length_nm:g} nm line at sigma_nm = "
                         f"{fixes['sigma_nm']:g} nm is {L:.4g}σ long)") from None


def _fit_profile(args):
    lo, hi = PARAMETER_RANGES["v_um_s"]
    if not (math.isfinite(args.v) and lo <= args.v <= hi):
        raise InputError(f"--v: the scan velocity must be a number of µm/s in [{lo:g}, {hi:g}], got {args.v}")
    check_output_path("--plot", args.plot, args.force, inputs=[("the input file", args.path)])
    if os.path.isdir(args.path):
        raise InputError(f"{args.path}: is a directory; fit-profile fits one file")
    fixes = {}
    for name, value in args.fix:
        if name in fixes:
            raise InputError(f"--fix: {name} given twice")
        lo, hi = PARAMETER_RANGES[name]
        if not lo <= value <= hi:
            raise InputError(f"--fix: {name} = {value:g} is outside the accepted range [{lo:g}, {hi:g}]")
        fixes[name] = value
    topo = read_topography(args.path, channel=args.channel, pixel_nm=args.pixel_nm, height_unit=args.height_unit)
    m = measure_image(topo, axis=args.axis, degree=args.line_degree, plane=args.plane, trim=args.trim)
    _check_fit_line(args, m, fixes)
    try:
        result = fit_profile(m, v_um_s=args.v, fix=fixes, pileup=args.pileup, degree=args.line_degree,
                             source=str(args.path))
    except ValueError as error:
        raise InputError(flag_message(error, FIT_PROFILE_FLAGS | {"data": str(args.path)})) from None
    write_outputs([("--plot", args.plot,
                    lambda path: plot_profile_fit(result, path, title=os.path.basename(args.path)))])
    out = result.to_json()
    out.update({"channel": topo.channel, "units": topo.units_note, "axis": args.axis,
                "levelling": {"line_degree": args.line_degree, "plane": args.plane}})
    if args.json:
        print(json_text(out))
        return 0
    print(f"{args.path}: simulator fit to {out['measured']['n_lines_used']} rippled lines at v = {args.v:g} um/s, "
          f"pile-up {args.pileup}")
    for name in ("N_nm_s", "N0_J_s", "k_N_m", "sigma_nm", "N0_over_k", "Gamma"):
        item = out[name]
        if item["value"] is None:
            text = "not identifiable (fix k or N0)"
        elif item.get("fixed"):
            text = f"{item['value']:.6g} (fixed)"
        else:
            text = f"{item['value']:.6g} ± {item['err']:.2g}" if item["err"] is not None else f"{item['value']:.6g}"
        print(f"  {name:10s} {text}")
    print(f"  measured: lambda = {out['measured']['wavelength_nm']:.2f} nm, A = {out['measured']['amplitude_nm']:.4f} nm;"
          f" model: lambda = {_nm(out['model']['wavelength_nm'], 2)}, A = {_nm(out['model']['amplitude_nm'], 4)};"
          f" chi2/dof = {out['chi2']:.4g}/{out['dof']}")
    return 0


def _nm(value, digits):
    return "none (no ripples)" if value is None else f"{value:.{digits}f} nm"


def run(args: argparse.Namespace) -> int:

    _check_flags(args)
    try:
        if args.command == "fit-profile":
            return _fit_profile(args)
        if args.command == "measure":
            if os.path.isdir(args.path):
                return _measure_directory(args)
            return _measure_one(args)
    except AfmFileError as error:
        raise InputError(str(error)) from None
    raise InputError(f"{args.command}: not a command of rippljax.afm")
