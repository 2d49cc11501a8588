"""Batches of raster images (rj.raster_batch, rj.raster_ensemble): one compiled, vmap-ed program.

Pinned here: rj.raster is bit for bit what it was before start offsets became a traced argument
(checksums of the heights and every stroke's profile recorded on the parent commit, on raster,
zigzag, retrace, offsets, carried exposure and frames > 1); images that differ only in their
offsets share one compiled program; every member of a batch (offsets, scenes, spacings; raster,
zigzag, retrace) is rj.raster of that member alone, to float32 rounding (same slips in every
stroke); the gradient of a batch-mean image observable matches central finite differences; bad
batches are refused naming the argument.
"""

import hashlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rippljax as rj
from rippljax import scans
from rippljax.model import groups

#: 2 µm lines at σ 50 nm, k 2 N/m, v 10 µm/s, Γ 0.7, 60 nm (1.2σ) apart: a cell of the determinism
#: map where the last float32 digit moves neither λ nor A (docs/sections/raster.md)
BASE = dict(N_nm_s=100.0, k_N_m=2.0, v_um_s=10.0, sigma_nm=50.0, length_um=2.0)
SCENE = rj.make_scene(**BASE, N0_J_s=groups.n0_for_gamma(0.7, 2.0, 50.0, 10.0))
TAU_SCENE = SCENE.replace(indentation_tau_s=0.02)
OFFSETS = [0.0, 17.0, -23.0, 41.0]

#: name: (scene, lines, spacing, options), and what rj.raster gave on the commit before offsets were traced
#: (sha256 of height, as-scanned, deposit and every stroke's profile, first 16 hex digits; image λ, A in nm)
BEFORE = {
    "raster": (SCENE, 4, 60.0, {}, "ddbd2f069b5af412", 252.91384887695312, 3.212472677230835),
    "zigzag": (SCENE, 4, 60.0, {"pattern": "zigzag"}, "286dd7f8bf876818", 247.96673583984375, 3.275665521621704),
    "retrace": (SCENE, 3, 60.0, {"retrace": True}, "70fe49ac3d47a9bf", 243.85289001464844, 5.1640496253967285),
    "offsets": (SCENE, 4, 60.0, {"offsets_nm": OFFSETS}, "1886e989c6ef9c6e", 253.30841064453125, 3.1469268798828125),
    "carried": (TAU_SCENE, 3, 60.0, {"exposure": "carried", "retrace": True}, "e60c8b7653179c36",
                200.37503051757812, 0.6324313879013062),
    "frames": (SCENE, 3, 60.0, {"frames": 2, "pattern": "zigzag"}, "4408b02a2a656239", 245.2637939453125,
               5.430718898773193),
}


def digest(image):
    h = hashlib.sha256()
    for a in (image.height_nm, image.as_scanned_nm, image.deposit_nm, image.strokes.profile_nm):
        h.update(np.asarray(a).tobytes())
    return h.hexdigest()[:16]


@pytest.mark.parametrize("name", list(BEFORE))
def test_raster_is_bit_identical_to_before(name):
    scene, n_lines, spacing, options, sha, wavelength, amplitude = BEFORE[name]
    image = rj.raster(scene, n_lines, spacing, **options)
    o = image.observables()
    assert (digest(image), float(o.wavelength_nm), float(o.amplitude_nm)) == (sha, wavelength, amplitude)


def test_offsets_do_not_select_the_compiled_program():
    first = rj.raster(SCENE, 4, 60.0, offsets_nm=OFFSETS)
    compiled = scans._image_jit._cache_size()
    other = rj.raster(SCENE, 4, 60.0, offsets_nm=OFFSETS[::-1])  # the same span, the lines' starts reversed
    assert scans._image_jit._cache_size() == compiled
    np.testing.assert_array_equal(other.offsets_nm, first.offsets_nm[::-1])
    assert not np.array_equal(np.asarray(other.height_nm), np.asarray(first.height_nm))


def assert_member_is_the_single_image(member, single):
    """Equal to float32 rounding: the vmap-ed solver's vectorised arithmetic (transcendentals, fused
    multiply-adds) rounds differently from the single program's in the last bits (measured: heights within
    1e-5 of the image's peak, λ and A within 1e-6), so heights are held to 1e-4 of the peak height and λ, A to
    1e-4 relative; the slips of every stroke are the same in number (a tip that landed in another well would
    move A by its order, far outside)."""
    assert member.height_nm.shape == single.height_nm.shape
    np.testing.assert_array_equal(member.offsets_nm, single.offsets_nm)
    np.testing.assert_array_equal(np.asarray(member.x_nm), np.asarray(single.x_nm))
    np.testing.assert_array_equal(np.asarray(member.strokes.observables.n_slips),
                                  np.asarray(single.strokes.observables.n_slips))
    peak = float(np.max(np.abs(np.asarray(single.height_nm))))
    for name in ("height_nm", "as_scanned_nm", "deposit_nm"):
        diff = np.max(np.abs(np.asarray(getattr(member, name)) - np.asarray(getattr(single, name))))
        assert diff <= 1e-4 * peak, (name, diff, peak)
    a, b = member.observables(), single.observables()
    for name in ("wavelength_nm", "amplitude_nm"):
        np.testing.assert_allclose(float(getattr(a, name)), float(getattr(b, name)), rtol=1e-4, err_msg=name)
    assert bool(member.complete) == bool(single.complete)


SCENES = [SCENE, SCENE.replace(N0_J_s=groups.n0_for_gamma(0.6, 2.0, 50.0, 10.0), N_nm_s=80.0),
          SCENE.replace(k_N_m=2.2, v_um_s=9.0)]
