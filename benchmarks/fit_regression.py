"""Record every fitted value, error and χ² of the fitting layer's cases to JSON, and compare two records.

    python benchmarks/fit_regression.py record OUT.json [--group fast|slow|all]
    python benchmarks/fit_regression.py compare BEFORE.json AFTER.json [--rtol 1e-6]

The cases are those of the fitting tests, the notebooks' fit cells and the README: the velocity and
load series (noisy and noise-free, every optimiser), the degenerate N0/k pair, the offset load, the
paper's figure 2 under three fixes, censored rows (the simulated load series of
tests/test_fit_censored.py, noise-free and seeds 0-11), fit-profile of images (the command and the
library), measure -> fit of the SYNTHETIC directory, and the viscoplastic fits (group ``slow``:
minutes each). A refactor of the fitting layer is checked by recording before and after and
comparing: every fitted number (values, errors, derived quantities, χ², the model's rows, the
fit-profile model statistics) must agree to ``--rtol``; the optimiser's own record (iterations,
wall time) and the leaves of :data:`REPORTED_ONLY` are reported, not compared.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import pathlib
import sys
import tempfile

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
#: JSON keys of a fit's record that are the optimiser's bookkeeping, not fitted numbers
NOT_COMPARED = {"optimizer", "iterations", "convergence", "start", "jacobian_check", "warnings", "wall_s",
                "source", "file", "predictions", "converged"}


def _json_of(result):
    return json.loads(json.dumps(result.to_json(), default=float, allow_nan=True))


def _series(name):
    import fitting

    return fitting.read_series(DATA / name)


def _series_cases():
    import fitting

    vel, load = _series("synthetic_velocity_series.csv"), _series("synthetic_load_series.csv")
    vel0, load0 = _series("synthetic_velocity_series_noisefree.csv"), _series("synthetic_load_series_noisefree.csv")
    fig2 = _series("paper_figure2.csv")
    cases = {
        "velocity": lambda: fitting.fit(vel),
        "velocity_noisefree": lambda: fitting.fit(vel0),
        "load_k3": lambda: fitting.fit(load, fix={"k_N_m": 3.0}),
        "load_degenerate": lambda: fitting.fit(load),
        "load_noisefree_k3": lambda: fitting.fit(load0, fix={"k": 3.0}),
        "load_noisefree_degenerate": lambda: fitting.fit(load0),
        "load_offset_k3": lambda: fitting.fit(load, fix={"k": 3.0}, offset=True),
        "load_3d_k3": lambda: fitting.fit(load, fix={"k": 3.0}, pileup="3d"),
        "velocity_noisefree_k2.5_lbfgs_4": lambda: fitting.fit(vel0, fix={"k": 2.5}, method="lbfgs", n_starts=4),
        "velocity_noisefree_k2.5_lm_4": lambda: fitting.fit(vel0, fix={"k": 2.5}, method="lm", n_starts=4),
        "load_noisefree_k3_lm_4": lambda: fitting.fit(load0, fix={"k": 3.0}, method="lm", n_starts=4),
        "load_noisefree_k3_optimistix_4": lambda: fitting.fit(load0, fix={"k": 3.0}, method="optimistix", n_starts=4),
        "load_noisefree_k3_lbfgs_4": lambda: fitting.fit(load0, fix={"k": 3.0}, method="lbfgs", n_starts=4),
        "figure2_alone": lambda: fitting.fit(fig2),
        "figure2_k2": lambda: fitting.fit(fig2, fix={"k": 2.0}),
        "figure2_k2_sigma50": lambda: fitting.fit(fig2, fix={"k": 2.0, "sigma": 50.0}),
        "figure2_sigma50": lambda: fitting.fit(fig2, fix={"sigma": 50.0}),
    }
    for name, series, fix in (("velocity", vel, {}), ("load_k3", load, {"k_N_m": 3.0})):
        for method in ("optimistix", "lbfgs", "adam"):
            cases[f"{name}_{method}"] = (lambda s=series, f=fix, m=method: fitting.fit(s, fix=f, method=m))
    return {k: (lambda f=f: _json_of(f())) for k, f in cases.items()}


def _censored_cases():
    sys.path.insert(0, str(ROOT / "tests"))
    import jax

    import fitting
    from test_fit_censored import LOADS, TRUTH, V_UM_S, censored_series

    holder = {}

    def simulated():
        if "sim" not in holder:
            with jax.enable_x64(True):
                holder["sim"] = fitting.simulate_series(
                    TRUTH["n_F_nm_s_per_nN"] * LOADS, TRUTH["u_F_J_s_per_nN"] * LOADS, TRUTH["k_N_m"],
                    TRUTH["sigma_nm"], np.full(LOADS.shape, V_UM_S), length_over_sigma=400.0)
        return holder["sim"]

    cases = {}
    for seed in [None, *range(12)]:
        cases[f"censored_seed_{seed}"] = (lambda s=seed: _json_of(fitting.fit(censored_series(simulated(), s),
                                                                              fix={"k": TRUTH["k_N_m"]})))
    return cases


def _cli_json(args):
    from rippljax.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(map(str, args)))
    if code != 0:
        raise RuntimeError(f"{args}: exit {code}: {err.getvalue()}")
    return json.loads(out.getvalue())


def _profile_cases():
    import rippljax as rj
    import rippljax.afm as afm

    def afm_image():
        """tests/test_afm.py's fit_file: a 10 µm line at N 130, N0 0.8e-12, 24 lines, 0.15 nm noise."""
        sim = rj.simulate(rj.make_scene(N_nm_s=130.0, N0_J_s=0.8e-12))
        image, pixel, spacing = afm.image_from_line(
            np.asarray(sim.x_nm, float), np.asarray(sim.height_nm, float), length_nm=10_000.0, n_pixels=512,
            n_lines=24, shift_nm=300.0, tilt_nm_per_um=(3.0, -1.5), offset_nm=4.0, noise_nm=0.15, seed=11)
        path = pathlib.Path(tempfile.mkdtemp()) / "fit_me.gwy"
        afm.write_gwy(path, {"Height": image}, pixel, spacing)
        return path

    def small_image():
        """tests/test_fitting_stack.py: 12 lines of a 4 µm line, 0.1 nm noise, through the library."""
        sim = rj.simulate(rj.make_scene(length_um=4.0, N_nm_s=130.0, N0_J_s=0.8e-12))
        image, pixel, spacing = afm.image_from_line(
            np.asarray(sim.x_nm, float), np.asarray(sim.height_nm, float), length_nm=4000.0, n_pixels=256,
            n_lines=12, shift_nm=200.0, noise_nm=0.1, seed=5)
        m = afm.measure_image(afm.make_topography("small.npy", image, pixel, line_spacing_nm=spacing))
        return json.loads(json.dumps(afm.fit_profile(m, v_um_s=10.0, fix={"k": 2.0, "sigma": 50.0}).to_json(),
                                     allow_nan=True))

    holder = {}

    def image():
        holder.setdefault("path", afm_image())
        return holder["path"]

    return {
        "profile_afm_k2_sigma50": lambda: _cli_json(["fit-profile", image(), "--v", "10", "--fix", "k=2",
                                                     "--fix", "sigma=50", "--json"]),
        "profile_afm_k2": lambda: _cli_json(["fit-profile", image(), "--v", "10", "--fix", "k=2", "--json"]),
        "profile_afm_sigma50": lambda: _cli_json(["fit-profile", image(), "--v", "10", "--fix", "sigma=50", "--json"]),
        "profile_small_library": small_image,
        "profile_notebook_3a": lambda: _cli_json(["fit-profile", DATA / "afm" / "ripples_3a_SYNTHETIC.gwy", "--v", "10",
                                                  "--fix", "k=2", "--fix", "sigma=50", "--json"]),
    }


