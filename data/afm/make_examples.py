"""Make the SYNTHETIC example topography files in data/afm/ (not measurements).

Each file is a line simulated by rippljax (the scene written beside it in
truth.csv) turned into an AFM-like image: 32 lines of 512 pixels over the
10 µm line [0, L], each line moved by a random shift of up to ±300 nm, plus a
tilted plane, a random offset per line and white pixel noise.

    python data/afm/make_examples.py        # rewrites the files here

Files:
- ripples_3a_SYNTHETIC.gwy, bumps_3c_SYNTHETIC.gwy, flat_3b_SYNTHETIC.gwy:
  figure 3(a), (c), (b) scenes (Gwyddion, heights and sizes in metres, a Phase
  channel of zeros before the Height channel to exercise channel selection).
- line_3a_SYNTHETIC.csv: one 3(a) profile, x_nm,height_nm.
- series/F530nN_v{6,8,10,12}ums_SYNTHETIC.gwy: a velocity series of the 3(a)
  material (N, N0, k, σ fixed), with series/conditions.csv (the load is a
  nominal label: the simulator takes N, not F_N).
- truth.csv: the simulator's own λ and A (rippljax.observables) for each file.
"""

from __future__ import annotations

import pathlib

import numpy as np

import rippljax as rj
from rippljax.afm import image_from_line, write_gwy

HERE = pathlib.Path(__file__).parent
NOISE_NM = {"ripples_3a": 0.1, "bumps_3c": 0.3, "flat_3b": 0.1}


def simulate(scene):
    sim = rj.simulate(scene)
    return np.asarray(sim.x_nm, float), np.asarray(sim.height_nm, float), rj.observables(sim)


def image(x, h, noise_nm, seed):
    return image_from_line(x, h, length_nm=10_000.0, n_pixels=512, n_lines=32, shift_nm=300.0,
                           tilt_nm_per_um=(4.0, -2.5), offset_nm=5.0, noise_nm=noise_nm, seed=seed)


def main():
    truth = ["# SYNTHETIC: the simulator's observables of the line each file was made from (not measurements)",
             "file,N_nm_s,N0_J_s,k_N_m,sigma_nm,v_um_s,Gamma,wavelength_nm,amplitude_nm,noise_nm"]

    def record(name, scene, obs, noise):
        lam = float(obs.wavelength_nm) if bool(obs.rippled) else ""
        truth.append(f"{name},{float(scene.N_nm_s):g},{float(scene.N0_J_s):g},{float(scene.k_N_m):g},"
                     f"{float(scene.sigma_nm):g},{float(scene.v_um_s):g},{float(scene.Gamma):.6g},"
                     f"{lam if lam == '' else f'{lam:.6g}'},{float(obs.amplitude_nm):.6g},{noise:g}")

    for seed, (stem, panel) in enumerate((("ripples_3a", "a"), ("bumps_3c", "c"), ("flat_3b", "b"))):
        scene = rj.figure_3(panel)
        x, h, obs = simulate(scene)
        img, pixel, spacing = image(x, h, NOISE_NM[stem], seed)
        name = f"{stem}_SYNTHETIC.gwy"
        write_gwy(HERE / name, [("Phase", np.zeros_like(img), "deg"), ("Height", img, "m")], pixel, spacing)
        record(name, scene, obs, NOISE_NM[stem])
        if panel == "a":
            keep = (x >= 0) & (x <= 10_000.0)
            noisy = h[keep] + 0.1 * np.random.default_rng(10).standard_normal(int(keep.sum()))
            grid = np.arange(0.0, 10_000.0 + 1e-9, 10.0)  # a 10 nm profile, like an exported line
            name = "line_3a_SYNTHETIC.csv"
            np.savetxt(HERE / name, np.column_stack([grid, np.interp(grid, x[keep], noisy)]), delimiter=",",
                       header="x_nm,height_nm", comments="", fmt="%.6f")
            record(name, scene, obs, 0.1)

    series = HERE / "series"
    series.mkdir(exist_ok=True)
    conditions = ["# SYNTHETIC velocity series of the figure 3(a) material; F_N_nN is a nominal label",
                  "file,F_N_nN,v_um_s"]
    for seed, v in enumerate((6.0, 8.0, 10.0, 12.0), start=10):
        scene = rj.figure_3("a", v_um_s=v)
        x, h, obs = simulate(scene)
        img, pixel, spacing = image(x, h, 0.1, seed)
        name = f"F530nN_v{v:g}ums_SYNTHETIC.gwy"
        write_gwy(series / name, {"Height": img}, pixel, spacing)
        conditions.append(f"{name},530,{v:g}")
        record(f"series/{name}", scene, obs, 0.1)
    (series / "conditions.csv").write_text("\n".join(conditions) + "\n")
    (HERE / "truth.csv").write_text("\n".join(truth) + "\n")
    print("\n".join(truth))


if __name__ == "__main__":
    main()
