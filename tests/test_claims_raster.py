"""The raster study's figure-2 table (docs/sections/raster.md, its "In brief" and "The study"), pinned at its printed digits.

Conditions of the paper's figure 2 (σ 50 nm, k 2 N/m, v 10 µm/s, N 95 nm/s, N0 0.56e-12 J/s,
10 µm lines): one line of the 1-D model, and 250 lines 40 nm apart scanned raster and zigzag,
measured by the image observables of the final image (rj.observe_image, the definitions
`rippljax measure` uses). The same numbers are in docs/raster_study.json (docs/raster_study.py).
Independent checks of the scan programs themselves (wide spacing = the 1-D line, mirror symmetry,
the transverse weights) are in tests/test_scans.py.
"""

import numpy as np
import pytest

import rippljax as rj
from rippljax.afm import make_topography, measure_image

FIGURE_2 = dict(N_nm_s=95.0, N0_J_s=0.56e-12, k_N_m=2.0, v_um_s=10.0, sigma_nm=50.0, length_um=10.0)
#: the table's rows: λ (nm), A (nm), ridge angle against the slow axis (°), adjacent-row correlation
TABLE = {
    "raster": ("222.6", "4.17", "28.6", "0.813"),
    "zigzag": ("229", "5.2", "0", "0.99"),
}
#: the precision the doc states for each row (at 0.8σ the images are sensitive to the last float32 digit:
#: relative for λ and A, absolute for the angle (°) and the correlation)
STATED_PRECISION = {
    "raster": (2e-3, 5e-3, 0.2, 0.005),
    "zigzag": (2e-2, 3e-2, 1.0, 0.01),
}
#: float32 room beyond the printed digits (another CPU's rounding)
EXTRA = 2e-4


def half_unit(text):
    return 0.5 * 10.0 ** -(len(text.split(".")[1]) if "." in text else 0)


def test_one_line_of_figure_2():
    obs = rj.observables(rj.simulate(rj.make_scene(**FIGURE_2)))
    assert abs(float(obs.wavelength_nm) - 222.4) <= 0.05 + 222.4 * EXTRA
    assert abs(float(obs.amplitude_nm) - 0.975) <= 0.0005 + EXTRA
    assert int(obs.n_slips) == 36


@pytest.mark.slow
@pytest.mark.parametrize("pattern", sorted(TABLE))
def test_figure_2_raster_table_row(pattern):
    image = rj.raster(rj.make_scene(**FIGURE_2), 250, 40.0, pattern=pattern)
    o = rj.observe_image(np.asarray(image.height_nm, float), float(image.pixel_nm), float(image.spacing_nm))
    got = (float(o.wavelength_nm), float(o.amplitude_nm), float(o.orientation_deg), float(o.adjacent_correlation))
    lam_rel, amp_rel, angle_abs, corr_abs = STATED_PRECISION[pattern]
    tolerances = (lam_rel * float(TABLE[pattern][0]), amp_rel * float(TABLE[pattern][1]), angle_abs, corr_abs)
    for name, value, text, tol in zip(("λ", "A", "orientation", "correlation"), got, TABLE[pattern], tolerances):
        stated = float(text)
        assert abs(value - stated) <= max(tol, half_unit(text) + EXTRA * max(abs(stated), 1.0)), (pattern, name, value, text)
    # raster.md's reading of the row (In brief): the raster keeps the 1-D λ within 0.2 %, A ≈ 4× the single line's
    if pattern == "raster":
        assert got[0] == pytest.approx(222.4, rel=2e-3) and 4.0 < got[1] / 0.975 < 4.5
        # and its reading of measure (The study): fewer than half the lines pass the per-line rule, the image
        # rule decides and reports the image observables' λ and A
        m = measure_image(make_topography("figure 2", np.asarray(image.height_nm, float), float(image.pixel_nm),
                                          line_spacing_nm=40.0))
        assert 2 * m.n_rippled_lines < m.n_lines and m.rippled and m.ripple_rule == "image spectrum"
        assert m.wavelength_nm == pytest.approx(got[0], rel=1e-6) and m.amplitude_nm == pytest.approx(got[1], rel=1e-6)
