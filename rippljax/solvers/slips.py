"""The slip log: where each slip of a line landed, in order, for the observables to read.

A solver only says, step by step, whether the tip slipped and where it landed;
what the slips mean (λ as the mean spacing in the steady part, its tapered
surrogate, the count) is :mod:`rippljax.line_observables`' business. The log
is a fixed-size buffer (shapes are static), sized by the layout for the densest
slips a line can have; ``count`` keeps counting past it, so an overflow shows.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

#: Shortest jump (σ) counted as a slip: a slip carries the tip over the pile-up ahead
#: (λ_c ≈ 4.4σ); a "fold" whose landing is within this of the tip is a near-tangency
#: resolved by rounding, not a slip. The same for every tip model.
MIN_SLIP = 1.0


class SlipLog(eqx.Module):
    """landing: the landing point (σ) of each slip so far, then zeros; count: slips so far."""

    landing: jax.Array
    count: jax.Array

    @property
    def overflowed(self):
        """Whether more slips happened than the log holds (then it lacks the last ones)."""
        return self.count > self.landing.shape[0]


def empty(n_slots: int, dtype) -> SlipLog:
    return SlipLog(jnp.zeros(n_slots, dtype), jnp.zeros((), jnp.int32))


def record(log: SlipLog, slip, landing) -> SlipLog:
    """The log after a step that slipped (``slip``) to ``landing`` (σ); a no-op when it did not.

    One ``dynamic_update_slice`` of one element (a scatter was measurably slower
    on XLA:CPU); a slip past the log's end rewrites the last slot with itself.
    """
    n = log.landing.shape[0]
    slot = jnp.minimum(log.count, n - 1)
    value = jnp.where(slip & (log.count < n), landing, lax.dynamic_index_in_dim(log.landing, slot, keepdims=False))
    return SlipLog(lax.dynamic_update_slice(log.landing, value[None], (slot,)), log.count + slip.astype(jnp.int32))
