"""What accuracy costs in time: λ and A error against warm time over a ladder of resolutions.

Run from the repository root (≈ 10-15 minutes on a loaded 2-core CPU):

    python benchmarks/bench_accuracy.py            # everything
    python benchmarks/bench_accuracy.py --quick    # two rungs per solver, to check the script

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
order in the support step).

Per configuration and regime: λ and A (float32, the default precision), their
relative error against the reference, the compile time (``jit(...).lower().compile()``),
the warm time (median of ``--repeats`` runs after compile, ``block_until_ready``),
and XLA's compiled memory (``memory_analysis()``: arguments + outputs + temporaries).
The process's peak RSS is reported once (a per-configuration RSS would need a
process per configuration). Writes ``benchmarks/results/accuracy.json`` and
``.md`` and ``docs/accuracy_pareto.png``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import statistics
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS_JSON = HERE / "results" / "accuracy.json"
RESULTS_MD = HERE / "results" / "accuracy.md"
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
QUICK = [LADDER[0], LADDER[2], LADDER[9], LADDER[11]]
#: hook for the diffrax dynamic tip: dimensionless damping ε and its resolution
DYNAMIC = [
    dict(epsilon=0.03, support_step=0.02, grid_step=0.04),
    dict(epsilon=0.01, support_step=0.02, grid_step=0.04),
]
#: skip the remaining dynamic rungs once one warm line takes longer than this (s)
DYNAMIC_BUDGET_S = 20.0
REFERENCE = dict(support_step=0.002, grid_step=0.01, newton_iterations=4)
HALVED = dict(support_step=0.004, grid_step=0.02, newton_iterations=4)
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


def measure(jax, rj, family, fields, regime, repeats):
    """Compile, run ``repeats`` warm times; λ, A and costs of one configuration on one regime."""
    scene = scene_for(rj, regime)
    solver = make_solver(rj, family, fields, scene)
    layout = rj.layout_for(REGIMES[regime]["L_over_sigma"], solver)

    def line(sc):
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


def markdown(result):
    ref = result["reference"]
    lines = ["# Accuracy against time (benchmarks/bench_accuracy.py)", ""]
    m = result["machine"]
    lines.append(f"Machine: {m['cpu_count']} CPUs, {m['platform']}, Python {m['python']}, JAX {m['jax']} "
                 f"({m['backend']}); ladder in float32, reference in float64; warm = median of {result['repeats']}.")
    lines.append("")
    lines.append("Converged reference (QuasistaticTracker, float64) and its halving check:")
    lines.append("")
    lines.append("| regime | Γ | L/σ | λ (nm) | A (nm) | λ at 2× steps | A at 2× steps | λ diff | A diff |")
    lines.append("|---|---|---|---|---|---|---|---|---|")
    for regime, r in ref.items():
        h = result["halved"][regime]
        lines.append(
            f"| {regime} | {REGIMES[regime]['Gamma']} | {REGIMES[regime]['L_over_sigma']:g} | {r['wavelength_nm']:.3f} | "
            f"{r['amplitude_nm']:.5f} | {h['wavelength_nm']:.3f} | {h['amplitude_nm']:.5f} | "
            f"{100 * relative(h['wavelength_nm'], r['wavelength_nm']):+.4f} % | "
            f"{100 * relative(h['amplitude_nm'], r['amplitude_nm']):+.4f} % |"
        )
    lines.append("")
    lines.append("| configuration | regime | λ (nm) | A (nm) | λ err | A err | warm (ms) | compile (s) | XLA memory (MiB) |")
    lines.append("|---|---|---|---|---|---|---|---|---|")
    for row in result["rows"]:
        if "error" in row:
            lines.append(f"| {row['label']} | {row['regime']} | error: {row['error']} | | | | | | |")
            continue
        mem = row["xla_memory"]["total_bytes"] / 2**20 if row.get("xla_memory") else float("nan")
        lam = "—" if row["wavelength_nm"] is None else f"{row['wavelength_nm']:.3f}"
        el = "—" if row["rel_err_wavelength"] is None else f"{100 * row['rel_err_wavelength']:+.3f} %"
        lines.append(
            f"| {row['label']} | {row['regime']} | {lam} | {row['amplitude_nm']:.5f} | {el} | "
            f"{100 * row['rel_err_amplitude']:+.3f} % | {1e3 * row['warm_median_s']:.1f} | {row['compile_s']:.2f} | {mem:.2f} |"
        )
    lines.append("")
    lines.append("Worst error over the three regimes (max of |λ err|, |A err|) against the figure-3(a) warm time; "
                 "Pareto front marked *:")
    lines.append("")
    lines.append("| configuration | worst error | warm 3(a) (ms) | warm bumps (ms) | compile (s) | front |")
    lines.append("|---|---|---|---|---|---|")
    configs = result["configs"]
    for name, c in sorted(configs.items(), key=lambda kv: kv[1]["warm_s_figure_3a"] or math.inf):
        front = "*" if name in result["pareto_front"] else ""
        bumps = c["regimes"].get("bumps", {}).get("warm_s")
        lines.append(f"| {name} | {100 * c['worst_err']:.3f} % | {1e3 * (c['warm_s_figure_3a'] or math.nan):.1f} | "
                     f"{1e3 * (bumps or math.nan):.1f} | {c['compile_s_max']:.2f} | {front} |")
    lines.append("")
    lines.append("The presets as wired (`--accuracy`; measured here in float32; precise runs in float64):")
    lines.append("")
    for preset, p in result["presets"].items():
        lines.append(f"- `{preset}`: {p['config']} — worst error {100 * p['worst_err']:.3f} %, "
                     f"figure-3(a) warm {1e3 * p['warm_s_figure_3a']:.1f} ms")
    if result.get("dynamic_note"):
        lines.append("")
        lines.append(result["dynamic_note"])
    lines.append("")
    lines.append(f"Peak RSS of the benchmark process: {result['peak_rss_mib']:.0f} MiB. Total run {result['total_s']:.0f} s.")
    return "\n".join(lines) + "\n"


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
    parser.add_argument("--quick", action="store_true", help="two rungs per tracker (checks the script)")
    parser.add_argument("--repeats", type=int, default=3, help="warm runs per configuration (median) [3]")
    parser.add_argument("--no-dynamic", action="store_true", help="skip the dynamic tip even if it exists")
    parser.add_argument("--out", type=Path, default=RESULTS_JSON, help="JSON output [benchmarks/results/accuracy.json]")
    args = parser.parse_args(argv)
    if args.repeats < 3:
        parser.error("--repeats: at least 3")

    start = time.perf_counter()
    import jax

    import rippljax as rj

    sys.stderr.write(f"rippljax from {rj.__file__}\n")
    sys.stderr.write("reference runs (float64) ...\n")
    reference, halved, reference_rows = {}, {}, []
    with jax.enable_x64(True):
        for regime in REGIMES:
            for store, fields in ((reference, REFERENCE), (halved, HALVED)):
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
    if args.no_dynamic:
        dynamic_note = "The dynamic tip was skipped (--no-dynamic)."
    elif not hasattr(rj, "DynamicTip"):
        dynamic_note = "rippljax.DynamicTip does not exist in this checkout: the dynamic-tip rows are missing."
    else:
        over_budget = False
        for fields in DYNAMIC[:1] if args.quick else DYNAMIC:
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
    result = {
        "machine": {
            "cpu_count": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
            "jax": jax.__version__, "backend": jax.default_backend(),
        },
        "regimes": REGIMES,
        "scene": {"sigma_nm": SIGMA_NM, "N_nm_s": N_NM_S, "k_N_m": K_N_M, "v_um_s": V_UM_S, "alpha": 0.5},
        "reference_definition": f"QuasistaticTracker({REFERENCE}) in float64; halving check at {HALVED}",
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
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1, default=float))
    text = markdown(result)
    args.out.with_suffix(".md").write_text(text)
    plot(result, FIGURE if args.out == RESULTS_JSON else args.out.with_suffix(".png"))
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
