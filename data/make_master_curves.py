"""Regenerate rippljax/master/tables/master_curves_{1d,3d}.csv (and their check files) with the simulator.

    python data/make_master_curves.py [--pileup 1d|3d|both] [--nodes 64]

What it does, per pile-up law (float64, rippljax.master.MASTER_TRACKER: Δs 0.02σ, Δx 0.04σ):

1. Γ_c, the onset of ripples, by bisection on ``rippled`` on lines of 200, 400
   and 800 σ (the table uses the 400 σ value; the spread is the finite-line
   caveat of docs/model.md section 3).
2. A coarse pass on 200 σ lines locates the bump regime; λ^(-1/2) extrapolated
   linearly in Γ gives the permanent-stick edge Γ_u, and from it Γ_top where
   λ/σ reaches about 300 and the spline variable's singular point Γ_s.
3. Nodes uniform in u = -ln(1 - Γ/Γ_s) from Γ_c + 0.01 to Γ_top (plus a few
   extra ones near the start, where λ(Γ) turns), each simulated on a line of
   L ≥ 16 λ (at least 400 σ), doubled until its steady part holds at least 8
   spacings. (Within 0.01 of Γ_c the finite-line λ still carries the start-up
   transient and depends on L; the spline continues linearly there.)
4. The check file: the same at the midpoints (in u) between nodes, with the
   spline's prediction beside it: the interpolation error.

Takes about 10-15 minutes for both laws on a 2-core CPU.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import rippljax as rj  # noqa: E402
from rippljax import master as m  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent.parent / "rippljax" / "master" / "tables"
BRACKETS = {"1d": (0.45, 0.7), "3d": (0.65, 0.9)}
START_OFFSET = 0.01
LAMBDA_TOP = 300.0
MIN_SPACINGS = 8
BUCKETS = [400.0 * 2**i for i in range(8)]


def log(*args):
    print(*args, file=sys.stderr, flush=True)


def bucket(L):
    for b in BUCKETS:
        if b >= L:
            return b
    return BUCKETS[-1]


def simulate_adaptive(G, lam_guess, pileup):
    """Tabulate each Γ on a line long enough for MIN_SPACINGS spacings in its steady part."""
    G = np.asarray(G, float)
    L = np.array([bucket(max(400.0, 16.0 * g)) for g in lam_guess])
    result = {k: np.zeros(G.size) for k in m.COLUMNS}
    result["rippled"] = np.zeros(G.size, bool)
    todo = np.ones(G.size, bool)
    while todo.any():
        for b in sorted(set(L[todo])):
            sel = todo & (L == b)
            t0 = time.time()
            T = m.tabulate(G[sel], pileup, b)
            log(f"  {pileup}: {sel.sum()} lines of {b:.0f} sigma in {time.time() - t0:.1f} s")
            for k in result:
                result[k][sel] = T[k]
        lam = result["wavelength_over_sigma"]
        spacings = np.where(np.isfinite(lam), 0.6 * L / np.where(np.isfinite(lam), lam, 1.0), 0.0)
        short = todo & (spacings < MIN_SPACINGS) & (L < BUCKETS[-1])
        L = np.where(short, L * 2, L)
        todo = short
    return result


def build(pileup, n_nodes):
    t_start = time.time()
    lo, hi = BRACKETS[pileup]
    onsets = {}
    for L in (200.0, 400.0, 800.0):
        onsets[L] = rj.critical_gamma(rj.make_scene(pileup=pileup), length_over_sigma=L, rtol=2e-4, bracket=(lo, hi),
                                         solver=m.MASTER_TRACKER)
        log(f"{pileup}: Gamma_c bracket at L = {L:.0f} sigma: {onsets[L]}")
    Gamma_c = onsets[400.0][1]
    start = Gamma_c + START_OFFSET

    coarse = m.tabulate(np.arange(start, 3.0, 0.05), pileup, 200.0)
    lam = coarse["wavelength_over_sigma"]
    ok = np.isfinite(lam) & (lam > 8.0) & (coarse["n_slips"] >= 4)
    Gc, lc = coarse["Gamma"][ok][-4:], lam[ok][-4:]
    slope, intercept = np.polyfit(Gc, lc**-0.5, 1)  # λ^-1/2 ≈ a (Γ_u - Γ)
    Gamma_u = -intercept / slope
    Gamma_top = Gamma_u - LAMBDA_TOP**-0.5 / -slope
    Gamma_s = Gamma_u + 0.05
    log(f"{pileup}: coarse pass: Gamma_u ~ {Gamma_u:.4f}, Gamma_top ~ {Gamma_top:.4f}, Gamma_s = {Gamma_s:.4f}")

    def u(G):
        return -np.log1p(-np.asarray(G) / Gamma_s)

    def G_of(uu):
        return Gamma_s * (-np.expm1(-np.asarray(uu)))

    def lam_guess(G):
        G = np.asarray(G)
        tail = (slope * G + intercept).clip(1e-3) ** -2.0
        return np.where(G < Gc[0], 10.0, np.maximum(tail, 5.0))

    nodes = G_of(np.linspace(u(start), u(Gamma_top), n_nodes))
    nodes = np.union1d(nodes, start + np.array([0.004, 0.008, 0.015, 0.025]))
    table = simulate_adaptive(nodes, lam_guess(nodes), pileup)
    keep = table["rippled"] & np.isfinite(table["wavelength_over_sigma"])
    if not keep.all():
        log(f"{pileup}: dropping {np.sum(~keep)} nodes without ripples: {nodes[~keep]}")
    table = {k: v[keep] for k, v in table.items()}
    meta = {
        "pileup": pileup,
        "alpha": m.pileup_alpha(pileup),
        "Gamma_c": Gamma_c,
        "Gamma_s": Gamma_s,
        "Gamma_u_estimate": Gamma_u,
    }
    write(HERE / f"master_curves_{pileup}.csv", table, meta, onsets, header_note="nodes")

    curves = m.from_table(table, {k: str(v) for k, v in meta.items()})
    un = u(table["Gamma"])
    mids = G_of(0.5 * (un[1:] + un[:-1]))
    check = simulate_adaptive(mids, table["wavelength_over_sigma"][:-1], pileup)
    lines = ["Gamma,quantity,simulated,spline,relative_error"]
    worst = {}
    for name in m.CURVES:
        pred = np.asarray(getattr(curves, name)(mids))
        sim = check[name]
        rel = (pred - sim) / np.abs(sim)
        valid = np.isfinite(rel)
        worst[name] = float(np.max(np.abs(rel[valid]))) if valid.any() else float("nan")
        for g, s_, p_, r_ in zip(mids, sim, pred, rel):
            lines.append(f"{g:.6f},{name},{s_:.8g},{p_:.8g},{r_:.3e}")
    (HERE / f"master_curves_{pileup}_check.csv").write_text(
        f"# rippljax master curves, pile-up {pileup}: spline against direct simulations at the midpoints (in u) between nodes\n"
        "# relative_error = (spline - simulated)/|simulated|; all quantities dimensionless (see master_curves_*.csv)\n"
        + "\n".join(lines) + "\n"
    )
    log(f"{pileup}: worst relative interpolation error at midpoints: {worst}")
    log(f"{pileup}: done in {time.time() - t_start:.0f} s")
    return worst


def write(path, table, meta, onsets, header_note):
    head = [
        f"# rippljax master curves, pile-up law {meta['pileup']} (alpha = {meta['alpha']:.10f}): simulator output, not measurements",
        "# made by data/make_master_curves.py: rippljax.simulate, SmoothTracker (support step 0.02 sigma, grid 0.04 sigma), float64",
        "# all columns dimensionless: Gamma = N0/(k sigma v); wavelength_over_sigma = lambda/sigma (mean slip spacing, steady part);",
        "# amplitude_v_over_N_sigma = A v/(N sigma) (A: half peak-to-valley of the steady part); max_height_v_over_N_sigma = h_max v/(N sigma);",
        "# lateral_force_max_over_k_sigma = F_L,max/(k sigma) (largest spring extension in sigma over the steady part);",
        "# length_over_sigma = simulated line length L/sigma; n_slips = slips on the whole line",
        "# Gamma_c: lowest rippled Gamma (bisection on `rippled`, tolerance 1e-4) on lines of L/sigma = "
        + ", ".join(f"{L:.0f}: [{a:.5f}, {b:.5f}]" for L, (a, b) in onsets.items()),
        f"# Gamma_c = {meta['Gamma_c']:.6f}",
        f"# Gamma_s = {meta['Gamma_s']:.6f}",
        f"# Gamma_u_estimate = {meta['Gamma_u_estimate']:.6f}",
        f"# pileup = {meta['pileup']}",
        f"# alpha = {meta['alpha']:.12f}",
    ]
    rows = [",".join(m.COLUMNS)]
    for i in range(table["Gamma"].size):
        rows.append(
            f"{table['Gamma'][i]:.8f},{table['wavelength_over_sigma'][i]:.9g},{table['amplitude_v_over_N_sigma'][i]:.9g},"
            f"{table['max_height_v_over_N_sigma'][i]:.9g},{table['lateral_force_max_over_k_sigma'][i]:.9g},"
            f"{table['length_over_sigma'][i]:.0f},{int(table['n_slips'][i])}"
        )
    path.write_text("\n".join(head + rows) + "\n")
    log(f"wrote {path} ({table['Gamma'].size} nodes)")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pileup", choices=["1d", "3d", "both"], default="both")
    p.add_argument("--nodes", type=int, default=64)
    args = p.parse_args()
    for pileup in (["1d", "3d"] if args.pileup == "both" else [args.pileup]):
        build(pileup, args.nodes)


if __name__ == "__main__":
    main()
