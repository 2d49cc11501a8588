"""The batch driver: many lines of one pile-up law, each distinct dimensionless key run once.

The tip's motion depends on Γ = N0/(kσv), α and L/σ alone (DESIGN.md section
2), and λ/σ, A·v/(Nσ) with it. So a batch maps every requested line to its
dimensionless key (Γ, L/σ), simulates each distinct key once, and returns the
dimensionless observables; callers scale back (λ by σ, heights by Nσ/v).

Distinct keys are run in fixed-size chunks of a ``vmap``-ed, ``jit``-ed line
(memory stays bounded for any batch size; one compile per chunk shape and line
length), each chunk sharded along its batch axis over the given devices (or
all hosts' under ``jax.distributed``), with progress on stderr and a check that
every line reached its end.
"""

from __future__ import annotations

import functools
import math
import sys
import time
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .line_observables import observables
from .model.scene import Scene
from .simulation import ended_short_message, simulate
from .solvers.trackers import SmoothTracker, layout_for

#: Relative rounding under which two Γ (or L/σ) count as the same run.
KEY_DIGITS = 9


def _round(x):
    # equal to KEY_DIGITS significant digits -> the same run
    x = np.asarray(x, np.float64)
    scale = 10.0 ** (KEY_DIGITS - 1 - np.floor(np.log10(np.where(x > 0, x, 1.0))))
    return np.where(x > 0, np.round(x * scale) / scale, 0.0)


def _device_mesh(devices):
    devices = jax.local_devices() if devices is None else list(devices)
    return Mesh(np.asarray(devices), ("batch",))


@functools.partial(jax.jit, static_argnames=("solver", "layout"))
def _batched_observables(base: Scene, Gamma, n0_per_gamma, solver, layout):
    # module-level and jitted on (solver, layout) only, so repeated sweeps reuse the compile;
    # the batch's sharding follows the input's (placed by the caller)
    def one(G):
        sim = simulate(base.replace(N0_J_s=G * n0_per_gamma), solver, layout=layout)
        return observables(sim), sim.complete

    return jax.vmap(one)(Gamma)


class _ChunkRunner:
    """One vmapped line for a given (L/σ, chunk size), its batch sharded over a device mesh."""

    def __init__(self, scene: Scene, solver, L_over_sigma: float, chunk: int, mesh: Mesh):
        self.layout = layout_for(L_over_sigma, solver)
        self.sharding = NamedSharding(mesh, PartitionSpec("batch"))
        self.chunk = chunk
        self.solver = solver
        # Canonical scene of this line length: σ, k, v fixed at the scene's, L set
        # from L/σ; each lane gets its Γ through N0, heights come out per unit Nσ/v.
        sigma, k, v = float(scene.sigma_nm), float(scene.k_N_m), float(scene.v_um_s)
        self.base = scene.replace(length_um=L_over_sigma * sigma * 1e-3, N_nm_s=1.0)
        self.n0_per_gamma = k * sigma * v * 1e-15
        self.sigma, self.height_scale = sigma, float(self.base.height_scale_nm)

    def fn(self, x):
        return _batched_observables(self.base, x, self.n0_per_gamma, self.solver, self.layout)

    def __call__(self, Gamma: np.ndarray) -> dict:
        n = Gamma.size
        padded = np.concatenate([Gamma, np.full(self.chunk - n, Gamma[-1])]) if n < self.chunk else Gamma
        dtype = jnp.zeros(()).dtype  # float32, or float64 under jax_enable_x64
        if jax.process_count() == 1:
            x = jax.device_put(jnp.asarray(padded, dtype), self.sharding)
            obs, complete = jax.device_get(self.fn(x))
        else:  # jax.distributed: every process holds the whole (small) input, feeds its own shards
            from jax.experimental import multihost_utils

            host = np.asarray(padded, dtype)
            x = jax.make_array_from_callback(host.shape, self.sharding, lambda index: host[index])
            obs, complete = multihost_utils.process_allgather(self.fn(x), tiled=True)
        short = ~np.asarray(complete, bool)[:n]
        if short.any():  # see rippljax.Simulation.complete
            raise ValueError(f"length_um: {ended_short_message(f'the line at Γ = {float(Gamma[short][0]):.6g}')}")
        return {
            "wavelength_over_sigma": np.asarray(obs.wavelength_nm, np.float64)[:n] / self.sigma,
            "smooth_wavelength_over_sigma": np.asarray(obs.smooth_wavelength_nm, np.float64)[:n] / self.sigma,
            "amplitude_scaled": np.asarray(obs.amplitude_nm, np.float64)[:n] / self.height_scale,
            "max_height_scaled": np.asarray(obs.max_height_nm, np.float64)[:n] / self.height_scale,
            "smooth_amplitude_scaled": np.asarray(obs.smooth_amplitude_nm, np.float64)[:n] / self.height_scale,
            "n_slips": np.asarray(obs.n_slips)[:n],
            "rippled": np.asarray(obs.rippled)[:n],
        }


def _progress_printer(enabled, total_lines):
    start = time.perf_counter()

    def report(done):
        if enabled:
            elapsed = time.perf_counter() - start
            sys.stderr.write(f"\rsweep: {done}/{total_lines} lines simulated, {elapsed:.1f} s")
            if done == total_lines:
                sys.stderr.write("\n")
            sys.stderr.flush()

    return report


def simulate_dimensionless(
    scene: Scene,
    Gamma: np.ndarray,
    L_over_sigma: np.ndarray,
    *,
    solver=None,
    chunk_size: int = 64,
    devices=None,
    progress: bool | Callable[[int], None] | None = None,
) -> dict:
    """Dimensionless observables (λ/σ, A/(Nσ/v), ...) at each (Γ, L/σ), each distinct pair run once.

    The scene supplies α (its pile-up law) and the solver resolution is in σ,
    so the answers depend on Γ and L/σ only.
    """
    solver = SmoothTracker() if solver is None else solver
    if chunk_size < 1:
        raise ValueError(f"chunk_size: must be >= 1, got {chunk_size}")
    Gamma = np.asarray(Gamma, np.float64).ravel()
    L_over_sigma = np.asarray(L_over_sigma, np.float64).ravel()
    keys = np.stack([_round(Gamma), _round(L_over_sigma)], axis=1)
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    mesh = _device_mesh(devices)
    n_devices = mesh.devices.size
    total = len(unique)
    if callable(progress):
        report = progress
    else:
        show = (total > chunk_size) if progress is None else bool(progress)
        report = _progress_printer(show, total)

    out = {}
    done = 0
    for L in np.unique(unique[:, 1]):
        rows = np.nonzero(unique[:, 1] == L)[0]
        chunk = min(chunk_size, len(rows))
        chunk = n_devices * math.ceil(chunk / n_devices)  # each device gets an equal share
        runner = _ChunkRunner(scene, solver, float(L), chunk, mesh)
        for start in range(0, len(rows), chunk):
            part = rows[start:start + chunk]
            result = runner(unique[part, 0])
            for name, values in result.items():
                if name not in out:
                    out[name] = np.zeros(total, values.dtype)
                out[name][part] = values
            done += len(part)
            report(done)
    return {name: values[inverse] for name, values in out.items()} | {"n_simulated": total}


