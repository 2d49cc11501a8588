"""Scan programs (rippljax.scans): a line over an existing surface, repeated passes, raster images.

Pinned here: a scene without an initial surface traces none of its code, h₀ = 0 is bit-identical
to a flat line, a tip set down on a slope finds its well; the first pass is the single line bit for
bit, the solver's fields are carried exactly, a backward stroke over a flat surface is the mirrored
trace (fields bit for bit), trace/retrace over a profile is the mirror of retrace/trace over the
mirrored profile; lines more than 6σ apart are the 1-D line bit for bit, 4σ apart within 1e-3; the
image is Σ_j w(m − j)·H_j; frames of one line are its passes; offsets shift lines by whole pixels.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rippljax as rj
from rippljax import scans, simulation
from rippljax.model.scene import Surface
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
    (dict(exposure="kept"), "exposure"),
])
def test_bad_arguments_name_themselves(kwargs, name):
    args = dict(n_lines=2, spacing_nm=40.0) | kwargs
    with pytest.raises(ValueError, match=f"^{name}:"):
        rj.raster(SCENE, args.pop("n_lines"), args.pop("spacing_nm"), **args)


def test_carried_exposure_is_left_for_the_viscoplastic_rate():
    with pytest.raises(NotImplementedError, match="exposure='carried'"):
        rj.raster(SCENE, 2, 40.0, exposure="carried")


def test_a_traced_spacing_needs_its_neighbours():
    with pytest.raises(ValueError, match="^spacing_nm:.*neighbours"):
        jax.grad(lambda dy: rj.raster(SCENE, 2, dy).observables().amplitude_nm)(40.0)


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
