"""Master curves: the simulator's hard observables as smooth functions of Γ alone.

In the dimensionless form (docs/model.md section 2) the tip's motion depends on
Γ = N0/(kσv) only (given the pile-up α and a line long enough), so

    λ/σ = f(Γ),   A·v/(Nσ) = g(Γ),   h_max·v/(Nσ) = m(Γ),   F_L,max/(kσ) = p(Γ).

:func:`tabulate` computes them with :func:`rippljax.simulate` (one ``vmap`` per
group of Γ that share a line length), ``data/make_master_curves.py`` writes the
tables ``data/master_curves_{1d,3d}.csv``, and :class:`MasterCurves` splines
them: a C² cubic spline in u = -ln(1 - Γ/Γ_s) (Γ_s a point just above the
permanent-stick edge, where λ diverges roughly as (Γ_u - Γ)^-2, so ln λ is
nearly linear in u there), of ln λ/σ, ln A·v/(Nσ), ln F_L,max/(kσ) and of
h_max·v/(Nσ) itself (it can be negative). Written in ``jax.numpy``, so ``jit``,
``grad`` and ``vmap`` pass through with exact derivatives of the spline; outside
the table it continues linearly in u (C¹), which a fit sees only on its way.

The table covers the ripple and bump regimes from the lower critical Γ_c (where
ripples start; located by bisection on ``rippled``) to λ/σ of a few hundred.
Γ_c is a finite-line quantity: ``rippled`` asks for two slips in the steady
part, and near Γ_c the first slip comes late, so Γ_c moves down slightly as the
line grows (the table's header records it at several lengths).
"""

from __future__ import annotations

import functools
import importlib.resources
import pathlib
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import arguments as arg
from ..model import groups
from ..model.kernel import alpha_1d, alpha_3d

#: Columns of a master-curve table, in this order (all dimensionless).
COLUMNS = (
    "Gamma",
    "wavelength_over_sigma",
    "amplitude_v_over_N_sigma",
    "max_height_v_over_N_sigma",
    "lateral_force_max_over_k_sigma",
    "length_over_sigma",
    "n_slips",
)
#: Curves splined in the log of their value (they are positive); max height is splined as is.
_LOG_CURVES = ("wavelength_over_sigma", "amplitude_v_over_N_sigma", "lateral_force_max_over_k_sigma")
CURVES = _LOG_CURVES[:2] + ("max_height_v_over_N_sigma",) + _LOG_CURVES[2:]

