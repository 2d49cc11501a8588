"""Sweep benchmarks (issue 3): the figure-4 sweep, batched throughput against a Python loop, scaling.

Run: ``python benchmarks/bench_sweep.py [--quick]``. Warm numbers are medians
after a first (compiling) run; the Python loop over the single-line simulator
runs in the same process as the baseline. Prints a Markdown table and writes
benchmarks/results/sweep.json.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import statistics
import time

import jax
import numpy as np

import rippljax as rj
from rippljax._cli_sweep import SWEEP_PARAMS
from rippljax._sweep import sweep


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


def figure_4(scene, num):
    for param in SWEEP_PARAMS:
        field, _, (start, stop) = SWEEP_PARAMS[param]
        sweep(scene, {field: np.linspace(start, stop, num)}, scale_N0_with_N=True, progress=False)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="fewer points and repeats (a smoke run)")
    args = parser.parse_args()
    repeats = 1 if args.quick else 3
    scene = rj.figure_3("a")
    rows, record = [], {"machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
                        "jax": jax.__version__}

    num = 16 if args.quick else 64
    first, warm = timed(lambda: figure_4(scene, num), repeats)
    distinct = 1 + 2 * num  # N with N0/N fixed keeps Γ: one line; v and k: one line per point
    rows.append((f"figure 4: 3 × {num} points ({distinct} distinct lines), 10 µm", f"{warm:.2f} s warm (first {first:.1f} s)"))
    record["figure_4"] = {"points": 3 * num, "distinct_lines": distinct, "first_s": first, "warm_s": warm}

    # throughput: batch sizes against a Python loop over single lines (figure 3(a) resolution)
    loop_lines = 4 if args.quick else 8
    k = np.linspace(1.4, 2.2, loop_lines)
    solver = rj.SmoothTracker()
    layout = rj.layout_for(scene.length_over_sigma, solver)

    def loop():
        for ki in k:
            jax.block_until_ready(rj.observables(rj.simulate(scene.replace(k_N_m=ki), solver, layout=layout)))

    _, loop_s = timed(loop, repeats)
    loop_rate = loop_lines / loop_s
    rows.append((f"Python loop over single lines ({loop_lines})", f"{loop_rate:.1f} lines/s"))
    record["loop_lines_per_s"] = loop_rate
    record["batch"] = {}
    for batch in ((8, 32) if args.quick else (8, 32, 64, 128)):
        k = np.linspace(1.4, 2.2, batch)
        _, s = timed(lambda: sweep(scene, {"k_N_m": k}, chunk_size=batch, progress=False), repeats)
        rate = batch / s
        rows.append((f"sweep, batch {batch}, 10 µm", f"{rate:.1f} lines/s ({rate / loop_rate:.2f}× loop)"))
        record["batch"][batch] = rate

    record["length"] = {}
    batch = 32
    k = np.linspace(1.4, 2.2, batch)
    for length in ((5.0, 10.0) if args.quick else (2.5, 5.0, 10.0, 20.0)):
        sc = scene.replace(length_um=length)
        _, s = timed(lambda: sweep(sc, {"k_N_m": k}, chunk_size=batch, progress=False), repeats)
        rows.append((f"sweep, batch {batch}, {length:g} µm", f"{s / batch * 1e3:.1f} ms/line"))
        record["length"][length] = s / batch

    print(f"Machine: {record['machine']}, JAX {record['jax']}, float32, smooth tracker (Δs σ/50, Δx σ/25)\n")
    print("| Measurement | Value |\n|---|---|")
    for name, value in rows:
        print(f"| {name} | {value} |")
    out = pathlib.Path(__file__).parent / "results" / "sweep.json"
    if not args.quick:
        out.write_text(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
