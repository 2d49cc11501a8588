"""rj.raster against the NumPy reference's separable raster (tests/reference_numpy.py).

The reference is written independently of the JAX solver: its own loop over lines and strokes,
each line started from the weighted sum of *every* earlier line's deposit (no neighbour cut-off),
a backward stroke as the reference line of the mirrored surface, float64 at dx σ/25, ds σ/100, and
the image observables computed by its own implementation of their definitions (the continuous 2-D
spectrum's maximum, refined by Nelder-Mead rather than by rippljax's parabola through bins).

Where the raster is deterministic (Δy ≥ 1.5σ at Γ 0.6-1.0: docs/model.md section 9's rows) rj.raster's
image λ and A agree with the reference within 1 %, for raster, zigzag, raster with retrace and
zigzag with start offsets, on 12 lines of 3 µm. The comparison discriminates: a reference whose
transverse weights are off (half-width 1.1σ, so w(1) 1.4x too large at Δy = 2σ), or whose zigzag runs
as a raster, or whose raster has no retrace, misses rj.raster by more than 2 %.

The determinism map (docs/raster_determinism.py, its JSON and docs/sections/raster.md's last section):
each cell's statistics follow from its members, the docs' tables and reading are the JSON's at their
printed precision, and members of two cells simulated again give the JSON's λ and A.
"""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

import rippljax as rj

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference_numpy as ref  # noqa: E402

SIGMA, K_N_M, V_UM_S = 50.0, 2.0, 10.0
LINES, LENGTH_UM = 12, 3.0


def scene(N, N0):
    return rj.make_scene(N_nm_s=N, N0_J_s=N0, k_N_m=K_N_M, v_um_s=V_UM_S, sigma_nm=SIGMA, length_um=LENGTH_UM)


def _offsets():
    """Start offsets on both grids (multiples of σ/5 = 10 nm): uniform whole nodes in ±110 nm."""
    return 10.0 * np.random.default_rng(1).integers(-11, 12, LINES)


#: (name, N nm/s, N0 J/s, Δy nm, pattern, retrace, offsets); Γ = N0 / (kσv)
SCENES = {
    "raster 100 nm, Γ 0.6": (100.0, 0.6e-12, 100.0, "raster", False, None),
    "raster 75 nm, Γ 0.65": (150.0, 0.65e-12, 75.0, "raster", False, None),
    "zigzag 100 nm, Γ 0.75": (100.0, 0.75e-12, 100.0, "zigzag", False, None),
    "zigzag 120 nm, Γ 1.0": (100.0, 1.0e-12, 120.0, "zigzag", False, None),
    "raster + retrace 100 nm, Γ 0.6": (100.0, 0.6e-12, 100.0, "raster", True, None),
    "zigzag 100 nm, Γ 0.75, offsets": (100.0, 0.75e-12, 100.0, "zigzag", False, "random"),
}

_IMAGES = {}


def simulated(name):
    """rj.raster's image observables of a scene, and the pixel spacing (cached per module)."""
    if name not in _IMAGES:
        N, N0, dy, pattern, retrace, offsets = SCENES[name]
        image = rj.raster(scene(N, N0), LINES, dy, pattern=pattern, retrace=retrace,
                          offsets_nm=None if offsets is None else _offsets())
        obs = image.observables()
        _IMAGES[name] = (float(obs.wavelength_nm), float(obs.amplitude_nm), float(image.pixel_nm),
                         np.asarray(image.height_nm).shape)
    return _IMAGES[name]


def reference(name, pixel_nm, **change):
    """The reference's image (nm) and its image observables, with any argument of raster_reference changed."""
    N, N0, dy, pattern, retrace, offsets = SCENES[name]
    Gamma = N0 / (K_N_M * SIGMA * 1e-9 * V_UM_S * 1e-6)
    args = dict(pattern=pattern, retrace=retrace,
                offsets_over_sigma=None if offsets is None else _offsets() / SIGMA) | change
    result = ref.raster_reference(Gamma, LINES, dy / SIGMA, length_over_sigma=LENGTH_UM * 1e3 / SIGMA, **args)
    height = ref.raster_height_nm(result, N, SIGMA, V_UM_S, pixel_nm)
    return height, ref.image_observables(height, pixel_nm, dy)


