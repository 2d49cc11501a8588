"""What accuracy costs in time: λ and A error against warm time over a ladder of resolutions.

Run from the repository root (≈ 10-15 minutes on a loaded 2-core CPU):

    python benchmarks/bench_accuracy.py            # everything
    python benchmarks/bench_accuracy.py --quick    # the three presets against a coarser reference (≈ 1 min)

Three regimes (α = 1/2, σ = 50 nm, k = 2 N/m, v = 10 µm/s, N = 100 nm/s; Γ = N0/(kσv)):

- ``figure_3a``: Γ = 0.6 on the paper's 10 µm line (200σ);
- ``near_Gamma_c``: Γ = 0.58, 4 % above the lower critical Γ_c ≈ 0.5555 (200σ);
- ``bumps``: Γ = 1.5 on a 20 µm line (400σ, ≈ 10 bumps of λ ≈ 1.2 µm, 5 in the steady part).

Solvers: ``SmoothTracker`` and ``QuasistaticTracker`` over a ladder of their static
fields (support_step, grid_step, newton_iterations, in units of σ), and, if the
package has it, ``rippljax.DynamicTip`` (the diffrax overdamped tip) at a few
damping times ε = γv/(kσ) — its bias against the quasi-static answer is physics
(a finite damping time), not only resolution.

Converged reference: ``QuasistaticTracker(support_step=0.002, grid_step=0.01)`` in
float64; the same at twice the steps (0.004, 0.02) is reported beside it, and its
difference bounds the reference's own error (the quasi-static slip time is first
order in the support step). ``--quick`` uses (0.01, 0.04) and (0.02, 0.08)
instead, so its errors below ≈ 0.1 % are the reference's, not the rung's.

Per configuration and regime: λ and A (float32, the default precision), their
relative error against the reference, the compile time (``jit(...).lower().compile()``),
the warm time (median of ``--repeats`` runs after compile, ``block_until_ready``),
and XLA's compiled memory (``memory_analysis()``: arguments + outputs + temporaries).
The process's peak RSS is reported once (a per-configuration RSS would need a
process per configuration). A configuration is compiled once per line length
(figure 3(a) and near Γ_c share the program). Writes
``benchmarks/results/accuracy.json`` and ``.md`` (tables ``accuracy-presets``,
``accuracy-reference``, ``accuracy-ladder``, ``accuracy-front``) and
``docs/accuracy_pareto.png`` (``--quick``: ``benchmarks/results/accuracy_pareto_quick.png``).
"""

from __future__ import annotations

import argparse
import math
import resource
import statistics
import sys
import time
import traceback
from pathlib import Path

import benchlib

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
FIGURE = ROOT / "docs" / "accuracy_pareto.png"

REGIMES = {
    "figure_3a": {"Gamma": 0.6, "L_over_sigma": 200.0},
    "near_Gamma_c": {"Gamma": 0.58, "L_over_sigma": 200.0},
    "bumps": {"Gamma": 1.5, "L_over_sigma": 400.0},
}
SIGMA_NM, N_NM_S, K_N_M, V_UM_S = 50.0, 100.0, 2.0, 10.0

