"""One fitting stack: fitting/ owns optimisers, uncertainty and identifiability, fit-profile uses them;
rippljax.afm only reads, levels and measures (here: the phase-free line statistics), and fitting imports
nothing of rippljax.afm or rippljax.cli."""

import ast
import pathlib

import numpy as np
import pytest

import fitting
import fitting.profile
from fitting import uncertainty
from fitting.driver import central_difference, solve_host

ROOT = pathlib.Path(__file__).resolve().parent.parent


def imported_modules(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            yield node.module or ""


def test_fitting_imports_nothing_of_afm_or_cli():
    for path in sorted((ROOT / "fitting").glob("*.py")):
        for name in imported_modules(path):
            assert not name.startswith(("rippljax.afm", "rippljax.cli")), (path.name, name)


def test_afm_keeps_only_the_measured_statistics():
    import rippljax.afm as afm  # the project's own package: a failed import must fail, not skip

    source = (ROOT / "rippljax" / "afm" / "_fit_profile.py").read_text()
    for word in ("svd", "linalg.solve", "jacobian", "covariance", "simulate"):
        assert word not in source, word  # no optimiser, no identifiability rule, no model here
    assert afm.ProfileFit is fitting.FitResult  # one result type for every fit
    assert afm.fit_profile.__module__ == "rippljax.afm._fit_profile"


def test_one_identifiability_rule_for_ad_and_fd_jacobians():
    # two columns along the same direction: (ln N0, ln k) enter only through their difference
    J = np.array([[1.0, -1.0, 0.3], [2.0, -2.0, 0.1], [0.5, -0.5, 1.0], [0.1, -0.1, 0.2]])
    for rtol in (uncertainty.rtol_for(np.float64), uncertainty.RTOL_FINITE_DIFFERENCE):
        a = uncertainty.analyse_jacobian(J, rtol)
        assert a.identifiable.tolist() == [False, False, True] and a.rank == 2
        value, err, ok = uncertainty.derived_from_gradient(1.0, np.array([1.0, -1.0, 0.0]), a)  # the ratio
        assert ok and err > 0
        assert uncertainty.derived_from_gradient(1.0, np.array([1.0, 0.0, 0.0]), a)[2] is False
    # a finite-difference Jacobian's rounding (1e-9 relative) is no direction of the data
    noisy = J + 1e-9 * np.random.default_rng(0).standard_normal(J.shape)
    assert uncertainty.analyse_jacobian(noisy, uncertainty.RTOL_FINITE_DIFFERENCE).rank == 2


def test_gauss_newton_decrease_is_zero_at_a_stationary_point_only():
    J = np.array([[1.0, 0.0], [0.0, 2.0], [1.0, 1.0]])
    r_opt = np.array([1.0, 1.0, -1.0]) - J @ np.linalg.lstsq(J, np.array([1.0, 1.0, -1.0]), rcond=None)[0]
    assert uncertainty.gauss_newton_decrease(J, r_opt, 1e-12) == pytest.approx(0.0, abs=1e-20)
    assert uncertainty.gauss_newton_decrease(J, np.array([1.0, 1.0, -1.0]), 1e-12) > 0.1
    assert not uncertainty.converged(float("inf"))


def test_host_levenberg_marquardt_on_a_finite_difference_jacobian():
    """The loop fit-profile runs, on a small nonlinear least-squares problem with a known optimum."""
    t = np.linspace(0.0, 1.0, 20)
    y = 2.0 * np.exp(-1.5 * t)

    def batch(X):
        F = np.exp(X[:, :1]) * np.exp(-np.exp(X[:, 1:2]) * t[None, :])
        return F, np.zeros(len(X))

    def evaluate(x):
        F, aux, J = central_difference(batch, x, 1e-4)
        return (F - y) / 0.01, J / 0.01, aux

    result = solve_host(evaluate, np.log([1.0, 1.0]), max_iter=50, chi2_atol=1e-12)
    assert result.converged and result.decrease < 1e-6
    assert np.exp(result.x) == pytest.approx([2.0, 1.5], rel=1e-5)


def test_fit_profile_reports_convergence_on_a_small_synthetic_image():
    """SYNTHETIC: 12 lines of a 4 µm simulated line (Γ = 0.8), 0.1 nm noise; k and σ fixed."""
    import rippljax as rj

    import rippljax.afm as afm

    truth = dict(N_nm_s=130.0, N0_J_s=0.8e-12)
    sim = rj.simulate(rj.make_scene(length_um=4.0, **truth))
    image, pixel, spacing = afm.image_from_line(
        np.asarray(sim.x_nm, float), np.asarray(sim.height_nm, float), length_nm=4000.0, n_pixels=256,
        n_lines=12, shift_nm=200.0, noise_nm=0.1, seed=5)
    m = afm.measure_image(afm.make_topography("small.npy", image, pixel, line_spacing_nm=spacing))
    result = afm.fit_profile(m, v_um_s=10.0, fix={"k": 2.0, "sigma": 50.0})
    out = result.to_json()
    assert out["converged"] is True and out["convergence"]["predicted_chi2_decrease"] <= 1e-2
    assert out["N_nm_s"]["value"] == pytest.approx(truth["N_nm_s"], rel=0.03)
    assert out["N0_J_s"]["value"] == pytest.approx(truth["N0_J_s"], rel=0.01)
    # the same through fitting directly, on the statistics as plain arrays
    data = afm._fit_profile.profile_data(m, 1)
    assert isinstance(data, fitting.profile.ProfileData) and data.stats.shape == (data.n_lines, 26)
    again = fitting.profile.fit_profile_data(data, v_um_s=10.0, fix={"k_N_m": 2.0, "sigma_nm": 50.0})
    assert again.values["N_nm_s"] == pytest.approx(result.values["N_nm_s"], rel=1e-9)


# ---------------------------------------------------------------- one driver, one result, short functions
def test_one_levenberg_marquardt_in_the_tree():
    """The damped Gauss-Newton solve is written once (fitting/driver.py, the host problems' loop); the
    traceable problems use optimistix's."""
    import re

    found = []
    for path in sorted(list((ROOT / "fitting").glob("*.py")) + list((ROOT / "rippljax").rglob("*.py"))):
        text = path.read_text()
        if re.search(r"linalg\.solve\([^)]*mu\b", text) or re.search(r"def \w*(levenberg|marquardt)\w*\(", text):
            found.append(path.relative_to(ROOT).as_posix())
    assert found == ["fitting/driver.py"], found
    driver = (ROOT / "fitting" / "driver.py").read_text()
    assert "optx.LevenbergMarquardt" in driver and "optax.adam" in driver and "optax.lbfgs" in driver


def test_no_function_in_fitting_over_80_lines():
    for path in sorted((ROOT / "fitting").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                assert node.end_lineno - node.lineno + 1 <= 80, (path.name, node.name)


def test_every_fit_returns_the_one_result_type():
    import fitting.master_fit
    import fitting.profile
    import fitting.viscoplastic

    for fn in (fitting.fit, fitting.master_fit.fit_master, fitting.viscoplastic.fit_viscoplastic,
               fitting.profile.fit_profile_data):
        assert fn.__annotations__["return"] in ("FitResult", fitting.FitResult), fn.__name__
    assert not hasattr(fitting.profile, "ProfileFit")


def test_viscoplastic_stencil_across_the_onset_has_no_value_and_no_warning():
    """A stencil point without ripples has A = 0 (ln A = -inf): the difference is NaN, not -inf - (-inf)."""
    import warnings

    from fitting.viscoplastic import FD_STEP, stencil_derivative

    plus = np.array([[np.log(2.0), -np.inf, np.nan], [1.0, 2.0, 3.0]])
    minus = np.array([[np.log(1.0), -np.inf, 0.5], [0.5, -np.inf, 3.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        d = stencil_derivative(plus, minus)
    assert d[0, 0] == pytest.approx(np.log(2.0) / (2 * FD_STEP), rel=1e-15)
    assert np.isnan(d[0, 1]) and np.isnan(d[0, 2]) and np.isnan(d[1, 1])
    assert d[1, 0] == 0.5 / (2 * FD_STEP) and d[1, 2] == 0.0


def test_fit_json_is_strict_where_a_number_is_not_finite():
    import json

    series = fitting.read_series(ROOT / "data" / "synthetic_load_series_noisefree.csv")
    r = fitting.fit(series, fix={"k": 3.0}, n_starts=2)
    r.chi2 = float("inf")
    r.optimiser["predicted_chi2_decrease"] = float("inf")
    r.rows["wavelength_model_nm"] = np.full(series.n_rows, np.nan)
    out = r.to_json()
    text = json.dumps(out, allow_nan=False)  # raises on NaN / Infinity
    assert "Infinity" not in text and "NaN" not in text
    assert out["chi2"] is None and out["chi2_dof"] is None and out["optimizer"]["predicted_chi2_decrease"] is None
    assert all(row["wavelength_model_nm"] is None for row in out["rows"])
    assert out["u_F_J_s_per_nN"]["value"] == pytest.approx(1.2e-15, rel=1e-3)


def _profile_data(**change):
    data = dict(stats=np.ones((3, 26)), noise_nm=0.1, line_length_nm=4000.0, pixel_nm=10.0, trim=0.2, degree=1,
                wavelength_nm=300.0, amplitude_nm=1.0, wavelength_err_nm=1.0, single_line_lambda_err_nm=None,
                median_line=np.zeros(400), window_nm=(800.0, 3200.0), levels_nm=np.linspace(-1, 1, 25))
    return fitting.ProfileData(**(data | change))


@pytest.mark.parametrize("kwargs, name", [
    ({"data": "image.gwy"}, "data"), ({"v_um_s": -1.0}, "v_um_s"), ({"v_um_s": float("nan")}, "v_um_s"),
    ({"v_um_s": True}, "v_um_s"), ({"v_um_s": "10"}, "v_um_s"), ({"pileup": "2d"}, "pileup"),
    ({"max_iter": -1}, "max_iter"), ({"max_iter": 1.5}, "max_iter"), ({"source": 3}, "source"),
    ({"fix": {"k": 0.0}}, "fix"), ({"fix": {"tau": 1.0}}, "fix"),
    ({"data": _profile_data(stats=np.ones((0, 26)))}, "data"),
])
def test_fit_profile_data_checks_its_arguments_at_the_door(kwargs, name):
    args = {"data": _profile_data(), "v_um_s": 10.0} | kwargs
    with pytest.raises(ValueError, match=f"^{name}: ") as info:
        fitting.fit_profile_data(**args)
    assert "--" not in str(info.value)


@pytest.mark.parametrize("change, name", [
    ({"N_nm_s": -1.0}, "N_nm_s"), ({"N0_J_s": float("nan")}, "N0_J_s"), ({"k_N_m": [1.0, 2.0]}, "k_N_m"),
    ({"sigma_nm": [40.0, 50.0, 60.0]}, "sigma_nm"), ({"v_um_s": []}, "v_um_s"), ({"v_um_s": [True, False, True]}, "v_um_s"),
    ({"pileup": "2d"}, "pileup"), ({"length_over_sigma": 0.0}, "length_over_sigma"), ({"tau_s": -1.0}, "tau_s"),
])
def test_simulate_series_checks_its_arguments_at_the_door(change, name):
    args = {"N_nm_s": 100.0, "N0_J_s": 1e-12, "k_N_m": 2.0, "sigma_nm": 50.0, "v_um_s": [1.0, 2.0, 3.0]} | change
    with pytest.raises(ValueError, match=f"^{name}: "):
        fitting.simulate_series(**args)


def test_the_fits_refuse_what_is_not_a_series():
    for fn in (fitting.fit, fitting.fit_viscoplastic, fitting.master_fit.fit_master):
        with pytest.raises(ValueError, match="^series: expected a fitting.Series"):
            fn([[530.0, 10.0, 232.0]])


def _host_loop_of_reference(evaluate, x0, *, max_iter=15, mu=1e-3, max_step=0.5, tries=3, chi2_rtol=1e-5,
                            chi2_atol=1e-2, step_atol=1e-5):
    """The single-start host Levenberg-Marquardt loop fit-profile and the viscoplastic fit were validated
    with, written out plainly: the driver's batched loop from one start must take the same steps."""
    def chi2_of(r):
        return float(np.sum(r**2)) if np.all(np.isfinite(r)) else float("inf")

    x = np.asarray(x0, float)
    r, J, aux = evaluate(x)
    chi = chi2_of(r)
    it, stop = 0, f"{max_iter} iterations"
    for it in range(1, max_iter + 1):
        A, g = J.T @ J, J.T @ r
        accepted = False
        for _ in range(tries):
            d = np.diag(A)
            step = np.linalg.solve(A + mu * np.diag(d + 1e-12 * (1.0 + np.max(d))), -g)
            step = np.clip(step, -max_step, max_step)
            r_t, J_t, aux_t = evaluate(x + step)
            chi_t = chi2_of(r_t)
            if chi_t <= chi:
                accepted = True
                break
            mu *= 10.0
        if not accepted:
            stop = "no step lowered chi2"
            break
        x, r, J, aux = x + step, r_t, J_t, aux_t
        small = chi - chi_t <= max(chi2_atol, chi2_rtol * chi) or np.max(np.abs(step)) < step_atol
        chi = chi_t
        mu = max(mu / 10.0, 1e-7)
        if small:
            stop = "chi2 or step below tolerance"
            break
    return x, chi, it, stop


@pytest.mark.parametrize("options", [{}, {"max_iter": 50, "chi2_atol": 1e-12}, {"max_iter": 3}, {"mu": 10.0, "tries": 1}])
@pytest.mark.parametrize("x0", [[1.0, 1.0, 1.0], [5.0, 0.1, 2.0]])
def test_one_start_of_the_driver_is_the_host_loop_step_for_step(options, x0):
    t = np.linspace(0.0, 3.0, 40)
    y = 2.0 * np.exp(-1.3 * t) + 0.5 * np.sin(2 * t) + 0.01 * np.cos(7 * t)

    def batch(X):
        return np.array([np.exp(x[0]) * np.exp(-np.exp(x[1]) * t) + np.exp(x[2]) * np.sin(2 * t) for x in X]), [None] * len(X)

    def evaluate(x):
        F, aux, J = central_difference(batch, x, 1e-4)
        return (F - y) / 0.01, J / 0.01, aux

    x, chi, it, stop = _host_loop_of_reference(evaluate, np.log(x0), **options)
    got = solve_host(evaluate, np.log(x0), **options)
    assert np.array_equal(got.x, x) and got.chi2 == chi and got.iterations == it and got.stop == stop


def test_batched_starts_are_each_the_one_start_loop():
    """Starts solved together take the steps each takes alone (their damping and stops are their own)."""
    from fitting.driver import levenberg_marquardt

    t = np.linspace(0.0, 2.0, 30)
    y = 1.5 * np.exp(-0.7 * t)

    def evaluate(X):
        R = np.array([(np.exp(a) * np.exp(-np.exp(b) * t) - y) / 0.01 for a, b in X])
        J = np.array([np.stack([np.exp(a) * np.exp(-np.exp(b) * t), -np.exp(a) * np.exp(b) * t * np.exp(-np.exp(b) * t)],
                               axis=1) / 0.01 for a, b in X])
        return R, J, [None] * len(X)

    X0 = np.log([[1.0, 1.0], [3.0, 0.2], [0.5, 2.0]])
    together = levenberg_marquardt(evaluate, X0, max_iter=40, chi2_atol=1e-12)
    for i in range(3):
        alone = levenberg_marquardt(evaluate, X0[i:i + 1], max_iter=40, chi2_atol=1e-12)
        # the same steps; the stacked arithmetic of several starts may round differently in the last digit
        assert np.allclose(alone.x[0], together.x[i], rtol=1e-12, atol=0) and alone.iterations[0] == together.iterations[i]
    assert together.chi2.max() < 1e-12 and np.allclose(np.exp(together.x), [1.5, 0.7], rtol=1e-6)
