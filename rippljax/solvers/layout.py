"""The static array sizes of one line: grid nodes, the window around the tip, scan steps, slip slots.

``jit`` needs every shape before it traces, and the shapes follow from the
line length in units of σ and the solver's resolution, so each solver builds
its :class:`Layout` from ``length_over_sigma`` (a concrete number). Under
``jax.grad`` with respect to σ or the length the layout stays that of the
primal value and the grid stretches.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ..model.kernel import KERNEL_REACH

#: Grid margin (σ) on both sides of the line, so every deposit stays on the grid.
GRID_MARGIN = KERNEL_REACH + 1.0
#: Steps per checkpointed chunk: backprop stores the state once per chunk and
#: recomputes the chunk, so gradient memory grows with line/chunk, not line×steps.
CHUNK = 64
#: Support travelled (σ) between two folds, at least, for sizing the scan and the slip
#: log: slips are λ ≥ λ_c ≈ 4.4σ apart, and near Γ_c the sub-σ jumps before the first
#: slips come ≈ 6σ apart. A line that still runs out of room ends short, and
#: ``Simulation.complete`` says so.
MIN_FOLD_SPACING = 4.0
class Layout(NamedTuple):
    """Static sizes of one line.

    n_steps: scan length (whole chunks); n_nodes: grid nodes over the line and
    its margins; n_behind, n_window: the window around the tip (nodes behind
    it, and in all); n_support_steps: L / Δs (the full support step is
    L / n_support_steps); n_slip_slots: slips the slip log can hold.
    """

    n_steps: int
    n_nodes: int
    n_behind: int
    n_window: int
    n_support_steps: int
    n_slip_slots: int


def whole_chunks(n_steps: int) -> int:
    """``n_steps`` rounded up to whole chunks (a shorter last chunk would be a second copy of the step)."""
    return CHUNK * max(1, math.ceil(n_steps / CHUNK))


def line_layout(length_over_sigma: float, grid_step: float, window_behind: float, window_ahead: float,
                n_steps: int, n_support_steps: int) -> Layout:
    """The layout of a line of ``length_over_sigma`` on a grid of ``grid_step`` (both in σ).

    window_behind, window_ahead: the window's reach (σ) behind and ahead of the tip.
    (The resource bounds are checked by :func:`rippljax.layout_for`, the way in.)
    """
    L = float(length_over_sigma)
    n_nodes = math.ceil((L + 2 * GRID_MARGIN) / grid_step) + 1
    n_behind = math.ceil(window_behind / grid_step)
    n_window = n_behind + math.ceil(window_ahead / grid_step) + 1
    n_nodes = max(n_nodes, n_window)
    n_slip_slots = math.ceil(L / MIN_FOLD_SPACING) + 8
    return Layout(n_steps, n_nodes, n_behind, n_window, n_support_steps, n_slip_slots)