# --------------------------------------------------------------------------- splines
def cubic_spline_coefficients(x, y):
    """C² cubic spline through (x, y), not-a-knot ends; returns (n-1, 4) coefficients per interval.

    On [x_i, x_{i+1}] the spline is c0 + c1 t + c2 t² + c3 t³ with t = x - x_i.
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    n = x.size
    if n < 4 or np.any(np.diff(x) <= 0) or not np.all(np.isfinite(y)):
        raise ValueError("cubic spline: need >= 4 increasing nodes and finite values")
    h = np.diff(x)
    # unknowns: second derivatives M_0..M_{n-1}
    A = np.zeros((n, n))
    b = np.zeros(n)
    for i in range(1, n - 1):
        A[i, i - 1], A[i, i], A[i, i + 1] = h[i - 1], 2 * (h[i - 1] + h[i]), h[i]
        b[i] = 6 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1])
    # not-a-knot: the third derivative is continuous at x_1 and x_{n-2}
    A[0, 0], A[0, 1], A[0, 2] = h[1], -(h[0] + h[1]), h[0]
    A[-1, -3], A[-1, -2], A[-1, -1] = h[-1], -(h[-2] + h[-1]), h[-2]
    M = np.linalg.solve(A, b)
    c0 = y[:-1]
    c1 = (y[1:] - y[:-1]) / h - h * (2 * M[:-1] + M[1:]) / 6
    c2 = M[:-1] / 2
    c3 = (M[1:] - M[:-1]) / (6 * h)
    return np.stack([c0, c1, c2, c3], axis=1)


def _spline_eval(x_nodes, coef, u):
    """Evaluate the spline at u (jnp); beyond the nodes continue along the end tangent (C¹)."""
    n = x_nodes.shape[0]
    i = jnp.clip(jnp.searchsorted(x_nodes, u, side="right") - 1, 0, n - 2)
    t = u - x_nodes[i]
    c = coef[i]
    inside = c[..., 0] + t * (c[..., 1] + t * (c[..., 2] + t * c[..., 3]))
    # end values and slopes
    h_last = x_nodes[-1] - x_nodes[-2]
    cl = coef[-1]
    y_end = cl[0] + h_last * (cl[1] + h_last * (cl[2] + h_last * cl[3]))
    s_end = cl[1] + h_last * (2 * cl[2] + 3 * h_last * cl[3])
    below = coef[0, 0] + coef[0, 1] * (u - x_nodes[0])
    above = y_end + s_end * (u - x_nodes[-1])
    return jnp.where(u < x_nodes[0], below, jnp.where(u > x_nodes[-1], above, inside))


class Prediction(NamedTuple):
    """What the master curves predict for one scene, in physical units."""

    Gamma: jax.Array
    wavelength_nm: jax.Array
    amplitude_nm: jax.Array
    max_height_nm: jax.Array
    lateral_force_max_nN: jax.Array
    rippled: jax.Array


class MasterCurves(eqx.Module):
    """Splined master curves of one pile-up law (see the module docstring).

    Gamma_c: the lower critical Γ of the table's header (onset of ripples);
    Gamma_s: the singular point of the spline variable u = -ln(1 - Γ/Γ_s);
    Gamma_min, Gamma_max: the range the table covers.
    """

    nodes: jax.Array
    coefficients: dict
    Gamma_c: float = eqx.field(static=True)
    Gamma_s: float = eqx.field(static=True)
    Gamma_min: float = eqx.field(static=True)
    Gamma_max: float = eqx.field(static=True)
    pileup: str = eqx.field(static=True)
    alpha: float = eqx.field(static=True)
    source: str = eqx.field(static=True, default="")

    def _u(self, Gamma):
        ratio = jnp.minimum(jnp.asarray(Gamma) / self.Gamma_s, 1.0 - 1e-9)
        return -jnp.log1p(-ratio)

    def _curve(self, name, Gamma):
        y = _spline_eval(self.nodes, self.coefficients[name], self._u(Gamma))
        return jnp.exp(y) if name in _LOG_CURVES else y

    def wavelength_over_sigma(self, Gamma):
        """λ/σ at Γ (the mean slip spacing of the steady part)."""
        return self._curve("wavelength_over_sigma", Gamma)

    def amplitude_v_over_N_sigma(self, Gamma):
        """A·v/(Nσ) at Γ (A: half the peak-to-valley height of the steady part)."""
        return self._curve("amplitude_v_over_N_sigma", Gamma)

    def max_height_v_over_N_sigma(self, Gamma):
        """h_max·v/(Nσ) at Γ (the maximum height of the steady part)."""
        return self._curve("max_height_v_over_N_sigma", Gamma)

    def lateral_force_max_over_k_sigma(self, Gamma):
        """F_L,max/(kσ) at Γ: the largest spring extension (in σ) over the steady part."""
        return self._curve("lateral_force_max_over_k_sigma", Gamma)

    def predict(self, *, N_nm_s, N0_J_s, k_N_m, v_um_s, sigma_nm) -> Prediction:
        """λ (nm), A (nm), h_max (nm), F_L,max (nN) and Γ of a scene, in the paper's units."""
        Gamma = groups.gamma(N0_J_s, k_N_m, sigma_nm, v_um_s)
        height = groups.height_scale_nm(N_nm_s, sigma_nm, v_um_s)
        return Prediction(
            Gamma=Gamma,
            wavelength_nm=sigma_nm * self.wavelength_over_sigma(Gamma),
            amplitude_nm=height * self.amplitude_v_over_N_sigma(Gamma),
            max_height_nm=height * self.max_height_v_over_N_sigma(Gamma),
            lateral_force_max_nN=groups.force_scale_nN(k_N_m, sigma_nm) * self.lateral_force_max_over_k_sigma(Gamma),
            rippled=Gamma >= self.Gamma_c,
        )


