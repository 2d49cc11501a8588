"""Synthetic AFM images from a simulated line: known λ and A, with the artefacts of a real scan.

For tests, the shipped example files and the notebook; everything made here
is SYNTHETIC, not a measurement.
"""

from __future__ import annotations

import numpy as np


def image_from_line(x_nm, height_nm, *, length_nm: float, n_pixels: int = 512, n_lines: int = 64,
                    shift_nm: float = 0.0, tilt_nm_per_um: tuple[float, float] = (0.0, 0.0),
                    offset_nm: float = 0.0, noise_nm: float = 0.0, line_spacing_nm: float | None = None,
                    seed: int = 0):
    """An image (n_lines, n_pixels) in nm sampling the line on [0, length_nm] (the simulator's [0, L]).

    Each line is the profile moved by a uniform random shift in ±shift_nm
    (taken from the profile's margins), plus a plane tilt (nm per µm along x
    and along y), a random offset per line (normal, std offset_nm) and white
    pixel noise (std noise_nm). Returns (image_nm, pixel_nm, line_spacing_nm).
    """
    rng = np.random.default_rng(seed)
    x_nm, height_nm = np.asarray(x_nm, float), np.asarray(height_nm, float)
    grid = np.linspace(0.0, length_nm, n_pixels)
    pixel_nm = grid[1] - grid[0]
    line_spacing_nm = pixel_nm if line_spacing_nm is None else line_spacing_nm
    if shift_nm and (x_nm[0] > -shift_nm or x_nm[-1] < length_nm + shift_nm):
        raise ValueError(f"shift_nm: the profile covers [{x_nm[0]:g}, {x_nm[-1]:g}] nm, "
                         f"not [-{shift_nm:g}, {length_nm + shift_nm:g}]")
    shifts = rng.uniform(-shift_nm, shift_nm, n_lines)
    image = np.stack([np.interp(grid + s, x_nm, height_nm) for s in shifts])
    y_nm = np.arange(n_lines)[:, None] * line_spacing_nm
    image = image + tilt_nm_per_um[0] * grid[None, :] * 1e-3 + tilt_nm_per_um[1] * y_nm * 1e-3
    image = image + offset_nm * rng.standard_normal((n_lines, 1)) + noise_nm * rng.standard_normal(image.shape)
    return image, pixel_nm, line_spacing_nm
