"""Named accuracy presets (``--accuracy fast|default|precise``): resolutions of the smooth tracker.

Each preset is a support step Δs, a grid step Δx (in σ), Newton iterations per
root and the float width. Their accuracy (worst error of λ and A over figure
3(a), the onset and bumps, against a converged reference) and their cost are
measured by ``benchmarks/bench_accuracy.py`` and ``bench_line.py``; the tables
are in ``benchmarks/results/`` and the README.

- fast: the default's support step on a grid twice as coarse, for forward
  runs and sweeps (under ``vmap`` the cost goes with the window). Its forward
  map carries each slip's phase on the grid, so its gradients are not the
  converged derivative: differentiate and fit with default.
- default: what every entry point uses unless told otherwise; accurate and
  differentiable at Δs = Δx = σ/5.
- precise: ten times finer support step, float64: the reference's floor.

The dynamic tip resolves its own ODE and has presets of its own.
"""

from __future__ import annotations

from typing import NamedTuple

from .solvers.smooth import SmoothTracker


class AccuracyPreset(NamedTuple):
    support_step: float  # σ
    grid_step: float  # σ
    newton_iterations: int
    x64: bool

    def tracker(self):
        """The preset's :class:`rippljax.SmoothTracker` (the caller sets float64 for ``x64``)."""
        return SmoothTracker(support_step=self.support_step, grid_step=self.grid_step,
                             newton_iterations=self.newton_iterations)


ACCURACY_PRESETS = {
    "fast": AccuracyPreset(support_step=0.2, grid_step=0.4, newton_iterations=1, x64=False),
    "default": AccuracyPreset(support_step=0.2, grid_step=0.2, newton_iterations=1, x64=False),
    "precise": AccuracyPreset(support_step=0.02, grid_step=0.04, newton_iterations=2, x64=True),
}

#: The dynamic tip's presets (its steps are bounded at 0.1σ and 0.2σ; newton_iterations is unused).
DYNAMIC_ACCURACY_PRESETS = {
    "fast": AccuracyPreset(support_step=0.05, grid_step=0.1, newton_iterations=0, x64=False),
    "default": AccuracyPreset(support_step=0.02, grid_step=0.04, newton_iterations=0, x64=False),
    "precise": AccuracyPreset(support_step=0.01, grid_step=0.02, newton_iterations=0, x64=True),
}
