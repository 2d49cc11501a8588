"""Named accuracy presets (``--accuracy fast|default|precise``), measured in benchmarks/bench_accuracy.py.

Worst error of λ and A over figure 3(a), Γ = 0.58 (near Γ_c) and bumps
(Γ = 1.5), against the quasistatic tracker at Δs = 0.002σ, Δx = 0.01σ in
float64 (itself converged to ≈ 0.02 %), and the figure-3(a) warm time relative
to ``default`` (docs/sections/accuracy.md):

- fast: Δs = 0.05σ, Δx = 0.1σ: 0.047 %, 0.3× the time of default.
- default: Δs = 0.02σ, Δx = 0.04σ: 0.007 % (at the reference's floor).
- precise: Δs = 0.01σ, Δx = 0.02σ in float64: 0.013 % in float32, i.e. within
  the reference's own uncertainty; 1.6× the time of default in float32.
"""

from __future__ import annotations

from typing import NamedTuple


class AccuracyPreset(NamedTuple):
    support_step: float  # σ
    grid_step: float  # σ
    x64: bool


ACCURACY_PRESETS = {
    "fast": AccuracyPreset(support_step=0.05, grid_step=0.1, x64=False),
    "default": AccuracyPreset(support_step=0.02, grid_step=0.04, x64=False),
    "precise": AccuracyPreset(support_step=0.01, grid_step=0.02, x64=True),
}
