"""The determinism map of docs/sections/raster.md: where a raster image's λ and A are a function of the parameters.

Run from the repository root (≈ 10 min on 2 shared CPU cores):

    python docs/raster_determinism.py            # computes, writes the JSON and the figure
    python docs/raster_determinism.py --plots-only
    python docs/raster_determinism.py --tables       # the markdown tables of docs/sections/raster.md

Writes docs/raster_determinism.json and docs/raster_determinism.png. Conditions: 24 lines of 5 µm,
σ = 50 nm, k = 2 N/m, v = 10 µm/s, N = 100 nm/s (A scales with N exactly, λ not at all: the tip's
motion depends on Γ alone), N0 = Γ·kσv; default SmoothTracker, float32, the final image measured by
the image observables (rippljax.observe_image on the heights in float64, as ``rippljax measure``).

Each cell (pattern, Δy/σ, Γ) is an ensemble of MEMBERS images of the same scene:

- ``none``: every line starting at x = 0;
- ``last digit``: the same with N0 raised by 2⁻²² of itself (Γ moves in the last digits of float32);
- ``seed 0`` … ``seed 7``: per-line start offsets, whole grid nodes (σ/5 = 10 nm) uniform in
  ±OFFSET_NODES nodes (±20 nm, < λ/10), drawn by numpy's default_rng(seed).

Reported per cell, for λ and A: the ensemble mean, the relative spread (sample standard deviation
over the mean), the largest relative deviation of a member from the mean, and the last-digit pair's
relative difference. A cell is *deterministic to 1 %* when every member's λ and A lie within 1 % of
the ensemble mean (max deviation < 1 %) and every stroke reached its line's end.

All Δy share one compiled program per offset set and pattern: the number of earlier lines a line
feels is fixed at NEIGHBOURS = ⌊6σ/(0.6σ)⌋ = 10 (at wider spacings the extra weights are below
exp(−18) = 1.5e-8, as rippljax's own cut-off drops).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
CONDITIONS = dict(N_nm_s=100.0, k_N_m=2.0, v_um_s=10.0, sigma_nm=50.0, length_um=5.0)
LINES = 24
SPACINGS = (0.6, 0.8, 1.0, 1.2, 1.5, 2.0, 3.0)  # Δy/σ
GAMMAS = (0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2)
PATTERNS = ("raster", "zigzag")
SEEDS = 8
OFFSET_NODES = 2
PIXEL_NM = 10.0
LAST_DIGIT = 2.0 ** -22
NEIGHBOURS = 10
TOLERANCE = 0.01
MEMBERS = ("none", "last digit") + tuple(f"seed {s}" for s in range(SEEDS))


def member_inputs(label):
    """(start offsets in nm or None, factor on N0) of an ensemble member."""
    if label == "none":
        return None, 1.0
    if label == "last digit":
        return None, 1.0 + LAST_DIGIT
    seed = int(label.split()[1])
    return PIXEL_NM * np.random.default_rng(seed).integers(-OFFSET_NODES, OFFSET_NODES + 1, LINES), 1.0


def simulate_member(rj, pattern, spacing_over_sigma, Gamma, label):
    """The image observables (λ nm, A nm, every stroke complete) of one member of a cell."""
    offsets, factor = member_inputs(label)
    c = CONDITIONS
    N0 = Gamma * c["k_N_m"] * c["sigma_nm"] * 1e-9 * c["v_um_s"] * 1e-6 * factor
    scene = rj.make_scene(N0_J_s=N0, **c)
    dy = spacing_over_sigma * c["sigma_nm"]
    image = rj.raster(scene, LINES, dy, pattern=pattern, offsets_nm=offsets, neighbours=NEIGHBOURS, throw=False)
    obs = rj.observe_image(np.asarray(image.height_nm, float), float(image.pixel_nm), dy)
    lam, amp = float(obs.wavelength_nm), float(obs.amplitude_nm)
    return (lam if math.isfinite(lam) else None), (amp if math.isfinite(amp) else None), bool(image.complete)


def statistics(values):
    """Ensemble mean, relative spread (sample std / mean) and largest relative deviation; None if any is missing."""
    if any(v is None for v in values):
        return {"mean": None, "spread": None, "max_deviation": None}
    v = np.asarray(values, float)
    mean = float(v.mean())
    return {"mean": mean, "spread": float(v.std(ddof=1) / mean), "max_deviation": float(np.max(np.abs(v / mean - 1)))}


def summarise(pattern, spacing_over_sigma, Gamma, results):
    """A cell of the map from its members' results {label: (λ, A, complete)}."""
    cell = {"pattern": pattern, "spacing_over_sigma": spacing_over_sigma, "Gamma": Gamma,
            "members": {label: {"wavelength_nm": r[0], "amplitude_nm": r[1], "complete": r[2]}
                        for label, r in results.items()}}
    for key, i in (("wavelength_nm", 0), ("amplitude_nm", 1)):
        stats = statistics([results[label][i] for label in MEMBERS])
        a, b = results["none"][i], results["last digit"][i]
        stats["last_digit"] = None if a is None or b is None else abs(b / a - 1.0)
        cell[key] = stats
    devs = [cell[k]["max_deviation"] for k in ("wavelength_nm", "amplitude_nm")]
    complete = all(r[2] for r in results.values())
    cell["complete"] = complete
    cell["deterministic"] = bool(complete and None not in devs and max(devs) < TOLERANCE)
    return cell