# (family, static fields); support_step and grid_step in units of σ
LADDER = [
    ("smooth", dict(support_step=0.2, grid_step=0.4, newton_iterations=1)),  # the fast preset
    ("smooth", dict(support_step=0.2, grid_step=0.3, newton_iterations=1)),
    ("smooth", dict(support_step=0.2, grid_step=0.2, newton_iterations=1)),  # the default
    ("smooth", dict(support_step=0.2, grid_step=0.2, newton_iterations=2)),
    ("smooth", dict(support_step=0.1, grid_step=0.2, newton_iterations=1)),
    ("smooth", dict(support_step=0.1, grid_step=0.1, newton_iterations=1)),
    ("smooth", dict(support_step=0.05, grid_step=0.1, newton_iterations=1)),
    ("smooth", dict(support_step=0.02, grid_step=0.04, newton_iterations=2)),  # precise (run here in float32)
    ("smooth", dict(support_step=0.01, grid_step=0.02, newton_iterations=2)),
    ("quasistatic", dict(support_step=0.02, grid_step=0.04, newton_iterations=4)),
    ("quasistatic", dict(support_step=0.01, grid_step=0.04, newton_iterations=4)),
    ("quasistatic", dict(support_step=0.005, grid_step=0.04, newton_iterations=4)),  # the default
    ("quasistatic", dict(support_step=0.0025, grid_step=0.02, newton_iterations=4)),
]
QUICK = [LADDER[0], LADDER[2], LADDER[7]]  # the three presets
#: hook for the diffrax dynamic tip: dimensionless damping ε and its resolution
DYNAMIC = [
    dict(epsilon=0.03, support_step=0.02, grid_step=0.04),
    dict(epsilon=0.01, support_step=0.02, grid_step=0.04),
]
#: skip the remaining dynamic rungs once one warm line takes longer than this (s)
DYNAMIC_BUDGET_S = 20.0
REFERENCE = dict(support_step=0.002, grid_step=0.01, newton_iterations=4)
HALVED = dict(support_step=0.004, grid_step=0.02, newton_iterations=4)
QUICK_REFERENCE = dict(support_step=0.01, grid_step=0.04, newton_iterations=4)
QUICK_HALVED = dict(support_step=0.02, grid_step=0.08, newton_iterations=4)
REGIME_LABELS = {"figure_3a": "figure 3(a)", "near_Gamma_c": "near Γ_c", "bumps": "bumps"}
DEFAULTS = {"smooth": LADDER[2][1], "quasistatic": LADDER[11][1]}


def scene_for(rj, regime):
    spec = REGIMES[regime]
    return rj.make_scene(
        sigma_nm=SIGMA_NM, N_nm_s=N_NM_S, k_N_m=K_N_M, v_um_s=V_UM_S,
        N0_J_s=spec["Gamma"] * K_N_M * SIGMA_NM * V_UM_S * 1e-15,
        length_um=spec["L_over_sigma"] * SIGMA_NM * 1e-3,
    )


def make_solver(rj, family, fields, scene=None):
    if family == "smooth":
        return rj.SmoothTracker(**fields)
    if family == "quasistatic":
        return rj.QuasistaticTracker(**fields)
    if family == "dynamic":
        options = {k: v for k, v in fields.items() if k != "epsilon"}
        return rj.DynamicTip.from_numbers(scene, fields["epsilon"], **options)
    raise ValueError(family)


def label(family, fields):
    if family == "dynamic":
        return f"dynamic ε={fields['epsilon']:g} Δs={fields['support_step']:g} Δx={fields['grid_step']:g}"
    return f"{family} Δs={fields['support_step']:g} Δx={fields['grid_step']:g} newton={fields['newton_iterations']}"


#: Compiled programs by (configuration, L/σ, precision): regimes of one length share one.
_COMPILED = {}


