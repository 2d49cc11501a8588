"""Master curves: the spline against direct simulation at off-node Γ, at sweeps.md's precision.

sweeps.md: "splined by rj.master_curves (spline error against direct simulation ≤ 1.3e-5 on λ, 2.3e-4
on A)". Those figures are the largest |relative_error| in the shipped check files
(rippljax/master/tables/master_curves_{1d,3d}_check.csv: the spline against direct simulations at
the midpoints between nodes, written by data/make_master_curves.py). Here the check files' worst λ
and worst A midpoints of each law, and two more, are simulated again at the tables' own settings
(MASTER_TRACKER: SmoothTracker Δs 0.02σ, Δx 0.04σ, two Newton iterations, float64, 400σ lines, as
the tables hold them below Γ 1.5) and compared with the spline: the direct value must equal the
check file's (it is reproducible), and the spline's error must stay within the stated bound.
"""

import csv
import importlib.resources

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rippljax as rj
from rippljax.master.tabulate import MASTER_TRACKER

LINE = 400.0  # σ: every midpoint used here is tabulated on 400σ
#: sweeps.md: the spline error bound on λ/σ and A·v/(Nσ)
STATED = {"wavelength_over_sigma": 1.3e-5, "amplitude_v_over_N_sigma": 2.3e-4}
QUANTITIES = tuple(STATED)
#: the check file prints Γ to 6 decimals (±8e-7 relative at Γ 0.6; λ, A move by up to ~3× that):
#: the direct values reproduce its entries to this
SIMULATED_RTOL = 5e-6


def check_rows(law):
    text = importlib.resources.files("rippljax.master").joinpath("tables", f"master_curves_{law}_check.csv").read_text()
    rows = list(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))
    return [{"Gamma": float(r["Gamma"]), "quantity": r["quantity"], "simulated": float(r["simulated"]),
             "spline": float(r["spline"]), "relative_error": float(r["relative_error"])} for r in rows]


def chosen_points(law):
    """The midpoints checked: the worst λ and worst A of the check file, and two more below Γ 1.5."""
    rows = [r for r in check_rows(law) if r["Gamma"] < 1.5]
    chosen = {max((r for r in rows if r["quantity"] == q), key=lambda r: abs(r["relative_error"]))["Gamma"]
              for q in QUANTITIES}
    lam_rows = sorted({r["Gamma"] for r in rows if r["quantity"] == QUANTITIES[0]})
    chosen |= {lam_rows[len(lam_rows) // 3], lam_rows[2 * len(lam_rows) // 3]}
    return sorted(chosen)


@pytest.fixture(scope="module")
def direct():
    """law -> {Γ: (λ/σ, A·v/(Nσ)) by direct simulation, and the spline's values}, one vmapped float64 run per law."""
    out = {}
    with jax.enable_x64(True):
        layout = rj.layout_for(LINE, MASTER_TRACKER)
        for law in ("1d", "3d"):
            Gammas = np.array(chosen_points(law))

            def one(Gamma):
                # at the figure-3 values kσv = 1e-12 J/s and Nσ/v = 0.5 nm
                scene = rj.make_scene(N0_J_s=Gamma * 1e-12, length_um=LINE * 50e-3, pileup=law)
                obs = rj.observables(rj.simulate(scene, MASTER_TRACKER, layout=layout))
                return obs.wavelength_nm / 50.0, obs.amplitude_nm / 0.5, obs.rippled

            lam, amp, rippled = (np.asarray(a) for a in jax.jit(jax.vmap(one))(jnp.asarray(Gammas)))
            assert lam.dtype == np.float64 and rippled.all()
            curves = rj.master_curves(law)
            spline = (np.asarray(curves.wavelength_over_sigma(jnp.asarray(Gammas)), float),
                      np.asarray(curves.amplitude_v_over_N_sigma(jnp.asarray(Gammas)), float))
            out[law] = {float(G): {"wavelength_over_sigma": (lam[i], spline[0][i]),
                                   "amplitude_v_over_N_sigma": (amp[i], spline[1][i])} for i, G in enumerate(Gammas)}
    return out


@pytest.mark.parametrize("law", ["1d", "3d"])
def test_spline_within_the_stated_error_against_direct_simulation(direct, law):
    check = {(r["Gamma"], r["quantity"]): r for r in check_rows(law)}
    for G, values in direct[law].items():
        for q, (simulated, spline) in values.items():
            error = spline / simulated - 1
            assert abs(error) <= STATED[q], (law, G, q, f"spline error {error:+.3e}, stated <= {STATED[q]:g}")
            row = check.get((G, q))
            if row is not None:  # the check file's entry, reproduced
                assert simulated == pytest.approx(row["simulated"], rel=SIMULATED_RTOL), (law, G, q)
                assert error == pytest.approx(row["relative_error"], abs=SIMULATED_RTOL)


def test_the_stated_bound_is_the_check_files_worst():
    """sweeps.md's bound is the worst over every midpoint of both laws, rounded up to two digits."""
    for q, bound in STATED.items():
        worst = max(abs(r["relative_error"]) for law in ("1d", "3d") for r in check_rows(law) if r["quantity"] == q)
        unit = 10.0 ** (np.floor(np.log10(worst)) - 1)
        assert bound == pytest.approx(np.ceil(worst / unit) * unit, rel=1e-9), (q, worst, bound)
