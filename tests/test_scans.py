"""Scan programs (rippljax.scans): a line over an existing surface, repeated passes, raster images.

Pinned here: a scene without an initial surface traces none of its code, h₀ = 0 is bit-identical
to a flat line, a tip set down on a slope finds its well; the first pass is the single line bit for
bit, the solver's fields are carried exactly, a backward stroke over a flat surface is the mirrored
trace (fields bit for bit), trace/retrace over a profile is the mirror of retrace/trace over the
mirrored profile; lines more than 6σ apart are the 1-D line bit for bit, 4σ apart within 1e-3; the
image is Σ_j w(m − j)·H_j; frames of one line are its passes; offsets shift lines by whole pixels.
The viscoplastic exposure: without τ carried is the reset program; carried, a pass starts from the
solver's e, e′ of the pass before bit for bit, the next line from w·E; a second pass over fresh
material is scaled by exp(−2√(π/2)σ/(vτ)); lines 10σ apart are reset bit for bit.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rippljax as rj
from rippljax import scans, simulation
from rippljax.model import groups
from rippljax.model.scene import Exposure, Surface
from rippljax.solvers import tracking
from rippljax.solvers.base import Line
from rippljax.solvers.field import potential
from rippljax.solvers.integrate import integrate

#: figure 3(a) (Γ = 0.6) on a 3 µm line (60σ): 13 slips, a steady part of 36σ
SCENE = rj.figure_3("a", length_um=3.0)
SOLVER = rj.SmoothTracker()
LAYOUT = rj.layout_for(60.0, SOLVER)


@pytest.fixture(scope="module")
def single():
    return rj.simulate(SCENE)


# ------------------------------------------------------------------ a line over an existing surface


def test_flat_scene_traces_none_of_the_initial_surface_code(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the initial-surface path was traced for a flat scene")

    monkeypatch.setattr(tracking, "starting_equilibrium", refuse)
    monkeypatch.setattr(simulation, "initial_surface_on_grid", refuse)
    monkeypatch.setattr(simulation, "heights_from_fields", refuse)
    # traced afresh (not through _simulate's cache): the flat program is the paper's model alone
    jaxpr = jax.make_jaxpr(lambda sc: integrate(SOLVER, simulation.line_of(sc, LAYOUT), LAYOUT))(SCENE)
    assert jaxpr is not None


@pytest.mark.parametrize("solver", [rj.SmoothTracker(), rj.QuasistaticTracker(support_step=0.02)],
                         ids=["smooth", "quasistatic"])
def test_zero_initial_surface_is_bit_identical(solver):
    flat = rj.simulate(SCENE, solver)
    x = np.linspace(-700.0, 3700.0, 333)
    zero = rj.simulate(SCENE.replace(initial_surface=Surface(jnp.asarray(x), jnp.zeros(x.size))), solver)
    np.testing.assert_array_equal(np.asarray(zero.height_nm), np.asarray(flat.height_nm))
    np.testing.assert_array_equal(np.asarray(zero.slips.landing), np.asarray(flat.slips.landing))
    assert int(zero.slips.count) == int(flat.slips.count) > 5


@pytest.mark.parametrize("pull", [1.5, -1.5])
def test_tip_set_down_on_a_slope_slides_into_its_well(pull):
    # a uniform slope with Γ·Ŵ′ = pull: the tip set down at ξ = 0 rests at ξ = −pull (the first
    # step's own bracket, [guess − 2Δx, fold], left it at −0.2σ for pull = 1.5: 1.3σ off)
    scene = SCENE.replace(outputs=rj.Outputs(trajectory=True))
    slope = pull / float(scene.Gamma) * float(scene.height_scale_nm) / float(scene.sigma_nm)  # nm per nm
    x = np.linspace(-1000.0, 4000.0, 501)
    sim = rj.simulate(scene.replace(initial_surface=Surface(jnp.asarray(x), jnp.asarray(slope * x))))
    assert float(sim.tip_nm[0]) / 50.0 == pytest.approx(-pull, abs=1e-4)


def test_tip_set_down_on_ripples_finds_the_well_downhill(single):
    # a second pass: h₀ is the first pass's profile (its start pit and pile-up at x = 0); the tip's rest is
    # the first minimum of U = ΓŴ + ½ξ² downhill from ξ = 0, found here by walking a fine grid over the
    # solver's own interpolant of h₀ (so this checks the choice of the well, not the interpolation)
    from rippljax.solvers.hermite import hermite

    scene = SCENE.replace(outputs=rj.Outputs(trajectory=True))
    x, h = np.asarray(single.x_nm, float), np.asarray(single.height_nm, float)
    for shift in (0.0, 40.0, 90.0, 150.0):  # set down in the pit, on its wall, on the pile-up, beyond it
        shifted = scene.replace(initial_surface=Surface(jnp.asarray(x - shift), jnp.asarray(h)))
        sim = rj.simulate(shifted)
        length = jnp.asarray(60.0)
        fields = simulation.initial_fields(shifted, length, LAYOUT.n_nodes)
        dx = float(simulation.grid_spacing(length, LAYOUT.n_nodes))
        P, Q = float(shifted.Gamma) * fields.dW, float(shifted.Gamma) * fields.d2W
        xi = np.linspace(-6.0, 6.0, 24001)
        dU = np.asarray(jax.vmap(lambda t: hermite(P, Q, -10.5, dx, t)[0])(jnp.asarray(xi))) + xi
        i = int(np.searchsorted(xi, 0.0))
        step = -1 if dU[i] > 0 else 1
        while np.sign(dU[i + step]) == np.sign(dU[i]):
            i += step
        assert float(sim.tip_nm[0]) / 50.0 == pytest.approx(xi[i], abs=1e-3), shift


def test_heights_over_an_initial_surface_keep_it_where_nothing_was_deposited():
    x = np.linspace(-600.0, 3600.0, 211)
    h0 = 2.0 + 0.5 * np.cos(2 * np.pi * x / 700.0)
    sim = rj.simulate(SCENE.replace(initial_surface=Surface(jnp.asarray(x), jnp.asarray(h0))))
    xs, h = np.asarray(sim.x_nm, float), np.asarray(sim.height_nm, float)
    untouched = (xs < -10.0 * 50) | (xs > 3000.0 + 10.0 * 50)  # beyond the deposits' reach (9.5σ)
    np.testing.assert_allclose(h[untouched], np.interp(xs[untouched], x, h0), atol=1e-5)


def test_gradients_flow_to_the_initial_surface_and_the_parameters():
    x = np.linspace(-600.0, 3600.0, 421)
    profile = 0.3 * np.sin(2 * np.pi * x / 310.0) * np.exp(-((x - 1500.0) / 1200.0) ** 2)

    def amplitude(p):
        c, n0, k = jnp.exp(p)
        scene = SCENE.replace(N0_J_s=n0, k_N_m=k, initial_surface=Surface(jnp.asarray(x), c * profile))
        return rj.observables(rj.simulate(scene, SOLVER, layout=LAYOUT)).smooth_amplitude_nm

    with jax.enable_x64(True):
        p0 = jnp.log(jnp.array([1.0, 0.6e-12, 2.0]))
        g = np.asarray(jax.grad(amplitude)(p0))
        h = 1e-3
        fd = (float(amplitude(p0.at[0].add(h))) - float(amplitude(p0.at[0].add(-h)))) / (2 * h)
    assert np.all(np.isfinite(g))
    assert g[1] == pytest.approx(-g[2], rel=1e-6)  # only Γ = N0/(kσv) moves the tip
    assert g[0] == pytest.approx(fd, rel=0.05)  # measured: AD 0.3446, FD 0.3373-0.3498 (h 1e-2 ... 1e-4)


# ------------------------------------------------------------------ passes over one line


def test_first_pass_is_the_single_line_bit_for_bit(single):
    p = rj.passes(SCENE, 2, retrace=True)
    np.testing.assert_array_equal(np.asarray(p.profile_nm[0]), np.asarray(single.height_nm))
    assert float(p.wavelength_nm[0]) == float(rj.observables(single).wavelength_nm)
    assert list(p.pass_index) == [0, 0, 1, 1] and list(p.backward) == [False, True, False, True]
    assert np.all(np.asarray(p.complete))
    # each pass ploughs deeper into what the last left
    assert float(p.amplitude_nm[3]) > float(p.amplitude_nm[1]) > float(p.amplitude_nm[0])


def test_passes_carry_the_solvers_fields_exactly():
    # the second pass starts from the first's Ŵ′, Ŵ″ as the solver left them (LineResult.fields), bit for bit;
    # re-deriving them from the heights (an initial surface) moves the second pass by 0.5 % (measured
    # 0.018 nm of 3.5 nm, A 2.819 against 2.828 nm)
    p = rj.passes(SCENE, 2)

    @jax.jit
    def two_lines(scene):
        line = simulation.line_of(scene, LAYOUT)
        first = integrate(SOLVER, line, LAYOUT)
        second = integrate(SOLVER, Line(line.Gamma, line.alpha, line.length, scene, False, None, first.fields),
                           LAYOUT)
        return scene.height_scale_nm * potential(second.fields, simulation.grid_spacing(line.length, LAYOUT.n_nodes))

    second = np.asarray(p.profile_nm[1])
    np.testing.assert_array_equal(second, np.asarray(two_lines(SCENE)))
    x, h = np.asarray(p.x_nm), np.asarray(p.profile_nm[0])
    rederived = rj.simulate(SCENE.replace(initial_surface=Surface(jnp.asarray(x), jnp.asarray(h))))
    assert np.abs(np.asarray(rederived.height_nm) - second).max() > 1e-3 * np.abs(second).max()


def test_backward_stroke_over_a_flat_surface_is_the_mirrored_trace(single):
    plan, _ = scans.plan_scan(SCENE, LAYOUT, 2, 400.0, pattern="zigzag", length_over_sigma=60.0)
    ys, *_ = jax.jit(lambda s: scans._program(s, SOLVER, 400.0, LAYOUT, plan))(SCENE)
    d = ys["deposit"]
    np.testing.assert_array_equal(np.asarray(d.dW[0, 1]), -np.asarray(d.dW[0, 0])[::-1])
    np.testing.assert_array_equal(np.asarray(d.d2W[0, 1]), np.asarray(d.d2W[0, 0])[::-1])
    np.testing.assert_array_equal(np.asarray(ys["landing"][0, 1]), np.asarray(ys["landing"][0, 0]))
    img = rj.raster(SCENE, 2, 400.0, pattern="zigzag")
    h = np.asarray(single.height_nm)
    # heights: the Hermite integral runs left to right over the mirrored fields (rounding only)
    np.testing.assert_allclose(np.asarray(img.strokes.profile_nm[1]), h[::-1], atol=1e-6 * np.abs(h).max())
    land = np.asarray(img.strokes.landing_nm)
    n = int(img.strokes.observables.n_slips[0])
    np.testing.assert_allclose(land[1, :n], 3000.0 - land[0, :n], atol=1e-3)


def test_trace_retrace_over_a_profile_mirrors_retrace_trace_over_the_mirrored_profile():
    x = np.linspace(-600.0, 3600.0, 421)
    h0 = 0.8 * np.sin(2 * np.pi * x / 290.0) + 0.3 * np.cos(2 * np.pi * x / 1100.0)
    mirrored = Surface(jnp.asarray(3000.0 - x[::-1]), jnp.asarray(h0[::-1]))
    a = rj.raster(SCENE.replace(initial_surface=Surface(jnp.asarray(x), jnp.asarray(h0))), 1, 400.0, retrace=True)
    b = rj.raster(SCENE.replace(initial_surface=mirrored), 2, 400.0, pattern="zigzag", retrace=True)
    assert list(b.strokes.backward[2:]) == [True, False]
    pa, pb = np.asarray(a.strokes.profile_nm), np.asarray(b.strokes.profile_nm)
    scale = np.abs(pa).max()
    np.testing.assert_allclose(pb[2][::-1], pa[0], atol=2e-5 * scale)
    np.testing.assert_allclose(pb[3][::-1], pa[1], atol=2e-5 * scale)
    oa, ob = a.strokes.observables, b.strokes.observables
    assert int(ob.n_slips[3]) == int(oa.n_slips[1]) and float(ob.wavelength_nm[3]) == pytest.approx(
        float(oa.wavelength_nm[1]), rel=1e-5)


# ------------------------------------------------------------------ raster images


def test_lines_far_apart_are_the_1d_line(single):
    far = rj.raster(SCENE, 3, 7 * 50.0)  # 7σ: beyond the 6σ reach, K = 0
    for m in range(3):
        np.testing.assert_array_equal(np.asarray(far.strokes.profile_nm[m]), np.asarray(single.height_nm))
    np.testing.assert_allclose(np.asarray(far.height_nm), np.asarray(far.deposit_nm), rtol=0, atol=0)
    near = rj.raster(SCENE, 3, 4 * 50.0)  # 4σ: w(1) = exp(−8) = 3.4e-4
    obs, one = near.strokes.observables, rj.observables(single)
    np.testing.assert_allclose(np.asarray(obs.wavelength_nm), float(one.wavelength_nm), rtol=1e-3)
    np.testing.assert_allclose(np.asarray(obs.amplitude_nm), float(one.amplitude_nm), rtol=2e-3)


def test_image_is_the_weighted_sum_of_the_lines_deposits():
    img = rj.raster(SCENE, 6, 40.0)
    K = int(np.floor(6 * 50.0 / 40.0))
    j = np.arange(6)
    w = np.where(np.abs(j[:, None] - j[None, :]) <= K, np.exp(-0.5 * ((j[:, None] - j[None, :]) * 0.8) ** 2), 0.0)
    dep = np.asarray(img.deposit_nm, float)
    np.testing.assert_allclose(np.asarray(img.height_nm), w @ dep, atol=1e-4 * np.abs(dep).max())
    # the last line's surface is final as soon as it is scanned; earlier ones gain the later lines' deposits
    np.testing.assert_allclose(np.asarray(img.as_scanned_nm[-1]), np.asarray(img.height_nm[-1]), atol=1e-5)
    low = np.tril(w)
    np.testing.assert_allclose(np.asarray(img.as_scanned_nm), low @ dep, atol=1e-4 * np.abs(dep).max())
    assert img.height_nm.shape == (6, 301) and float(img.pixel_nm) == pytest.approx(10.0)


def test_frames_of_one_line_are_its_passes():
    p = rj.passes(SCENE, 3)
    f = rj.raster(SCENE, 1, 40.0, frames=3)
    a, b = np.asarray(p.profile_nm), np.asarray(f.strokes.profile_nm)
    np.testing.assert_allclose(b, a, atol=1e-5 * np.abs(a).max())
    assert list(f.strokes.frame) == [0, 1, 2]


def test_frames_rescan_the_image_from_the_surface_the_last_left():
    img = rj.raster(SCENE, 3, 40.0, frames=2)
    assert list(img.strokes.frame) == [0, 0, 0, 1, 1, 1] and list(img.strokes.line) == [0, 1, 2] * 2
    j = np.arange(3)
    w = np.exp(-0.5 * ((j[:, None] - j[None, :]) * 0.8) ** 2)
    dep = np.asarray(img.deposit_nm, float)  # each line's deposit over both frames
    np.testing.assert_allclose(np.asarray(img.height_nm), w @ dep, atol=1e-4 * np.abs(dep).max())
    # frame 2's first line starts from every line of frame 1 (lines after it too): it ploughs deeper
    amp = np.asarray(img.strokes.observables.amplitude_nm)
    assert amp[3] > amp[0]


def test_start_offsets_shift_lines_by_whole_pixels():
    img = rj.raster(SCENE, 2, 400.0, offsets_nm=[-3.0, 68.0])  # 71 nm: 7 grid nodes of 10 nm
    assert list(img.offsets_nm) == pytest.approx([-3.0, 67.0])
    dep = np.asarray(img.deposit_nm)
    assert dep.shape[1] == 301 + 7
    np.testing.assert_allclose(dep[1, 7:], dep[0, :-7], atol=1e-5 * np.abs(dep).max())
    assert float(img.x_nm[0]) == pytest.approx(-3.0)


@pytest.mark.parametrize("kwargs, name", [
    (dict(n_lines=0), "n_lines"), (dict(n_lines=2.5), "n_lines"), (dict(spacing_nm=0.0), "spacing_nm"),
    (dict(spacing_nm=-40.0), "spacing_nm"), (dict(spacing_nm=float("nan")), "spacing_nm"),
    (dict(pattern="spiral"), "pattern"), (dict(passes=0), "passes"), (dict(frames=0), "frames"),
    (dict(offsets_nm=[0.0]), "offsets_nm"), (dict(offsets_nm=[0.0, float("nan")]), "offsets_nm"),
    (dict(exposure="kept"), "exposure"), (dict(exposure="Carried"), "exposure"), (dict(exposure=None), "exposure"),
])
def test_bad_arguments_name_themselves(kwargs, name):
    args = dict(n_lines=2, spacing_nm=40.0) | kwargs
    with pytest.raises(ValueError, match=f"^{name}:"):
        rj.raster(SCENE, args.pop("n_lines"), args.pop("spacing_nm"), **args)


# ------------------------------------------------------------------ the viscoplastic exposure, reset or carried
#: figure 3(a) with vτ/σ = 20 (τ = 0.1 s): ripples, and a second pass that feels the first's exposure
TAU_SCENE = SCENE.replace(indentation_tau_s=20.0 * 50.0 / 1e4)


def test_without_tau_carried_is_the_reset_program():
    # the plan (the compiled program's static key) is the same, and so is every number
    kw = dict(pattern="zigzag", retrace=True, length_over_sigma=60.0)
    carried, reset = (scans.plan_scan(SCENE, LAYOUT, 2, 40.0, exposure=e, **kw)[0] for e in ("carried", "reset"))
    assert carried == reset and not carried.carry_exposure
    assert scans.plan_scan(TAU_SCENE, LAYOUT, 2, 40.0, exposure="carried", **kw)[0].carry_exposure
    a = rj.raster(SCENE, 2, 40.0, pattern="zigzag", retrace=True)
    b = rj.raster(SCENE, 2, 40.0, pattern="zigzag", retrace=True, exposure="carried")
    np.testing.assert_array_equal(np.asarray(b.height_nm), np.asarray(a.height_nm))
    np.testing.assert_array_equal(np.asarray(b.strokes.landing_nm), np.asarray(a.strokes.landing_nm))
    assert a.strokes.exposure_s is None and b.strokes.exposure_s is None


def test_carried_second_pass_starts_from_the_first_pass_exposure():
    p = rj.passes(TAU_SCENE, 2, exposure="carried")
    single = rj.simulate(TAU_SCENE)
    np.testing.assert_array_equal(np.asarray(p.profile_nm[0]), np.asarray(single.height_nm))
    np.testing.assert_allclose(np.asarray(p.exposure_s[0]), np.asarray(single.exposure_s), rtol=1e-6, atol=0)

    # pass 2 is the solver started from pass 1's Ŵ′, Ŵ″ and e, e′ exactly as it left them: bit for bit
    @jax.jit
    def two_lines(scene):
        line = simulation.line_of(scene, LAYOUT)
        first = integrate(SOLVER, line, LAYOUT)
        second = integrate(SOLVER, Line(line.Gamma, line.alpha, line.length, scene, False, line.tau, first.fields,
                                        first.exposure_fields), LAYOUT)
        dx = simulation.grid_spacing(line.length, LAYOUT.n_nodes)
        return scene.height_scale_nm * potential(second.fields, dx), second.exposure

    h2, e2 = two_lines(TAU_SCENE)
    np.testing.assert_array_equal(np.asarray(p.profile_nm[1]), np.asarray(h2))
    np.testing.assert_allclose(np.asarray(p.exposure_s[1]) * 1e4 / 50.0, np.asarray(e2), rtol=1e-6, atol=0)

    # rj.simulate from pass 1's heights and exposure_s (Scene.initial_surface, initial_exposure): the same
    # line but for the slopes re-derived by finite differences (0.5 % for the surface alone, see
    # test_passes_carry_the_solvers_fields_exactly); measured A 1.75624 against 1.75722 nm (−0.06 %),
    # λ 216.608 against 216.597 nm (+0.005 %), e(x) 1.4e-4 s off at most (0.34 % of its 0.0406 s peak)
    x, h1, e1 = np.asarray(p.x_nm), np.asarray(p.profile_nm[0]), np.asarray(p.exposure_s[0])
    again = rj.simulate(TAU_SCENE.replace(initial_surface=Surface(jnp.asarray(x), jnp.asarray(h1)),
                                          initial_exposure=Exposure(jnp.asarray(x), jnp.asarray(e1))))
    o, ref = rj.observables(again), p.observables
    assert float(o.amplitude_nm) == pytest.approx(float(ref.amplitude_nm[1]), rel=5e-3)
    assert float(o.wavelength_nm) == pytest.approx(float(ref.wavelength_nm[1]), rel=1e-3)
    np.testing.assert_allclose(np.asarray(again.exposure_s), np.asarray(p.exposure_s[1]),
                               atol=1e-2 * np.asarray(p.exposure_s[1]).max())
    # and the carried exposure matters: reset's second pass ploughs deeper
    reset = rj.passes(TAU_SCENE, 2)
    assert float(reset.amplitude_nm[1]) > float(ref.amplitude_nm[1])


def _sliding_scene(tau_over_transit):
    # as tests/test_viscoplastic.py: below the 3D onset the tip slides, the groove is flat
    sigma, v = 50.0, 10.0
    return rj.make_scene(sigma_nm=sigma, N_nm_s=100.0, v_um_s=v, k_N_m=2.0,
                         N0_J_s=groups.n0_for_gamma(0.3, 2.0, sigma, v), pileup="3d", length_um=5.0,
                         indentation_tau_s=tau_over_transit * sigma / (v * 1e3))


@pytest.mark.parametrize("retrace", [False, True])
def test_carried_second_pass_over_fresh_material_closed_form(retrace):
    """A tip sliding at v over fresh material leaves a uniform exposure √(2π)σ/v in the steady part; the next
    pass's own exposure at the tip is √(π/2)σ/v as before, so its rate, and its groove, are scaled by
    exp(−2√(π/2)σ/(vτ)) (the third stroke's by exp(−4√(π/2)σ/(vτ))); reset scales nothing."""
    tau = 3.0  # vτ/σ: second-pass factor exp(−2√(π/2)/3) = 0.4336
    factor = math.exp(-2.0 * math.sqrt(math.pi / 2.0) / tau)
    with jax.enable_x64(True):
        p = rj.passes(_sliding_scene(tau), 2, retrace=retrace, exposure="carried")
        x, h = np.asarray(p.x_nm), np.asarray(p.profile_nm)
        steady = (x > 1000.0) & (x < 4000.0)
        depth = -h[:, steady].mean(axis=1)
        assert np.all(np.asarray(p.n_slips) == 0)
        # measured: 0.4336377 against 0.4336391 (−3.1e-6) trace only and with a retrace; third stroke
        # 0.18804 against 0.18804
        assert (depth[1] - depth[0]) / depth[0] == pytest.approx(factor, rel=2e-5)
        assert np.ptp(h[1, steady]) < 1e-4 * depth[1]
        if retrace:
            assert (depth[2] - depth[1]) / depth[0] == pytest.approx(factor ** 2, rel=5e-5)
            # the retrace's exposure is the mirror of the trace's where the tip slid steadily: the line's total
            # after trace and retrace is symmetric about its centre
            e = np.asarray(p.exposure_s[1])
            np.testing.assert_allclose(e[steady], e[::-1][steady], rtol=1e-4)
        else:
            reset = rj.passes(_sliding_scene(tau), 2, retrace=retrace)
            d = -np.asarray(reset.profile_nm)[:, steady].mean(axis=1)
            assert (d[1] - d[0]) / d[0] == pytest.approx(1.0, rel=1e-6)  # measured 1 + 3.5e-8


def test_carried_exposure_of_lines_far_apart_is_reset():
    # 10σ apart: no line reaches another (K = 0), the exposure's weights too, so carried is reset bit for bit
    a = rj.raster(TAU_SCENE, 3, 10 * 50.0)
    b = rj.raster(TAU_SCENE, 3, 10 * 50.0, exposure="carried")
    assert b.strokes.exposure_s is not None
    np.testing.assert_array_equal(np.asarray(b.height_nm), np.asarray(a.height_nm))
    np.testing.assert_array_equal(np.asarray(b.strokes.exposure_s), np.asarray(a.strokes.exposure_s))


def test_carried_exposure_reaches_the_next_line_with_the_deposits_weight():
    # Δy = σ: line 1 starts from w·(line 0's fields) and w·(line 0's e, e′), w = exp(−1/2)
    img = rj.raster(TAU_SCENE, 2, 50.0, exposure="carried")
    w = math.exp(-0.5)

    @jax.jit
    def two_lines(scene):
        line = simulation.line_of(scene, LAYOUT)
        first = integrate(SOLVER, line, LAYOUT)
        scale = lambda f: type(f)(w * f.dW, w * f.d2W)  # noqa: E731
        second = integrate(SOLVER, Line(line.Gamma, line.alpha, line.length, scene, False, line.tau,
                                        scale(first.fields), scale(first.exposure_fields)), LAYOUT)
        dx = simulation.grid_spacing(line.length, LAYOUT.n_nodes)
        return scene.height_scale_nm * potential(second.fields, dx), second.exposure

    h2, e2 = two_lines(TAU_SCENE)
    scale = np.abs(np.asarray(h2)).max()
    np.testing.assert_allclose(np.asarray(img.strokes.profile_nm[1]), np.asarray(h2), atol=1e-5 * scale)
    np.testing.assert_allclose(np.asarray(img.strokes.exposure_s[1]) * 1e4 / 50.0, np.asarray(e2),
                               atol=1e-5 * np.asarray(e2).max())
    reset = rj.raster(TAU_SCENE, 2, 50.0)
    assert float(reset.strokes.observables.amplitude_nm[1]) > float(img.strokes.observables.amplitude_nm[1])


def test_carried_frames_of_one_line_are_its_carried_passes():
    a = rj.passes(TAU_SCENE, 2, exposure="carried")
    b = rj.raster(TAU_SCENE, 1, 40.0, frames=2, exposure="carried")
    scale = np.abs(np.asarray(a.profile_nm)).max()
    np.testing.assert_allclose(np.asarray(b.strokes.profile_nm), np.asarray(a.profile_nm), atol=1e-5 * scale)
    np.testing.assert_allclose(np.asarray(b.strokes.exposure_s), np.asarray(a.exposure_s),
                               atol=1e-5 * np.asarray(a.exposure_s).max())


def test_a_traced_spacing_needs_its_neighbours():
    with pytest.raises(ValueError, match="^spacing_nm:.*neighbours"):
        jax.grad(lambda dy: rj.raster(SCENE, 2, dy).observables().amplitude_nm)(40.0)


def test_the_plan_names_a_spacing_that_is_no_number():
    with pytest.raises(ValueError, match="^spacing_nm: expected a number, got 'abc'"):
        scans.plan_scan(SCENE, LAYOUT, 2, "abc")


@pytest.mark.slow
def test_image_gradients_against_finite_differences():
    # 4 lines 2σ apart (where the image's forward map is smooth), float64: AD of the image's amplitude and
    # adjacent-line correlation w.r.t. ln N0 and ln Δy against central FD (the 32-line, 10 µm version is
    # benchmarks/bench_raster.py)
    def f(p):
        n0, dy = jnp.exp(p)
        img = rj.raster(SCENE.replace(N0_J_s=n0), 4, dy, layout=LAYOUT, neighbours=3, throw=False)
        o = img.observables()
        return jnp.stack([o.amplitude_nm, o.adjacent_correlation])

    with jax.enable_x64(True):
        p0 = jnp.log(jnp.array([0.6e-12, 100.0]))
        J = np.asarray(jax.jacrev(f)(p0))
        h = 1e-4
        fd = np.stack([(np.asarray(f(p0.at[i].add(h))) - np.asarray(f(p0.at[i].add(-h)))) / (2 * h) for i in range(2)], 1)
    assert np.all(np.isfinite(J))
    np.testing.assert_allclose(J, fd, rtol=0.02, atol=2e-3 * np.abs(fd).max())
