"""``sweep``: the observables over a 1-D or 2-D grid of N, N0, k, v, σ, batched with ``vmap``.

The tip's motion depends on Γ = N0/(kσv), α and L/σ alone (DESIGN.md section
2), and λ/σ, A·v/(Nσ) with it. So a sweep first maps every grid point to its
dimensionless key (Γ, L/σ), simulates each distinct key once (a sweep over N
with N0 fixed is one line), then scales back: λ by σ, heights by Nσ/v.

Distinct keys are run in fixed-size chunks of a ``vmap``-ed, ``jit``-ed line
(memory stays bounded for any sweep size; one compile per chunk shape and line
length), each chunk sharded along its batch axis over the given devices.
"""

from __future__ import annotations

import functools
import math
import sys
import time
from typing import Callable, Mapping, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ._observables import Observables, observables
from ._scene import Scene
from ._simulate import ended_short_message, simulate
from ._solver import SmoothTracker, layout_for

#: Parameters a sweep may vary (Scene field names, units in the names).
SWEEPABLE = ("N_nm_s", "N0_J_s", "k_N_m", "v_um_s", "sigma_nm")
#: Relative rounding under which two Γ (or L/σ) count as the same run.
KEY_DIGITS = 9


class SweepResult(NamedTuple):
    """Observables over a sweep grid.

    params: every Scene parameter on the grid (name -> array of the grid's
    shape, so a tied N0 is visible). observables: :class:`Observables` whose
    fields are NumPy arrays of that shape. n_simulated: distinct lines actually
    run (points sharing Γ and L/σ share one line).
    """

    params: dict
    observables: Observables
    n_simulated: int


def _grid(axes: Mapping[str, Sequence[float]]):
    if not 1 <= len(axes) <= 2:
        raise ValueError(f"axes: sweep one parameter or a 2-D grid of two, got {list(axes)}")
    for name in axes:
        if name not in SWEEPABLE:
            raise ValueError(f"axes: {name!r} cannot be swept; choose from {', '.join(SWEEPABLE)}")
    values = []
    for name, v in axes.items():
        v = np.asarray(v, dtype=np.float64)
        if v.ndim != 1 or v.size == 0:
            raise ValueError(f"{name}: expected a non-empty 1-D sequence of values")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{name}: all values must be finite")
        values.append(v)
    return dict(zip(axes, np.meshgrid(*values, indexing="ij")))


def point_parameters(scene: Scene, axes: Mapping[str, Sequence[float]], *, scale_N0_with_N: bool = False) -> dict:
    """Every Scene parameter at every grid point (float64 NumPy arrays).

    scale_N0_with_N: keep N0/N at the scene's ratio while N varies, as the
    paper's figures 3(b) and 4(a) do (both follow the normal load), so that a
    sweep over N crosses the critical value N_c. Off, N changes the heights only.
    """
    grid = _grid(axes)
    shape = next(iter(grid.values())).shape
    params = {name: np.full(shape, float(getattr(scene, name))) for name in SWEEPABLE}
    params["length_um"] = np.full(shape, float(scene.length_um))
    params.update(grid)
    if scale_N0_with_N and "N_nm_s" in grid and "N0_J_s" not in grid:
        params["N0_J_s"] = grid["N_nm_s"] * (float(scene.N0_J_s) / float(scene.N_nm_s))
    for name in ("k_N_m", "v_um_s", "sigma_nm"):
        if np.any(params[name] <= 0):
            raise ValueError(f"{name}: must be positive at every sweep point")
    for name in ("N_nm_s", "N0_J_s"):
        if np.any(params[name] < 0):
            raise ValueError(f"{name}: must not be negative at any sweep point")
    return params


def _dimensionless_keys(params):
    Gamma = params["N0_J_s"] * 1e15 / (params["k_N_m"] * params["sigma_nm"] * params["v_um_s"])
    L_over_sigma = params["length_um"] * 1e3 / params["sigma_nm"]
    return Gamma, L_over_sigma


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


def sweep(
    scene: Scene,
    axes: Mapping[str, Sequence[float]],
    *,
    solver=None,
    scale_N0_with_N: bool = False,
    chunk_size: int = 64,
    devices=None,
    progress: bool | Callable[[int], None] | None = None,
) -> SweepResult:
    """Observables of ``scene`` over a grid of one or two of N, N0, k, v, σ.

    axes: ``{"k_N_m": [...]}`` or two such entries (a 2-D grid, ``ij`` order).
    chunk_size: lines per compiled batch (bounds memory). devices: the devices
    to shard each batch over (default all local ones; under
    ``jax.distributed`` pass ``jax.devices()``). progress: print progress to
    stderr (default: when more than one chunk), or a callable taking the
    number of lines done.
    """
    params = point_parameters(scene, axes, scale_N0_with_N=scale_N0_with_N)
    shape = params["sigma_nm"].shape
    Gamma, L_over_sigma = _dimensionless_keys(params)
    if np.any(L_over_sigma <= 0):
        raise ValueError("length_um: must be positive")
    result = simulate_dimensionless(
        scene, Gamma, L_over_sigma, solver=solver, chunk_size=chunk_size, devices=devices, progress=progress
    )
    sigma = params["sigma_nm"]
    height_scale = params["N_nm_s"] * sigma / (params["v_um_s"] * 1e3)
    rippled = result["rippled"].reshape(shape)
    obs = Observables(
        wavelength_nm=np.where(rippled, result["wavelength_over_sigma"].reshape(shape) * sigma, np.nan),
        amplitude_nm=result["amplitude_scaled"].reshape(shape) * height_scale,
        max_height_nm=result["max_height_scaled"].reshape(shape) * height_scale,
        n_slips=result["n_slips"].reshape(shape),
        rippled=rippled,
        Gamma=Gamma.reshape(shape),
        smooth_wavelength_nm=result["smooth_wavelength_over_sigma"].reshape(shape) * sigma,
        smooth_amplitude_nm=result["smooth_amplitude_scaled"].reshape(shape) * height_scale,
    )
    return SweepResult(params=params, observables=obs, n_simulated=result["n_simulated"])
