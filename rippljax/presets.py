"""Named accuracy presets (``--accuracy fast|default|precise``), measured in benchmarks/bench_accuracy.py.

Worst error of λ and A over figure 3(a), Γ = 0.58 (near Γ_c) and bumps
(Γ = 1.5), against the quasistatic tracker at Δs = 0.002σ, Δx = 0.01σ in
float64 (itself converged to ≈ 0.02 %), and the figure-3(a) warm time
(docs/sections/accuracy.md has the measured table):

- fast: Δs = 0.2σ, Δx = 0.4σ: 0.50 % (bumps; figure 3(a) 0.06 %), a coarser
  grid than default for sweeps (under vmap the cost goes with the window). Its
  forward map wiggles with each slip's phase on the grid, so its gradients are
  not the converged derivative: differentiate and fit with default.
- default: Δs = 0.2σ, Δx = 0.2σ: 0.34 % (bumps; figure 3(a) 0.06 %), about 9 ms
  a line; AD within 1.5 % of converged finite differences on the 10 µm line.
  Γ_c comes out 1.4 % high (0.565 against 0.557): the critical-value commands
  use a finer step of their own, and ``rippljax simulate`` re-runs a line near
  the onset at it.
- precise: Δs = 0.02σ, Δx = 0.04σ in float64: ≈ 0.01 %, at the reference's floor.

fast and default take one Newton iteration per root: the roots start from
predictions a step ahead, and a second iteration changed λ and A by < 1e-6.
The dynamic tip's steps are bounded (0.1σ, 0.2σ), so it has presets of its own.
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
