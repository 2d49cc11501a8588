"""The sin² taper over a line's steady part, shared by the solver's slip statistics and the observables."""

import jax.numpy as jnp


def steady_taper(x, length):
    """Weights sin²(π u) over the steady part [0.2 L, 0.8 L] (u its fraction), zero outside; any length unit."""
    u = (x - 0.2 * length) / (0.6 * length)
    return jnp.where((u > 0) & (u < 1), jnp.sin(jnp.pi * jnp.clip(u, 0.0, 1.0)) ** 2, 0.0)
