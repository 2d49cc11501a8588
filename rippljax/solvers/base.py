"""The tip-solver interface: a line in the solver's units, and ``init``/``step`` over a named state.

In the manner of diffrax's ``AbstractSolver``: a solver is an ``eqx.Module``
whose static fields set its resolution and whose numeric fields (if any) are
differentiable parameters of the tip model; it says how big a line is
(:meth:`AbstractTipSolver.layout`), what the state is before the first support
step (``init``) and how one support step changes it (``step``). The loop that
runs the steps is the same for every solver (:func:`rippljax.solvers.integrate.integrate`).
"""

from __future__ import annotations

import abc
from typing import Any, NamedTuple

import equinox as eqx
import jax

from ..model.scene import Scene
from .field import Fields
from .layout import Layout
from .slips import SlipLog


class Line(eqx.Module):
    """One line in the dimensionless form of docs/model.md section 2, what every solver reads.

    Gamma: Γ = N0/(kσv); alpha: the pile-up factor; length: L/σ (all in the
    solver's float dtype, possibly traced). scene: the physical scene, for tip
    models with parameters of their own to make dimensionless (the dynamic
    tip's damping). record: whether each step's tip and support are kept.
    tau: vτ/σ of the viscoplastic rate, or None for the constant rate.
    initial: Ŵ′, Ŵ″ of the surface the line starts from on the solver's grid,
    or None for a flat one. initial_exposure: the exposure e, e′ (units of σ/v)
    the line starts from with a viscoplastic rate, or None for fresh material.
    """

    Gamma: jax.Array
    alpha: jax.Array
    length: jax.Array
    scene: Scene
    record: bool = eqx.field(static=True)
    tau: jax.Array | None = None
    initial: Fields | None = None
    initial_exposure: Fields | None = None


class StepRecord(NamedTuple):
    """What one step keeps for the trajectory (σ): the tip and the support at the step's start."""

    tip: jax.Array
    support: jax.Array


class AbstractTipSolver(eqx.Module):
    """How the tip moves along a line and the surface grows under it, one support step at a time.

    Every solver has the static fields ``support_step`` (Δs) and ``grid_step``
    (the grid spacing), both in units of σ: they set the array sizes.
    """

    @abc.abstractmethod
    def layout(self, length_over_sigma: float) -> Layout:
        """The static sizes of a line of that length (σ) at this resolution; ValueError if too big."""

    @abc.abstractmethod
    def init(self, line: Line, layout: Layout) -> Any:
        """The state before the first step: a flat surface, the tip at ξ = 0."""

    @abc.abstractmethod
    def step(self, line: Line, layout: Layout, state) -> tuple[Any, StepRecord | None]:
        """One support step; the record only when ``line.record``."""

    @abc.abstractmethod
    def support(self, line: Line, layout: Layout, state) -> jax.Array:
        """How far (σ) the support has come; the line is done when it reaches ``line.length``."""

    @abc.abstractmethod
    def fields(self, state) -> Fields:
        """The surface's fields over the whole grid after the last step."""

    @abc.abstractmethod
    def slips(self, state) -> SlipLog:
        """The slips so far."""

    def exposure(self, state) -> Fields | None:
        """The viscoplastic exposure e, e′ over the grid after the last step (units of σ/v), None without τ."""
        return None

    def validate(self, scene: Scene | None = None) -> None:
        """ValueError naming the first bad setting for ``scene`` (concrete values only); nothing by default."""
