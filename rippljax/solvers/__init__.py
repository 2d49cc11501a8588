"""Tip solvers: how the tip moves along a line and the surface grows under it.

One interface (:class:`~rippljax.solvers.base.AbstractTipSolver`: ``layout``,
``init``, ``step`` over a named state), one loop
(:func:`~rippljax.solvers.integrate.integrate`), three tip models that share the
field, window, deposit, slip-log and reconstruction code:

- :class:`SmoothTracker` (``smooth.py``): the event-consistent quasi-static
  tracker, accurate at coarse steps and smooth for AD; the default.
- :class:`QuasistaticTracker` (``quasistatic.py``): the plain exact tracker,
  the reference the smooth one is validated against.
- :class:`DynamicTip` (``dynamic.py``): an overdamped or inertial tip integrated
  with diffrax.
"""

from .base import AbstractTipSolver, Line, StepRecord
from .dynamic import DynamicTip
from .integrate import LineResult, integrate
from .layout import Layout
from .quasistatic import QuasistaticTracker
from .smooth import SmoothTracker

#: The quasi-static trackers by the names the command line uses.
SOLVERS = {"smooth": SmoothTracker, "quasistatic": QuasistaticTracker}

__all__ = [
    "AbstractTipSolver",
    "DynamicTip",
    "Layout",
    "Line",
    "LineResult",
    "QuasistaticTracker",
    "SOLVERS",
    "SmoothTracker",
    "StepRecord",
    "integrate",
]