def _measure_cases():
    def measured(extra=()):
        out = pathlib.Path(tempfile.mkdtemp()) / "series.csv"
        from rippljax.cli import main

        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            assert main(["measure", str(DATA / "afm" / "series"), "--output", str(out), *extra]) == 0
        return out

    return {"measure_to_fit_k2": lambda: _cli_json(["fit", measured(), "--json", "--quiet", "--fix", "k=2"])}


def _viscoplastic_cases():
    import fitting

    return {
        "viscoplastic_noisefree_free": lambda: _json_of(fitting.fit(_series("synthetic_viscoplastic_series_noisefree.csv"),
                                                                    tau="free")),
        "viscoplastic_noisy_free": lambda: _json_of(fitting.fit(_series("synthetic_viscoplastic_series.csv"), tau="free")),
        "viscoplastic_velocity_free": lambda: _json_of(fitting.fit(_series("synthetic_velocity_series_noisefree.csv"),
                                                                   tau="free")),
    }


GROUPS = {"fast": (_series_cases, _censored_cases, _measure_cases, _profile_cases), "slow": (_viscoplastic_cases,)}


def record(path, group, only=None):
    import time
    import warnings

    makers = GROUPS["fast"] + GROUPS["slow"] if group == "all" else GROUPS[group]
    out = {}
    for make in makers:
        for name, case in make().items():
            if only and name not in only:
                continue
            t0 = time.perf_counter()
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                value = case()
            value["_warnings"] = sorted({f"{w.category.__name__}: {w.message}" for w in caught})
            value["_seconds"] = time.perf_counter() - t0
            out[name] = value
            print(f"{name}: {value['_seconds']:.1f} s{' WARNINGS ' + str(value['_warnings']) if caught else ''}",
                  flush=True)
            pathlib.Path(path).write_text(json.dumps(out, indent=1, allow_nan=True))


