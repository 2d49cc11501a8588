"""Master curves: the spline against direct simulation at off-node Γ, at the README's precision.

README: "splined by rj.master_curves (spline error against direct simulation ≤ 3.6e-5 on λ, 2.4e-4
on A)". Those figures are the largest |relative_error| in data/master_curves_{1d,3d}_check.csv,
whose "simulated" column was written with the solver of the day the tables were made. Here the
same Γ (the check files' midpoints between nodes, among them the worst λ and A entries) are
simulated again with today's solver at the tables' own settings (SmoothTracker Δs 0.02σ,
Δx 0.04σ, two Newton iterations, float64, 400σ lines: data/make_master_curves.py) and
compared with the spline.

Measured (spline/direct − 1): λ up to +7.7e-5 and A up to +2.8e-4, beyond the stated 3.6e-5 and
2.4e-4: today's solver gives λ 4e-5 to 8e-5 below the stored check values (the tables predate the
slip-restarted, graded tracker). The stated bound is kept as a strict xfail; the measured values
are pinned so that a bias in the simulator's λ or A (or a changed table) fails.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rippljax as rj

#: the tables' tracker (data/master_curves_*.csv header: support step 0.02 sigma, grid 0.04 sigma, float64)
TABLE_TRACKER = rj.SmoothTracker(support_step=0.02, grid_step=0.04, newton_iterations=2)
LINE = 400.0  # σ: every node and midpoint below Γ 1.5 is tabulated on 400σ
#: check-file midpoints, and the measured (spline/direct − 1) of λ/σ and A·v/(Nσ)
POINTS = {
    "1d": {0.723059: (+4.17e-5, +4.28e-5),  # the check file's worst λ entry
           0.635083: (+6.25e-5, +2.82e-4),  # its worst A entry
           1.022722: (+2.89e-5, -1.07e-4),
           0.882667: (+3.43e-5, +2.69e-5)},
    "3d": {0.932094: (+5.12e-5, +2.26e-5),  # worst λ
           1.312569: (+2.92e-5, +2.57e-4),  # worst A
           0.882586: (+7.70e-5, +2.68e-4)},
}
#: float64 runs are reproducible to ~1e-9; the pinned values are printed to 3 digits
MARGIN = 5e-6
STATED = {"wavelength": 3.6e-5, "amplitude": 2.4e-4}


@pytest.fixture(scope="module")
def spline_errors():
    """law -> {Γ: (λ error, A error)}: spline against a direct simulation, one vmapped float64 run per law."""
    out = {}
    with jax.enable_x64(True):
        layout = rj.layout_for(LINE, TABLE_TRACKER)
        for law, points in POINTS.items():
            Gammas = np.array(sorted(points))

            def one(Gamma):
                # at the figure-3 values kσv = 1e-12 J/s, Nσ/v = 0.5 nm
                scene = rj.make_scene(N0_J_s=Gamma * 1e-12, length_um=LINE * 50e-3, pileup=law)
                obs = rj.observables(rj.simulate(scene, TABLE_TRACKER, layout=layout))
                return obs.wavelength_nm / 50.0, obs.amplitude_nm / 0.5, obs.rippled

            lam, amp, rippled = (np.asarray(a) for a in jax.jit(jax.vmap(one))(jnp.asarray(Gammas)))
            assert lam.dtype == np.float64 and rippled.all()
            curves = rj.master_curves(law)
            spline_lam = np.asarray(curves.wavelength_over_sigma(jnp.asarray(Gammas)), float)
            spline_amp = np.asarray(curves.amplitude_v_over_N_sigma(jnp.asarray(Gammas)), float)
            out[law] = {float(G): (sl / l - 1, sa / a - 1)
                        for G, l, a, sl, sa in zip(Gammas, lam, amp, spline_lam, spline_amp)}
    return out


@pytest.mark.parametrize("law", sorted(POINTS))
def test_spline_against_direct_simulation_pinned(spline_errors, law):
    for G, (lam_expected, amp_expected) in POINTS[law].items():
        lam, amp = spline_errors[law][G]
        assert abs(lam - lam_expected) <= MARGIN, (law, G, f"λ {lam:+.3e}, pinned {lam_expected:+.3e}")
        assert abs(amp - amp_expected) <= MARGIN, (law, G, f"A {amp:+.3e}, pinned {amp_expected:+.3e}")


@pytest.mark.parametrize("law", sorted(POINTS))
@pytest.mark.xfail(strict=True, reason=(
    "README: spline error <= 3.6e-5 on λ, 2.4e-4 on A; against today's simulator λ is off by up to "
    "7.7e-5 (3d, Γ 0.8826) and A by up to 2.8e-4 (1d, Γ 0.6351): regenerate the tables "
    "(data/make_master_curves.py) or state <= 1e-4 on λ, 3e-4 on A"))
def test_spline_within_the_stated_error(spline_errors, law):
    errors = np.array(list(spline_errors[law].values()))
    assert np.abs(errors[:, 0]).max() <= STATED["wavelength"]
    assert np.abs(errors[:, 1]).max() <= STATED["amplitude"]
