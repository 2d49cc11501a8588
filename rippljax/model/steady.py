"""The steady part of a line, [0.2 L, 0.8 L], and the sin² taper over it (docs/model.md section 5).

The ends of a line carry the start and stop pits, so every observable reads
the middle 60 % only; the taper makes the smooth observables continuous as
ripples enter or leave that part. One definition for the simulator, the
observables and the measured AFM lines.
"""

import math

import jax.numpy as jnp

from .. import arguments as arg

#: Fractions of the line where the steady part starts and ends.
STEADY_START = 0.2
STEADY_END = 0.8


def in_steady_part(x, length):
    """Whether positions ``x`` lie in the steady part of a line of ``length`` (any length unit)."""
    return (x >= STEADY_START * length) & (x <= STEADY_END * length)


@arg.accepts("rippljax.steady_taper", x=arg.Number(array=True), length=arg.Number(0.0, math.inf, lo_open=True))
def steady_taper(x, length):
    """Weights sin²(π u) over the steady part (u its fraction), zero outside; any length unit."""
    u = (x - STEADY_START * length) / ((STEADY_END - STEADY_START) * length)
    return jnp.where((u > 0) & (u < 1), jnp.sin(jnp.pi * jnp.clip(u, 0.0, 1.0)) ** 2, 0.0)


def steady_columns(n_pixels: int, trim: float = STEADY_START) -> slice:
    """Columns of a sampled line whose position lies in [trim·W, (1 − trim)·W], W = (n_pixels − 1) pixels.

    The steady part of a measured or simulated image's rows (its extent is the
    first to the last pixel), for ``rippljax measure`` and the image observables.
    """
    if not 0.0 <= trim < 0.5:
        raise ValueError(f"--trim: the fraction dropped at each end must be in [0, 0.5), got {trim}")
    extent = n_pixels - 1
    first = int(math.ceil(trim * extent - 1e-9))
    last = int(math.floor((1.0 - trim) * extent + 1e-9))
    return slice(first, last + 1)