def measure(jax, rj, family, fields, regime, repeats):
    """Compile (once per length), run ``repeats`` warm times; λ, A and costs of one configuration on one regime."""
    scene = scene_for(rj, regime)
    solver = make_solver(rj, family, fields, scene)
    L = REGIMES[regime]["L_over_sigma"]
    key = (label(family, fields), L, bool(jax.config.jax_enable_x64))
    if family == "dynamic" or key not in _COMPILED:  # the dynamic tip's damping is a leaf made from the scene
        layout = rj.layout_for(L, solver)

        def line(sc):  # the trackers' fields are all static: one label, one program
            obs = rj.observables(rj.simulate(sc, solver, layout=layout))
            return obs.wavelength_nm, obs.amplitude_nm, obs.n_slips, obs.rippled

        t0 = time.perf_counter()
        compiled = jax.jit(line).lower(scene).compile()
        compile_s = time.perf_counter() - t0
        memory = None
        try:
            m = compiled.memory_analysis()
            memory = {
                "argument_bytes": int(m.argument_size_in_bytes),
                "output_bytes": int(m.output_size_in_bytes),
                "temp_bytes": int(m.temp_size_in_bytes),
            }
            memory["total_bytes"] = sum(memory.values())
        except Exception:  # memory_analysis is backend-dependent
            pass
        _COMPILED[key] = (compiled, compile_s, memory, layout)
    compiled, compile_s, memory, layout = _COMPILED.pop(key) if family == "dynamic" else _COMPILED[key]
    out = jax.block_until_ready(compiled(scene))  # first run (not timed as warm)
    warm = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(compiled(scene))
        warm.append(time.perf_counter() - t0)
    wavelength, amplitude, n_slips, rippled = (float(x) for x in out)
    return {
        "family": family, "fields": fields, "label": label(family, fields), "regime": regime,
        "wavelength_nm": wavelength if rippled else None, "amplitude_nm": amplitude,
        "n_slips": int(n_slips), "rippled": bool(rippled),
        "compile_s": compile_s, "warm_median_s": statistics.median(warm), "warm_s": warm,
        "n_steps": layout.n_steps, "n_nodes": layout.n_nodes, "xla_memory": memory,
        "precision": "float64" if jax.config.jax_enable_x64 else "float32",
    }


def relative(value, reference):
    if value is None or reference is None:
        return None
    return (value - reference) / reference


def pareto(points):
    """Indices of the points no other point beats in both time and error (lower is better)."""
    front = []
    for i, (t, e) in enumerate(points):
        if not any((t2 <= t and e2 <= e) and (t2 < t or e2 < e) for j, (t2, e2) in enumerate(points) if j != i):
            front.append(i)
    return sorted(front, key=lambda i: points[i][0])


def summarise(rows, reference):
    """Per configuration: error (max |rel| of λ, A) per regime and overall, warm and compile times."""
    configs = {}
    for row in rows:
        if "error" in row:
            continue
        ref = reference[row["regime"]]
        e_l = relative(row["wavelength_nm"], ref["wavelength_nm"])
        e_a = relative(row["amplitude_nm"], ref["amplitude_nm"])
        row["rel_err_wavelength"], row["rel_err_amplitude"] = e_l, e_a
        worst = math.inf if e_l is None or e_a is None else max(abs(e_l), abs(e_a))
        row["rel_err_max"] = worst
        c = configs.setdefault(row["label"], {"family": row["family"], "fields": row["fields"], "regimes": {}})
        c["regimes"][row["regime"]] = {"err": worst, "warm_s": row["warm_median_s"], "compile_s": row["compile_s"]}
    for c in configs.values():
        c["worst_err"] = max(r["err"] for r in c["regimes"].values())
        c["warm_s_figure_3a"] = c["regimes"].get("figure_3a", {}).get("warm_s")
        c["compile_s_max"] = max(r["compile_s"] for r in c["regimes"].values())
        c["complete"] = len(c["regimes"]) == len(REGIMES)
    return configs


def wired_presets(configs):
    """The rows of the presets as rippljax wires them (``--accuracy``), with their measured error and time."""
    from rippljax.presets import ACCURACY_PRESETS

    presets = {}
    for preset, p in ACCURACY_PRESETS.items():
        fields = dict(support_step=p.support_step, grid_step=p.grid_step, newton_iterations=p.newton_iterations)
        name = label("smooth", fields)
        if name in configs:
            presets[preset] = {"config": name, "x64": p.x64, **configs[name]}
    return presets


def _pct(x, spec="+.3f"):
    return "—" if x is None or not math.isfinite(x) else f"{100 * x:{spec}} %"


def _ms(s):
    return "—" if s is None else f"{1e3 * s:.1f} ms"