def main():
    import rippljax as rj

    t_start = time.perf_counter()
    cells = []
    for pattern in PATTERNS:
        for ratio in SPACINGS:
            for Gamma in GAMMAS:
                t0 = time.perf_counter()
                results = {label: simulate_member(rj, pattern, ratio, Gamma, label) for label in MEMBERS}
                cell = summarise(pattern, ratio, Gamma, results)
                cells.append(cell)
                lam, amp = cell["wavelength_nm"], cell["amplitude_nm"]
                print(f"{pattern} Δy/σ {ratio} Γ {Gamma}: λ {lam['mean'] or 0:.1f} nm (dev {lam['max_deviation'] or 0:.3%})"
                      f" A {amp['mean'] or 0:.3f} nm (dev {amp['max_deviation'] or 0:.3%})"
                      f" {'deterministic' if cell['deterministic'] else 'not'} ({time.perf_counter() - t0:.1f} s)",
                      file=sys.stderr, flush=True)
    out = {"conditions": CONDITIONS | {"lines": LINES, "pixel_nm": PIXEL_NM, "neighbours": NEIGHBOURS},
           "members": list(MEMBERS), "offset_nodes": OFFSET_NODES, "last_digit": LAST_DIGIT,
           "tolerance": TOLERANCE, "spacings_over_sigma": list(SPACINGS), "Gammas": list(GAMMAS),
           "patterns": list(PATTERNS), "cells": cells, "seconds": time.perf_counter() - t_start}
    (HERE / "raster_determinism.json").write_text(json.dumps(out, indent=1))
    plots(out)


def grid(out, pattern, key):
    """(Γ, Δy/σ) array of a cell's value ``key(cell)``, NaN where missing."""
    table = np.full((len(out["Gammas"]), len(out["spacings_over_sigma"])), np.nan)
    for cell in out["cells"]:
        if cell["pattern"] == pattern:
            value = key(cell)
            i, j = out["Gammas"].index(cell["Gamma"]), out["spacings_over_sigma"].index(cell["spacing_over_sigma"])
            table[i, j] = np.nan if value is None else value
    return table


def worst_deviation(cell):
    devs = [cell[k]["max_deviation"] for k in ("wavelength_nm", "amplitude_nm")]
    return None if None in devs else max(devs)


def last_digit_difference(cell):
    diffs = [cell[k]["last_digit"] for k in ("wavelength_nm", "amplitude_nm")]
    return None if None in diffs else max(diffs)


PANELS = ((worst_deviation, "ensemble: largest deviation from its mean"),
          (last_digit_difference, "the last float32 digit alone"))


