"""The surface as the solvers hold it: Ŵ′ and Ŵ″ on a uniform grid, read and grown in a window.

Ŵ is the dimensionless interaction potential per unit Γ (W = Γ·Ŵ, h = (Nσ/v)·Ŵ,
docs/model.md section 2). The solvers need its slope (the force) and curvature (the
stability of the tip's well), so they keep Ŵ′ and Ŵ″ as fields, grown by the
kernel's analytic derivatives, and interpolate Ŵ′ with its nodal slopes Ŵ″ (C¹
Hermite). A step touches only a window around the tip (``dynamic_slice`` /
``dynamic_update_slice``), so it costs O(window), not O(line). Ŵ itself is
rebuilt once, at the end, from the two fields.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

from .layout import GRID_MARGIN


class Fields(eqx.Module):
    """Ŵ′ and Ŵ″ at the nodes of the grid, or of a window of it."""

    dW: jax.Array
    d2W: jax.Array


def zeros(n: int, dtype) -> Fields:
    return Fields(jnp.zeros(n, dtype), jnp.zeros(n, dtype))


def grid_origin(dtype):
    """Position (σ) of the grid's first node: the line starts at 0, the grid GRID_MARGIN before it."""
    return -jnp.asarray(GRID_MARGIN, dtype)


def grid_spacing(length, n_nodes: int):
    """Node spacing (σ) of a grid of ``n_nodes`` over the line and its margins (follows a traced L)."""
    return (length + 2 * GRID_MARGIN) / (n_nodes - 1)


def window_start(a_ref, local, dx, n_behind: int, n_nodes: int, n_window: int):
    """First node of the window around a point ``local`` σ past node ``a_ref`` (clipped to the grid)."""
    return jnp.clip(a_ref + jnp.floor(local / dx).astype(jnp.int32) - n_behind, 0, n_nodes - n_window)


def read(fields: Fields, start, size: int) -> Fields:
    return Fields(lax.dynamic_slice(fields.dW, (start,), (size,)), lax.dynamic_slice(fields.d2W, (start,), (size,)))


def write(fields: Fields, start, window: Fields) -> Fields:
    return Fields(lax.dynamic_update_slice(fields.dW, window.dW, (start,)),
                  lax.dynamic_update_slice(fields.d2W, window.d2W, (start,)))


def mirror(fields: Fields) -> Fields:
    """The fields of the surface mirrored about the line's centre: node i ↔ node G−1−i.

    The grid is symmetric about L/2 (margins of GRID_MARGIN on both sides), so a
    surface W(ξ) mirrored to W(L − ξ) has Ŵ′ → −Ŵ′ and Ŵ″ → Ŵ″, both reversed. A
    scan in the −x direction is a scan of the mirrored fields, mirrored back.
    Exact (a sign and a reversal), and its own inverse.
    """
    return Fields(-fields.dW[::-1], fields.d2W[::-1])


def potential(fields: Fields, dx):
    """Ŵ at the nodes from Ŵ′ and Ŵ″ by the Hermite rule (exact for cubics), Ŵ = 0 at the untouched left end."""
    dW, d2W = fields.dW, fields.d2W
    increments = 0.5 * dx * (dW[:-1] + dW[1:]) + dx * dx / 12.0 * (d2W[:-1] - d2W[1:])
    return jnp.concatenate([jnp.zeros(1, dW.dtype), jnp.cumsum(increments)])
