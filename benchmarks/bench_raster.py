"""Benchmark raster images (rippljax.raster): an image against single lines, and its gradient.

Run from the repository root:

    python benchmarks/bench_raster.py

It prints a markdown table and writes it to ``benchmarks/results/raster.md``
and the numbers, raw timings and machine info to ``benchmarks/results/raster.json``.
Stages:

1. a 256-line image of 10 µm lines at the paper's figure-2 conditions
   (Δy = 40 nm, σ = 50 nm, k = 2 N/m, v = 10 µm/s, N = 95 nm/s,
   N0 = 0.56e-12 J/s: Γ = 0.56), raster pattern, default SmoothTracker,
   float32: the first call (compile included) and the warm median of
   ``rj.raster(...)`` with ``block_until_ready`` (the whole call: checks, the
   scan over lines, the image's pixels and every stroke's observables);
2. 256 single lines ``rj.simulate`` of the same scene run one after another
   in the same process (each blocked on), warm median; the ratio of the two
   (targets: the image ≤ 1.5 × the single lines and ≤ 5 s);
3. the gradient of two image observables (the image's amplitude and its
   adjacent-line correlation) w.r.t. ln N0 and ln Δy through 32 lines of
   10 µm, float64, by ``jax.jacrev``, against central finite differences at
   steps 1e-2 … 1e-5 in ln p, at Γ = 0.6 and Δy = 2σ (where the image's forward
   map is smooth) and at the figure-2 conditions (Δy = 0.8σ, where it is not:
   the FD spread is reported);
4. the memory of that gradient: XLA's ``memory_analysis()`` temp size of the
   compiled ``jacrev`` for 8, 16 and 32 lines, with every stroke checkpointed
   (the default) and without;
5. an ensemble: 8 images of 24 lines of 5 µm (σ = 50 nm, k = 2 N/m,
   v = 10 µm/s, Γ = 0.6, Δy = 40 nm, start offsets uniform in ±20 nm, a
   different set per image) by ``rj.raster_ensemble`` (one ``vmap``-ed
   program), against the same 8 images by ``rj.raster`` one after another and
   against the batch driver's line rate (``rj.sweep`` of 32 distinct 5 µm
   lines in one chunk, as ``bench_sweep.py``'s cost-per-line row), warm
   medians, interleaved in one run; strokes per second of each (target: the
   ensemble ≥ the batch driver's lines per second). Its table is the block
   ``raster-ensemble`` (``benchmarks/readme_tables.py`` copies it into
   docs/sections/raster.md).

Every stage is guarded: a failing stage is an error row, the others still run.
Stages left out by ``--skip`` keep their results from the existing output file.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
import traceback
from pathlib import Path

import benchlib

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"

FIGURE_2 = dict(N_nm_s=95.0, N0_J_s=0.56e-12, k_N_m=2.0, v_um_s=10.0, sigma_nm=50.0, length_um=10.0)
FD_STEPS = (1e-2, 1e-3, 1e-4, 1e-5)
STAGES = ("image", "gradient", "memory", "ensemble")


def _float(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def stage_image(rj, jax, n_lines, repeats):
    scene = rj.make_scene(**FIGURE_2)
    t0 = time.perf_counter()
    image = rj.raster(scene, n_lines, 40.0)
    jax.block_until_ready(image.height_nm)
    first = time.perf_counter() - t0

    def run_image():
        jax.block_until_ready(rj.raster(scene, n_lines, 40.0).height_nm)

    def run_singles():
        for _ in range(n_lines):
            jax.block_until_ready(rj.simulate(scene).height_nm)

    run_singles()  # warm
    out = {"n_lines": n_lines, "first_call_s": first}
    # interleaved, so that the load of a shared machine falls on both alike
    t_img, t_single = [], []
    for _ in range(repeats):
        t_img.append(_median_time(run_image, 1)[0])
        t_single.append(_median_time(run_singles, 1)[0])
    out["image_warm_s"] = statistics.median(t_img)
    out["singles_warm_s"] = statistics.median(t_single)
    out["image_times_s"], out["singles_times_s"] = t_img, t_single
    out["ratio"] = out["image_warm_s"] / out["singles_warm_s"]
    out["per_line_ms"] = {"image": 1e3 * out["image_warm_s"] / n_lines, "single": 1e3 * out["singles_warm_s"] / n_lines}
    o = image.observables()
    out["image_observables"] = {k: v for k, v in o.summary(rows=False).items()}
    out["complete"] = bool(image.complete)
    return out


def _gradient_case(rj, jax, jnp, np, gamma, spacing, n_lines, neighbours, with_ad=True):
    scene = rj.make_scene(**(FIGURE_2 | {"N0_J_s": rj.model.groups.n0_for_gamma(gamma, 2.0, 50.0, 10.0)}))
    solver = rj.SmoothTracker()
    layout = rj.layout_for(float(scene.length_over_sigma), solver)

    def f(p):
        n0, dy = jnp.exp(p[0]), jnp.exp(p[1])
        img = rj.raster(scene.replace(N0_J_s=n0), n_lines, dy, solver=solver, layout=layout, neighbours=neighbours,
                        throw=False)
        o = img.observables()
        return jnp.stack([o.amplitude_nm, o.adjacent_correlation])

    fj = jax.jit(f)
    p0 = jnp.log(jnp.array([float(scene.N0_J_s), spacing]))
    value = np.asarray(fj(p0))
    out = {"Gamma": gamma, "spacing_nm": spacing, "n_lines": n_lines, "value": value.tolist(),
           "observables": ["amplitude_nm", "adjacent_correlation"], "parameters": ["ln N0", "ln spacing"]}
    fd = {}
    for h in FD_STEPS:
        cols = [(np.asarray(fj(p0.at[i].add(h))) - np.asarray(fj(p0.at[i].add(-h)))) / (2 * h) for i in range(2)]
        fd[h] = np.stack(cols, 1)
    out["fd"] = {f"{h:g}": fd[h].tolist() for h in FD_STEPS}
    ref = fd[1e-4]
    spread = max(float(np.max(np.abs(fd[h] - ref) / np.maximum(np.abs(ref), 1e-12))) for h in (1e-3, 1e-5))
    out["fd_spread_1e-3_to_1e-5"] = spread
    if with_ad:
        J = jax.jit(jax.jacrev(f))
        t0 = time.perf_counter()
        ad = np.asarray(J(p0))
        out["ad_first_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        jax.block_until_ready(J(p0))
        out["ad_warm_s"] = time.perf_counter() - t0
        out["ad"] = ad.tolist()
        out["ad_over_fd_minus_1"] = (ad / ref - 1.0).tolist()
    return out


def stage_gradient(rj, jax, jnp, np):
    with jax.enable_x64(True):
        smooth = _gradient_case(rj, jax, jnp, np, 0.6, 100.0, 32, 7)
        rough = _gradient_case(rj, jax, jnp, np, 0.56, 40.0, 32, 7, with_ad=False)
    return {"smooth": smooth, "figure_2": rough}


def stage_memory(rj, jax, jnp, np):
    from rippljax import scans

    out = {}
    with jax.enable_x64(True):
        scene = rj.make_scene(**(FIGURE_2 | {"N0_J_s": 0.6e-12}))
        solver = rj.SmoothTracker()
        layout = rj.layout_for(200.0, solver)
        for n_lines in (8, 16, 32):
            for checkpoint in (True, False):
                plan, _ = scans.plan_scan(scene, layout, n_lines, 100.0, neighbours=7, length_over_sigma=200.0)
                plan = plan._replace(checkpoint=checkpoint)

                def f(p, plan=plan):
                    out = scans._image(scene.replace(N0_J_s=jnp.exp(p[0])), solver, jnp.exp(p[1]), layout, plan)
                    o = rj.observe_image(out["height"], out["pixel"], jnp.exp(p[1]))
                    return jnp.stack([o.amplitude_nm, o.adjacent_correlation])

                p0 = jnp.log(jnp.array([0.6e-12, 100.0]))
                t0 = time.perf_counter()
                compiled = jax.jit(jax.jacrev(f)).lower(p0).compile()
                m = compiled.memory_analysis()
                out[f"{n_lines}_{'checkpoint' if checkpoint else 'plain'}"] = {
                    "temp_MB": m.temp_size_in_bytes / 2**20, "compile_s": time.perf_counter() - t0}
    return out


ENSEMBLE = dict(members=8, wide_members=32, sweep_lines=32, n_lines=24, length_um=5.0, spacing_nm=40.0, Gamma=0.6,
                jitter_nm=20.0, seed=0)


def stage_ensemble(rj, jax, np, repeats):
    e = ENSEMBLE
    scene = rj.make_scene(N_nm_s=100.0, N0_J_s=rj.model.groups.n0_for_gamma(e["Gamma"], 2.0, 50.0, 10.0), k_N_m=2.0,
                          v_um_s=10.0, sigma_nm=50.0, length_um=e["length_um"])
    n, B, wide = e["n_lines"], e["members"], e["wide_members"]

    def ensemble(members):
        return rj.raster_ensemble(scene, n, e["spacing_nm"], members, jitter_nm=e["jitter_nm"], seed=e["seed"])

    t0 = time.perf_counter()
    batch = ensemble(B)
    jax.block_until_ready(batch.height_nm)
    first = time.perf_counter() - t0

    def run_singles():
        for row in batch.offsets_nm:
            jax.block_until_ready(rj.raster(scene, n, e["spacing_nm"], offsets_nm=row).height_nm)

    def run_sweep(lines):  # distinct lines of the batch driver (each its own Γ) in one chunk, as bench_sweep.py
        k = np.linspace(1.4, 2.2, lines)
        return lambda: rj.sweep(scene, {"k_N_m": k}, chunk_size=lines, progress=False)

    runs = {  # name: (what, strokes or lines per call, the call)
        "ensemble": (f"`rj.raster_ensemble`: {B} images as one program", B * n,
                     lambda: jax.block_until_ready(ensemble(B).height_nm)),
        "singles": (f"`rj.raster` × {B}, one after another", B * n, run_singles),
        "sweep": (f"batch driver (`rj.sweep`): {e['sweep_lines']} distinct {e['length_um']:g} µm lines in one chunk "
                  "(`bench_sweep.py`'s cost-per-line row)", e["sweep_lines"], run_sweep(e["sweep_lines"])),
        "sweep_narrow": (f"batch driver: {B} distinct lines in one chunk (as many lanes as the ensemble)", B,
                         run_sweep(B)),
        "ensemble_wide": (f"`rj.raster_ensemble`: {wide} images as one program", wide * n,
                          lambda: jax.block_until_ready(ensemble(wide).height_nm)),
    }
    t0 = time.perf_counter()
    run_singles()
    singles_first = time.perf_counter() - t0
    for name in ("sweep", "sweep_narrow", "ensemble_wide"):
        runs[name][2]()
    times = {name: [] for name in runs}
    for _ in range(repeats):  # interleaved, so that the load of a shared machine falls on each alike
        for name, (_, _, fn) in runs.items():
            times[name].append(_median_time(fn, 1)[0])
    t0 = time.perf_counter()
    obs = batch.observables()
    jax.block_until_ready(obs.amplitude_nm)
    observables_first_s = time.perf_counter() - t0
    observables_s = _median_time(lambda: jax.block_until_ready(batch.observables().amplitude_nm), repeats)[0]
    med = {name: statistics.median(t) for name, t in times.items()}
    rate = {name: runs[name][1] / med[name] for name in runs}
    out = dict(e, first_call_s=first, singles_first_s=singles_first, times_s=times, warm_s=med,
               strokes_per_s=rate, observables_s=observables_s, observables_first_s=observables_first_s, complete=bool(np.all(np.asarray(batch.complete))),
               amplitude_nm=np.asarray(obs.amplitude_nm).tolist(), wavelength_nm=np.asarray(obs.wavelength_nm).tolist())
    m = benchlib.machine_info()
    what = (f"Images of {n} lines of {e['length_um']:g} µm (σ 50 nm, k 2 N/m, v 10 µm/s, Γ {e['Gamma']}, "
            f"Δy {e['spacing_nm']:g} nm, start offsets uniform in ±{e['jitter_nm']:g} nm, one set per image); float32, "
            f"the default SmoothTracker, one CPU device; warm medians of {repeats}, interleaved in one run on a "
            "machine shared with other work (the load below). Measured by")
    rows = [(what_, f"{med[name]:.2f} s", f"{rate[name]:.0f}") for name, (what_, _, _) in runs.items()]
    table_md = (benchlib.caption("bench_raster.py", m, False, what) + "\n\n"
                + benchlib.markdown_table(("run", "warm", "strokes (lines) per s"), rows) + "\n\n"
                + f"The {B}-image ensemble runs {med['singles'] / med['ensemble']:.2f}× as fast as the images one by "
                f"one, at {rate['ensemble'] / rate['sweep_narrow']:.2f}× the batch driver's line rate per stroke at "
                f"as many lanes ({B}) and at {rate['ensemble'] / rate['sweep']:.2f}× its rate at "
                f"{e['sweep_lines']} lanes (target ≥ 1); {wide} images reach "
                f"{rate['ensemble_wide'] / rate['sweep']:.2f}× the latter. First call {first:.1f} s (compile "
                f"included; the {B} single images {singles_first:.1f} s, one compile: offsets no longer select "
                f"the program); the {B} members' image observables (`.observables()`) {observables_s:.2f} s more warm "
                f"({observables_first_s:.1f} s the first time: one compile per distinct image width, "
                f"{len(np.unique(batch.n_pixels))} here).")
    out["machine"], out["table"] = m, table_md
    return out


def machine(jax, np):
    return {"cpu_count": os.cpu_count(), "affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
            "platform": platform.platform(), "python": sys.version.split()[0], "jax": jax.__version__,
            "numpy": np.__version__, "backend": jax.default_backend(),
            "loadavg": os.getloadavg() if hasattr(os, "getloadavg") else None}


def table(results) -> str:
    lines = ["# Raster images: benchmark", "",
             "`python benchmarks/bench_raster.py` (figure-2 conditions: 10 µm lines, Δy = 40 nm, σ = 50 nm, "
             "k = 2 N/m, v = 10 µm/s, N = 95 nm/s, N0 = 0.56e-12 J/s; default SmoothTracker).", ""]
    m = results["machine"]
    lines.append(f"Machine: {m['platform']}, {m['affinity']} CPU cores available, JAX {m['jax']} ({m['backend']}), "
                 f"load average at the start {m['loadavg'][0]:.1f}." if m.get("loadavg") else "")
    lines.append("")
    img = results.get("image", {})
    if "error" in img:
        lines.append(f"image: error: {img['error']}")
    else:
        n = img["n_lines"]
        lines += ["| stage | time |", "| --- | --- |",
                  f"| {n}-line image, first call (compile included) | {img['first_call_s']:.1f} s |",
                  f"| {n}-line image, warm median | {img['image_warm_s']:.2f} s ({img['per_line_ms']['image']:.1f} ms per line) |",
                  f"| {n} single lines one after another, warm median | {img['singles_warm_s']:.2f} s "
                  f"({img['per_line_ms']['single']:.1f} ms per line) |",
                  f"| image / single lines | {img['ratio']:.2f} (target ≤ 1.5) |",
                  f"| image ≤ 5 s | {'yes' if img['image_warm_s'] <= 5 else 'no'} |", "",
                  f"Repeats (interleaved): image {', '.join(f'{t:.2f}' for t in img['image_times_s'])} s; "
                  f"single lines {', '.join(f'{t:.2f}' for t in img['singles_times_s'])} s.", ""]
    grad = results.get("gradient", {})
    if "error" in grad:
        lines.append(f"gradient: error: {grad['error']}")
    elif grad:
        s = grad["smooth"]
        lines += [f"## Gradient through {s['n_lines']} lines (float64)", "",
                  f"Γ = {s['Gamma']}, Δy = {s['spacing_nm']:g} nm = 2σ; d/d ln p of the image's amplitude "
                  f"(value {s['value'][0]:.5f} nm) and adjacent-line correlation (value {s['value'][1]:.5f}); "
                  "AD by `jax.jacrev`, FD central in ln p.", "",
                  "| observable | parameter | AD | FD 1e-2 | FD 1e-3 | FD 1e-4 | FD 1e-5 | AD/FD(1e-4) − 1 |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for i, obs in enumerate(s["observables"]):
            for j, par in enumerate(s["parameters"]):
                fds = " | ".join(f"{s['fd'][f'{h:g}'][i][j]:.5g}" for h in FD_STEPS)
                lines.append(f"| {obs} | {par} | {s['ad'][i][j]:.5g} | {fds} | {100 * s['ad_over_fd_minus_1'][i][j]:+.2f} % |")
        lines += ["", f"FD spread (steps 1e-3 and 1e-5 against 1e-4): {100 * s['fd_spread_1e-3_to_1e-5']:.2f} %. "
                  f"AD: first call {s['ad_first_s']:.1f} s (compile included), warm {s['ad_warm_s']:.1f} s.", ""]
        r = grad["figure_2"]
        lines += [f"At the figure-2 conditions (Γ = {r['Gamma']}, Δy = {r['spacing_nm']:g} nm = 0.8σ) the image's "
                  "forward map is not smooth through 32 lines: FD of the same observables does not converge "
                  f"(spread {100 * r['fd_spread_1e-3_to_1e-5']:.0f} % between steps 1e-3 … 1e-5; "
                  "FD at 1e-2 … 1e-5 for amplitude vs ln N0: "
                  + ", ".join(f"{r['fd'][f'{h:g}'][0][0]:.3g}" for h in FD_STEPS)
                  + "): the tip's landing jumps between the wells the earlier lines left, so no gradient is "
                  "reported there.", ""]
    ens = results.get("ensemble", {})
    if "error" in ens:
        lines.append(f"ensemble: error: {ens['error']}")
    elif ens:
        lines += ["## An ensemble of images in one program", "", benchlib.block("raster-ensemble", ens["table"]), ""]
    mem = results.get("memory", {})
    if "error" in mem:
        lines.append(f"memory: error: {mem['error']}")
    elif mem:
        lines += ["## Gradient memory (XLA temp size of the compiled jacrev, float64, 10 µm lines)", "",
                  "| lines | every stroke checkpointed | not checkpointed |", "| --- | --- | --- |"]
        for n in (8, 16, 32):
            a, b = mem.get(f"{n}_checkpoint"), mem.get(f"{n}_plain")
            lines.append(f"| {n} | {a['temp_MB']:.1f} MB | {b['temp_MB']:.1f} MB |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--lines", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip", nargs="*", default=[], choices=STAGES)
    parser.add_argument("--output", default=str(RESULTS / "raster.json"))
    args = parser.parse_args(argv)
    import jax
    import jax.numpy as jnp
    import numpy as np

    import rippljax as rj

    out = Path(args.output)
    earlier = json.loads(out.read_text()) if out.exists() else {}
    results = {"machine": machine(jax, np)}
    if {"image", "gradient", "memory"} <= set(args.skip) and "machine" in earlier:
        results["machine"] = earlier["machine"]  # the heading's machine is that of the stages carried over
    for name, fn in (("image", lambda: stage_image(rj, jax, args.lines, args.repeats)),
                     ("gradient", lambda: stage_gradient(rj, jax, jnp, np)),
                     ("memory", lambda: stage_memory(rj, jax, jnp, np)),
                     ("ensemble", lambda: stage_ensemble(rj, jax, np, args.repeats))):
        if name in args.skip:
            if name in earlier:  # a stage not rerun keeps the numbers of the run that measured it
                results[name] = earlier[name]
            continue
        t0 = time.perf_counter()
        try:
            results[name] = fn()
        except Exception as error:  # noqa: BLE001 - a failing stage is a row, the others still run
            results[name] = {"error": f"{type(error).__name__}: {error}", "traceback": traceback.format_exc()}
        results[name]["stage_s"] = time.perf_counter() - t0
        print(f"{name}: {results[name]['stage_s']:.1f} s", file=sys.stderr, flush=True)
    if "table" in results.get("ensemble", {}):
        results["tables"] = {"raster-ensemble": results["ensemble"]["table"]}
    text = table(results)
    print(text)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(_strict(results), indent=1, allow_nan=False))
    out.with_suffix(".md").write_text(text + "\n")


def _strict(x):
    """``x`` as strict JSON: NumPy numbers as Python numbers, NaN and infinities as null."""
    if isinstance(x, dict):
        return {str(k): _strict(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_strict(v) for v in x]
    if hasattr(x, "item") and callable(x.item):
        x = x.item()
    return _float(x) if isinstance(x, float) else x


if __name__ == "__main__":
    main()
