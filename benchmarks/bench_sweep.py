"""Sweep benchmarks: the figure-4 sweep, batched throughput against a Python loop, scaling.

Run: ``python benchmarks/bench_sweep.py [--quick]``. Warm numbers are medians
after a first (compiling) run; the Python loop over the single-line simulator
runs in the same process as the baseline, and the one-device-per-core rows in a
child process (XLA reads the device count at start-up). Prints the table and
writes benchmarks/results/sweep.json and sweep.md (table ``sweep``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import jax
import numpy as np

import benchlib
import rippljax as rj
from rippljax.cli.sweep import SWEEP_PARAMS
from rippljax.presets import ACCURACY_PRESETS
from rippljax.sweeps import sweep


def timed(fn, repeats):
    t0 = time.perf_counter()
    fn()
    first = time.perf_counter() - t0
    warm = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        warm.append(time.perf_counter() - t0)
    return first, statistics.median(warm)


#: The ``--accuracy fast`` tracker (rippljax/presets.py): Δs 0.2σ, Δx 0.4σ.
FAST = ACCURACY_PRESETS["fast"].tracker()


def figure_4(scene, num, solver=None):
    for param in SWEEP_PARAMS:
        field, _, (start, stop) = SWEEP_PARAMS[param]
        sweep(scene, {field: np.linspace(start, stop, num)}, solver=solver, scale_N0_with_N=True, progress=False)


def single_line_loop(scene, k, solver):
    """The baseline: a Python loop over the single-line simulator, one line per k."""
    layout = rj.layout_for(scene.length_over_sigma, solver)

    def loop():
        for ki in k:
            jax.block_until_ready(rj.observables(rj.simulate(scene.replace(k_N_m=ki), solver, layout=layout)))

    return loop


SHARDED_CHILD = """
from rippljax.cli.common import use_every_cpu_core
use_every_cpu_core()  # as `rippljax sweep` does, before JAX starts its backend
import json, statistics, time, numpy as np, jax, rippljax as rj
from rippljax.presets import ACCURACY_PRESETS
fast = ACCURACY_PRESETS["fast"].tracker()
scene = rj.figure_3("a")
out = {"devices": len(jax.devices())}
for solver, name in ((fast, "fast"), (rj.SmoothTracker(), "default")):
    batch = 256 if name == "fast" else 64
    k = np.linspace(1.4, 2.2, batch)
    run = lambda: rj.sweep(scene, {"k_N_m": k}, solver=solver, chunk_size=batch, progress=False)
    run()
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter(); run(); times.append(time.perf_counter() - t0)
    out[name] = {"batch": batch, "lines_per_s": batch / statistics.median(times)}
