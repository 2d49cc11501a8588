"""The steady part of a line, [0.2 L, 0.8 L], and the sin² taper over it (DESIGN.md section 5).

The ends of a line carry the start and stop pits, so every observable reads
the middle 60 % only; the taper makes the smooth observables continuous as
ripples enter or leave that part. One definition for the simulator, the
observables and the measured AFM lines.
"""

import jax.numpy as jnp

#: Fractions of the line where the steady part starts and ends.
STEADY_START = 0.2
STEADY_END = 0.8


def in_steady_part(x, length):
    """Whether positions ``x`` lie in the steady part of a line of ``length`` (any length unit)."""
    return (x >= STEADY_START * length) & (x <= STEADY_END * length)


def steady_taper(x, length):
    """Weights sin²(π u) over the steady part (u its fraction), zero outside; any length unit."""
    u = (x - STEADY_START * length) / ((STEADY_END - STEADY_START) * length)
    return jnp.where((u > 0) & (u < 1), jnp.sin(jnp.pi * jnp.clip(u, 0.0, 1.0)) ** 2, 0.0)