# --------------------------------------------------------------------------- CSV
def read_table(path) -> tuple[dict, dict]:
    """Read a master-curve CSV: (columns as NumPy arrays, header metadata from ``# key = value`` lines)."""
    path = pathlib.Path(path)
    meta, rows, header = {}, [], None
    for number, line in enumerate(path.read_text().splitlines(), 1):
        text = line.strip()
        if not text:
            continue
        if text.startswith("#"):
            body = text[1:].strip()
            if "=" in body and body.split("=", 1)[0].strip().isidentifier():
                key, value = (part.strip() for part in body.split("=", 1))
                meta[key] = value
            continue
        cells = [c.strip() for c in text.split(",")]
        if header is None:
            header = cells
            missing = [c for c in COLUMNS if c not in header]
            if missing:
                raise ValueError(f"{path}:{number}: master-curve table lacks columns {missing}")
            continue
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise ValueError(f"{path}:{number}: non-numeric cell in master-curve table") from None
    if header is None or not rows:
        raise ValueError(f"{path}: empty master-curve table")
    data = np.asarray(rows)
    return {name: data[:, header.index(name)] for name in header}, meta


def from_table(columns: dict, meta: dict, source: str = "") -> MasterCurves:
    """Build the splines from table columns and header metadata (keys Gamma_c, Gamma_s, pileup, alpha)."""
    G = np.asarray(columns["Gamma"], float)
    order = np.argsort(G)
    G = G[order]
    Gamma_s = float(meta["Gamma_s"])
    u = -np.log1p(-G / Gamma_s)
    coefficients = {}
    for name in CURVES:
        y = np.asarray(columns[name], float)[order]
        if name in _LOG_CURVES:
            y = np.log(y)
        coefficients[name] = jnp.asarray(cubic_spline_coefficients(u, y))
    return MasterCurves(
        nodes=jnp.asarray(u),
        coefficients=coefficients,
        Gamma_c=float(meta["Gamma_c"]),
        Gamma_s=Gamma_s,
        Gamma_min=float(G[0]),
        Gamma_max=float(G[-1]),
        pileup=meta.get("pileup", "1d"),
        alpha=float(meta.get("alpha", "nan")),
        source=source,
    )


def table_path(pileup: str, *, check: bool = False) -> pathlib.Path:
    """The packaged table of ``pileup`` (its check table, off the spline nodes, with ``check``).

    The tables are package data of ``rippljax.master`` (``tables/``), read with
    ``importlib.resources``, so they come with any install, editable or not.
    """
    name = f"master_curves_{pileup}{'_check' if check else ''}.csv"
    return pathlib.Path(str(importlib.resources.files("rippljax.master").joinpath("tables", name)))


@functools.lru_cache(maxsize=None)
def _load(pileup: str, dtype: str) -> MasterCurves:
    path = table_path(pileup)
    if not path.is_file():
        raise ValueError(
            f"master curves: {path} not found: the installed package lacks its tables "
            "(rippljax/master/tables/*.csv; regenerate them with data/make_master_curves.py)"
        )
    columns, meta = read_table(path)
    return from_table(columns, meta, source=str(path))


@arg.accepts("rippljax.master_curves", pileup=arg.Choice(("1d", "3d")))
def master_curves(pileup: str = "1d") -> MasterCurves:
    """The splined master curves of the simulator for ``pileup`` "1d" (α = 1/2) or "3d" (eq. 4)."""
    if pileup not in ("1d", "3d"):
        raise ValueError(f"pileup: expected '1d' or '3d', got {pileup!r}")
    return _load(pileup, str(jnp.result_type(float)))


def pileup_alpha(pileup: str) -> float:
    return {"1d": alpha_1d(), "3d": alpha_3d()}[pileup]


__all__ = [
    "COLUMNS",
    "CURVES",
    "MasterCurves",
    "Prediction",
    "cubic_spline_coefficients",
    "from_table",
    "master_curves",
    "read_table",
    "table_path",
]