print(json.dumps(out))
"""


def sharded(repeats):
    """Throughput with one JAX device per core (a child process: XLA reads the flag at start-up)."""
    env = {name: value for name, value in os.environ.items() if name != "XLA_FLAGS"}
    child = subprocess.run([sys.executable, "-c", SHARDED_CHILD.replace("REPEATS", str(repeats))], env=env,
                           capture_output=True, text=True, check=True)
    return json.loads(child.stdout.strip().splitlines()[-1])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer points and repeats (a smoke run)")
    parser.add_argument("--output-dir", type=Path, default=benchlib.RESULTS, help="[benchmarks/results]")
    args = parser.parse_args(argv)
    repeats = 1 if args.quick else 3
    scene = rj.figure_3("a")
    machine = benchlib.machine_info()
    rows, record = [], {"repeats": repeats}

    num = 16 if args.quick else 64
    first, warm = timed(lambda: figure_4(scene, num), repeats)
    distinct = 1 + 2 * num  # N with N0/N fixed keeps Γ: one line; v and k: one line per point
    rows.append((f"figure 4: 3 × {num} points ({distinct} distinct lines), 10 µm", f"{warm:.2f} s warm (first {first:.1f} s)"))
    record["figure_4"] = {"points": 3 * num, "distinct_lines": distinct, "first_s": first, "warm_s": warm}
    if not args.quick:
        first, warm = timed(lambda: figure_4(scene, num, FAST), repeats)
        rows.append((f"figure 4, `--accuracy fast` (Δs 0.2σ, Δx 0.4σ)", f"{warm:.2f} s warm (first {first:.1f} s)"))
        record["figure_4_fast"] = {"points": 3 * num, "distinct_lines": distinct, "first_s": first, "warm_s": warm}

    # throughput: batch sizes against a Python loop over single lines (figure 3(a) resolution)
    loop_lines = 4 if args.quick else 8
    k = np.linspace(1.4, 2.2, loop_lines)
    solver = rj.SmoothTracker()
    _, loop_s = timed(single_line_loop(scene, k, solver), repeats)
    loop_rate = loop_lines / loop_s
    rows.append((f"Python loop over single lines ({loop_lines})", f"{loop_rate:.1f} lines/s"))
    record["loop_lines_per_s"] = loop_rate
    record["batch"] = {}
    for batch in ((32,) if args.quick else (8, 32, 64, 128)):
        k = np.linspace(1.4, 2.2, batch)
        _, s = timed(lambda: sweep(scene, {"k_N_m": k}, chunk_size=batch, progress=False), repeats)
        rate = batch / s
        rows.append((f"sweep, batch {batch}, 10 µm", f"{rate:.1f} lines/s ({rate / loop_rate:.2f}× loop)"))
        record["batch"][batch] = rate

    # the fast preset: its own loop baseline and the largest batch
    _, s = timed(single_line_loop(scene, np.linspace(1.4, 2.2, loop_lines), FAST), repeats)
    fast_loop_rate = loop_lines / s
    rows.append((f"`--accuracy fast`: Python loop over single lines ({loop_lines})", f"{fast_loop_rate:.1f} lines/s"))
    batch = 32 if args.quick else 128
    k = np.linspace(1.4, 2.2, batch)
    _, s = timed(lambda: sweep(scene, {"k_N_m": k}, solver=FAST, chunk_size=batch, progress=False), repeats)
    rows.append((f"`--accuracy fast`: sweep, batch {batch}, 10 µm",
                 f"{batch / s:.1f} lines/s ({batch / s / fast_loop_rate:.2f}× its loop)"))
    record["fast"] = {"loop_lines_per_s": fast_loop_rate, "batch": batch, "batch_lines_per_s": batch / s}

    shard = sharded(repeats)
    record["one_device_per_core"] = shard
    for name in ("fast", "default"):
        r = shard[name]
        label = "`--accuracy fast`" if name == "fast" else "default resolution"
        rows.append((f"{label}: sweep, batch {r['batch']}, one device per core ({shard['devices']}, as `rippljax sweep`)",
                     f"{r['lines_per_s']:.1f} lines/s"))

    record["length"] = {}
    batch = 32
    k = np.linspace(1.4, 2.2, batch)
    for length in ((10.0,) if args.quick else (2.5, 5.0, 10.0, 20.0)):
        sc = scene.replace(length_um=length)
        _, s = timed(lambda: sweep(sc, {"k_N_m": k}, chunk_size=batch, progress=False), repeats)
        rows.append((f"cost per line: sweep, batch {batch}, {length:g} µm lines", f"{s / batch * 1e3:.1f} ms/line"))
        record["length"][length] = s / batch

    default = rj.SmoothTracker()
    what = (f"Float32, the smooth tracker at its default (Δs {default.support_step:g}σ, Δx {default.grid_step:g}σ) "
            f"unless a row says fast; warm medians of {repeats} after a first run; the Python-loop baseline in the "
            "same process. Measured by")
    tables = {"sweep": benchlib.caption("bench_sweep.py", machine, args.quick, what) + "\n\n"
              + benchlib.markdown_table(("Measurement", "Value"), rows)}
    print(tables["sweep"])
    benchlib.write_results("sweep", title="Sweeps (benchmarks/bench_sweep.py)", tables=tables, data=record,
                           machine=machine, quick=args.quick, out_dir=args.output_dir)


if __name__ == "__main__":
    main()
