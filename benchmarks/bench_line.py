"""Benchmark one scan line of the paper's figure 3(a) (Γ = 0.6, L = 10 µm, σ = 50 nm).

Run from the repository root:

    python benchmarks/bench_line.py

It prints a markdown table and writes the same numbers (plus machine info and
the raw timings) to ``benchmarks/results/line.json``. Stages:

1. compile time of the single-line SmoothTracker simulation (AOT lower + compile);
2. warm single-line median for SmoothTracker (its default, the ``--accuracy
   default`` preset), the ``fast`` preset and QuasistaticTracker (its default);
3. ``jax.vmap`` over 256 lines (N0 from 0.58e-12 to 0.62e-12 J/s): warm median, lines/s;
4. the NumPy reference (tests/reference_numpy.py) at the smooth tracker's
   resolution, at its own default (dx = 1/25, ds = 1/100 σ) and, once,
   converged (dx = 1/50, ds = 1/200), with λ and A of every row and their
   deviation from the converged reference; and the cheapest resolution of
   REF_LADDER that is as accurate as the default tracker on figure 3(a), and
   the one as accurate as ``--accuracy fast``;
5. the speed-up of the default tracker over NumPy at equal resolution and at
   equal accuracy (single line and per line in vmap); the same for ``fast``;
6. peak memory of ``jax.value_and_grad`` of ``smooth_amplitude_nm`` w.r.t. N0
   for one line: the increase of ``ru_maxrss`` in a fresh subprocess (compile
   included; the high-water mark left by the imports is reset first through
   /proc/self/clear_refs where Linux allows it), and XLA's ``memory_analysis()``
   of the compiled program; again with XLA's legacy CPU emitters
   (LEAN_COMPILE_FLAG), which compile the same program in less memory. The
   forward pass alone is measured the same way for comparison.

Every stage is guarded: a failing stage is reported as an error row and the
others still run. Times are wall-clock (``time.perf_counter``) with
``block_until_ready``; JAX runs at its default precision (float32 unless
JAX_ENABLE_X64 is set), the NumPy reference in float64.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results" / "line.json"

N0_RANGE = (0.58e-12, 0.62e-12)
# NumPy reference resolutions (dx, ds) in units of σ
REF_DEFAULT = (1.0 / 25.0, 1.0 / 100.0)  # simulate_reference's own default
REF_CONVERGED = (1.0 / 50.0, 1.0 / 200.0)
# Candidates for "the NumPy reference as accurate as the tracker": the cheapest of these
# whose worst error in λ and A on figure 3(a) (against REF_CONVERGED) is at most the
# tracker's is taken. Its error does not fall monotonically with the step (measured:
# ds 0.1/dx 0.1 0.07 %, ds 0.05/dx 0.05 0.08 %), so several are tried, coarse first.
REF_LADDER = (  # (ds, dx)
    (0.2, 0.2), (0.1, 0.2), (0.1, 0.1), (0.08, 0.08), (0.0625, 0.0625), (0.05, 0.05),
    (0.04, 0.04), (0.04, 0.02), (0.04, 0.01))


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------
def _float(x):
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _timed(fn, repeats):
    times = []
    out = None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return out, times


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


def machine_info():
    import jax
    import numpy as np

    info = {
        "cpu_count": os.cpu_count(),
        "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "platform": platform.platform(),
        "machine": platform.machine(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "jax": jax.__version__,
        "jax_backend": jax.default_backend(),
        "jax_devices": [str(d) for d in jax.devices()],
        "jax_enable_x64": bool(jax.config.jax_enable_x64),
        "jax_compilation_cache_dir": jax.config.jax_compilation_cache_dir,
    }
    try:
        import jaxlib

        info["jaxlib"] = jaxlib.__version__
    except Exception:  # noqa: BLE001
        pass
    try:
        import equinox

        info["equinox"] = equinox.__version__
    except Exception:  # noqa: BLE001
        pass
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu_model"] = line.split(":", 1)[1].strip()
                break
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                info["mem_total_kib"] = int(line.split()[1])
                break
    except OSError:
        pass
    try:
        info["git_commit"] = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, timeout=10
        ).stdout.strip() or None
    except Exception:  # noqa: BLE001
        pass
    return info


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


def numpy_ladder(scene, converged):
    """Each REF_LADDER resolution once: its time and its worst error on figure 3(a)."""
    rows = []
    for ds, dx in REF_LADDER:
        r = bench_reference(scene, dx, ds, 1)
        r["worst_error"] = worst_error(r, converged)
        rows.append(r)
        print(f"  NumPy ds {ds:g}, dx {dx:g}: {1e3 * r['median_s']:.0f} ms, worst error {100 * r['worst_error']:.3f} %",
              file=sys.stderr, flush=True)
    return {"rows": rows}


# ---------------------------------------------------------------------------
# gradient memory, in a fresh subprocess
# ---------------------------------------------------------------------------
def _child(mode):
    """Run in a fresh interpreter: peak-RSS increase of compiling + running one line."""
    import jax
    import jax.numpy as jnp
    import rippljax as rj

    solver = rj.SmoothTracker()
    layout = rj.layout_for(rj.figure_3("a").length_over_sigma, solver)

    def amplitude(n0):
        sim = rj.simulate(rj.figure_3("a", N0_J_s=n0), solver, layout=layout)
        return rj.observables(sim).smooth_amplitude_nm

    f = jax.value_and_grad(amplitude) if mode == "grad" else amplitude
    x = jnp.asarray(rj.figure_3("a").N0_J_s)
    jax.block_until_ready(x + 1)  # backend initialised before the baseline
    # The imports leave a high-water mark above the current RSS; reset it (Linux
    # >= 4.0: "5" > /proc/self/clear_refs) so the increase is not hidden under it.
    rss_now = _current_rss_kib()
    try:
        Path("/proc/self/clear_refs").write_text("5")
        hwm_reset = True
    except OSError:
        hwm_reset = False
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    hwm_before = _proc_status_kib("VmHWM")
    t = time.perf_counter()
    compiled = jax.jit(f).lower(x).compile()
    t_compile = time.perf_counter() - t
    after_compile = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    hwm_after_compile = _proc_status_kib("VmHWM")
    # split off the run: reset the mark again and measure the run's own peak
    rss_before_run = _current_rss_kib()
    if hwm_reset:
        Path("/proc/self/clear_refs").write_text("5")
        run_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t = time.perf_counter()
    out = jax.block_until_ready(compiled(x))
    t_first = time.perf_counter() - t
    after_run = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    hwm_after_run = _proc_status_kib("VmHWM")
    after = max(after_compile, after_run)  # the peak over compile + first run
    _, times = _timed(lambda: jax.block_until_ready(compiled(x)), 3)
    record = {
        "mode": mode,
        "maxrss_before_kib": before,
        "maxrss_after_kib": after,
        "maxrss_increase_mib": (after - before) / 1024.0,  # Linux: ru_maxrss is in KiB
        "rss_at_baseline_kib": rss_now,
        "maxrss_after_compile_kib": after_compile,
        "rss_before_run_kib": rss_before_run,
        "run_only_maxrss_increase_mib": (after_run - run_before) / 1024.0 if hwm_reset else None,
        "high_water_mark_reset": hwm_reset,
        # cross-check from /proc/self/status (this process's own mm only)
        "vmhwm_increase_mib": (max(hwm_after_compile, hwm_after_run) - hwm_before) / 1024.0
        if None not in (hwm_before, hwm_after_compile, hwm_after_run) else None,
        # ru_maxrss also holds the parent's peak at spawn time (Linux copies it
        # through fork/exec); the mark cannot be reset below it
        "maxrss_floor_from_parent": bool(hwm_before is not None and before > hwm_before + 1024),
        "compile_s": t_compile,
        "first_run_s": t_first,
        "warm_median_s": statistics.median(times),
    }
    if mode == "grad":
        record["value_nm"] = _float(out[0])
        record["grad_nm_per_J_s"] = _float(out[1])
    else:
        record["value_nm"] = _float(out)
    try:
        stats = compiled.memory_analysis()
    except Exception as error:  # noqa: BLE001
        stats = None
        record["memory_analysis_error"] = f"{type(error).__name__}: {error}"
    if stats is not None:
        for key in (
            "temp_size_in_bytes",
            "argument_size_in_bytes",
            "output_size_in_bytes",
            "alias_size_in_bytes",
            "generated_code_size_in_bytes",
        ):
            value = getattr(stats, key, None)
            if value is not None:
                record[key] = int(value)
    print("CHILD_JSON " + json.dumps(record), flush=True)


def _proc_status_kib(field):
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    except OSError:
        pass
    return None


def _current_rss_kib():
    return _proc_status_kib("VmRSS")


#: XLA:CPU's legacy emitters: compiling the gradient of one line peaked at +210 MiB RSS with
#: them against +555 MiB with the default (fusion) emitters; the warm line time was the same.
LEAN_COMPILE_FLAG = "--xla_cpu_use_fusion_emitters=false"


def bench_memory(mode, timeout_s, xla_flags=None):
    env = dict(os.environ)
    if xla_flags:
        env["XLA_FLAGS"] = f"{env.get('XLA_FLAGS', '')} {xla_flags}".strip()
    proc = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--child", mode],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        cwd=ROOT,
        env=env,
    )
    for line in proc.stdout.splitlines():
        if line.startswith("CHILD_JSON "):
            return json.loads(line[len("CHILD_JSON "):])
    raise RuntimeError(f"child exited {proc.returncode}: {proc.stderr.strip()[-2000:]}")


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
        r = res.get(key, {"error": "not run"})
        add(f"{label} (n={r.get('repeats', '?')})", res_of(key),
            None if "error" in r else _fmt_time(r["median_s"]), r, r.get("wavelength_nm"), r.get("amplitude_nm"))
    for key, label, of in (("vmap", "vmap, default", "smooth"), ("vmap_fast", "vmap, fast", "fast")):
        v = res.get(key, {"error": "not run"})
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
    for key, label in (
        ("numpy_equal", "NumPy reference, the default's resolution"),
        ("numpy_accuracy", "NumPy reference, cheapest as accurate as default on 3(a)"),
        ("numpy_fast_accuracy", "NumPy reference, cheapest as accurate as fast on 3(a)"),
        ("numpy_default", "NumPy reference, its default"),
        ("numpy_converged", "NumPy reference, converged"),
    ):
        r = res.get(key, {"error": "not run"})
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
            rows.append((f"Speed-up {label}", resolution,
                         f"{_fmt(s.get('single_line'), '.1f')}× single line, "
                         f"{_fmt(s.get('vmap_per_line'), '.1f')}× per line in vmap", "", "", "", ""))
    for key, label in (("grad_memory", "value_and_grad(smooth A) w.r.t. N0, one line"),
                       ("grad_memory_lean", f"the same with XLA_FLAGS={LEAN_COMPILE_FLAG}"),
                       ("forward_memory", "forward smooth A, one line (for comparison)")):
        m = res.get(key, {})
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
    parser.add_argument("--repeats", type=int, default=7, help="warm repeats for a single line (>= 7)")
    parser.add_argument("--vmap-lines", type=int, default=256)
    parser.add_argument("--vmap-repeats", type=int, default=3)
    parser.add_argument("--ref-repeats", type=int, default=3)
    parser.add_argument("--output", type=Path, default=RESULTS)
    parser.add_argument("--child", choices=("grad", "forward"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        _child(args.child)
        return

    t_start = time.perf_counter()
    # The memory stages come first: a child's ru_maxrss starts at the parent's
    # peak RSS at spawn time, so spawn them before this process imports JAX.
    memory = {}
    _stage(memory, "grad_memory", lambda: bench_memory("grad", 150))
    _stage(memory, "forward_memory", lambda: bench_memory("forward", 100))
    _stage(memory, "grad_memory_lean", lambda: bench_memory("grad", 150, LEAN_COMPILE_FLAG))

    import rippljax as rj
    from rippljax.presets import ACCURACY_PRESETS

    fast = ACCURACY_PRESETS["fast"].tracker()
    scene = rj.figure_3("a")
    res = {
        "benchmark": "bench_line",
        "scene": {
            "figure": "3(a)",
            "Gamma": float(scene.Gamma),
            "length_um": float(scene.length_um),
            "sigma_nm": float(scene.sigma_nm),
            "length_over_sigma": float(scene.length_over_sigma),
            "N_nm_s": float(scene.N_nm_s),
            "N0_J_s": float(scene.N0_J_s),
            "alpha": float(scene.alpha),
        },
    }
    res["machine"] = machine_info()
    _stage(res, "compile", lambda: bench_compile(scene))
    _stage(res, "smooth", lambda: bench_single(scene, rj.SmoothTracker(), args.repeats))
    _stage(res, "fast", lambda: bench_single(scene, fast, args.repeats))
    _stage(res, "quasistatic", lambda: bench_single(scene, rj.QuasistaticTracker(), args.repeats))
    _stage(res, "vmap", lambda: bench_vmap(args.vmap_lines, args.vmap_repeats, float(scene.length_over_sigma)))
    _stage(res, "vmap_fast", lambda: bench_vmap(args.vmap_lines, args.vmap_repeats, float(scene.length_over_sigma),
                                                fast))
    default = rj.SmoothTracker()
    _stage(res, "numpy_converged", lambda: bench_reference(scene, *REF_CONVERGED, 1))
    _stage(res, "numpy_equal", lambda: bench_reference(scene, default.grid_step, default.support_step, args.ref_repeats))
    _stage(res, "numpy_default", lambda: bench_reference(scene, *REF_DEFAULT, args.ref_repeats))
    _stage(res, "numpy_ladder", lambda: numpy_ladder(scene, res["numpy_converged"]))

    def as_accurate(key):
        """The cheapest ladder resolution at least as accurate as res[key] on figure 3(a), re-timed."""
        target = worst_error(res[key], res["numpy_converged"])
        ok = [r for r in res["numpy_ladder"]["rows"] if r["worst_error"] <= target]
        if not ok:
            raise RuntimeError(f"no NumPy resolution tried is as accurate as {key} ({100 * target:.3f} %)")
        best = min(ok, key=lambda r: r["median_s"])
        out = bench_reference(scene, best["dx_sigma"], best["ds_sigma"], args.ref_repeats)
        out["target_worst_error"] = target
        out["worst_error"] = best["worst_error"]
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
    res.update(memory)
    res["total_wall_s"] = time.perf_counter() - t_start

    table = report(res)
    res["table_markdown"] = table
    print(table)
    m = res["machine"]
    print(
        f"\nMachine: {m.get('cpu_model', m['machine'])}, {m['cpu_count']} CPUs; {m['platform']}; "
        f"Python {m['python']}, JAX {m['jax']} ({m['jax_backend']}, x64={m['jax_enable_x64']}), "
        f"NumPy {m['numpy']}. Total {res['total_wall_s']:.0f} s."
    )
    try:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(json.dumps(res, indent=2) + "\n")
        print(f"Wrote {args.output}")
    except OSError as error:
        print(f"could not write {args.output}: {error}", file=sys.stderr)


if __name__ == "__main__":
    main()
