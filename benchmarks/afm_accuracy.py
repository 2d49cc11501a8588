"""Accuracy of ``rippljax measure`` against the simulator's own λ and A (SYNTHETIC images).

For the figure 3(a) ripples and the 3(c) bumps, the simulated line becomes
images of 32 lines (per-line shifts up to ±300 nm, a tilted plane, line offsets
of 5 nm std, white noise) at several pixel counts over the 10 µm line and noise
levels; each cell is the mean over 4 noise seeds of the relative error of the
image's λ (spectrum; autocorrelation in brackets) and A against
``rippljax.observables`` of the same simulation. Also the per-ripple A taken
literally as the simulator does (half the highest ridge minus the lowest
trough), to show why it is not the default.

    python benchmarks/afm_accuracy.py      # about a minute on 2 cores; writes benchmarks/results/afm_accuracy.md
"""

from __future__ import annotations

import pathlib

import numpy as np

import rippljax as rj
from rippljax.afm import image_from_line, make_topography, measure_image

OUT = pathlib.Path(__file__).parent / "results" / "afm_accuracy.md"


def main():
    rows = ["| scene | pixels (nm/pixel) | noise (nm) | λ error (spectrum) [ACF] | A error (per-ripple mean) "
            "| A error (extremes) | lines rippled |", "|---|---|---|---|---|---|---|"]
    for panel in ("a", "c"):
        sim = rj.simulate(rj.figure_3(panel))
        obs = rj.observables(sim)
        x, h = np.asarray(sim.x_nm, float), np.asarray(sim.height_nm, float)
        lam, amp = float(obs.wavelength_nm), float(obs.amplitude_nm)
        for n_pixels in (256, 512, 1024):
            for noise in (0.0, 0.1, 0.3, 1.0):
                el, ea, ex, eacf, frac = [], [], [], [], []
                for seed in range(4):
                    img, pixel, spacing = image_from_line(
                        x, h, length_nm=10_000.0, n_pixels=n_pixels, n_lines=32, shift_nm=300.0,
                        tilt_nm_per_um=(4.0, -2.5), offset_nm=5.0, noise_nm=noise, seed=seed)
                    m = measure_image(make_topography("synthetic", img, pixel, line_spacing_nm=spacing))
                    frac.append(m.n_rippled_lines / m.n_lines)
                    if m.rippled:
                        el.append(m.wavelength_nm / lam - 1)
                        eacf.append(m.wavelength_acf_nm / lam - 1)
                        ea.append(m.amplitude_nm / amp - 1)
                        ex.append(m.amplitude_extreme_nm / amp - 1)
                pct = (lambda v: f"{100 * np.mean(v):+.2f} %" if v else "not rippled")
                rows.append(f"| 3({panel}) λ = {lam:.1f} nm, A = {amp:.3f} nm | {n_pixels} ({10_000 / (n_pixels - 1):.1f}) "
                            f"| {noise:g} | {pct(el)} [{pct(eacf)}] | {pct(ea)} | {pct(ex)} | {100 * np.mean(frac):.0f} % |")
                print(rows[-1], flush=True)
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text("# rippljax measure: accuracy on SYNTHETIC images (benchmarks/afm_accuracy.py)\n\n"
                   + "\n".join(rows) + "\n")


if __name__ == "__main__":
    main()
