"""Accuracy of ``rippljax measure`` against the simulator's own λ and A (SYNTHETIC images).

For the figure 3(a) ripples and the 3(c) bumps, the simulated line becomes
images of 32 lines (per-line shifts up to ±300 nm, a tilted plane, line offsets
of 5 nm std, white noise) at several pixel counts over the 10 µm line and noise
levels; each cell is the mean over 4 noise seeds of the relative error of the
image's λ (spectrum; autocorrelation in brackets) and A against
``rippljax.observables`` of the same simulation. Also the per-ripple A taken
literally as the simulator does (half the highest ridge minus the lowest
trough), to show why it is not the default.

    python benchmarks/afm_accuracy.py           # about a minute on 2 cores
    python benchmarks/afm_accuracy.py --quick   # 512 pixels, two noise levels, two seeds

Writes benchmarks/results/afm_accuracy.json and .md: the table ``afm`` (every
cell) and ``afm-summary`` (worst errors per scene).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import benchlib
import rippljax as rj
from rippljax.afm import image_from_line, make_topography, measure_image

LENGTH_NM = 10_000.0


def cell(x, h, lam, amp, n_pixels, noise, seeds):
    el, ea, ex, eacf, frac = [], [], [], [], []
    for seed in range(seeds):
        img, pixel, spacing = image_from_line(
            x, h, length_nm=LENGTH_NM, n_pixels=n_pixels, n_lines=32, shift_nm=300.0,
            tilt_nm_per_um=(4.0, -2.5), offset_nm=5.0, noise_nm=noise, seed=seed)
        m = measure_image(make_topography("synthetic", img, pixel, line_spacing_nm=spacing))
        frac.append(m.n_rippled_lines / m.n_lines)
        if m.rippled:
            el.append(m.wavelength_nm / lam - 1)
            eacf.append(m.wavelength_acf_nm / lam - 1)
            ea.append(m.amplitude_nm / amp - 1)
            ex.append(m.amplitude_extreme_nm / amp - 1)
    mean = (lambda v: float(np.mean(v)) if v else None)
    return {"n_pixels": n_pixels, "pixel_nm": LENGTH_NM / (n_pixels - 1), "noise_nm": noise, "seeds": seeds,
            "wavelength_error": mean(el), "wavelength_acf_error": mean(eacf), "amplitude_error": mean(ea),
            "amplitude_extreme_error": mean(ex), "rippled_fraction": float(np.mean(frac))}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="512 pixels, noise 0 and 0.3 nm, 2 seeds")
    parser.add_argument("--output-dir", type=Path, default=benchlib.RESULTS, help="[benchmarks/results]")
    args = parser.parse_args(argv)
    pixels = (512,) if args.quick else (256, 512, 1024)
    noises = (0.0, 0.3) if args.quick else (0.0, 0.1, 0.3, 1.0)
    seeds = 2 if args.quick else 4
    machine = benchlib.machine_info()

    pct = (lambda v: "not rippled" if v is None else f"{100 * v:+.2f} %")
    scenes, rows = [], []
    for panel in ("a", "c"):
        sim = rj.simulate(rj.figure_3(panel))
        obs = rj.observables(sim)
        x, h = np.asarray(sim.x_nm, float), np.asarray(sim.height_nm, float)
        lam, amp = float(obs.wavelength_nm), float(obs.amplitude_nm)
        label = f"3({panel}) λ = {lam:.1f} nm, A = {amp:.3f} nm"
        cells = []
        for n_pixels in pixels:
            for noise in noises:
                c = cell(x, h, lam, amp, n_pixels, noise, seeds)
                cells.append(c)
                rows.append((label, f"{n_pixels} ({c['pixel_nm']:.1f})", f"{noise:g}",
                             f"{pct(c['wavelength_error'])} [{pct(c['wavelength_acf_error'])}]",
                             pct(c["amplitude_error"]), pct(c["amplitude_extreme_error"]),
                             f"{100 * c['rippled_fraction']:.0f} %"))
                print("| " + " | ".join(rows[-1]) + " |", flush=True)
        scenes.append({"panel": panel, "wavelength_nm": lam, "amplitude_nm": amp, "label": label, "cells": cells})

    def worst(cells, key):
        values = [abs(c[key]) for c in cells if c[key] is not None]
        return f"{100 * max(values):.2f} %" if values else "—"

    summary = []
    for s in scenes:
        fine = [c for c in s["cells"] if c["pixel_nm"] <= 20.0]
        missed = [f"{c['n_pixels']} px, {c['noise_nm']:g} nm" for c in s["cells"] if c["wavelength_error"] is None]
        summary.append((s["label"], worst(s["cells"], "wavelength_error"), worst(s["cells"], "wavelength_acf_error"),
                        worst(fine, "amplitude_error"), worst(s["cells"], "amplitude_error"),
                        "; ".join(missed) or "none"))
    what = ("`rippljax measure` on SYNTHETIC 32-line images of the simulated figure 3(a) and 3(c) lines (per-line "
            "shifts up to ±300 nm, a tilted plane, 5 nm line offsets, white noise); relative errors against "
            f"`rippljax.observables` of the same simulation, mean over {seeds} noise seeds. Measured by")
    cap = benchlib.caption("afm_accuracy.py", machine, args.quick, what)
    tables = {
        "afm-summary": cap + "\n\n" + benchlib.markdown_table(
            ("scene", "worst λ error (spectrum)", "worst λ error (ACF)", "worst A error, pixels ≤ 20 nm",
             "worst A error, all pixels", "images not rippled (pixels, noise)"), summary),
        "afm": cap + "\n\n" + benchlib.markdown_table(
            ("scene", "pixels (nm/pixel)", "noise (nm)", "λ error (spectrum) [ACF]", "A error (per-ripple mean)",
             "A error (extremes)", "lines rippled"), rows),
    }
    print(tables["afm-summary"])
    benchlib.write_results("afm_accuracy", title="rippljax measure: accuracy on SYNTHETIC images "
                           "(benchmarks/afm_accuracy.py)", tables=tables, data={"scenes": scenes},
                           machine=machine, quick=args.quick, out_dir=args.output_dir)


if __name__ == "__main__":
    main()
