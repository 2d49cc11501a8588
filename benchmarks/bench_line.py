"""Benchmark one scan line of the paper's figure 3(a) (Γ = 0.6, L = 10 µm, σ = 50 nm), and old against new.

Run from the repository root:

    python benchmarks/bench_line.py            # the benchmark (a few minutes on 2 cores)
    python benchmarks/bench_line.py --quick    # a smoke check (about a minute)

It writes ``benchmarks/results/line.json`` and ``line.md`` with two tables:
``line`` (this tree) and ``line-baseline`` (this tree against ``--baseline REF``).

Stages of ``line``:

1. compile time of the single-line SmoothTracker simulation (AOT lower + compile);
2. warm single-line median for SmoothTracker (its default, the ``--accuracy
   default`` preset), the ``fast`` preset and QuasistaticTracker (its default);
3. ``jax.vmap`` over 256 lines (N0 from 0.58e-12 to 0.62e-12 J/s): warm median, lines/s;
4. the NumPy reference (tests/reference_numpy.py) at the default tracker's
   resolution, at its own default (dx = 1/25, ds = 1/100 σ) and, once,
   converged (dx = 1/50, ds = 1/200), with λ and A of every row and their
   deviation from the converged reference; and the cheapest resolution of
   REF_LADDER that is as accurate as the default tracker on figure 3(a), and
   the one as accurate as ``--accuracy fast``;
5. the speed-up of the default tracker over NumPy at equal resolution and at
   equal accuracy (single line and per line in vmap); the same for ``fast``;
6. peak memory of ``jax.value_and_grad`` of ``smooth_amplitude_nm`` w.r.t. N0
   for one line, in a fresh process (benchmarks/line_probe.py: the increase of
   ``ru_maxrss`` over compile and first run, the imports' high-water mark reset
   first), and XLA's ``memory_analysis()``; again with XLA's legacy CPU emitters
   (LEAN_COMPILE_FLAG); the forward pass alone for comparison.

``--quick`` runs 3 repeats, 8 lines in vmap, a three-rung NumPy ladder, one
old/new round, and skips the quasistatic tracker, the fast vmap, the NumPy
reference's own default and the two extra memory probes.

``line-baseline`` (the bar: the figure-3(a) line no slower, the gradient
compiled in no more memory): the tree of ``--baseline REF`` (default 35f14dd,
the commit before the solver redesign) is exported with ``git archive REF | tar
-x`` into a temporary directory, and benchmarks/line_probe.py runs in fresh
processes with PYTHONPATH set to that tree or to this one (PYTHONPATH comes
before the editable install), alternating old and new process by process
(old, new, new, old, ...) ``--rounds`` times: the warm median of the default
line (each process's median of ``--repeats`` warm runs; the table gives the
median over processes), its compile time, and the peak RSS of compiling
``value_and_grad`` of the smooth amplitude (``--memory-rounds`` processes each).

Every stage is guarded: a failing stage is reported as an error row and the
others still run. Times are wall-clock (``time.perf_counter``) with
``block_until_ready``; JAX runs at its default precision (float32 unless
JAX_ENABLE_X64 is set), the NumPy reference in float64. The memory probes run
before this process imports JAX (a child's ``ru_maxrss`` starts at its parent's
peak RSS on Linux).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

import benchlib
from benchlib import ROOT, finite as _float, timed as _timed

HERE = Path(__file__).resolve().parent
PROBE = HERE / "line_probe.py"

#: The commit before the solver redesign: the default --baseline.
DEFAULT_BASELINE = "35f14dd"

N0_RANGE = (0.58e-12, 0.62e-12)
# NumPy reference resolutions (dx, ds) in units of σ
REF_DEFAULT = (1.0 / 25.0, 1.0 / 100.0)  # simulate_reference's own default
REF_CONVERGED = (1.0 / 50.0, 1.0 / 200.0)
# Candidates for "the NumPy reference as accurate as the tracker": the cheapest of these
# whose worst error in λ and A on figure 3(a) (against REF_CONVERGED) is at most the
# tracker's is taken. Its error does not fall monotonically with the step, so several
# are tried, coarse first.
REF_LADDER = (  # (ds, dx)
    (0.2, 0.2), (0.1, 0.2), (0.1, 0.1), (0.08, 0.08), (0.0625, 0.0625), (0.05, 0.05),
    (0.04, 0.04), (0.04, 0.02), (0.04, 0.01), (0.02, 0.02), (0.01, 0.02))
QUICK_LADDER = ((0.2, 0.2), (0.1, 0.1), (0.04, 0.04))

#: XLA:CPU's legacy emitters, which compile the same gradient program in less memory.
LEAN_COMPILE_FLAG = "--xla_cpu_use_fusion_emitters=false"


def _stage(results, name, fn):
    """Run one stage; on failure record the error and carry on."""
    t = time.perf_counter()
    print(f"[bench] {name} ...", file=sys.stderr, flush=True)
    try:
        value = fn()
    except Exception as error:  # noqa: BLE001 - a benchmark stage must not kill the rest
        traceback.print_exc(file=sys.stderr)
        value = {"error": f"{type(error).__name__}: {error}"}
    value["stage_wall_s"] = time.perf_counter() - t
    results[name] = value
    print(f"[bench] {name}: {value['stage_wall_s']:.1f} s", file=sys.stderr, flush=True)
    return value


# ---------------------------------------------------------------------------
# JAX stages
# ---------------------------------------------------------------------------
def _line_fn(solver, layout):
    import rippljax as rj

    def run(scene):
        return rj.observables(rj.simulate(scene, solver, layout=layout))

    return run


def bench_compile(scene):
    import jax
    import rippljax as rj

    solver = rj.SmoothTracker()
    layout = rj.layout_for(scene.length_over_sigma, solver)
    t = time.perf_counter()
    lowered = jax.jit(_line_fn(solver, layout)).lower(scene)
    t_lower = time.perf_counter() - t
    t = time.perf_counter()
    compiled = lowered.compile()
    t_compile = time.perf_counter() - t
    t = time.perf_counter()
    jax.block_until_ready(compiled(scene))
    t_first = time.perf_counter() - t
    return {
        "solver": "SmoothTracker",
        "layout": layout._asdict(),
        "lower_s": t_lower,
        "compile_s": t_compile,
        "lower_plus_compile_s": t_lower + t_compile,
        "first_run_s": t_first,
    }


def bench_single(scene, solver, repeats):
    import jax
    import rippljax as rj

    layout = rj.layout_for(scene.length_over_sigma, solver)
    t = time.perf_counter()
    compiled = jax.jit(_line_fn(solver, layout)).lower(scene).compile()
    t_compile = time.perf_counter() - t
    jax.block_until_ready(compiled(scene))  # warm-up
    obs, times = _timed(lambda: jax.block_until_ready(compiled(scene)), repeats)
    return {
        "solver": type(solver).__name__,
        "support_step_sigma": solver.support_step,
        "grid_step_sigma": solver.grid_step,
        "layout": layout._asdict(),
        "compile_s": t_compile,
        "repeats": repeats,
        "times_s": times,
        "median_s": statistics.median(times),
        "wavelength_nm": _float(obs.wavelength_nm),
        "amplitude_nm": _float(obs.amplitude_nm),
        "smooth_wavelength_nm": _float(obs.smooth_wavelength_nm),
        "smooth_amplitude_nm": _float(obs.smooth_amplitude_nm),
        "n_slips": int(obs.n_slips),
    }


def bench_vmap(n_lines, repeats, length_over_sigma, solver=None):
    import jax
    import jax.numpy as jnp
    import numpy as np
    import rippljax as rj

    solver = rj.SmoothTracker() if solver is None else solver
    layout = rj.layout_for(length_over_sigma, solver)
    f = jax.vmap(lambda n0: rj.observables(rj.simulate(rj.make_scene(N0_J_s=n0), solver, layout=layout)))
    n0 = jnp.linspace(N0_RANGE[0], N0_RANGE[1], n_lines)
    t = time.perf_counter()
    compiled = jax.jit(f).lower(n0).compile()
    t_compile = time.perf_counter() - t
    t = time.perf_counter()
    jax.block_until_ready(compiled(n0))  # warm-up
    t_first = time.perf_counter() - t
    obs, times = _timed(lambda: jax.block_until_ready(compiled(n0)), repeats)
    median = statistics.median(times)
    lam = np.asarray(obs.wavelength_nm, dtype=float)
    amp = np.asarray(obs.amplitude_nm, dtype=float)
    return {
        "solver": "SmoothTracker",
        "n_lines": n_lines,
        "N0_J_s_range": list(N0_RANGE),
        "compile_s": t_compile,
        "first_run_s": t_first,
        "repeats": repeats,
        "times_s": times,
        "median_s": median,
        "lines_per_s": n_lines / median,
        "per_line_s": median / n_lines,
        "wavelength_nm_min": _float(np.nanmin(lam)) if np.isfinite(lam).any() else None,
        "wavelength_nm_max": _float(np.nanmax(lam)) if np.isfinite(lam).any() else None,
        "amplitude_nm_min": _float(amp.min()),
        "amplitude_nm_max": _float(amp.max()),
        "n_rippled": int(np.asarray(obs.rippled).sum()),
    }


# ---------------------------------------------------------------------------
# NumPy reference
# ---------------------------------------------------------------------------
def bench_reference(scene, dx, ds, repeats):
    if str(ROOT / "tests") not in sys.path:
        sys.path.insert(0, str(ROOT / "tests"))
    from reference_numpy import observables, simulate_reference

    Gamma = float(scene.Gamma)
    alpha = float(scene.alpha)
    L = float(scene.length_over_sigma)
    result, times = _timed(
        lambda: simulate_reference(Gamma, alpha=alpha, length_over_sigma=L, dx=dx, ds=ds), repeats
    )
    obs = observables(result, float(scene.N_nm_s), float(scene.sigma_nm), float(scene.v_um_s))
    return {
        "dx_sigma": dx,
        "ds_sigma": ds,
        "scheme": "trapezoid",
        "locate_folds": True,
        "repeats": repeats,
        "times_s": times,
        "median_s": statistics.median(times),
        "wavelength_nm": _float(obs["wavelength_nm"]),
        "amplitude_nm": _float(obs["amplitude_nm"]),
        "n_slips": obs["n_slips"],
    }


def worst_error(row, converged):
    """The larger relative error of λ and A against the converged reference."""
    return max(abs(row[k] / converged[k] - 1.0) for k in ("wavelength_nm", "amplitude_nm"))


def numpy_ladder(scene, converged, ladder=REF_LADDER):
    """Each ladder resolution once: its time and its worst error on figure 3(a)."""
    rows = []
    for ds, dx in ladder:
        r = bench_reference(scene, dx, ds, 1)
        r["worst_error"] = worst_error(r, converged)
        rows.append(r)
        print(f"  NumPy ds {ds:g}, dx {dx:g}: {1e3 * r['median_s']:.0f} ms, worst error {100 * r['worst_error']:.3f} %",
              file=sys.stderr, flush=True)
    return {"rows": rows}


# ---------------------------------------------------------------------------
# fresh-process probes (benchmarks/line_probe.py) of a tree: this one or --baseline's
# ---------------------------------------------------------------------------
def export_tree(ref):
    """``git archive REF | tar -x`` into a new temporary directory; (directory, full commit)."""
    commit = benchlib.git("rev-parse", "--verify", f"{ref}^{{commit}}")
    if not commit:
        raise RuntimeError(f"--baseline: {ref!r} is not a commit of this repository")
    directory = Path(tempfile.mkdtemp(prefix=f"rippljax-{commit[:7]}-"))
    archive = subprocess.Popen(["git", "archive", "--format=tar", commit], cwd=ROOT, stdout=subprocess.PIPE)
    untar = subprocess.run(["tar", "-x", "-C", str(directory)], stdin=archive.stdout, capture_output=True)
    archive.stdout.close()
    if archive.wait() != 0 or untar.returncode != 0:
        shutil.rmtree(directory, ignore_errors=True)
        raise RuntimeError(f"--baseline: could not export {ref}: {untar.stderr.decode(errors='replace')[-500:]}")
    return directory, commit


def probe(tree, mode, *, repeats=7, xla_flags=None, timeout_s=300):
    """Run line_probe.py in a fresh interpreter with ``rippljax`` imported from ``tree``."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree)
    env["RIPPLJAX_PROBE_EXPECT"] = str(tree)
    if xla_flags:
        env["XLA_FLAGS"] = f"{env.get('XLA_FLAGS', '')} {xla_flags}".strip()
    proc = subprocess.run([sys.executable, str(PROBE), mode, "--repeats", str(repeats)], capture_output=True,
                          text=True, timeout=timeout_s, cwd=tempfile.gettempdir(), env=env)
    for line in proc.stdout.splitlines():
        if line.startswith("PROBE_JSON "):
            return json.loads(line[len("PROBE_JSON "):])
    raise RuntimeError(f"line_probe {mode} on {tree} exited {proc.returncode}: {proc.stderr.strip()[-2000:]}")


