"""The gradient table: AD (jacfwd) of the smooth λ and A against converged central finite differences.

    python benchmarks/bench_gradients.py            # Γ 0.6, 0.75, 0.9, 1.0, 1.1 (≈ minutes)
    python benchmarks/bench_gradients.py --quick    # Γ 0.6 only

The check of docs/sections/gradients.md's table: float64, the paper's 10 µm
figure-3(a) line (σ = 50 nm, k = 2 N/m, v = 10 µm/s, N = 100 nm/s; 200σ),
Γ set through N0 (N0 = Γ·1e-12 J/s there), the default SmoothTracker (Δs σ/5,
Δx σ/5); derivatives with respect to ln p for p in N, N0, k, v, σ, against
central FD at steps 1e-2, 3e-3 and 1e-3 in ln p (the table shows 3e-3; the
FD spread column is the largest relative difference of the other two steps
from it over λ, A and N0, k, v, σ). FD runs the forward map only, so it is
independent of the tracker's custom JVPs. ``tests/test_claims_gradients.py``
recomputes every entry and checks it against ``results/gradients.json`` at
the printed digits.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import benchlib
import rippljax as rj

PARAMS = ("N_nm_s", "N0_J_s", "k_N_m", "v_um_s", "sigma_nm")
FD_STEPS = (1e-2, 3e-3, 1e-3)  # in ln p; the table shows the middle one
LINE_UM = 10.0
GAMMAS = (0.6, 0.75, 0.9, 1.0, 1.1)
#: the table's entries: (observable index 0 = λ, 1 = A; parameter)
ENTRIES = (("λ", "N0_J_s"), ("A", "N0_J_s"), ("A", "v_um_s"), ("λ", "sigma_nm"), ("A", "sigma_nm"))


def line_observables(log_params):
    """Smooth λ and A (nm) of the 10 µm line at p = exp(log_params), the default tracker and layout."""
    solver = rj.SmoothTracker()
    layout = rj.layout_for(LINE_UM * 1e3 / 50.0, solver)
    p = {name: jnp.exp(value) for name, value in zip(PARAMS, log_params)}
    obs = rj.observables(rj.simulate(rj.make_scene(length_um=LINE_UM, **p), solver, layout=layout))
    return jnp.stack([obs.smooth_wavelength_nm, obs.smooth_amplitude_nm])


def log_params(Gamma):
    """ln p at the figure-3 values with N0 = Γ·1e-12 J/s (there kσv = 1e-12 J/s)."""
    return jnp.log(jnp.array([100.0, Gamma * 1e-12, 2.0, 10.0, 50.0], dtype=jnp.float64))


def ad_and_fd(Gamma, forward, jac):
    """(value [2], AD [2, 5], FD [3 steps, 2, 5]) at Γ, in float64."""
    x = log_params(Gamma)
    value = np.asarray(forward(x))
    ad = np.asarray(jac(x))
    fd = np.array([[np.asarray(forward(x + h * e) - forward(x - h * e)) / (2 * h) for e in np.eye(5)]
                   for h in FD_STEPS]).transpose(0, 2, 1)  # [step, observable, parameter]
    return value, ad, fd


def fd_spread_pct(fd):
    """Largest |FD(h) − FD(3e-3)| / |FD(3e-3)| (%) over λ, A and N0, k, v, σ (dλ/dlnN is exactly 0)."""
    cols = [PARAMS.index(p) for p in ("N0_J_s", "k_N_m", "v_um_s", "sigma_nm")]
    mid = fd[1][:, cols]
    return 100 * max(float(np.max(np.abs(fd[s][:, cols] - mid) / np.abs(mid))) for s in (0, 2))


def fmt(x):
    return f"{x:.2f}" if abs(x) >= 10 else f"{x:.3f}"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="Γ 0.6 only")
    parser.add_argument("--output-dir", default=benchlib.RESULTS, help="[benchmarks/results]")
    args = parser.parse_args(argv)
    gammas = GAMMAS[:1] if args.quick else GAMMAS
    machine = benchlib.machine_info()
    rows, data = [], []
    with jax.enable_x64(True):
        forward = jax.jit(line_observables)
        jac = jax.jit(jax.jacfwd(line_observables))
        for Gamma in gammas:
            t0 = time.perf_counter()
            value, ad, fd = ad_and_fd(Gamma, forward, jac)
            mid = fd[1]
            entries = []
            cells = [f"{Gamma:g}"]
            for obs_name, param in ENTRIES:
                k, j = ("λ", "A").index(obs_name), PARAMS.index(param)
                err = 100 * (ad[k, j] / mid[k, j] - 1)
                entries.append({"observable": obs_name, "param": param, "ad": float(ad[k, j]),
                                "fd": float(mid[k, j]), "ad_over_fd_minus_1_pct": float(err),
                                "ad_printed": fmt(ad[k, j]), "fd_printed": fmt(mid[k, j]),
                                "err_printed_pct": f"{err:+.1f}"})
                cells.append(f"{fmt(ad[k, j])} / {fmt(mid[k, j])} ({err:+.1f} %)")
            spread = fd_spread_pct(fd)
            cells.append(f"{spread:.1f} %")
            rows.append(cells)
            data.append({"Gamma": Gamma, "value_nm": value.tolist(), "ad": ad.tolist(), "fd": fd.tolist(),
                         "entries": entries, "fd_spread_pct": spread, "fd_spread_printed_pct": f"{spread:.1f}"})
            print(f"Γ {Gamma}: " + "; ".join(cells[1:]) + f"  ({time.perf_counter() - t0:.0f} s)", flush=True)
    header = ("Γ", "dλ/dlnN0 AD / FD", "dA/dlnN0 AD / FD", "dA/dlnv AD / FD", "dλ/dlnσ AD / FD",
              "dA/dlnσ AD / FD", "FD spread (3 steps)")
    what = ("AD (jacfwd) of the smooth λ and A (nm per unit ln p) against central FD at h = 3e-3 in ln p, "
            "float64, the 10 µm figure-3(a) line with Γ set by N0, default SmoothTracker (Δs σ/5, Δx σ/5); "
            "FD spread: the other two steps (1e-2, 1e-3) against it. Measured by")
    tables = {"gradients": benchlib.caption("bench_gradients.py", machine, args.quick, what) + "\n\n"
              + benchlib.markdown_table(header, rows)}
    print()
    print(tables["gradients"])
    benchlib.write_results("gradients", title="AD against finite differences (benchmarks/bench_gradients.py)",
                           tables=tables, data={"fd_steps": FD_STEPS, "params": PARAMS, "rows": data},
                           machine=machine, quick=args.quick, out_dir=args.output_dir)


if __name__ == "__main__":
    main()
