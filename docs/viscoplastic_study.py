"""The velocity study of the viscoplastic rate: λ and A against v with a viscoplastic τ, in the manner of figure 5(b).

    python docs/viscoplastic_study.py [--quick] [--force]

The paper's figure-2 estimates (σ = 50 nm, k = 2 N/m, N = 95 nm/s, N0 = 0.56e-12 J/s),
v from 0.1 to 100 µm/s, τ = ∞, 5 s, 0.5 s, 0.05 s. Every point is one line of the
default SmoothTracker (Δs = Δx = σ/5, float64) through ``rj.sweep`` (the batch driver
keys each line by Γ and vτ/σ); a line starts at 400σ and is doubled (up to 25 600σ)
until its steady part holds 8 spacings or it stops slipping. The upper velocity edge
v_c of each τ is bisected by ``rj.critical_value(scene, "v")`` (vτ/σ follows v) on a
400σ line; the τ = ∞ permanent-stick edge is the README's Γ_u = 1.996 ± 0.004.

Writes docs/viscoplastic.png and docs/viscoplastic_study.json (every point, the
edges, the saturation values; docs/sections/viscoplastic.md quotes them).
About 10 minutes on the 2-core CPU (--quick: 9 velocities, 2 lengths, ~2 min).
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
import time

from rippljax.cli.common import use_every_cpu_core

use_every_cpu_core()  # a device per core, before JAX starts: the sweeps' batches are sharded over them

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import rippljax as rj  # noqa: E402
from rippljax.model import groups  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
#: the paper's figure-2 estimates (section 4)
PAPER = dict(sigma_nm=50.0, k_N_m=2.0, N_nm_s=95.0, N0_J_s=0.56e-12)
TAUS = (None, 5.0, 0.5, 0.05)
#: the 1D permanent-stick edge, measured (README, rj.regime_bounds): Γ_u = 1.996 ± 0.004
GAMMA_U = (1.996, 0.004)
FIRST_LINE, LONGEST_LINE = 400.0, 25600.0


def scene_for(tau, length_over_sigma, v=10.0):
    return rj.make_scene(**PAPER, v_um_s=v, length_um=length_over_sigma * PAPER["sigma_nm"] * 1e-3,
                         indentation_tau_s=tau)


def series(tau, v, longest, progress=False):
    """λ, A, h_max, n_slips, rippled and the line used at each v (lines doubled until 8 spacings fit)."""
    n = v.size
    out = {key: np.full(n, np.nan) for key in ("wavelength_nm", "amplitude_nm", "max_height_nm", "n_slips",
                                                "length_over_sigma")}
    out["rippled"] = np.zeros(n, bool)
    todo = np.arange(n)
    L = FIRST_LINE
    while todo.size:
        r = rj.sweep(scene_for(tau, L), {"v_um_s": v[todo]}, progress=progress)
        o = r.observables
        lam_sigma = np.asarray(o.wavelength_nm) / PAPER["sigma_nm"]
        rippled = np.asarray(o.rippled)
        slips = np.asarray(o.n_slips)
        for key, value in (("wavelength_nm", o.wavelength_nm), ("amplitude_nm", o.amplitude_nm),
                           ("max_height_nm", o.max_height_nm), ("n_slips", slips)):
            out[key][todo] = np.asarray(value, float)
        out["rippled"][todo] = rippled
        out["length_over_sigma"][todo] = L
        # longer: too few spacings in the steady part, or slips that have not yet settled
        # into ripples (a first slip at 0.4 L and no second), or no slip at a Γ where the
        # constant-rate model sticks for good (τ finite: the tip may slip later)
        Gamma = groups.gamma(PAPER["N0_J_s"], PAPER["k_N_m"], PAPER["sigma_nm"], v[todo])
        need = (rippled & (16.0 * np.nan_to_num(lam_sigma) > L)) | (~rippled & (slips >= 1)) | \
            (~rippled & (slips == 0) & (Gamma > 1.5) & (tau is not None))
        if L >= longest:
            break
        todo, L = todo[need], 2 * L
    return out


def upper_edge(tau):
    """v_c (µm/s): ripples above it vanish (Γ's bisection, vτ/σ following v), on a 400σ line."""
    c = rj.critical_value(scene_for(tau, FIRST_LINE), "v", rtol=2e-3)
    return c.numeric, list(c.numeric_bracket), c.Gamma_c


def plot(results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    colours = {None: "k", 5.0: "C0", 0.5: "C1", 0.05: "C3"}
    for entry in results["series"]:
        tau = entry["tau_s"]
        v = np.asarray(entry["v_um_s"])
        rip = np.asarray(entry["rippled"], bool)
        lam, amp = np.asarray(entry["wavelength_nm"], float), np.asarray(entry["amplitude_nm"], float)
        label = "τ = ∞ (paper's model)" if tau is None else f"τ = {tau:g} s"
        c = colours[tau]
        axes[0].plot(v[rip], lam[rip], "o-", color=c, ms=3.5, lw=1.2, label=label)
        axes[1].plot(v[rip], amp[rip], "o-", color=c, ms=3.5, lw=1.2, label=label)
        edge = entry["v_c_um_s"]
        for ax in axes:
            ax.axvline(edge, color=c, ls=":", lw=1.0)
        if tau is not None:
            axes[1].axhline(entry["A_saturation_per_N_tau"] * PAPER["N_nm_s"] * tau, color=c, ls="--", lw=0.7)
    v_u = results["tau_inf_permanent_stick_v_um_s"]
    for ax in axes:
        ax.axvspan(0.08, v_u, color="0.9", zorder=0)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(0.08, 125)
        ax.set_xlabel("scan velocity v (µm/s)")
    axes[0].text(0.1, 0.03, f"grey: τ = ∞ sticks for good\n(v < {v_u:.2f} µm/s, Γ > Γ_u)", fontsize=8,
                 transform=axes[0].get_xaxis_transform())
    for ax in axes:
        ax.text(35.0, 0.5, "no ripples for any τ\n(continuous sliding)", fontsize=8, ha="center",
                transform=ax.get_xaxis_transform())
    ratios = [e["A_saturation_per_N_tau"] for e in results["series"] if e["tau_s"] is not None]
    axes[0].set_ylabel("ripple wavelength λ (nm)")
    axes[1].set_ylabel("ripple amplitude A (nm)")
    axes[0].set_title("(a) λ against v; dotted: v_c of each τ", fontsize=10)
    axes[1].set_title(f"(b) A against v; dashed: its v → 0 limit, {min(ratios):.2f}–{max(ratios):.2f}·Nτ",
                      fontsize=10)
    axes[1].legend(fontsize=8, loc="upper right")
    fig.suptitle("Viscoplastic indentation rate r = exp(−e(x0)/τ): σ = 50 nm, k = 2 N/m, N = 95 nm/s, "
                 "N0 = 0.56e-12 J/s (figure 2's estimates)", fontsize=10)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="9 velocities, lines up to 800σ (a smoke run)")
    p.add_argument("--force", action="store_true", help="overwrite docs/viscoplastic.{png,json}")
    p.add_argument("--replot", action="store_true", help="redraw the figure from the JSON (no simulation)")
    args = p.parse_args()
    png, js = HERE / "viscoplastic.png", HERE / "viscoplastic_study.json"
    if args.replot:
        plot(json.loads(js.read_text()), png)
        return
    for path in (png, js):
        if path.exists() and not args.force:
            sys.exit(f"{path} exists; pass --force")
    v = np.geomspace(0.1, 100.0, 9 if args.quick else 31)
    longest = 800.0 if args.quick else LONGEST_LINE
    t0 = time.perf_counter()
    results = {"parameters": PAPER | {"solver": "SmoothTracker(support_step=0.2, grid_step=0.2), float64"},
               "series": []}
    Gu, Gu_err = GAMMA_U
    results["tau_inf_permanent_stick_v_um_s"] = groups.gamma(PAPER["N0_J_s"], PAPER["k_N_m"], PAPER["sigma_nm"], 1.0) / Gu
    results["tau_inf_permanent_stick_Gamma_u"] = [Gu, Gu_err]
    for tau in TAUS:
        s = series(tau, v, longest)
        edge, bracket, Gamma_c = upper_edge(tau)
        entry = {"tau_s": tau, "v_um_s": v.tolist(), "v_c_um_s": edge, "v_c_bracket_um_s": bracket,
                 "Gamma_at_v_c": Gamma_c,
                 "tau_over_transit": None if tau is None else (v * tau * 1e3 / PAPER["sigma_nm"]).tolist(),
                 "Gamma": groups.gamma(PAPER["N0_J_s"], PAPER["k_N_m"], PAPER["sigma_nm"], v).tolist()}
        entry |= {key: [None if not np.isfinite(x) else float(x) for x in value] if value.dtype != bool else
                  value.tolist() for key, value in s.items()}
        if tau is not None:
            # the saturated low-velocity limit: A/(Nτ) and λ/σ over Π = N0 τ/(k σ²) at the slowest rippled v
            rip = np.flatnonzero(s["rippled"])
            i = rip[0] if rip.size else None
            Pi = PAPER["N0_J_s"] * tau / (PAPER["k_N_m"] * (PAPER["sigma_nm"] * 1e-9) ** 2)
            entry["Pi"] = Pi
            entry["A_saturation_per_N_tau"] = None if i is None else float(s["amplitude_nm"][i]) / (PAPER["N_nm_s"] * tau)
            entry["lambda_saturation_over_sigma_Pi"] = None if i is None else \
                float(s["wavelength_nm"][i]) / PAPER["sigma_nm"] / Pi
        results["series"].append(entry)
        print(f"tau = {tau}: v_c = {edge:.4g} um/s, rippled at {np.count_nonzero(s['rippled'])}/{v.size} velocities "
              f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    results["wall_s"] = time.perf_counter() - t0
    js.write_text(json.dumps(results, indent=1))
    plot(results, png)
    print(f"wrote {png} and {js} in {results['wall_s']:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