BATCHES = {  # each member differs from the others in its scene, and in its offsets or spacing
    "raster: scenes, spacings, offsets": dict(scenes=SCENES, n_lines=4, spacing_nm=[55.0, 60.0, 70.0], neighbours=5,
                                              offsets_nm=[OFFSETS, [5.0, -30.0, 12.0, 0.0], [0.0] * 4]),
    "zigzag, retrace: scenes": dict(scenes=SCENES, n_lines=3, spacing_nm=60.0, offsets_nm=OFFSETS[:3],
                                    pattern="zigzag", retrace=True),
}


@pytest.mark.parametrize("case", list(BATCHES))
def test_each_member_is_raster_of_that_member_alone(case):
    kw = BATCHES[case]
    batch = rj.raster_batch(**kw)
    assert batch.size == 3 and batch.height_nm.shape[0] == 3
    options = {k: v for k, v in kw.items() if k not in ("scenes", "n_lines", "spacing_nm", "offsets_nm")}
    stacked = batch.observables()
    for i in range(batch.size):
        scene = kw["scenes"][i] if isinstance(kw["scenes"], list) else kw["scenes"]
        spacing = kw["spacing_nm"][i] if isinstance(kw["spacing_nm"], list) else kw["spacing_nm"]
        offsets = kw["offsets_nm"][i] if np.ndim(kw["offsets_nm"]) == 2 else kw["offsets_nm"]
        single = rj.raster(scene, kw["n_lines"], spacing, offsets_nm=offsets, **options)
        member = batch.member(i)
        assert_member_is_the_single_image(member, single)
        for name in ("wavelength_nm", "amplitude_nm", "adjacent_correlation"):
            np.testing.assert_allclose(float(getattr(stacked, name)[i]), float(getattr(member.observables(), name)),
                                       rtol=1e-5, err_msg=name)


def test_ensemble_member_zero_is_the_command_lines_jitter():
    layout = rj.layout_for(float(SCENE.length_over_sigma), rj.SmoothTracker())
    offsets = np.random.default_rng(3).uniform(-20.0, 20.0, 4)  # as `rippljax raster --jitter-nm 20 --seed 3`
    _, used = scans.plan_scan(SCENE, layout, 4, 60.0, offsets_nm=offsets)
    ensemble = rj.raster_ensemble(SCENE, 4, 60.0, 2, jitter_nm=20.0, seed=3)
    np.testing.assert_array_equal(ensemble.offsets_nm[0], used)
    assert not np.array_equal(ensemble.offsets_nm[0], ensemble.offsets_nm[1])
    assert ensemble.height_nm.shape[:2] == (2, 4)


def test_gradient_of_an_ensemble_mean_matches_finite_differences():
    with jax.enable_x64(True):
        scene = rj.make_scene(**BASE, N0_J_s=groups.n0_for_gamma(0.6, 2.0, 50.0, 10.0))
        layout = rj.layout_for(float(scene.length_over_sigma), rj.SmoothTracker())
        offsets = [[0.0, 20.0, -20.0], [10.0, -10.0, 0.0]]

        def mean_amplitude(log_n0):
            batch = rj.raster_batch(scene.replace(N0_J_s=jnp.exp(log_n0)), 3, 100.0, offsets_nm=offsets,
                                    layout=layout, throw=False)
            return jnp.mean(batch.observables().amplitude_nm)

        p = jnp.log(scene.N0_J_s)
        value = jax.jit(mean_amplitude)
        ad = float(jax.jit(jax.grad(mean_amplitude))(p))
        h = 1e-4
        fd = (float(value(p + h)) - float(value(p - h))) / (2 * h)
        assert abs(fd) > 0.1  # A grows with N0 here: a derivative that can be missed
        assert ad == pytest.approx(fd, rel=1e-2)


@pytest.mark.parametrize("kwargs, parameter", [
    (dict(scenes=[SCENE, SCENE], offsets_nm=[[0.0] * 3] * 3), "scenes"),
    (dict(scenes=SCENE, spacing_nm=[60.0, 70.0], offsets_nm=[[0.0] * 3] * 3), "spacing_nm"),
    (dict(scenes=SCENE, spacing_nm=[60.0, 200.0]), "neighbours"),
    (dict(scenes=[SCENE, SCENE.replace(sigma_nm=45.0)]), "sigma_nm"),
    (dict(scenes=[SCENE, TAU_SCENE]), "scenes"),
    (dict(scenes=[]), "scenes"),
    (dict(scenes=SCENE, offsets_nm=[[[0.0]]]), "offsets_nm"),
])
def test_bad_batches_are_refused_naming_the_argument(kwargs, parameter):
    kwargs = {"n_lines": 3, "spacing_nm": 60.0} | kwargs
    with pytest.raises(ValueError, match=f"^{parameter}"):
        rj.raster_batch(**kwargs)


@pytest.mark.parametrize("kwargs, parameter", [
    (dict(n_members=0, jitter_nm=20.0), "n_members"),
    (dict(n_members=2, jitter_nm=-1.0), "jitter_nm"),
    (dict(n_members=2, jitter_nm=float("nan")), "jitter_nm"),
])
def test_bad_ensembles_are_refused_naming_the_argument(kwargs, parameter):
    with pytest.raises(ValueError, match=f"^{parameter}"):
        rj.raster_ensemble(SCENE, 3, 60.0, **kwargs)


def test_raster_page_shows_the_ensemble_benchmark_block():
    """docs/sections/raster.md's cost table is the block bench_raster.py writes (benchmarks/readme_tables.py)."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    assert "<!-- table: raster-ensemble -->" in (root / "docs/sections/raster.md").read_text()
    assert "<!-- table: raster-ensemble -->" in (root / "benchmarks/results/raster.md").read_text()
