"""Resource bounds: sizes checked before anything is allocated or compiled.

A bad or mistyped input (a support step of 1e-6 nm, a line of 1e300 µm, a
profile whose last x is a typo) must end in a ValueError naming the parameter
at once, not in an int32 overflow inside XLA, an allocation of terabytes or an
hour of compute. The bounds are set well above every use the project knows
(the paper's 10 µm line has 1106 nodes and 1344 steps at the default
resolution; the 100 µm hard case with the exact tracker 400 000 steps; the
regime bounds run 3000σ lines) and low enough that the largest accepted job
still fits a laptop: about a minute for one line, ten minutes for a batch.

Measured on this project's 2-core CPU: a line costs ≈ 15-70 ns per grid node
of its deposit window per scan step (the exact tracker's 10 µm line, 40 000
steps × 526 nodes: 0.3 s; the default's 1344 × 106: 9 ms).
"""

from __future__ import annotations

import math

#: Grid nodes of one line: two float64 fields of 2e6 nodes are 32 MB per line.
MAX_NODES = 2_000_000
#: Scan steps of one line (per-step records of 5e6 steps are 40 MB each; XLA's int32
#: indices overflow at 2.1e9, which a 1e-6 nm support step reached).
MAX_STEPS = 5_000_000
#: Work of one line, scan steps × nodes of the deposit window (≈ 1 min at 15 ns each).
MAX_LINE_WORK = 4_000_000_000
#: Work of a batch (sweep, critical value): distinct lines × steps × window (≈ 10 min).
MAX_BATCH_WORK = 40_000_000_000
#: Lines of a batch held in memory at once × grid nodes (≈ 0.4 GB of float64 fields).
MAX_BATCH_NODES = 10_000_000
#: Points of one sweep axis (and repeats of ``simulate --repeat``).
MAX_SWEEP_POINTS = 100_000
MAX_REPEAT = 1000

#: AFM data: pixels of an image (4096 x 4096), of one line, bytes of a file read.
MAX_IMAGE_PIXELS = 4096 * 4096
MAX_LINE_PIXELS = 1 << 20
MAX_FILE_BYTES = 1 << 30
#: A measured profile may be resampled onto an even grid only when no step of its x
#: exceeds this multiple of the median step (a larger gap is missing data or a typo).
MAX_PROFILE_GAP = 4.0
#: Physical plausibility of AFM data (nm): heights within ±1 m, pixels from 1 fm to 1 m.
MAX_ABS_HEIGHT_NM = 1e9
PIXEL_NM_RANGE = (1e-6, 1e9)


def check_layout(layout, *, where: str = "length_um", nodes_where: str | None = None,
                 steps_where: str | None = None) -> None:
    """ValueError when one line of this :class:`rippljax.Layout` exceeds the bounds.

    The message starts with the parameter to change: ``nodes_where`` for too many
    grid nodes, ``steps_where`` for too many steps (both default ``where``).
    """
    nodes_where, steps_where = nodes_where or where, steps_where or where
    if layout.n_nodes > MAX_NODES:
        raise ValueError(f"{nodes_where}: the line needs {layout.n_nodes} grid nodes (limit {MAX_NODES}); "
                         "use a shorter line or a coarser grid step")
    if layout.n_steps > MAX_STEPS:
        raise ValueError(f"{steps_where}: the line needs {layout.n_steps} scan steps (limit {MAX_STEPS}); "
                         "use a shorter line or a coarser support step")
    work = line_work(layout)
    if work > MAX_LINE_WORK:
        raise ValueError(f"{where}: the line needs {layout.n_steps} steps x {layout.n_window} window nodes = "
                         f"{work:.3g} node-steps (limit {MAX_LINE_WORK:.3g}); use a shorter line or coarser steps")


def line_work(layout) -> int:
    return int(layout.n_steps) * int(layout.n_window)


def check_line(length_over_sigma: float, solver, *, where: str = "length_um", nodes_where: str | None = None,
               steps_where: str | None = None) -> float:
    """The line's length (σ) and the solver's steps checked before they become array sizes (finite, not absurd).

    Returns L/σ as a float; the layout itself is checked by :func:`check_layout`.
    """
    L = float(length_over_sigma)
    if not math.isfinite(L) or L <= 0:
        raise ValueError(f"{where}: the line length must be a positive finite number of σ, got L/σ = {L:g}")
    for name, limit, named in (("support_step", MAX_STEPS, steps_where), ("grid_step", MAX_NODES, nodes_where)):
        step = float(getattr(solver, name))
        if not math.isfinite(step) or step <= 0:
            raise ValueError(f"{named or name}: must be a positive finite number of σ, got {step:g}")
        if L / step > limit:
            raise ValueError(f"{named or where}: a line of {L:.4g}σ at a {name.replace('_', ' ')} of {step:.3g}σ "
                             f"needs {L / step:.3g} {'steps' if name == 'support_step' else 'grid nodes'} "
                             f"(limit {limit})")
    return L


def check_batch(layout, n_lines: int, chunk: int, *, where: str = "num") -> None:
    """ValueError when ``n_lines`` lines of this layout (``chunk`` at a time) exceed the batch bounds."""
    work = line_work(layout) * int(n_lines)
    if work > MAX_BATCH_WORK:
        raise ValueError(f"{where}: {n_lines} lines of {layout.n_steps} steps x {layout.n_window} window nodes "
                         f"= {work:.3g} node-steps (limit {MAX_BATCH_WORK:.3g}); use fewer lines, a shorter "
                         "line or coarser steps")
    held = int(layout.n_nodes) * int(min(chunk, n_lines))
    if held > MAX_BATCH_NODES:
        raise ValueError(f"chunk_size: {min(chunk, n_lines)} lines of {layout.n_nodes} nodes at once "
                         f"= {held} nodes (limit {MAX_BATCH_NODES}); use a smaller chunk size")
