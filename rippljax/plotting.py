"""Figures in the manner of the paper's figure 3: profile, tip trajectory, lateral force."""

from __future__ import annotations

import numpy as np


def plot_line(sim, obs, path) -> None:
    """Write a three-panel figure of one simulated line to ``path`` (PNG)."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left as it is

    scene = sim.scene
    x_um = np.asarray(sim.x_nm) / 1e3
    h = np.asarray(sim.height_nm)
    fig = Figure(figsize=(7.5, 7.5), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    ax = axes[0]
    ax.plot(x_um, h, color="k", lw=1.0)
    length = float(scene.length_um)
    ax.axvspan(0.2 * length, 0.8 * length, color="0.92", zorder=0, label="steady part")
    ax.set_ylabel("height h (nm)")
    lam = obs.wavelength_nm
    title = (
        f"σ = {float(scene.sigma_nm):g} nm, N = {float(scene.N_nm_s):g} nm/s, "
        f"N0 = {float(scene.N0_J_s):.3g} J/s, k = {float(scene.k_N_m):g} N/m, v = {float(scene.v_um_s):g} µm/s"
    )
    summary = (
        f"Γ = {float(obs.Gamma):.3f}: "
        + (f"λ = {float(lam):.1f} nm, A = {float(obs.amplitude_nm):.3f} nm" if bool(obs.rippled) else "no ripples")
    )
    ax.set_title(title + "\n" + summary, fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    if sim.support_nm is not None:
        support_um = np.asarray(sim.support_nm) / 1e3
        if sim.tip_nm is not None:
            axes[1].plot(support_um, np.asarray(sim.tip_nm) / 1e3, color="C0", lw=1.0, label="tip x0")
            axes[1].plot(support_um, support_um, color="0.5", lw=0.8, ls="--", label="support vt")
            axes[1].legend(loc="upper left", fontsize=8)
        axes[1].set_ylabel("position (µm)")
        if sim.lateral_force_nN is not None:
            axes[2].plot(support_um, np.asarray(sim.lateral_force_nN), color="C3", lw=1.0)
        axes[2].set_ylabel("lateral force F_L (nN)")
        axes[2].set_xlabel("x, support position vt (µm)")
    else:
        axes[2].set_xlabel("x (µm)")
    fig.savefig(path, dpi=120)


def plot_sweeps(panels, path) -> None:
    """Figure 4 of the paper: λ (left axis), corrugation/2 and max height (right axis) per swept parameter.

    panels: dicts with ``param``, ``unit``, ``x``, ``observables`` (arrays over x),
    ``numeric`` (where ``rippled`` changes within the sweep) and ``criterion``
    (the analytic critical value, or None).
    """
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left as it is

    fig = Figure(figsize=(4.6 * len(panels), 3.8), layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False)
    for ax, panel in zip(axes[0], panels):
        x, obs = np.asarray(panel["x"]), panel["observables"]
        ax.plot(x, np.asarray(obs.wavelength_nm), "o-", color="C0", ms=3, lw=1.2, label="λ")
        ax.set_xlabel(f"{panel['param']} ({panel['unit']})")
        ax.set_ylabel("wavelength λ (nm)", color="C0")
        right = ax.twinx()
        right.plot(x, np.asarray(obs.amplitude_nm), "-", color="C3", lw=1.2, label="corrugation/2")
        right.plot(x, np.asarray(obs.max_height_nm), "--", color="C3", lw=1.0, label="max height")
        right.set_ylabel("height (nm)", color="C3")
        for i, value in enumerate(panel["numeric"]):
            ax.axvline(value, color="k", lw=0.9, label=f"{panel['param']}_c numeric" if i == 0 else None)
        if panel["criterion"] is not None:
            ax.axvline(panel["criterion"], color="k", lw=0.9, ls=":", label=f"{panel['param']}_c criterion")
        handles = ax.get_legend_handles_labels()[0] + right.get_legend_handles_labels()[0]
        ax.legend(handles=handles, fontsize=7, loc="upper center")
    fig.savefig(path, dpi=120)


def plot_master_curves(tables, path) -> None:
    """λ/σ = f(Γ) and A·v/(Nσ) = g(Γ) (with h_max·v/(Nσ)) per pile-up law, table nodes and spline.

    tables: ``{label: (columns, curves)}`` with the CSV columns of
    ``rippljax._master.read_table`` and the matching :class:`rippljax.MasterCurves`.
    """
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left as it is

    fig = Figure(figsize=(6.5, 7.0), layout="constrained")
    (top, bottom) = fig.subplots(2, 1, sharex=True)
    for i, (label, (columns, curves)) in enumerate(tables.items()):
        color = f"C{i}"
        G = np.linspace(curves.Gamma_min, curves.Gamma_max, 400)
        top.semilogy(columns["Gamma"], columns["wavelength_over_sigma"], "o", ms=2.5, color=color)
        top.semilogy(G, np.asarray(curves.wavelength_over_sigma(G)), "-", lw=1.0, color=color,
                     label=f"{label} (α = {curves.alpha:.4f}), Γ_c = {curves.Gamma_c:.4f}")
        bottom.semilogy(columns["Gamma"], columns["amplitude_v_over_N_sigma"], "o", ms=2.5, color=color)
        bottom.semilogy(G, np.asarray(curves.amplitude_v_over_N_sigma(G)), "-", lw=1.0, color=color,
                        label=f"{label}: corrugation/2")
        bottom.plot(G, np.asarray(curves.max_height_v_over_N_sigma(G)), "--", lw=1.0, color=color,
                    label=f"{label}: max height")
        for ax in (top, bottom):
            ax.axvline(curves.Gamma_c, color=color, lw=0.6, ls=":")
    top.set_ylabel("λ/σ")
    bottom.set_ylabel("A·v/(Nσ), h_max·v/(Nσ)")
    bottom.set_xlabel("Γ = N0/(kσv)")
    top.legend(fontsize=8)
    bottom.legend(fontsize=7, ncol=2)
    top.set_title("master curves (simulator; points: table, lines: spline; dotted: Γ_c)", fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_raster(image, path, *, which: str = "final", force_map=None, title: str = ""):
    """A figure in the manner of the paper's figure 2(a): the image, one line's profile and, given
    ``force_map`` (nN, one row per line), the lateral force map and that line's force.

    image: a :class:`rippljax.RasterImage`; which: the image shown (``final`` or ``as_scanned``).
    """
    from matplotlib.figure import Figure  # no pyplot: the caller's backend is left as it is

    heights = np.asarray(image.height_nm if which == "final" else image.as_scanned_nm, float)
    x_um = np.asarray(image.x_nm, float) / 1e3
    y_um = np.asarray(image.y_nm, float) / 1e3
    n_lines = heights.shape[0]
    row = n_lines // 2
    panels = 4 if force_map is not None else 2
    fig = Figure(figsize=(7.5, 2.6 * panels + 0.6), layout="constrained")
    axes = fig.subplots(panels, 1, gridspec_kw={"height_ratios": [2, 1] * (panels // 2)})
    spacing = float(image.spacing_nm)
    extent = (x_um[0], x_um[-1], y_um[-1] + spacing / 2e3, y_um[0] - spacing / 2e3)
    shown = axes[0].imshow(heights, aspect="auto", cmap="afmhot", extent=extent, interpolation="nearest")
    fig.colorbar(shown, ax=axes[0], label="height (nm)")
    axes[0].axhline(y_um[row], color="c", lw=0.8)
    axes[0].set_ylabel("slow axis y (µm)")
    scene = image.scene
    head = (f"{n_lines} lines, Δy = {spacing:g} nm, {image.pattern}{' + retrace' if image.retrace else ''}"
            f"{f', {image.passes} passes' if image.passes > 1 else ''}{f', {image.frames} frames' if image.frames > 1 else ''}; "
            f"σ = {float(scene.sigma_nm):g} nm, N = {float(scene.N_nm_s):g} nm/s, N0 = {float(scene.N0_J_s):.3g} J/s, "
            f"k = {float(scene.k_N_m):g} N/m, v = {float(scene.v_um_s):g} µm/s")
    axes[0].set_title((title + "\n" if title else "") + head + f"\n{which.replace('_', ' ')} surface along each line",
                      fontsize=8)
    axes[1].plot(x_um, heights[row], color="k", lw=0.8)
    length = float(scene.length_um)
    x0 = x_um[0]
    axes[1].axvspan(x0 + 0.2 * (x_um[-1] - x0), x0 + 0.8 * (x_um[-1] - x0), color="0.92", zorder=0, label="steady part")
    axes[1].set_ylabel("height (nm)")
    axes[1].set_xlabel("fast axis x (µm)")
    axes[1].legend(loc="upper right", fontsize=7)
    axes[1].set_title(f"line {row} (y = {y_um[row]:.2f} µm), L = {length:g} µm", fontsize=8)
    if force_map is not None:
        force_map = np.asarray(force_map, float)
        shown = axes[2].imshow(force_map, aspect="auto", cmap="viridis", extent=extent, interpolation="nearest")
        fig.colorbar(shown, ax=axes[2], label="lateral force (nN)")
        axes[2].axhline(y_um[row], color="w", lw=0.8)
        axes[2].set_ylabel("slow axis y (µm)")
        axes[2].set_title("lateral force of each line's first stroke, F_L = k(vt − x0) against the motion", fontsize=8)
        axes[3].plot(x_um, force_map[row], color="C3", lw=0.8)
        axes[3].set_ylabel("F_L (nN)")
        axes[3].set_xlabel("fast axis x (µm)")
    fig.savefig(path, dpi=120)
    return fig