def relative(a, b):
    return a / b - 1.0


@pytest.mark.parametrize("name", list(SCENES))
def test_raster_image_lambda_and_amplitude_match_the_reference(name):
    lam, amp, pixel, shape = simulated(name)
    height, obs = reference(name, pixel)
    assert height.shape == shape  # the same pixels: one row per line, the lines' union along x
    assert abs(relative(lam, obs["wavelength_nm"])) < 0.01, (lam, obs["wavelength_nm"])
    assert abs(relative(amp, obs["amplitude_nm"])) < 0.01, (amp, obs["amplitude_nm"])


@pytest.mark.parametrize("name, change", [
    ("raster 100 nm, Γ 0.6", dict(transverse_width=1.1)),
    ("raster 100 nm, Γ 0.6", dict(pattern="zigzag")),
    ("zigzag 100 nm, Γ 0.75", dict(transverse_width=1.1)),
    ("zigzag 100 nm, Γ 0.75", dict(pattern="raster")),
    ("raster + retrace 100 nm, Γ 0.6", dict(retrace=False)),
], ids=["raster-weights", "raster-as-zigzag", "zigzag-weights", "zigzag-as-raster", "retrace-dropped"])
def test_the_comparison_discriminates(name, change):
    """A reference with the weights or the strokes wrong misses rj.raster by > 2 %: the 1 % check would fail."""
    lam, amp, pixel, _ = simulated(name)
    _, obs = reference(name, pixel, **change)
    miss = max(abs(relative(lam, obs["wavelength_nm"])), abs(relative(amp, obs["amplitude_nm"])))
    assert miss > 0.02, (change, lam, amp, obs)


# ------------------------------------------------------------------ the reference's own pieces


def test_reference_line_over_a_zero_surface_is_the_flat_line():
    L = 40.0
    n = ref.reference_grid(L).size
    flat = ref.simulate_reference(0.6, length_over_sigma=L)
    zero = ref.simulate_reference(0.6, length_over_sigma=L, initial=(np.zeros(n), np.zeros(n)))
    assert flat["slip_s"].size == zero["slip_s"].size >= 5
    np.testing.assert_allclose(zero["slip_s"], flat["slip_s"], atol=1e-9)
    np.testing.assert_allclose(zero["W"], flat["W"], atol=1e-9)
    with pytest.raises(ValueError, match="initial"):
        ref.simulate_reference(0.6, length_over_sigma=L, initial=(np.zeros(n - 1), np.zeros(n - 1)))


def test_reference_raster_lines_far_apart_are_the_one_line_and_its_mirror():
    """At Δy = 8σ (w(1) = e^-32) each zigzag line is the 1-D line, odd lines its mirror image."""
    L = 40.0
    line = ref.simulate_reference(0.6, length_over_sigma=L)["W"]
    image = ref.raster_reference(0.6, 3, 8.0, pattern="zigzag", length_over_sigma=L)
    np.testing.assert_allclose(image["W"][0], line, atol=1e-12)
    np.testing.assert_allclose(image["W"][1], line[::-1], atol=1e-12)
    np.testing.assert_allclose(image["W"][2], line, atol=1e-12)
    assert [s[1] for s in image["strokes"]] == [False, True, False]


def test_reference_raster_image_is_the_weighted_sum_of_the_deposits():
    """W(x, y_m) = Σ_j exp(−((m − j)Δy)²/2σ²)·H_j, and line 1 started from w(1)·H_0 (it differs from line 0)."""
    L, dy = 40.0, 1.5
    image = ref.raster_reference(0.6, 3, dy, length_over_sigma=L)
    H = image["deposit"]
    w1, w2 = math.exp(-0.5 * dy * dy), math.exp(-2.0 * dy * dy)
    np.testing.assert_allclose(image["W"][1], w1 * H[0] + H[1] + w1 * H[2], atol=1e-12)
    np.testing.assert_allclose(image["W"][0], H[0] + w1 * H[1] + w2 * H[2], atol=1e-12)
    assert np.max(np.abs(H[1] - H[0])) > 0.1 * np.max(np.abs(H[0]))


