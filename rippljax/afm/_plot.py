"""``rippljax measure --plot``: the levelled image, one line with its ridges and troughs, its power spectrum."""

from __future__ import annotations

import numpy as np

from ._level import line_level, steady_columns
from ._measure import ImageMeasurement
from ._wavelength import tapered_spectrum


def _shown_line(m: ImageMeasurement) -> int:
    """The rippled line whose A is the median (the first line when none is rippled)."""
    good = [i for i, line in enumerate(m.lines) if line.rippled]
    if not good:
        return 0
    order = sorted(good, key=lambda i: m.lines[i].amplitude_nm)
    return order[len(order) // 2]


def plot_measurement(m: ImageMeasurement, path, title: str = "") -> None:
    """Write the figure to ``path`` (PNG)."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left as it is

    image = m.levelled_nm
    n_panels = 3 if image.shape[0] > 1 else 2
    fig = Figure(figsize=(7.5, 3.0 * n_panels), layout="constrained")
    axes = fig.subplots(n_panels, 1)
    x_um = np.arange(image.shape[1]) * m.pixel_nm / 1e3
    index = _shown_line(m)
    ax = axes[0]
    if n_panels == 3:
        extent = (0, x_um[-1], image.shape[0] - 0.5, -0.5)
        shown = ax.imshow(image, aspect="auto", cmap="afmhot", extent=extent, interpolation="nearest")
        fig.colorbar(shown, ax=ax, label="height (nm)")
        ax.axhline(index, color="c", lw=0.8)
        for x in m.steady_nm:
            ax.axvline(x / 1e3, color="w", lw=0.6, ls="--")
        ax.set_xlabel("position along the line x (µm)")
        ax.set_ylabel("line index")
        ax.set_title("levelled image (steady part between the dashed lines)", fontsize=9)
        ax = axes[1]
    line = m.lines[index]
    ax.plot(x_um, image[index], color="k", lw=0.8)
    ax.axvspan(m.steady_nm[0] / 1e3, m.steady_nm[1] / 1e3, color="0.92", zorder=0, label="steady part")
    if line.rippled and line.extrema is not None:
        e = line.extrema
        ax.plot(e.ridge_px * m.pixel_nm / 1e3, e.ridge_nm, "rv", ms=4, label="ridges (fitted)")
        ax.plot(e.trough_px * m.pixel_nm / 1e3, e.trough_nm, "b^", ms=4, label="troughs (fitted)")
        text = f"line {index}: λ = {line.wavelength_nm:.1f} nm, A = {line.amplitude_nm:.3f} nm"
    else:
        text = f"line {index}: no ripples"
    ax.set_xlabel("position along the line x (µm)")
    ax.set_ylabel("height (nm)")
    ax.legend(loc="upper right", fontsize=7)
    summary = (f"image: λ = {m.wavelength_nm:.1f} ± {m.wavelength_err_nm or 0:.1f} nm, "
               f"A = {m.amplitude_nm:.3f} ± {m.amplitude_err_nm or 0:.3f} nm" if m.rippled else "image: no ripples")
    ax.set_title(f"{title}\n{text}; {summary}".strip(), fontsize=9)
    ax = axes[-1]
    steady = steady_columns(image.shape[1], m.trim)
    freq, power = tapered_spectrum(image[index, steady], m.pixel_nm)
    ax.semilogy(freq[1:] * 1e3, power[1:] / power[1:].max(), color="k", lw=0.8)
    if line.rippled:
        ax.axvline(1e3 / line.wavelength_nm, color="r", lw=0.8, label=f"1/λ, λ = {line.wavelength_nm:.1f} nm")
        ax.legend(loc="upper right", fontsize=7)
    ax.set_xlabel("spatial frequency (1/µm)")
    ax.set_ylabel("power (normalised)")
    ax.set_title("sin²-tapered power spectrum of that line's steady part", fontsize=9)
    fig.savefig(path, dpi=120)



def aligned_model_line(fit, x_meas_nm):
    """The fitted simulated line sampled at the measured pixels, levelled the same way and shifted (within
    one wavelength, by the maximum of the cross-correlation over the steady part) onto the measured median
    line. The fit itself is phase-free; the shift is for the eye only."""
    d = fit.details["data"]
    x_sim, h_sim = fit.details["simulator"].profile(fit.raw_values)
    steady = steady_columns(x_meas_nm.size, d.trim)
    lam = d.wavelength_nm
    shifts = np.linspace(-lam, lam, 241)
    y = d.median_line[steady] - d.median_line[steady].mean()
    best, score = 0.0, -np.inf
    for s in shifts:
        model = np.interp(x_meas_nm + s, x_sim, h_sim)
        model = line_level(model[None, :], d.degree, steady)[0]
        c = float(np.dot(model[steady] - model[steady].mean(), y))
        if c > score:
            best, score = s, c
    model = line_level(np.interp(x_meas_nm + best, x_sim, h_sim)[None, :], d.degree, steady)[0]
    return model, best


def plot_profile_fit(fit, path, title: str = "") -> None:
    """``rippljax fit-profile --plot``: measured median line with the fitted simulation over it, and the height
    distribution (measured mean ± its standard error over lines, model)."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left as it is

    d = fit.details["data"]
    x = np.arange(d.median_line.size) * d.pixel_nm
    model, shift = aligned_model_line(fit, x)
    fig = Figure(figsize=(7.5, 6.2), layout="constrained")
    axes = fig.subplots(2, 1)
    ax = axes[0]
    lo, hi = d.trim * d.line_length_nm, (1 - d.trim) * d.line_length_nm
    ax.axvspan(lo / 1e3, hi / 1e3, color="0.92", zorder=0, label="steady part")
    ax.plot(x / 1e3, d.median_line, color="k", lw=0.8, label="measured (median-A line, levelled)")
    ax.plot(x / 1e3, model, color="r", lw=1.0, alpha=0.8, label=f"fitted simulation (shifted {shift:+.0f} nm)")
    ax.set_xlabel("position along the line x (µm)")
    ax.set_ylabel("height (nm)")
    ax.legend(loc="upper right", fontsize=7)
    v = fit.values
    text = ", ".join(f"{n} = {v[n]:.4g}" for n in ("N_nm_s", "N0_J_s", "k_N_m", "sigma_nm") if v[n] is not None)
    ax.set_title(f"{title}\n{text}; Γ = {fit.derived['Gamma'][0]:.4g}".strip(), fontsize=9)
    ax = axes[1]
    levels = d.levels_nm
    err = d.stats[:, 1:].std(axis=0, ddof=1) / np.sqrt(d.n_lines) if d.n_lines > 1 else np.zeros(levels.size)
    ax.errorbar(levels, d.mean[1:], yerr=err, fmt="ko", ms=3, label=f"measured, mean over {d.n_lines} lines")
    ax.plot(levels, fit.details["model_stats"][1:], "r-", label="simulated (pixel noise added)")
    ax.set_xlabel("height (nm)")
    ax.set_ylabel("fraction of pixels at or below")
    ax.set_title(f"height distribution over whole periods of the steady part; λ measured {d.wavelength_nm:.2f} nm, "
                 f"model {fit.details['model_stats'][0]:.2f} nm", fontsize=9)
    ax.legend(loc="upper left", fontsize=7)
    fig.savefig(path, dpi=120)