def tables(result, machine, quick):
    """The results' tables: {table_id: caption + markdown}."""
    ref = result["reference"]
    what = (f"λ and A over three regimes (figure 3(a) Γ 0.6 on 200σ; near Γ_c, Γ 0.58 on 200σ; bumps, Γ 1.5 on "
            f"400σ) against the converged reference ({result['reference_definition']}); the ladder in float32, "
            f"warm = median of {result['repeats']} after compile. Measured by")
    cap = benchlib.caption("bench_accuracy.py", machine, quick, what)
    out = {}

    rows = []
    for preset, p in result["presets"].items():
        f = p["fields"]
        regimes = p["regimes"]
        worst_regime = max(regimes, key=lambda r: regimes[r]["err"])
        rows.append((f"`{preset}`", f"SmoothTracker, Δs {f['support_step']:g}, Δx {f['grid_step']:g}, "
                     f"{f['newton_iterations']} Newton iteration{'s' if f['newton_iterations'] > 1 else ''}"
                     + (" (float64 as wired; measured here in float32)" if p["x64"] else ""),
                     f"{_pct(p['worst_err'], '.3f')} ({REGIME_LABELS[worst_regime]})",
                     *(_pct(regimes.get(r, {}).get("err"), ".3f") for r in REGIMES),
                     _ms(p["warm_s_figure_3a"]), _ms(regimes.get("bumps", {}).get("warm_s"))))
    out["accuracy-presets"] = cap + "\n\n" + benchlib.markdown_table(
        ("preset (`--accuracy`)", "solver and steps (σ)", "worst error of λ, A (regime)",
         *(REGIME_LABELS[r] for r in REGIMES), "warm 3(a)", "warm bumps"), rows)

    rows = []
    for regime, r in ref.items():
        h = result["halved"][regime]
        rows.append((REGIME_LABELS[regime], REGIMES[regime]["Gamma"], f"{REGIMES[regime]['L_over_sigma']:g}",
                     f"{r['wavelength_nm']:.3f}", f"{r['amplitude_nm']:.5f}", f"{h['wavelength_nm']:.3f}",
                     f"{h['amplitude_nm']:.5f}", _pct(relative(h["wavelength_nm"], r["wavelength_nm"]), "+.4f"),
                     _pct(relative(h["amplitude_nm"], r["amplitude_nm"]), "+.4f")))
    out["accuracy-reference"] = cap + "\n\n" + benchlib.markdown_table(
        ("regime", "Γ", "L/σ", "λ (nm)", "A (nm)", "λ at 2× steps", "A at 2× steps", "λ diff", "A diff"), rows)

    rows = []
    for row in result["rows"]:
        if "error" in row:
            rows.append((row["label"], row["regime"], f"error: {row['error']}", "", "", "", "", "", ""))
            continue
        mem = row["xla_memory"]["total_bytes"] / 2**20 if row.get("xla_memory") else float("nan")
        lam = "—" if row["wavelength_nm"] is None else f"{row['wavelength_nm']:.3f}"
        rows.append((row["label"], REGIME_LABELS[row["regime"]], lam, f"{row['amplitude_nm']:.5f}", _pct(row["rel_err_wavelength"]),
                     _pct(row["rel_err_amplitude"]), f"{1e3 * row['warm_median_s']:.1f}", f"{row['compile_s']:.2f}",
                     f"{mem:.2f}"))
    out["accuracy-ladder"] = cap + "\n\n" + benchlib.markdown_table(
        ("configuration", "regime", "λ (nm)", "A (nm)", "λ err", "A err", "warm (ms)", "compile (s)",
         "XLA memory (MiB)"), rows)

    rows = []
    configs = result["configs"]
    for name, c in sorted(configs.items(), key=lambda kv: kv[1]["warm_s_figure_3a"] or math.inf):
        bumps = c["regimes"].get("bumps", {}).get("warm_s")
        rows.append((name, _pct(c["worst_err"], ".3f"), f"{1e3 * (c['warm_s_figure_3a'] or math.nan):.1f}",
                     f"{1e3 * (bumps or math.nan):.1f}", f"{c['compile_s_max']:.2f}",
                     "*" if name in result["pareto_front"] else ""))
    out["accuracy-front"] = (cap + " *Worst error over the three regimes (the larger of λ's and A's) against the "
                             "figure-3(a) warm time; the Pareto front marked \\*.*\n\n" + benchlib.markdown_table(
        ("configuration", "worst error", "warm 3(a) (ms)", "warm bumps (ms)", "compile (s)", "front"), rows))
    return out


