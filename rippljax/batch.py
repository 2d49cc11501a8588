"""The batch driver: many lines of one pile-up law, each distinct dimensionless key run once.

The tip's motion depends on Γ = N0/(kσv), α and L/σ alone (docs/model.md section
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
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .line_observables import observables
from .model import groups
from .model.limits import check_batch
from .model.scene import Scene
from .simulation import ended_short_message, layout_for, simulate
from .solvers.smooth import SmoothTracker

#: Relative rounding under which two Γ (or L/σ) count as the same run.
KEY_DIGITS = 9


def _round(x):
    # equal to KEY_DIGITS significant digits -> the same run
    x = np.asarray(x, np.float64)
    scale = 10.0 ** (KEY_DIGITS - 1 - np.floor(np.log10(np.where(x > 0, x, 1.0))))
    return np.where(x > 0, np.round(x * scale) / scale, 0.0)


def _device_mesh(devices):
    # all processes' devices: the local ones, unless jax.distributed joined several processes
    devices = jax.devices() if devices is None else list(devices)
    return Mesh(np.asarray(devices), ("batch",))


def dimensionless_observables(scene: Scene, solver, layout):
    """The default per-line program: the observables in their dimensionless form, and completeness.

    λ/σ (``wavelength_over_sigma``, NaN without ripples, and its smooth
    surrogate), heights over Nσ/v (``amplitude_scaled``, ``max_height_scaled``,
    ``smooth_amplitude_scaled``), ``n_slips``, ``rippled`` and, when the scene
    records the lateral force, F_L,max/(kσ) (``lateral_force_max_over_k_sigma``).
    """
    sim = simulate(scene, solver, layout=layout, throw=False)
    obs = observables(sim)
    sigma, height = scene.sigma_nm, scene.height_scale_nm
    out = {
        "wavelength_over_sigma": obs.wavelength_nm / sigma,
        "smooth_wavelength_over_sigma": obs.smooth_wavelength_nm / sigma,
        "amplitude_scaled": obs.amplitude_nm / height,
        "max_height_scaled": obs.max_height_nm / height,
        "smooth_amplitude_scaled": obs.smooth_amplitude_nm / height,
        "n_slips": obs.n_slips,
        "rippled": obs.rippled,
    }
    if obs.lateral_force_max_nN is not None:
        out["lateral_force_max_over_k_sigma"] = obs.lateral_force_max_nN / scene.force_scale_nN
    return out, sim.complete


@functools.partial(jax.jit, static_argnames=("program", "layout", "lane_length"))
def _run_chunk(base: Scene, keys, n0_per_gamma, tau_per_key, program, solver, layout, lane_length):
    # module-level and jitted on (program, layout) and the solver's structure, so repeated
    # batches reuse the compile; the batch's sharding follows the input's (placed by the caller).
    # keys: Γ, L/σ[, vτ/σ] per lane; the lane's L/σ is used only when the lanes share one layout.
    def one(key):
        changes = {"N0_J_s": key[0] * n0_per_gamma}
        if lane_length:
            changes["length_um"] = key[1] * base.sigma_nm * 1e-3
        if tau_per_key is not None:
            changes["indentation_tau_s"] = key[2] * tau_per_key
        return program(base.replace(**changes), solver, layout)

    return jax.vmap(one)(keys)


class _ChunkRunner:
    """One vmapped program for a given (L/σ, chunk size), its batch sharded over a device mesh."""

    def __init__(self, scene: Scene, solver, L_over_sigma: float, chunk: int, mesh: Mesh, program, layout=None,
                 n_lines: int = 1):
        # one layout per line length, unless the caller fixes one for every length (the grid stretches)
        self.lane_length = layout is not None
        self.layout = layout_for(L_over_sigma, solver) if layout is None else layout
        check_batch(self.layout, n_lines, chunk)
        self.sharding = NamedSharding(mesh, PartitionSpec("batch"))
        self.chunk = chunk
        self.solver = solver
        self.program = program
        # Canonical scene of this line length: σ, k, v fixed at the scene's, L set
        # from L/σ; each lane gets its Γ through N0, heights come out per unit Nσ/v.
        sigma, k, v = float(scene.sigma_nm), float(scene.k_N_m), float(scene.v_um_s)
        self.base = scene.replace(length_um=L_over_sigma * sigma * 1e-3, N_nm_s=1.0)
        self.n0_per_gamma = groups.n0_for_gamma(1.0, k, sigma, v)
        # with a viscoplastic rate each lane gets its τ from its vτ/σ
        self.tau_per_key = None if scene.indentation_tau_s is None else 1.0 / groups.tau_over_transit(1.0, v, sigma)

    def fn(self, x):
        return _run_chunk(self.base, x, self.n0_per_gamma, self.tau_per_key, self.program, self.solver, self.layout,
                          self.lane_length)

    def __call__(self, keys: np.ndarray) -> dict:
        """Run the lines of ``keys`` (rows: Γ, L/σ, and vτ/σ with a viscoplastic rate)."""
        Gamma = keys[:, 0]
        n = Gamma.size
        padded = np.concatenate([keys, np.repeat(keys[-1:], self.chunk - n, axis=0)]) if n < self.chunk else keys
        dtype = jnp.zeros(()).dtype  # float32, or float64 under jax_enable_x64
        if jax.process_count() == 1:
            x = jax.device_put(jnp.asarray(padded, dtype), self.sharding)
            out, complete = jax.device_get(self.fn(x))
        else:  # jax.distributed: every process holds the whole (small) input, feeds its own shards
            host = np.asarray(padded, dtype)
            x = jax.make_array_from_callback(host.shape, self.sharding, lambda index: host[index])
            out, complete = multihost_utils.process_allgather(self.fn(x), tiled=True)
        short = ~np.asarray(complete, bool)[:n]
        if short.any():  # see rippljax.Simulation.complete
            raise ValueError(f"length_um: {ended_short_message(f'the line at Γ = {float(Gamma[short][0]):.6g}')}")
        return jax.tree_util.tree_map(lambda a: np.asarray(a)[:n], out)


def _progress_printer(enabled, total_lines, label):
    start = time.perf_counter()

    def report(done):
        if enabled:
            elapsed = time.perf_counter() - start
            sys.stderr.write(f"\r{label}: {done}/{total_lines} lines simulated, {elapsed:.1f} s")
            if done == total_lines:
                sys.stderr.write("\n")
            sys.stderr.flush()

    return report


def run_lines(
    scene: Scene,
    Gamma: np.ndarray,
    L_over_sigma: np.ndarray,
    *,
    tau_over_transit: np.ndarray | None = None,
    program: Callable = dimensionless_observables,
    solver=None,
    layout=None,
    chunk_size: int = 64,
    devices=None,
    progress: bool | Callable[[int], None] | None = None,
    label: str = "batch",
) -> dict:
    """Run ``program`` on the line of each (Γ, L/σ), each distinct pair once, and gather the results.

    Arguments:
        scene: supplies α (its pile-up law), σ, k, v of the canonical lines and their outputs.
        Gamma, L_over_sigma: the lines wanted (any shape, flattened; equal to
            :data:`KEY_DIGITS` significant digits is the same line).
        tau_over_transit: vτ/σ of each line when the scene has a viscoplastic
            rate (required then; it is the third dimensionless key).
        program: ``program(scene, solver, layout) -> (pytree, complete)`` for one
            line (traced, ``vmap``-ed); default :func:`dimensionless_observables`.
        solver: the tip solver (default :class:`~rippljax.SmoothTracker`).
        layout: one layout for every line (its grid stretches with each line's
            L/σ, as under ``jax.grad``), for callers that vary σ a little and must
            not compile per length (a fit's finite differences); default: each
            distinct L/σ gets its own, as :func:`rippljax.simulate` does.
        chunk_size: lines per compiled batch (bounds memory); devices: the devices
            to shard each batch over (default ``jax.devices()``: the local ones, or
            every process's under ``jax.distributed``, :mod:`rippljax.distributed`);
            progress: print progress
            to stderr (default: when more than one chunk), or a callable taking the
            number of lines done; label: the progress line's name.

    Returns:
        The program's pytree with NumPy leaves of leading size ``Gamma.size``, in
        the input order, and ``n_simulated``: the distinct lines run. Raises
        ValueError naming Γ when a line did not reach its end.
    """
    solver = SmoothTracker() if solver is None else solver
    if int(chunk_size) < 1:
        raise ValueError(f"chunk_size: must be >= 1, got {chunk_size}")
    Gamma = np.asarray(Gamma, np.float64).ravel()
    L_over_sigma = np.asarray(L_over_sigma, np.float64).ravel()
    if Gamma.size == 0 or Gamma.size != L_over_sigma.size:
        raise ValueError(f"Gamma: expected one value per line ({L_over_sigma.size} lengths), got {Gamma.size}")
    if not (np.all(np.isfinite(Gamma)) and np.all(Gamma >= 0)):
        raise ValueError("Gamma: every line needs a finite Γ >= 0 (N0 >= 0; k, σ, v > 0)")
    columns = [_round(Gamma), _round(L_over_sigma)]
    if scene.indentation_tau_s is not None:
        if tau_over_transit is None:
            tau_over_transit = np.full(Gamma.size, float(scene.tau_over_transit))
        tau_over_transit = np.asarray(tau_over_transit, np.float64).ravel()
        if tau_over_transit.size != Gamma.size or not np.all(np.isfinite(tau_over_transit) & (tau_over_transit > 0)):
            raise ValueError("indentation_tau_s: every line needs a finite positive vτ/σ")
        columns.append(_round(tau_over_transit))
    keys = np.stack(columns, axis=1)
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    mesh = _device_mesh(devices)
    n_devices = mesh.devices.size
    total = len(unique)
    if callable(progress):
        report = progress
    else:
        show = (total > chunk_size) if progress is None else bool(progress)
        report = _progress_printer(show, total, label)

    parts, rows_of = [], []
    done = 0
    groups_by_length = [None] if layout is not None else np.unique(unique[:, 1])
    for L in groups_by_length:
        rows = np.arange(total) if L is None else np.nonzero(unique[:, 1] == L)[0]
        chunk = min(chunk_size, len(rows))
        chunk = n_devices * math.ceil(chunk / n_devices)  # each device gets an equal share
        runner = _ChunkRunner(scene, solver, float(unique[rows[0], 1] if L is None else L), chunk, mesh, program,
                              layout, n_lines=len(rows))
        for start in range(0, len(rows), chunk):
            part = rows[start:start + chunk]
            parts.append(runner(unique[part]))
            rows_of.append(part)
            done += len(part)
            report(done)
    order = np.argsort(np.concatenate(rows_of))
    gathered = jax.tree_util.tree_map(lambda *leaves: np.concatenate(leaves)[order][inverse], *parts)
    return gathered | {"n_simulated": total} if isinstance(gathered, dict) else (gathered, total)


def simulate_dimensionless(scene: Scene, Gamma, L_over_sigma, *, solver=None, chunk_size: int = 64, devices=None,
                           progress=None) -> dict:
    """The dimensionless observables (:func:`dimensionless_observables`) at each (Γ, L/σ): :func:`run_lines`."""
    return run_lines(scene, Gamma, L_over_sigma, solver=solver, chunk_size=chunk_size, devices=devices,
                     progress=progress, label="sweep")
