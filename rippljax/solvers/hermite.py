"""C¹ cubic Hermite interpolation of a field known with its derivative on a uniform grid.

The solver stores W' and W'' at the grid nodes; interpolating W' with its exact
nodal slopes W'' gives a W' that is continuous with a continuous derivative, so
the tip's equilibrium moves smoothly with the parameters (a piecewise-linear
W' would put kinks into the step map, which backprop amplifies).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import lax


def _locate(values, origin, dx, x):
    """Cell index and local coordinate of x.

    The index is clipped while still a float and converted afterwards: with
    ``clip(floor(t).astype(int32))`` XLA:CPU's algebraic simplifier (jax 0.10)
    miscompiled the solver's step under ``jit`` with traced parameters (Newton
    roots off by 0.1σ, a forward map that jumped at relative parameter changes
    of 1e-6; eager and ``--xla_disable_hlo_passes=algsimp`` were right).
    """
    n = values.shape[0]
    t_full = (x - origin) / dx
    cell = jnp.clip(jnp.floor(t_full), 0, n - 2)
    return cell.astype(jnp.int32), t_full - cell


def hermite(values, slopes, origin, dx, x):
    """Value, first and second derivative at x of the Hermite interpolant."""
    i, t = _locate(values, origin, dx, x)
    # one two-element slice per field (under vmap, one gather instead of two)
    f0, f1 = lax.dynamic_slice(values, (i,), (2,))
    m0, m1 = lax.dynamic_slice(slopes, (i,), (2,)) * dx
    t2 = t * t
    t3 = t2 * t
    value = (2 * t3 - 3 * t2 + 1) * f0 + (t3 - 2 * t2 + t) * m0 + (-2 * t3 + 3 * t2) * f1 + (t3 - t2) * m1
    d1 = ((6 * t2 - 6 * t) * (f0 - f1) + (3 * t2 - 4 * t + 1) * m0 + (3 * t2 - 2 * t) * m1) / dx
    d2 = ((12 * t - 6) * (f0 - f1) + (6 * t - 4) * m0 + (6 * t - 2) * m1) / (dx * dx)
    return value, d1, d2
