"""One measurement of the figure-3(a) default line in a fresh process, for bench_line.py.

    PYTHONPATH=TREE python benchmarks/line_probe.py time --repeats 7
    PYTHONPATH=TREE python benchmarks/line_probe.py grad     # or forward

It imports ``rippljax`` from whatever tree PYTHONPATH names (PYTHONPATH comes
before the editable install on ``sys.path``), so the same script measures this
tree and an exported older one. It uses only the names both the current code
and the code before the solver redesign (35f14dd) have: ``rippljax.figure_3``,
``SmoothTracker``, ``layout_for``, ``simulate(scene, solver, layout=...)`` and
``observables``. It prints one line ``PROBE_JSON {...}``.

Modes:

- ``time``: compile the line (``jit(...).lower().compile()``), run it once, then
  the warm median of ``--repeats`` runs (``block_until_ready``).
- ``grad`` / ``forward``: the peak-RSS increase of compiling and first running
  ``jax.value_and_grad`` of the smooth amplitude w.r.t. N0 (or the amplitude
  alone): ``ru_maxrss`` after minus before, with the high-water mark left by the
  imports reset first (``/proc/self/clear_refs``, Linux >= 4.0); ``VmHWM`` as a
  cross-check; XLA's ``memory_analysis()`` of the compiled program.

If the environment sets RIPPLJAX_PROBE_EXPECT, the probe exits with an error
unless ``rippljax`` was imported from under that directory.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import sys
import time
from pathlib import Path


def _status_kib(field):
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    except OSError:
        pass
    return None


def _maxrss_kib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # Linux: KiB


def _reset_high_water_mark():
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


def _float(x):
    x = float(x)
    return x if x == x and abs(x) != float("inf") else None


def _import_rippljax():
    import rippljax as rj

    origin = str(Path(rj.__file__).resolve())
    expect = os.environ.get("RIPPLJAX_PROBE_EXPECT")
    if expect and not origin.startswith(str(Path(expect).resolve()) + os.sep):
        sys.exit(f"line_probe: rippljax came from {origin}, expected it under {expect}")
    return rj, origin


def probe_time(repeats):
    import jax

    rj, origin = _import_rippljax()
    scene = rj.figure_3("a")
    solver = rj.SmoothTracker()
    layout = rj.layout_for(scene.length_over_sigma, solver)

    def line(sc):
        return rj.observables(rj.simulate(sc, solver, layout=layout))

    t = time.perf_counter()
    lowered = jax.jit(line).lower(scene)
    t_lower = time.perf_counter() - t
    t = time.perf_counter()
    compiled = lowered.compile()
    t_compile = time.perf_counter() - t
    t = time.perf_counter()
    jax.block_until_ready(compiled(scene))
    t_first = time.perf_counter() - t
    times = []
    obs = None
    for _ in range(repeats):
        t = time.perf_counter()
        obs = jax.block_until_ready(compiled(scene))
        times.append(time.perf_counter() - t)
    return {
        "mode": "time", "rippljax": origin, "jax": jax.__version__,
        "support_step_sigma": solver.support_step, "grid_step_sigma": solver.grid_step,
        "n_steps": int(layout.n_steps),
        "lower_s": t_lower, "compile_s": t_compile, "first_run_s": t_first,
        "repeats": repeats, "times_s": times, "median_s": statistics.median(times), "min_s": min(times),
        "wavelength_nm": _float(obs.wavelength_nm), "amplitude_nm": _float(obs.amplitude_nm),
        "smooth_amplitude_nm": _float(obs.smooth_amplitude_nm), "n_slips": int(obs.n_slips),
    }


def probe_memory(mode, repeats):
    import jax
    import jax.numpy as jnp

    rj, origin = _import_rippljax()
    solver = rj.SmoothTracker()
    layout = rj.layout_for(rj.figure_3("a").length_over_sigma, solver)

    def amplitude(n0):
        sim = rj.simulate(rj.figure_3("a", N0_J_s=n0), solver, layout=layout)
        return rj.observables(sim).smooth_amplitude_nm

    f = jax.value_and_grad(amplitude) if mode == "grad" else amplitude
    x = jnp.asarray(rj.figure_3("a").N0_J_s)
    jax.block_until_ready(x + 1)  # the backend is up before the baseline
    rss_at_baseline = _status_kib("VmRSS")
    hwm_reset = _reset_high_water_mark()
    before = _maxrss_kib()
    hwm_before = _status_kib("VmHWM")
    t = time.perf_counter()
    compiled = jax.jit(f).lower(x).compile()
    t_compile = time.perf_counter() - t
    after_compile = _maxrss_kib()
    hwm_after_compile = _status_kib("VmHWM")
    if hwm_reset:  # the run's own peak, separately
        _reset_high_water_mark()
    run_before = _maxrss_kib()
    t = time.perf_counter()
    out = jax.block_until_ready(compiled(x))
    t_first = time.perf_counter() - t
    after_run = _maxrss_kib()
    hwm_after_run = _status_kib("VmHWM")
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(compiled(x))
        times.append(time.perf_counter() - t)
    after = max(after_compile, after_run)
    record = {
        "mode": mode, "rippljax": origin, "jax": jax.__version__,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "maxrss_before_kib": before, "maxrss_after_kib": after,
        "maxrss_increase_mib": (after - before) / 1024.0,
        "run_only_maxrss_increase_mib": (after_run - run_before) / 1024.0 if hwm_reset else None,
        "rss_at_baseline_kib": rss_at_baseline,
        "high_water_mark_reset": hwm_reset,
        "vmhwm_increase_mib": (max(hwm_after_compile, hwm_after_run) - hwm_before) / 1024.0
        if None not in (hwm_before, hwm_after_compile, hwm_after_run) else None,
        # ru_maxrss starts at the parent's peak at spawn; the mark cannot be reset below it
        "maxrss_floor_from_parent": bool(hwm_before is not None and before > hwm_before + 1024),
        "compile_s": t_compile, "first_run_s": t_first, "warm_median_s": statistics.median(times),
    }
    if mode == "grad":
        record["value_nm"], record["grad_nm_per_J_s"] = _float(out[0]), _float(out[1])
    else:
        record["value_nm"] = _float(out)
    try:
        stats = compiled.memory_analysis()
    except Exception as error:  # noqa: BLE001 - backend-dependent
        stats = None
        record["memory_analysis_error"] = f"{type(error).__name__}: {error}"
    if stats is not None:
        for key in ("temp_size_in_bytes", "argument_size_in_bytes", "output_size_in_bytes",
                    "generated_code_size_in_bytes"):
            value = getattr(stats, key, None)
            if value is not None:
                record[key] = int(value)
    return record


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("mode", choices=("time", "grad", "forward"))
    parser.add_argument("--repeats", type=int, default=7, help="warm runs (time: the median's sample) [7]")
    args = parser.parse_args(argv)
    record = probe_time(args.repeats) if args.mode == "time" else probe_memory(args.mode, min(args.repeats, 3))
    print("PROBE_JSON " + json.dumps(record), flush=True)


if __name__ == "__main__":
    main()