def test_reference_image_observables_of_tilted_sinusoidal_ridges():
    """Closed form: h = A sin(2π(x − y·tanθ)/λ) gives λ, A and the angle θ back (λ 0.1 %, A 1 %, θ 0.2°)."""
    lam, amp, theta, pixel, dy = 230.0, 1.5, 12.0, 10.0, 60.0
    x = pixel * np.arange(401)
    y = dy * np.arange(24)
    h = amp * np.sin(2 * np.pi * (x[None, :] - y[:, None] * math.tan(math.radians(theta))) / lam)
    obs = ref.image_observables(h, pixel, dy)
    assert abs(relative(obs["wavelength_nm"], lam)) < 1e-3
    assert abs(relative(obs["amplitude_nm"], amp)) < 1e-2
    assert abs(obs["orientation_deg"] - theta) < 0.2


def test_reference_image_observables_agree_with_observe_image_on_a_raster():
    """The two implementations of the definitions on one reference image: A to 1e-9, λ to 0.5 %.

    λ: rippljax's parabola through the 4-fold padded bins (a bin is 2.5 % of λ on these 3 µm lines)
    against the continuous maximum; a fifth of a bin.
    """
    _, _, pixel, _ = simulated("raster 100 nm, Γ 0.6")
    height, obs = reference("raster 100 nm, Γ 0.6", pixel)
    theirs = rj.observe_image(height, pixel, 100.0)
    assert abs(relative(obs["amplitude_nm"], float(theirs.amplitude_nm))) < 1e-9
    assert abs(relative(obs["wavelength_nm"], float(theirs.wavelength_nm))) < 5e-3


