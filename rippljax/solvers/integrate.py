"""The one loop that runs a tip solver over a line: checkpointed chunks of ``lax.scan``.

Every solver goes through :func:`integrate`. Steps are scanned in chunks of
:data:`~rippljax.solvers.layout.CHUNK` under ``jax.checkpoint``, so backprop
stores the state once per chunk and recomputes the chunk: gradient memory grows
with the line over the chunk, not with line × steps. A scan is sized for the
most steps a line can need; a chunk that starts after the line's end advances
nothing and is skipped (``lax.cond``; under ``vmap`` the cond becomes a select
and both branches run). With per-step records on, every chunk runs, so the
records have a fixed length.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from .base import AbstractTipSolver, Line, StepRecord
from .field import Fields, grid_origin, grid_spacing, potential
from .layout import CHUNK, Layout
from .slips import SlipLog


class LineResult(NamedTuple):
    """A finished line in the solver's units (σ; Ŵ = W/Γ).

    xi: the grid; W_hat: Ŵ on it; slips: the slip log; records: each step's
    record (a :class:`~rippljax.solvers.base.StepRecord` or a solver's own
    record type, arrays of length ``n_steps``), None unless ``line.record``;
    support_end: how far the support came (L unless the scan ran out of steps);
    exposure: with a viscoplastic rate, the exposure e on the grid (units of
    σ/v), else None;
    fields: the solver's Ŵ′, Ŵ″ after the last step (what a further pass over the
    line starts from, exactly; Ŵ is rebuilt from them with W = 0 at the left end).
    """

    xi: jax.Array
    W_hat: jax.Array
    slips: SlipLog
    records: StepRecord | None
    support_end: jax.Array
    exposure: jax.Array | None = None
    fields: Fields | None = None


def integrate(solver: AbstractTipSolver, line: Line, layout: Layout) -> LineResult:
    """Run ``solver`` over ``line`` (``layout`` static; every number in ``line`` may be traced)."""

    def step(state, _):
        return solver.step(line, layout, state)

    @jax.checkpoint
    def chunk(state, _):
        if line.record:
            return lax.scan(step, state, None, length=CHUNK)
        done = line.length - solver.support(line, layout, state) <= 1e-6 * line.length
        return lax.cond(done, lambda st: (st, None), lambda st: lax.scan(step, st, None, length=CHUNK), state)

    state, records = lax.scan(chunk, solver.init(line, layout), None, length=layout.n_steps // CHUNK)
    if line.record:
        records = jax.tree_util.tree_map(lambda r: r.reshape(-1), records)
    dtype = line.length.dtype
    dx = grid_spacing(line.length, layout.n_nodes)
    xi = grid_origin(dtype) + jnp.arange(layout.n_nodes) * dx
    final = solver.fields(state)
    return LineResult(
        xi=xi,
        W_hat=potential(final, dx),
        slips=solver.slips(state),
        records=records,
        support_end=solver.support(line, layout, state),
        exposure=None if (E := solver.exposure(state)) is None else E.dW,
        fields=final,
    )