def _leaves(x, prefix=""):
    if isinstance(x, dict):
        for k, v in x.items():
            if k in NOT_COMPARED or k.startswith("_"):
                continue
            yield from _leaves(v, f"{prefix}/{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _leaves(v, f"{prefix}[{i}]")
    else:
        yield prefix, x


def _differs(a, b, rtol):
    if isinstance(a, bool) or isinstance(b, bool) or isinstance(a, str) or isinstance(b, str) or a is None or b is None:
        # null and NaN both mean "no number" (strict JSON writes a NaN as null)
        none_a = a is None or (isinstance(a, float) and math.isnan(a))
        none_b = b is None or (isinstance(b, float) and math.isnan(b))
        return (0.0 if a == b or (none_a and none_b) else math.inf)
    a, b = float(a), float(b)
    if math.isnan(a) and math.isnan(b) or a == b:
        return 0.0
    scale = max(abs(a), abs(b))
    return abs(a - b) / scale if scale > 0 else 0.0


#: leaves whose magnitude is rounding noise of an exact zero (a singular value of an exact symmetry, a
#: correlation with a parameter at machine-zero, the onset penalty of rows far from the onset): compared absolutely against this
ABS_FLOOR = {"singular_values": 1e-6, "correlation": 1e-6, "chi2": 1e-12}
#: leaves reported but not held to ``--rtol``: the onset hinge's penalty (a diagnostic, not a fitted
#: number: at a row the hinge holds it is steep, and any two optimisers stopping at rounding give it
#: a few 1e-5 apart), and the model's F_L,max of a fit whose k the data leave undetermined (it follows
#: the arbitrary split of the N0/k pair)
REPORTED_ONLY = ("penalty_chi2",)


def _reported_only(case_json, key):
    if any(part in key for part in REPORTED_ONLY):
        return True
    k = case_json.get("k_N_m")
    return "lateral_force_max_model_nN" in key and isinstance(k, dict) and k.get("value") is None


def compare(before, after, rtol):
    a, b = json.loads(pathlib.Path(before).read_text()), json.loads(pathlib.Path(after).read_text())
    worst_all, failed = 0.0, []
    for case in a:
        if case not in b:
            print(f"{case}: missing after")
            failed.append(case)
            continue
        la, lb = dict(_leaves(a[case])), dict(_leaves(b[case]))
        worst, where, aside = 0.0, "", 0.0
        for key in sorted(set(la) | set(lb)):
            if key not in la or key not in lb:
                worst, where = math.inf, f"{key} only {'before' if key in la else 'after'}"
                break
            d = _differs(la[key], lb[key], rtol)
            floor = next((f for part, f in ABS_FLOOR.items() if part in key), None)
            if floor is not None and d and max(abs(float(la[key] or 0)), abs(float(lb[key] or 0))) < floor:
                d = 0.0
            if _reported_only(a[case], key):
                aside = max(aside, d)
            elif d > worst:
                worst, where = d, f"{key}: {la[key]!r} -> {lb[key]!r}"
        worst_all = max(worst_all, worst)
        status = "ok" if worst <= rtol else "MOVED"
        if worst > rtol:
            failed.append(case)
        ta, tb = a[case].get("_seconds", float("nan")), b[case].get("_seconds", float("nan"))
        print(f"{status:5s} {case:36s} max rel {worst:.2e}  ({ta:.1f} s -> {tb:.1f} s){'  ' + where if worst > 0 else ''}"
              + (f"  [not compared: {aside:.1e}]" if aside else "")
              + (f"  warnings before {a[case]['_warnings']}" if a[case].get("_warnings") else "")
              + (f"  warnings after {b[case]['_warnings']}" if b[case].get("_warnings") else ""))
    print(f"{len(a)} cases, worst relative change {worst_all:.2e}; {len(failed)} beyond {rtol:g}: {failed}")
    return 1 if failed else 0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("record")
    r.add_argument("output")
    r.add_argument("--group", choices=("fast", "slow", "all"), default="all")
    r.add_argument("--only", nargs="*", help="case names")
    c = sub.add_parser("compare")
    c.add_argument("before")
    c.add_argument("after")
    c.add_argument("--rtol", type=float, default=1e-6)
    args = parser.parse_args(argv)
    if args.command == "record":
        record(args.output, args.group, args.only)
        return 0
    return compare(args.before, args.after, args.rtol)


if __name__ == "__main__":
    raise SystemExit(main())
