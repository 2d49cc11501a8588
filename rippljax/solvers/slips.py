"""Slip statistics carried through a line: count, steady-part first/last landing, tapered spacings.

Shared by the trackers and the dynamic tip, so λ (mean slip spacing in the
steady part) and its tapered smooth surrogate mean the same for all of them.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..model.steady import steady_taper


def record_slip(stats, slip, landing, L):
    """``stats`` (a Carry-like NamedTuple) after a step that slipped (``slip``) to ``landing`` (σ).

    L: line length in σ; the steady part is [0.2 L, 0.8 L].
    """
    steady = slip & (landing >= 0.2 * L) & (landing <= 0.8 * L)
    w = jnp.where(slip, steady_taper(landing, L), 0.0)
    return stats._replace(
        n_slips=stats.n_slips + slip.astype(jnp.int32),
        last_landing=jnp.where(slip, landing, stats.last_landing),
        steady_first=jnp.where(steady & (stats.steady_count == 0), landing, stats.steady_first),
        steady_last=jnp.where(steady, landing, stats.steady_last),
        steady_count=stats.steady_count + steady.astype(jnp.int32),
        taper_sum=stats.taper_sum + w,
        taper_spacing_sum=stats.taper_spacing_sum + w * (landing - stats.last_landing),
    )
