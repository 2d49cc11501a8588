"""The specs the fitting layer's rows of :data:`rippljax.arguments.ACCEPTS` share.

Each public function of ``fitting`` declares what it accepts with ``@arg.accepts``; the parameters
several of them take (a series, a pile-up, the ``fix`` table, master curves, τ) are spelled once
here, so every door says the same thing about the same parameter.
"""

from __future__ import annotations

import dataclasses

from rippljax import arguments as arg

from .measurements import Series

#: the range τ (s) is fitted in (and ``--tau`` accepts)
TAU_BOUNDS = (1e-6, 1e6)


@dataclasses.dataclass(frozen=True)
class SeriesSpec(arg.Instance):
    """A :class:`fitting.Series`, and a refusal that says where one comes from."""

    types: tuple = ("fitting.measurements:Series",)

    def check_value(self, name, value):
        if not isinstance(value, Series):
            raise ValueError(f"{name}: expected a fitting.Series (fitting.read_series), got {type(value).__name__}")


SERIES = SeriesSpec()
PILEUP = arg.Choice(("1d", "3d"))
#: {name: value} or (name, value) pairs; names and values are the fit's to check (it knows its parameters)
FIX = arg.Instance(("builtins:dict", "builtins:list", "builtins:tuple"), optional=True)
CURVES = arg.Instance(("rippljax.master:MasterCurves",), optional=True)
#: a viscoplastic τ held fixed (s) or "free" to fit it
TAU = arg.Number(TAU_BOUNDS[0], TAU_BOUNDS[1], unit="s", choices=("free",))
#: the same, or None for the paper's constant rate
TAU_OR_NONE = dataclasses.replace(TAU, optional=True)
#: a line length in units of σ
LENGTH_OVER_SIGMA = arg.Number(0.0, lo_open=True, unit="sigma", optional=True)
RESULT = arg.Instance(("fitting.result:FitResult",))
#: a traceable residual problem (fitting.problem) and its starting points, one row each
PROBLEM = arg.Instance(("fitting.problem:Problem",))
STARTS = arg.Number(array=True)
#: the parameters of a host problem at one point (none when every one is held)
PARAMETERS = arg.Number(array=True, empty_ok=True)
