"""The raster study of docs/sections/raster.md: λ, A and order of simulated images at the paper's figure-2 conditions.

Run from the repository root (≈ 10-20 min on 2 CPU cores):

    python docs/raster_study.py

Writes docs/raster_figure2.png, docs/raster_evolution.png, docs/raster_spacing.png and the numbers to
docs/raster_study.json. Conditions (the paper's figure 2): 10 µm lines, k = 2 N/m, v = 10 µm/s,
N = 95 nm/s, N0 = 0.56e-12 J/s, σ = 50 nm (Γ = 0.56), default SmoothTracker, float32.

1. Figure 2: 250 lines 40 nm apart (0.8σ), raster, zigzag, raster with retrace: the image observables
   of the final image (rippljax.observe_image), what ``rippljax measure`` reports of it, and the 1-D
   model's line (the first line, which ploughs a flat surface).
2. Evolution over the lines (the 250-line images): each line's slip spacing and as-scanned A (the
   simulator's definitions), each row's spectral λ and amplitude and its correlation with the row
   before (the image definitions), in blocks of lines.
3. Against the spacing: Δy/σ = 0.25 … 4, raster and zigzag, with and without random start offsets
   (uniform in ±λ/2 = ±110 nm), 96 lines each; the image observables over the converged rows
   (from line 32 to the last line that has its K = ⌊6σ/Δy⌋ later neighbours).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
FIGURE_2 = dict(N_nm_s=95.0, N0_J_s=0.56e-12, k_N_m=2.0, v_um_s=10.0, sigma_nm=50.0, length_um=10.0)
SPACINGS = (0.25, 0.5, 0.8, 1.0, 1.5, 2.0, 3.0, 4.0)  # Δy/σ
PAPER = {"wavelength_nm": 210.0, "amplitude_nm": 2.0}
BLOCK = 10


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


def image_summary(rj, image, rows=None):
    """Image observables of the final image (rows: a slice of them) and per-line arrays."""
    h = np.asarray(image.height_nm, float)
    if rows is not None:
        h = h[rows]
    o = rj.observe_image(h, float(image.pixel_nm), float(image.spacing_nm))
    return o.summary(rows=False)


def per_line(rj, image):
    st = image.strokes
    last = np.flatnonzero(np.r_[st.line[1:] != st.line[:-1], True])  # each line's last stroke
    first = np.flatnonzero(np.r_[True, st.line[1:] != st.line[:-1]])
    o = st.observables
    lam = np.where(np.asarray(o.rippled), np.asarray(o.wavelength_nm, float), np.nan)
    io = rj.observe_image(np.asarray(image.height_nm, float), float(image.pixel_nm), float(image.spacing_nm))
    return {
        "slip_wavelength_nm": lam[first].tolist(),
        "slips": np.asarray(o.n_slips)[first].tolist(),
        "as_scanned_amplitude_nm": np.asarray(o.amplitude_nm, float)[last].tolist(),
        "row_wavelength_nm": np.asarray(io.row_wavelength_nm, float).tolist(),
        "row_amplitude_nm": np.asarray(io.row_amplitude_nm, float).tolist(),
        "row_correlation": [None if not np.isfinite(v) else float(v) for v in np.asarray(io.row_correlation)],
    }


def blocks(values, size=BLOCK):
    v = np.asarray([np.nan if x is None else x for x in values], float)
    return [_num(np.nanmean(v[i:i + size])) for i in range(0, v.size, size)]


def main():
    import rippljax as rj
    from rippljax.afm import Topography, measure_image
    from rippljax.plotting import plot_raster

    t_start = time.perf_counter()
    scene = rj.make_scene(**FIGURE_2)
    one = rj.observables(rj.simulate(scene))
    out = {"conditions": FIGURE_2 | {"Gamma": float(scene.Gamma)}, "paper": PAPER,
           "one_line": {"wavelength_nm": _num(one.wavelength_nm), "amplitude_nm": _num(one.amplitude_nm),
                        "n_slips": int(one.n_slips)}}

    # 1-2. figure 2: 250 lines, 40 nm apart
    fig2 = {}
    evolution = {}
    for name, kwargs in (("raster", {}), ("zigzag", {"pattern": "zigzag"}), ("raster_retrace", {"retrace": True})):
        t0 = time.perf_counter()
        image = rj.raster(scene.replace(outputs=rj.Outputs(lateral_force=True)) if name == "raster" else scene,
                          250, 40.0, **kwargs)
        heights = np.asarray(image.height_nm, float)
        m = measure_image(Topography(heights, float(image.pixel_nm), 40.0, source=name)).summary()
        m.pop("image_observables")
        K = 7
        fig2[name] = {"image": image_summary(rj, image), "converged_rows": image_summary(rj, image, slice(50, 250 - K)),
                      "measure": {k: m[k] for k in ("wavelength_nm", "wavelength_std_nm", "amplitude_nm",
                                                      "amplitude_std_nm", "n_rippled_lines", "n_lines")},
                      "seconds": time.perf_counter() - t0}
        evolution[name] = per_line(rj, image)
        if name == "raster":
            st = image.strokes
            x = np.asarray(image.x_nm, float)
            force = np.stack([np.interp(x, np.asarray(st.support_nm[i]), np.asarray(st.lateral_force_nN[i]))
                              for i in range(250)])
            steady = (x > 2000) & (x < 8000)
            fig2[name]["lateral_force_max_nN_median"] = float(np.median(force[:, steady].max(axis=1)))
            plot_raster(image, HERE / "raster_figure2.png", force_map=force,
                        title="simulated figure 2(a): 250 lines of 10 µm, 40 nm apart")
        print(f"figure 2 {name}: {fig2[name]['seconds']:.1f} s", file=sys.stderr, flush=True)
    out["figure_2"] = fig2
    out["evolution_blocks"] = {name: {key: blocks(v) for key, v in e.items()} for name, e in evolution.items()}
    out["evolution"] = evolution

    # 3. against the spacing
    spacing = []
    rng = np.random.default_rng(2015)
    for ratio in SPACINGS:
        dy = ratio * 50.0
        K = int(math.floor(6.0 / ratio + 1e-9))
        n_lines = 96
        rows = slice(32, n_lines - K) if n_lines - K > 40 else slice(32, n_lines)
        for pattern in ("raster", "zigzag"):
            for jitter in (False, True):
                t0 = time.perf_counter()
                offsets = rng.uniform(-110.0, 110.0, n_lines) if jitter else None
                image = rj.raster(scene, n_lines, dy, pattern=pattern, offsets_nm=offsets)
                row = {"spacing_over_sigma": ratio, "pattern": pattern, "jitter": jitter, "n_lines": n_lines,
                       "rows": [rows.start, rows.stop], **image_summary(rj, image, rows)}
                st = image.strokes.observables
                lam = np.where(np.asarray(st.rippled), np.asarray(st.wavelength_nm, float), np.nan)[32:]
                row["slip_wavelength_nm"] = _num(np.nanmean(lam))
                row["as_scanned_amplitude_nm"] = _num(np.mean(np.asarray(st.amplitude_nm, float)[32:]))
                row["deposit_correlation"] = _num(rj.observe_image(np.asarray(image.deposit_nm, float)[rows],
                                                                   float(image.pixel_nm), dy).adjacent_correlation)
                row["seconds"] = time.perf_counter() - t0
                spacing.append(row)
                print(f"Δy/σ {ratio} {pattern} jitter={jitter}: λ {row['wavelength_nm']:.1f} A {row['amplitude_nm']:.2f} "
                      f"θ {row['orientation_deg'] or 0:.1f} c {row['adjacent_correlation'] or 0:.3f} "
                      f"({row['seconds']:.1f} s)", file=sys.stderr, flush=True)
    out["spacing"] = spacing
    out["seconds"] = time.perf_counter() - t_start
    (HERE / "raster_study.json").write_text(json.dumps(out, indent=1))
    plots(out)


def plots(out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ev = out["evolution"]
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.5), sharex=True, constrained_layout=True)
    for i, (name, e) in enumerate(ev.items()):
        c = f"C{i}"
        lines = np.arange(len(e["row_wavelength_nm"]))
        axes[0].plot(lines, e["row_wavelength_nm"], "-", color=c, lw=1.0, label=f"{name}: image row (spectrum)")
        axes[0].plot(lines, e["slip_wavelength_nm"], ".", color=c, ms=2.5, label=f"{name}: slip spacing")
        axes[1].plot(lines, e["row_amplitude_nm"], "-", color=c, lw=1.0, label=f"{name}: image row (√2·RMS)")
        axes[1].plot(lines, e["as_scanned_amplitude_nm"], ".", color=c, ms=2.5, label=f"{name}: as scanned (½ p-v)")
        axes[2].plot(lines, [np.nan if v is None else v for v in e["row_correlation"]], "-", color=c, lw=1.0,
                     label=name)
    one, paper = out["one_line"], out["paper"]
    axes[0].axhline(one["wavelength_nm"], color="k", ls=":", lw=0.9, label="1-D model")
    axes[0].axhline(paper["wavelength_nm"], color="k", ls="--", lw=0.9, label="paper, measured")
    axes[1].axhline(one["amplitude_nm"], color="k", ls=":", lw=0.9)
    axes[1].axhline(paper["amplitude_nm"], color="k", ls="--", lw=0.9)
    axes[0].set_ylabel("λ (nm)")
    axes[0].set_ylim(150, 600)
    axes[1].set_ylabel("A (nm)")
    axes[2].set_ylabel("correlation with the row before")
    axes[2].set_xlabel("line number")
    axes[0].legend(fontsize=6, ncol=2)
    axes[1].legend(fontsize=6, ncol=2)
    axes[2].legend(fontsize=7)
    axes[0].set_title("figure-2 conditions (Γ = 0.56), 250 lines 40 nm (0.8σ) apart", fontsize=9)
    fig.savefig(HERE / "raster_evolution.png", dpi=120)
    plt.close(fig)

    rows = out["spacing"]
    fig, axes = plt.subplots(2, 2, figsize=(9.0, 6.5), constrained_layout=True)
    keys = (("wavelength_nm", "λ along the fast axis (nm)"), ("amplitude_nm", "A: √2 × RMS (nm)"),
            ("orientation_deg", "ridge angle to the slow axis (°)"), ("adjacent_correlation", "adjacent-row correlation"))
    for ax, (key, label) in zip(axes.ravel(), keys):
        for i, pattern in enumerate(("raster", "zigzag")):
            for jitter, style in ((False, "o-"), (True, "s--")):
                sel = [r for r in rows if r["pattern"] == pattern and r["jitter"] == jitter]
                ax.plot([r["spacing_over_sigma"] for r in sel], [np.nan if r[key] is None else r[key] for r in sel],
                        style, color=f"C{i}", ms=3.5, lw=1.0,
                        label=f"{pattern}{' + jitter' if jitter else ''}")
        if key == "adjacent_correlation":
            s = np.linspace(0.25, 4, 100)
            ax.plot(s, np.exp(-s * s / 4), "k:", lw=0.9, label="random phases, exp(−Δy²/4σ²)")
        if key == "wavelength_nm":
            ax.axhline(out["one_line"]["wavelength_nm"], color="k", ls=":", lw=0.9, label="1-D model")
            ax.axhline(210.0, color="k", ls="--", lw=0.9, label="paper, measured")
        if key == "amplitude_nm":
            ax.axhline(out["one_line"]["amplitude_nm"], color="k", ls=":", lw=0.9)
            ax.axhline(2.0, color="k", ls="--", lw=0.9)
        ax.set_xscale("log")
        ax.set_xticks(SPACINGS, [f"{v:g}" for v in SPACINGS])
        ax.minorticks_off()
        ax.set_xlabel("Δy/σ")
        ax.set_ylabel(label)
    axes[0, 0].legend(fontsize=7)
    axes[1, 1].legend(fontsize=7)
    fig.suptitle("96 lines at the figure-2 conditions; image observables over the converged rows", fontsize=9)
    fig.savefig(HERE / "raster_spacing.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--plots-only":
        plots(json.loads((HERE / "raster_study.json").read_text()))
    else:
        main()