def alternating(trees, rounds):
    """The order of the probes: old, new, then new, old, ... (each round reverses the last)."""
    order = []
    for r in range(rounds):
        order += trees if r % 2 == 0 else trees[::-1]
    return order


def median_record(records, key):
    """The record whose ``key`` is the median (the lower middle one for an even count)."""
    ranked = sorted(records, key=lambda r: r[key])
    return ranked[(len(ranked) - 1) // 2]


def side_by_side(old_tree, new_tree, rounds, memory_rounds, repeats):
    """Both trees' default line (time) and gradient compile (memory), process by process, alternating."""
    trees = {"old": old_tree, "new": new_tree}
    out = {"time": {"old": [], "new": []}, "grad_memory": {"old": [], "new": []}, "order": {}}
    order = alternating(["old", "new"], memory_rounds)
    out["order"]["grad_memory"] = order
    for which in order:
        r = probe(trees[which], "grad")
        out["grad_memory"][which].append(r)
        print(f"  grad memory, {which}: +{r['maxrss_increase_mib']:.0f} MiB, compile {r['compile_s']:.1f} s",
              file=sys.stderr, flush=True)
    order = alternating(["old", "new"], rounds)
    out["order"]["time"] = order
    for which in order:
        r = probe(trees[which], "time", repeats=repeats)
        out["time"][which].append(r)
        print(f"  line, {which}: {1e3 * r['median_s']:.2f} ms (compile {r['compile_s']:.1f} s)",
              file=sys.stderr, flush=True)
    summary = {}
    for which in ("old", "new"):
        t = out["time"][which]
        m = out["grad_memory"][which]
        summary[which] = {
            "line_median_s": statistics.median(r["median_s"] for r in t),
            "line_process_medians_s": [r["median_s"] for r in t],
            "line_process_min_s": [r["min_s"] for r in t],
            "compile_s": statistics.median(r["lower_s"] + r["compile_s"] for r in t),
            "wavelength_nm": t[-1]["wavelength_nm"], "amplitude_nm": t[-1]["amplitude_nm"],
            "n_steps": t[-1]["n_steps"],
            "grad_compile_maxrss_increase_mib": statistics.median(r["maxrss_increase_mib"] for r in m),
            "grad_compile_maxrss_increases_mib": [r["maxrss_increase_mib"] for r in m],
            "grad_compile_s": statistics.median(r["compile_s"] for r in m),
            "grad_warm_s": statistics.median(r["warm_median_s"] for r in m),
            "grad_xla_temp_bytes": m[-1].get("temp_size_in_bytes"),
            "smooth_amplitude_nm": m[-1].get("value_nm"),
        }
    summary["ratio_line"] = summary["new"]["line_median_s"] / summary["old"]["line_median_s"]
    summary["ratio_grad_memory"] = (summary["new"]["grad_compile_maxrss_increase_mib"]
                                    / summary["old"]["grad_compile_maxrss_increase_mib"])
    summary["ratio_compile"] = summary["new"]["compile_s"] / summary["old"]["compile_s"]
    summary["ratio_grad_compile"] = summary["new"]["grad_compile_s"] / summary["old"]["grad_compile_s"]
    out["summary"] = summary
    return out


def baseline_table(res, quick, machine):
    b = res.get("baseline", {})
    if "error" in b:
        return f"*The side-by-side run failed: {b['error']}*"
    s = b["summary"]
    old, new = s["old"], s["new"]
    n_proc = len(old["line_process_medians_s"])
    n_mem = len(old["grad_compile_maxrss_increases_mib"])
    repeats = b["time"]["old"][0]["repeats"]

    def ms_list(xs):
        return ", ".join(f"{1e3 * x:.2f}" for x in xs) + " ms"

    rows = [
        (f"figure-3(a) default line, warm (median over {n_proc} process{'es' if n_proc > 1 else ''} of each "
         f"one's median of {repeats} runs)",
         _fmt_time(old["line_median_s"]), _fmt_time(new["line_median_s"]), f"{s['ratio_line']:.3f}"),
        ("… each process's median, in run order", ms_list(old["line_process_medians_s"]),
         ms_list(new["line_process_medians_s"]), ""),
        ("… each process's fastest run (less sensitive to a loaded machine)", ms_list(old["line_process_min_s"]),
         ms_list(new["line_process_min_s"]),
         f"{statistics.median(new['line_process_min_s']) / statistics.median(old['line_process_min_s']):.3f}"),
        ("compile of the line (lower + compile, median)", _fmt_time(old["compile_s"]), _fmt_time(new["compile_s"]),
         f"{s['ratio_compile']:.3f}"),
        (f"`value_and_grad` of the smooth A w.r.t. N0: peak RSS of compile + first run (median of {n_mem})",
         f"+{old['grad_compile_maxrss_increase_mib']:.1f} MiB", f"+{new['grad_compile_maxrss_increase_mib']:.1f} MiB",
         f"{s['ratio_grad_memory']:.3f}"),
        ("… its compile time, warm run, XLA temp",
         f"{old['grad_compile_s']:.2f} s, {_fmt_time(old['grad_warm_s'])}, {_mib(old['grad_xla_temp_bytes'])}",
         f"{new['grad_compile_s']:.2f} s, {_fmt_time(new['grad_warm_s'])}, {_mib(new['grad_xla_temp_bytes'])}",
         f"{s['ratio_grad_compile']:.3f} (compile)"),
        ("λ, A of the line (nm); scan steps", f"{old['wavelength_nm']:.3f}, {old['amplitude_nm']:.5f}; {old['n_steps']}",
         f"{new['wavelength_nm']:.3f}, {new['amplitude_nm']:.5f}; {new['n_steps']}", ""),
    ]
    ref = b["ref"] if b["commit"].startswith(b["ref"]) else f"{b['ref']} ({b['commit'][:7]})"
    header = ("Measurement (fresh process each, old and new alternating)", f"old: {ref}",
              f"new: {machine['tree']}", "new / old")
    what = (f"The figure-3(a) default line (SmoothTracker, Δs σ/5, Δx σ/5, float32) before the solver redesign "
            f"and now, measured by")
    return benchlib.caption("bench_line.py", machine, quick, what) + "\n\n" + benchlib.markdown_table(header, rows)


def _mib(n):
    return "n/a" if n is None else f"{n / 2**20:.2f} MiB"


# ---------------------------------------------------------------------------
# report
# ---------------------------------------------------------------------------
def _fmt_time(s):
    if s is None:
        return "—"
    if s < 1.0:
        return f"{s * 1e3:.1f} ms"
    return f"{s:.2f} s"


def _fmt(x, spec):
    return "—" if x is None else format(x, spec)


def _rel(x, ref):
    if x is None or ref is None or ref == 0:
        return "—"
    return f"{(x / ref - 1.0) * 100:+.3f} %"


def _err(r):
    return f"error: {r['error']}" if "error" in r else None


def report(res):
    conv = res.get("numpy_converged", {})
    lam_ref, amp_ref = conv.get("wavelength_nm"), conv.get("amplitude_nm")
    rows = []

    def add(name, resolution, value, r=None, lam=None, amp=None):
        if r is not None and "error" in r:
            rows.append((name, resolution, _err(r), "—", "—", "—", "—"))
            return
        rows.append(
            (name, resolution, value, _fmt(lam, ".3f"), _fmt(amp, ".4f"), _rel(lam, lam_ref), _rel(amp, amp_ref))
        )

    def res_of(key):
        r = res.get(key, {})
        return f"Δs {r['support_step_sigma']:g}, Δx {r['grid_step_sigma']:g}" if "support_step_sigma" in r else "—"

    c = res["compile"]
    add("Compile, default single line (lower + compile)", res_of("smooth"),
        None if "error" in c else f"{_fmt_time(c['lower_plus_compile_s'])} "
        f"(lower {_fmt_time(c['lower_s'])}, compile {_fmt_time(c['compile_s'])})", c)
    for key, label in (
        ("smooth", "SmoothTracker default, one line, warm median"),
        ("fast", "`--accuracy fast` (SmoothTracker), one line, warm median"),
        ("quasistatic", "QuasistaticTracker, one line, warm median"),
    ):
        if key not in res:  # not run (--quick)
            continue
        r = res[key]
        add(f"{label} (n={r.get('repeats', '?')})", res_of(key),
            None if "error" in r else _fmt_time(r["median_s"]), r, r.get("wavelength_nm"), r.get("amplitude_nm"))
    for key, label, of in (("vmap", "vmap, default", "smooth"), ("vmap_fast", "vmap, fast", "fast")):
        if key not in res:
            continue
        v = res[key]
        if "error" in v:
            add(label, res_of(of), None, v)
            continue
        rows.append((
            f"{label} {v['n_lines']} lines, warm median (n={v['repeats']})", res_of(of),
            f"{_fmt_time(v['median_s'])} = {v['lines_per_s']:.1f} lines/s ({_fmt_time(v['per_line_s'])}/line)",
            f"{_fmt(v['wavelength_nm_min'], '.1f')}–{_fmt(v['wavelength_nm_max'], '.1f')}",
            f"{_fmt(v['amplitude_nm_min'], '.4f')}–{_fmt(v['amplitude_nm_max'], '.4f')}",
            "(N0 range)", "(N0 range)",
        ))
    def accurate_label(key, name):
        if res.get(key, {}).get("as_accurate", True):
            return f"NumPy reference, cheapest as accurate as {name} on 3(a)"
        return f"NumPy reference, most accurate tried (none as accurate as {name} on 3(a))"

    for key, label in (
        ("numpy_equal", "NumPy reference, the default's resolution"),
        ("numpy_accuracy", accurate_label("numpy_accuracy", "default")),
        ("numpy_fast_accuracy", accurate_label("numpy_fast_accuracy", "fast")),
        ("numpy_default", "NumPy reference, its default"),
        ("numpy_converged", "NumPy reference, converged"),
    ):
        if key not in res:
            continue
        r = res[key]
        n = r.get("repeats", "?")
        resolution = f"ds {r['ds_sigma']:g}, dx {r['dx_sigma']:g}" if "ds_sigma" in r else "—"
        add(f"{label} ({'once' if n == 1 else f'median of {n}'})", resolution,
            None if "error" in r else f"{_fmt_time(r['median_s'])}/line", r, r.get("wavelength_nm"),
            r.get("amplitude_nm"))
    ladder = res.get("numpy_ladder", {}).get("rows", [])
    if ladder:
        tried = "; ".join(f"{r['ds_sigma']:g}/{r['dx_sigma']:g}: {100 * r['worst_error']:.3f} %, "
                          f"{_fmt_time(r['median_s'])}" for r in ladder)
        rows.append(("NumPy resolutions tried (ds/dx: worst error on 3(a), time)", "", tried, "", "", "", ""))
    for key, label, numpy_key in (("speedup", "default vs NumPy, equal resolution", "numpy_equal"),
                                  ("speedup_accuracy", "default vs NumPy, equal accuracy", "numpy_accuracy"),
                                  ("speedup_fast_accuracy", "fast vs NumPy, equal accuracy", "numpy_fast_accuracy")):
        s = res.get(key, {"error": "not run"})
        r = res.get(numpy_key, {})
        resolution = f"NumPy ds {r['ds_sigma']:g}, dx {r['dx_sigma']:g}" if "ds_sigma" in r else "—"
        if "error" in s:
            add(f"Speed-up {label}", resolution, None, s)
        else:
            bound = "" if r.get("as_accurate", True) else "≥ "  # NumPy less accurate there: a lower bound
            value = f"{bound}{_fmt(s.get('single_line'), '.1f')}× single line"
            if s.get("vmap_per_line") is not None:
                value += f", {bound}{s['vmap_per_line']:.1f}× per line in vmap"
            rows.append((f"Speed-up {label}", resolution, value, "", "", "", ""))
    for key, label in (("grad_memory", "value_and_grad(smooth A) w.r.t. N0, one line"),
                       ("grad_memory_lean", f"the same with XLA_FLAGS={LEAN_COMPILE_FLAG}"),
                       ("forward_memory", "forward smooth A, one line (for comparison)")):
        if key not in res:  # not run (--quick)
            continue
        m = res[key]
        if "error" in m:
            add(label, res_of("smooth"), None, m)
            continue
        temp = m.get("temp_size_in_bytes")
        temp_s = "n/a" if temp is None else f"{temp / 2**20:.2f} MiB"
        rows.append((label, res_of("smooth"),
                     f"peak RSS +{m['maxrss_increase_mib']:.1f} MiB (compile incl."
                     f"{'' if m.get('high_water_mark_reset') and not m.get('maxrss_floor_from_parent') else '; lower bound'}), "
                     f"run alone +{_fmt(m.get('run_only_maxrss_increase_mib'), '.1f')} MiB; XLA temp {temp_s}; "
                     f"compile {_fmt_time(m['compile_s'])}, warm {_fmt_time(m['warm_median_s'])}",
                     "", _fmt(m.get("value_nm"), ".4f") + " (smooth A)", "", ""))

    header = ("Measurement", "Resolution (σ)", "Value", "λ (nm)", "A (nm)", "λ vs converged", "A vs converged")
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(x) for x in row) + " |" for row in rows]
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="a smoke check: fewer repeats and lines, a short NumPy ladder, one round old/new")
    parser.add_argument("--repeats", type=int, help="warm repeats of a single line [7; quick 3]")
    parser.add_argument("--vmap-lines", type=int, help="lines in the vmap stage [256; quick 8]")
    parser.add_argument("--vmap-repeats", type=int, help="[3; quick 1]")
    parser.add_argument("--ref-repeats", type=int, help="NumPy reference repeats [3; quick 1]")
    parser.add_argument("--baseline", default=DEFAULT_BASELINE, metavar="REF",
                        help=f"git ref of the old code to run side by side [{DEFAULT_BASELINE}: before the redesign]")
    parser.add_argument("--no-baseline", action="store_true", help="skip the side-by-side stage")
    parser.add_argument("--rounds", type=int, help="old/new process pairs for the line's time [3; quick 1]")
    parser.add_argument("--memory-rounds", type=int, help="old/new process pairs for the gradient's memory [2; quick 1]")
    parser.add_argument("--output-dir", type=Path, default=benchlib.RESULTS, help="[benchmarks/results]")
    args = parser.parse_args(argv)
    q = args.quick
    repeats = args.repeats or (3 if q else 7)
    vmap_lines = args.vmap_lines or (8 if q else 256)
    vmap_repeats = args.vmap_repeats or (1 if q else 3)
    ref_repeats = args.ref_repeats or (1 if q else 3)
    rounds = args.rounds or (1 if q else 3)
    memory_rounds = args.memory_rounds or (1 if q else 2)
    ladder = QUICK_LADDER if q else REF_LADDER

    t_start = time.perf_counter()
    res = {"benchmark": "bench_line", "quick": q}
    # The probes come first: a child's ru_maxrss starts at the parent's peak RSS at
    # spawn time, so spawn them before this process imports JAX.
    if args.no_baseline:
        _stage(res, "grad_memory", lambda: probe(ROOT, "grad"))
    else:
        def run_baseline():
            tree, commit = export_tree(args.baseline)
            try:
                out = side_by_side(tree, ROOT, rounds, memory_rounds, repeats)
            finally:
                shutil.rmtree(tree, ignore_errors=True)
            return {"ref": args.baseline, "commit": commit, **out}

        _stage(res, "baseline", run_baseline)
        if "error" in res["baseline"]:
            _stage(res, "grad_memory", lambda: probe(ROOT, "grad"))
        else:
            res["grad_memory"] = median_record(res["baseline"]["grad_memory"]["new"], "maxrss_increase_mib")
    if not q:
        _stage(res, "forward_memory", lambda: probe(ROOT, "forward"))
        _stage(res, "grad_memory_lean", lambda: probe(ROOT, "grad", xla_flags=LEAN_COMPILE_FLAG))

    import rippljax as rj
    from rippljax.presets import ACCURACY_PRESETS

    fast = ACCURACY_PRESETS["fast"].tracker()
    scene = rj.figure_3("a")
    res["scene"] = {
        "figure": "3(a)", "Gamma": float(scene.Gamma), "length_um": float(scene.length_um),
        "sigma_nm": float(scene.sigma_nm), "length_over_sigma": float(scene.length_over_sigma),
        "N_nm_s": float(scene.N_nm_s), "N0_J_s": float(scene.N0_J_s), "alpha": float(scene.alpha),
    }
    res["machine"] = machine = benchlib.machine_info()
    _stage(res, "compile", lambda: bench_compile(scene))
    _stage(res, "smooth", lambda: bench_single(scene, rj.SmoothTracker(), repeats))
    _stage(res, "fast", lambda: bench_single(scene, fast, repeats))
    if not q:  # --quick keeps under a minute without these three
        _stage(res, "quasistatic", lambda: bench_single(scene, rj.QuasistaticTracker(), repeats))
    _stage(res, "vmap", lambda: bench_vmap(vmap_lines, vmap_repeats, float(scene.length_over_sigma)))
    if not q:
        _stage(res, "vmap_fast", lambda: bench_vmap(vmap_lines, vmap_repeats, float(scene.length_over_sigma), fast))
    default = rj.SmoothTracker()
    _stage(res, "numpy_converged", lambda: bench_reference(scene, *REF_CONVERGED, 1))
    _stage(res, "numpy_equal", lambda: bench_reference(scene, default.grid_step, default.support_step, ref_repeats))
    if not q:
        _stage(res, "numpy_default", lambda: bench_reference(scene, *REF_DEFAULT, ref_repeats))
    _stage(res, "numpy_ladder", lambda: numpy_ladder(scene, res["numpy_converged"], ladder))

    def as_accurate(key):
        """The cheapest ladder resolution at least as accurate as res[key] on figure 3(a), re-timed."""
        target = worst_error(res[key], res["numpy_converged"])
        rows = res["numpy_ladder"]["rows"]
        ok = [r for r in rows if r["worst_error"] <= target]
        # none as accurate: the most accurate one tried, flagged (the speed-up is then a lower bound)
        best = min(ok, key=lambda r: r["median_s"]) if ok else min(rows, key=lambda r: r["worst_error"])
        out = bench_reference(scene, best["dx_sigma"], best["ds_sigma"], ref_repeats)
        out["target_worst_error"] = target
        out["worst_error"] = best["worst_error"]
        out["as_accurate"] = bool(ok)
        return out

    _stage(res, "numpy_accuracy", lambda: as_accurate("smooth"))
    _stage(res, "numpy_fast_accuracy", lambda: as_accurate("fast"))

    def speedup(numpy_key, single_key, vmap_key):
        """NumPy's time per line over the JAX single line's and over the JAX vmap's per-line time."""
        ref = res[numpy_key]["median_s"]
        out = {"numpy_median_s": ref, "single_line": ref / res[single_key]["median_s"]}
        if "per_line_s" in res.get(vmap_key, {}):
            out["vmap_per_line"] = ref / res[vmap_key]["per_line_s"]
        return out

    _stage(res, "speedup", lambda: speedup("numpy_equal", "smooth", "vmap"))
    _stage(res, "speedup_accuracy", lambda: speedup("numpy_accuracy", "smooth", "vmap"))
    _stage(res, "speedup_fast_accuracy", lambda: speedup("numpy_fast_accuracy", "fast", "vmap_fast"))
    res["total_wall_s"] = time.perf_counter() - t_start

    what = ("Figure 3(a) (Γ = 0.6, L = 10 µm = 200σ): JAX in float32, warm medians after compile; the NumPy "
            "reference (tests/reference_numpy.py, float64) run beside it; errors against the converged reference. "
            "Measured by")
    tables = {"line": benchlib.caption("bench_line.py", machine, q, what) + "\n\n" + report(res)}
    if not args.no_baseline:
        tables["line-baseline"] = baseline_table(res, q, machine)
    for content in tables.values():
        print(content + "\n")
    print(f"Total {res['total_wall_s']:.0f} s.")
    benchlib.write_results("line", title="One line of figure 3(a) (benchmarks/bench_line.py)", tables=tables,
                           data=res, machine=machine, quick=q, out_dir=args.output_dir)


if __name__ == "__main__":
    main()