def plots(out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    dy = np.asarray(out["spacings_over_sigma"])
    gammas = np.asarray(out["Gammas"])
    fig, axes = plt.subplots(2, 2, figsize=(10.0, 7.6), constrained_layout=True, sharex=True, sharey=True)
    for row, (key, what) in zip(axes, PANELS):
        for ax, pattern in zip(row, out["patterns"]):
            dev = 100.0 * grid(out, pattern, key)
            mesh = ax.pcolormesh(dy, gammas, np.clip(dev, 0.01, 100.0), shading="nearest",
                                 norm=LogNorm(vmin=0.01, vmax=100.0), cmap="viridis")
            if np.nanmax(dev) > 1.0 and np.nanmin(dev) < 1.0:
                ax.contour(dy, gammas, np.log10(np.clip(dev, 1e-3, None)), levels=[0.0], colors="w", linewidths=2.0)
            for i, g in enumerate(gammas):
                for j, d in enumerate(dy):
                    if np.isfinite(dev[i, j]):
                        label = "<0.01" if dev[i, j] < 0.01 else f"{dev[i, j]:.2g}" if dev[i, j] < 10 else f"{dev[i, j]:.0f}"
                        ax.text(d, g, label, ha="center", va="center", fontsize=6.5,
                                color="k" if dev[i, j] > 3 else "w")
            ax.set_xscale("log")
            ax.set_xticks(dy, [f"{v:g}" for v in dy])
            ax.minorticks_off()
            ax.set_title(f"{pattern}: {what} (%)", fontsize=9)
        row[0].set_ylabel("Γ = N0 / (kσv) (dimensionless)")
    for ax in axes[-1]:
        ax.set_xlabel(f"line spacing Δy / σ (σ = {out['conditions']['sigma_nm']:g} nm)")
    fig.colorbar(mesh, ax=axes, label="max over λ and A of the relative deviation (%); white line: 1 %")
    c = out["conditions"]
    fig.suptitle(f"{c['lines']} lines of {c['length_um']:g} µm, k {c['k_N_m']:g} N/m, v {c['v_um_s']:g} µm/s: "
                 f"ensembles of {len(out['members'])} images (start offsets within ±{out['offset_nodes'] * c['pixel_nm']:g} nm; "
                 "the last float32 digit of N0)", fontsize=9)
    fig.savefig(HERE / "raster_determinism.png", dpi=120)
    plt.close(fig)


def _table(out, pattern, entry, caption):
    lines = [caption + "\n", "| Γ \\ Δy/σ | " + " | ".join(f"{v:g}" for v in out["spacings_over_sigma"]) + " |",
             "| --- |" + " --- |" * len(out["spacings_over_sigma"])]
    for g in out["Gammas"]:
        row = [entry(_find(out, pattern, d, g)) for d in out["spacings_over_sigma"]]
        lines.append(f"| {g:g} | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def _find(out, pattern, ratio, Gamma):
    return next(c for c in out["cells"]
                if c["pattern"] == pattern and c["spacing_over_sigma"] == ratio and c["Gamma"] == Gamma)


def _deviations(cell):
    lam, amp = cell["wavelength_nm"]["max_deviation"], cell["amplitude_nm"]["max_deviation"]
    text = "–" if lam is None or amp is None else f"{100 * lam:.1f} / {100 * amp:.1f}"
    if not cell["complete"]:
        text += " †"
    return f"**{text}**" if cell["deterministic"] else text


def _means(cell):
    lam, amp = cell["wavelength_nm"]["mean"], cell["amplitude_nm"]["mean"]
    return "–" if lam is None or amp is None else f"{lam:.0f} / {amp:.2f}"


def _last_digit(cell):
    diff = last_digit_difference(cell)
    return "–" if diff is None else f"{100 * diff:.2f}"


def markdown_tables(out):
    """The tables of docs/sections/raster.md: per pattern, Γ down and Δy/σ across."""
    text = []
    for pattern in out["patterns"]:
        text.append(_table(out, pattern, _deviations, f"**{pattern}**: the largest deviation of a member from the "
                           "ensemble mean, λ / A (%); bold: deterministic to 1 %; †: a stroke of a member ended short"))
        text.append(_table(out, pattern, _means, f"**{pattern}**: the ensemble mean, λ (nm) / A (nm)"))
        text.append(_table(out, pattern, _last_digit, f"**{pattern}**: the last digit alone, the pair's largest "
                           "relative difference in λ or A (%)"))
    return "\n".join(text)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--plots-only":
        plots(json.loads((HERE / "raster_determinism.json").read_text()))
    elif len(sys.argv) > 1 and sys.argv[1] == "--tables":
        print(markdown_tables(json.loads((HERE / "raster_determinism.json").read_text())))
    else:
        main()
