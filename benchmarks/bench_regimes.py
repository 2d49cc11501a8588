"""The regimes table: Γ_c, the criterion 1/S″(0), Γ_b, Γ_u of both pile-up laws, and k_c of figure 4(c).

    python benchmarks/bench_regimes.py           # ≈ 1-2 minutes on 2 cores

Runs what ``rippljax regimes [--pileup 1d|3d]`` and ``rippljax critical --param k
--N 95 --N0 0.56e-12`` run (``rj.regime_bounds``, ``rj.critical_value``, float32,
the default SmoothTracker), and writes ``results/regimes.{md,json}``, whose table
docs/model.md and docs/sections/sweeps.md show. ``tests/test_claims_regimes.py`` recomputes every number and
checks it against ``results/regimes.json`` at the printed digits, and against
the NumPy reference.
"""

from __future__ import annotations

import argparse
import time

import benchlib
import rippljax as rj

#: the paper's figure 4(c) scene (appendix A.1.2)
K_C_SCENE = dict(N_nm_s=95.0, N0_J_s=0.56e-12, sigma_nm=50.0, v_um_s=10.0)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="accepted for symmetry with the others; no effect")
    parser.add_argument("--output-dir", default=benchlib.RESULTS, help="[benchmarks/results]")
    args = parser.parse_args(argv)
    machine = benchlib.machine_info()
    bounds, seconds = {}, {}
    for law in ("1d", "3d"):
        t0 = time.perf_counter()
        bounds[law] = rj.regime_bounds(rj.make_scene(pileup=law))._asdict()
        seconds[law] = time.perf_counter() - t0
        print(f"{law}: {bounds[law]} ({seconds[law]:.0f} s)", flush=True)
    t0 = time.perf_counter()
    kc = rj.critical_value(rj.make_scene(**K_C_SCENE), "k")._asdict()
    seconds["k_c"] = time.perf_counter() - t0
    print(f"k_c: {kc} ({seconds['k_c']:.0f} s)", flush=True)
    b1, b3 = bounds["1d"], bounds["3d"]
    printed = {
        law: {"Gamma_c": f"{b['Gamma_c']:.4f}", "criterion": f"{b['Gamma_c_criterion']:.4f}",
              "inverse_criterion": f"{1 / b['Gamma_c_criterion']:.3f}", "Gamma_b": f"{b['Gamma_b']:.2f}",
              "Gamma_u": f"{b['Gamma_u']:.3f}", "Gamma_u_err": f"{b['Gamma_u_err']:.3f}",
              "width": f"{b['trace_width_over_sigma']:.2f}"}
        for law, b in bounds.items()
    }
    printed["k_c"] = {"numeric": f"{kc['numeric']:.3f}", "criterion": f"{kc['criterion']:.3f}"}
    p1, p3 = printed["1d"], printed["3d"]
    rows = [
        ("Γ_c, ripples start (400σ line)", p1["Gamma_c"], p3["Gamma_c"], "NumPy reference: ≈ 0.55"),
        ("criterion 1/S″(0) (S″(0) by `jax.grad` of the kernel)", f"{p1['criterion']} (1/{p1['inverse_criterion']})",
         f"{p3['criterion']} (1/{p3['inverse_criterion']})", "paper: k < 1.406·N0/(σv)"),
        ("Γ_b, ripples → bumps (λ = one trace width)", f"{p1['Gamma_b']} (width {p1['width']}σ)",
         f"{p3['Gamma_b']} (width {p3['width']}σ)", "NumPy reference: ≈ 1.2"),
        ("Γ_u, permanent stick (infinite line)", f"{p1['Gamma_u']} ± {p1['Gamma_u_err']}",
         f"{p3['Gamma_u']} ± {p3['Gamma_u_err']}", "NumPy reference: ≈ 2.0"),
        ("k_c at N = 95 nm/s, N0 = 0.56e-12 J/s, σ = 50 nm, v = 10 µm/s (10 µm line)",
         f"{printed['k_c']['numeric']} N/m numeric, {printed['k_c']['criterion']} N/m criterion", "",
         "paper: ≈ 2.15, 1.57"),
    ]
    what = ("`rj.regime_bounds` per pile-up law and `rj.critical_value(..., 'k')` (what `rippljax regimes` and "
            "`rippljax critical` run), float32, default SmoothTracker; Γ_c bracketed to 2e-4 relative on 400σ, Γ_b where "
            "λ equals the trace width (|S| > 1 % of its peak), Γ_u by a power-law extrapolation of λ to an "
            "infinite line (Γ_b to two decimals: the ladder's interpolation, within 0.5 % of the NumPy reference's crossing). "
            "Measured by")
    tables = {"regimes": benchlib.caption("bench_regimes.py", machine, False, what) + "\n\n"
              + benchlib.markdown_table(("quantity", "1D (α = 1/2)", "3D (eq. 4)", "reference"), rows)}
    print()
    print(tables["regimes"])
    benchlib.write_results("regimes", title="Regimes and critical values (benchmarks/bench_regimes.py)",
                           tables=tables, data={"bounds": bounds, "k_c": kc, "printed": printed, "seconds": seconds,
                                                "k_c_scene": K_C_SCENE},
                           machine=machine, quick=False, out_dir=args.output_dir)


if __name__ == "__main__":
    main()