# ------------------------------------------------------------------ the determinism map (docs/raster_determinism.*)

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _study():
    import importlib.util

    spec = importlib.util.spec_from_file_location("raster_determinism", DOCS / "raster_determinism.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def study():
    import json

    module = _study()
    return module, json.loads((DOCS / "raster_determinism.json").read_text())


def _cell(out, pattern, ratio, Gamma):
    (cell,) = [c for c in out["cells"] if c["pattern"] == pattern and c["spacing_over_sigma"] == ratio
               and c["Gamma"] == Gamma]
    return cell


def test_determinism_map_statistics_are_those_of_its_members(study):
    """Every cell's mean, spread, deviation, last-digit difference and verdict follow from its members."""
    module, out = study
    assert len(out["cells"]) == len(out["patterns"]) * len(out["spacings_over_sigma"]) * len(out["Gammas"])
    for cell in out["cells"]:
        results = {label: (m["wavelength_nm"], m["amplitude_nm"], m["complete"]) for label, m in cell["members"].items()}
        assert list(results) == list(module.MEMBERS)
        again = module.summarise(cell["pattern"], cell["spacing_over_sigma"], cell["Gamma"], results)
        assert again == cell


def test_determinism_table_in_the_docs_is_the_json(study):
    """docs/sections/raster.md's tables are the JSON's, as printed (deviations 0.1 %, means 1 nm / 0.01 nm,
    last-digit differences 0.01 %, the bold verdicts and the † of strokes that ended short)."""
    module, out = study
    text = (DOCS / "sections" / "raster.md").read_text()
    assert module.markdown_tables(out) in text


@pytest.mark.parametrize("pattern, ratio, Gamma, labels", [
    ("zigzag", 2.0, 0.8, ("none", "last digit", "seed 0")),
    ("raster", 2.0, 0.8, ("none", "seed 2")),
], ids=["zigzag-2σ-Γ0.8", "raster-2σ-Γ0.8"])
def test_determinism_map_cells_recomputed(study, pattern, ratio, Gamma, labels):
    """Members of two cells simulated again give the JSON's λ and A (to 1e-4: both cells are insensitive to the
    last digit), and the verdicts: zigzag at 2σ, Γ 0.8 is deterministic, raster there is not (offsets move λ)."""
    module, out = study
    cell = _cell(out, pattern, ratio, Gamma)
    for label in labels:
        lam, amp, complete = module.simulate_member(rj, pattern, ratio, Gamma, label)
        stored = cell["members"][label]
        assert complete and stored["complete"]
        assert lam == pytest.approx(stored["wavelength_nm"], rel=1e-4), label
        assert amp == pytest.approx(stored["amplitude_nm"], rel=1e-4), label
    assert cell["deterministic"] == (pattern == "zigzag")


def test_determinism_prose_is_the_json(study):
    """The reading of the map in docs/sections/raster.md, from the JSON."""
    module, out = study
    c = out["conditions"]
    assert (c["lines"], c["length_um"], c["sigma_nm"], c["k_N_m"], c["v_um_s"], c["N_nm_s"]) == (24, 5.0, 50.0, 2.0,
                                                                                                  10.0, 100.0)
    assert out["offset_nodes"] * c["pixel_nm"] == 20.0 and out["last_digit"] == 2.0 ** -22
    assert len(out["members"]) == 10 and out["tolerance"] == 0.01

    def cell(pattern, ratio, Gamma):
        return _cell(out, pattern, ratio, Gamma)

    def last(x):
        return module.last_digit_difference(x)

    cells = {p: [x for x in out["cells"] if x["pattern"] == p] for p in out["patterns"]}
    deterministic = {p: {(x["spacing_over_sigma"], x["Gamma"]) for x in cells[p] if x["deterministic"]} for p in cells}
    assert deterministic["raster"] == {(1.2, 0.6), (1.5, 0.7), (2.0, 0.6)} | {(3.0, g) for g in (0.6, 0.7, 0.8, 0.9, 1.0)}
    assert deterministic["zigzag"] == {(1.5, 0.6), (2.0, 0.6), (2.0, 0.7), (2.0, 0.8)} | {
        (3.0, g) for g in (0.6, 0.7, 0.8, 0.9, 1.0)}
    assert sum(last(x) > 0.01 for x in cells["raster"]) == 3
    assert sum(last(x) > 0.01 for x in cells["zigzag"]) == 28
    reach = {0.7: 1.0, 0.8: 1.0, 0.9: 1.5, 1.0: 2.0, 1.1: 2.0, 1.2: 2.0}  # the widest Δy/σ the last digit moves
    described = {(d, g) for g, top in reach.items() for d in out["spacings_over_sigma"] if d <= top} - {(0.6, 1.2)}
    assert {(x["spacing_over_sigma"], x["Gamma"]) for x in cells["zigzag"] if last(x) > 0.01} == described
    assert round(100 * last(cell("zigzag", 0.6, 1.2)), 2) == 0.48
    lam = [cell("raster", 2.0, g)["wavelength_nm"]["max_deviation"] for g in (0.7, 0.8, 0.9, 1.0)]
    assert round(100 * min(lam)) == 6 and round(100 * max(lam)) == 15
    assert round(100 * max(last(cell("raster", 2.0, g)) for g in (0.7, 0.8, 0.9, 1.0)), 2) == 1.03
    for pattern in out["patterns"]:
        for Gamma in (1.1, 1.2):
            x = cell(pattern, 3.0, Gamma)
            assert x["wavelength_nm"]["max_deviation"] > 0.01 and x["amplitude_nm"]["max_deviation"] < 0.04
        assert round(100 * cell(pattern, 3.0, 1.1)["wavelength_nm"]["max_deviation"]) == 2
    split = sorted(m["wavelength_nm"] for m in cell("raster", 3.0, 1.2)["members"].values())
    assert all(abs(v - 245) < 15 for v in split[:8]) and all(abs(v - 490) < 15 for v in split[-2:])
    short = [x for x in out["cells"] if not x["complete"]]
    assert len(short) == 5 and all(max(x[k]["max_deviation"] for k in ("wavelength_nm", "amplitude_nm")) > 0.01
                                   for x in short)
    assert round(100 * cell("raster", 1.5, 0.6)["amplitude_nm"]["max_deviation"]) == 4