def notes(result):
    text = []
    if result.get("dynamic_note"):
        text.append(result["dynamic_note"])
    text.append(f"Peak RSS of the benchmark process: {result['peak_rss_mib']:.0f} MiB. "
                f"Total run {result['total_s']:.0f} s.")
    return text


def plot(result, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    markers = {"smooth": "o", "quasistatic": "s", "dynamic": "^"}
    colours = {"smooth": "tab:blue", "quasistatic": "tab:orange", "dynamic": "tab:green"}
    fig, axes = plt.subplots(1, len(REGIMES) + 1, figsize=(4.2 * (len(REGIMES) + 1), 4.0), sharey=True)
    floor = 1e-6
    panels = [(regime, regime) for regime in REGIMES] + [("worst", "worst of the three (time: figure 3(a))")]
    for ax, (key, title) in zip(axes, panels):
        pts, fams = [], []
        for name, c in result["configs"].items():
            if key == "worst":
                if not c["complete"]:
                    continue
                t, e = c["warm_s_figure_3a"], c["worst_err"]
            else:
                if key not in c["regimes"]:
                    continue
                t, e = c["regimes"][key]["warm_s"], c["regimes"][key]["err"]
            if not math.isfinite(e):
                continue
            pts.append((t, max(e, floor)))
            fams.append(c["family"])
        for fam in markers:
            xs = [p[0] for p, f in zip(pts, fams) if f == fam]
            ys = [p[1] for p, f in zip(pts, fams) if f == fam]
            if xs:
                ax.loglog(xs, ys, markers[fam], color=colours[fam], label=fam, ms=7, alpha=0.85)
        front = pareto(pts)
        if front:
            ax.loglog([pts[i][0] for i in front], [pts[i][1] for i in front], "k--", lw=1, label="Pareto front")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("warm time per line (s)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("max(|λ err|, |A err|) vs converged")
    axes[0].legend(fontsize=8)
    fig.suptitle("rippljax: accuracy against time (float32, 2-core CPU)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="the three presets, no dynamic tip, a coarser reference (a smoke check)")
    parser.add_argument("--repeats", type=int, default=3, help="warm runs per configuration (median) [3]")
    parser.add_argument("--no-dynamic", action="store_true", help="skip the dynamic tip even if it exists")
    parser.add_argument("--output-dir", type=Path, default=benchlib.RESULTS, help="[benchmarks/results]")
    args = parser.parse_args(argv)
    if args.repeats < 3:
        parser.error("--repeats: at least 3")

    start = time.perf_counter()
    import jax

    import rippljax as rj

    sys.stderr.write(f"rippljax from {rj.__file__}\n")
    sys.stderr.write("reference runs (float64) ...\n")
    reference, halved, reference_rows = {}, {}, []
    ref_fields, halved_fields = (QUICK_REFERENCE, QUICK_HALVED) if args.quick else (REFERENCE, HALVED)
    with jax.enable_x64(True):
        for regime in REGIMES:
            for store, fields in ((reference, ref_fields), (halved, halved_fields)):
                t0 = time.perf_counter()
                row = measure(jax, rj, "quasistatic", fields, regime, repeats=1)
                store[regime] = row
                reference_rows.append(row)
                sys.stderr.write(f"  {regime} {label('quasistatic', fields)}: λ = {row['wavelength_nm']}, "
                                 f"A = {row['amplitude_nm']:.6f} ({time.perf_counter() - t0:.1f} s)\n")

    ladder = [(f, dict(x)) for f, x in (QUICK if args.quick else LADDER)]
    rows = []
    for family, fields in ladder:
        for regime in REGIMES:
            try:
                row = measure(jax, rj, family, fields, regime, args.repeats)
            except Exception as error:  # keep the other rungs
                traceback.print_exc()
                row = {"family": family, "fields": fields, "label": label(family, fields), "regime": regime,
                       "error": f"{type(error).__name__}: {error}"}
            rows.append(row)
            sys.stderr.write(f"  {row['label']} {regime}: " + (
                row.get("error") or f"λ = {row['wavelength_nm']}, A = {row['amplitude_nm']:.5f}, "
                f"warm {1e3 * row['warm_median_s']:.1f} ms, compile {row['compile_s']:.1f} s") + "\n")

    dynamic_note = None
    if args.no_dynamic or args.quick:
        dynamic_note = f"The dynamic tip was skipped ({'--quick' if args.quick else '--no-dynamic'})."
    elif not hasattr(rj, "DynamicTip"):
        dynamic_note = "rippljax.DynamicTip does not exist in this checkout: the dynamic-tip rows are missing."
    else:
        over_budget = False
        for fields in DYNAMIC:
            if over_budget:
                break
            for regime in REGIMES:
                try:
                    row = measure(jax, rj, "dynamic", dict(fields), regime, args.repeats)
                except Exception as error:
                    traceback.print_exc()
                    row = {"family": "dynamic", "fields": fields, "label": label("dynamic", fields), "regime": regime,
                           "error": f"{type(error).__name__}: {str(error).splitlines()[0][:200]}"}
                rows.append(row)
                sys.stderr.write(f"  {row['label']} {regime}: " + (
                    row.get("error") or f"λ = {row['wavelength_nm']}, A = {row['amplitude_nm']:.5f}, "
                    f"warm {1e3 * row['warm_median_s']:.1f} ms, compile {row['compile_s']:.1f} s") + "\n")
                if row.get("warm_median_s", 0.0) > DYNAMIC_BUDGET_S:
                    over_budget = True
        dynamic_note = (
            "DynamicTip (overdamped, Tsit5 + PID, default tolerances) at damping ε = γv/(kσ): its error against "
            "the quasi-static reference is mostly the physics of a finite damping time (it vanishes as ε → 0), "
            "not resolution."
            + (" Smaller ε were skipped: one line took longer than the budget." if over_budget else "")
        )

    configs = summarise(rows, reference)
    complete = {n: c for n, c in configs.items() if c["complete"] and math.isfinite(c["worst_err"])}
    names = list(complete)
    front_idx = pareto([(complete[n]["warm_s_figure_3a"], complete[n]["worst_err"]) for n in names])
    machine = benchlib.machine_info()
    result = {
        "regimes": REGIMES,
        "scene": {"sigma_nm": SIGMA_NM, "N_nm_s": N_NM_S, "k_N_m": K_N_M, "v_um_s": V_UM_S, "alpha": 0.5},
        "reference_definition": (f"QuasistaticTracker, Δs {ref_fields['support_step']:g}σ, Δx {ref_fields['grid_step']:g}σ, "
                                 f"float64; halving check at Δs {halved_fields['support_step']:g}σ, "
                                 f"Δx {halved_fields['grid_step']:g}σ"),
        "reference": {r: {k: v[k] for k in ("wavelength_nm", "amplitude_nm", "n_slips", "warm_median_s")} for r, v in reference.items()},
        "halved": {r: {k: v[k] for k in ("wavelength_nm", "amplitude_nm", "n_slips", "warm_median_s")} for r, v in halved.items()},
        "reference_rows": reference_rows,
        "repeats": args.repeats,
        "rows": rows,
        "configs": configs,
        "pareto_front": [names[i] for i in front_idx],
        "presets": wired_presets(configs),
        "dynamic_note": dynamic_note,
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "quick": args.quick,
    }
    result["total_s"] = time.perf_counter() - start
    out = tables(result, machine, args.quick)
    for content in out.values():
        print(content + "\n")
    benchlib.write_results("accuracy", title="Accuracy against time (benchmarks/bench_accuracy.py)", tables=out,
                           data=result, machine=machine, quick=args.quick, out_dir=args.output_dir,
                           notes=notes(result))
    figure = FIGURE if not args.quick and args.output_dir == benchlib.RESULTS else \
        Path(args.output_dir) / f"accuracy_pareto{'_quick' if args.quick else ''}.png"
    plot(result, figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
