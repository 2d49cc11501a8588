"""Scan programs: repeated passes over one line, and raster images of parallel lines (docs/model.md section 8).

A *stroke* is one run of the 1-D solver along a line, forwards (+x, a trace)
or backwards (−x); a scan program is a sequence of strokes, each starting
from the surface the strokes before it left:

- :func:`passes`: P passes over one line, trace only (the tip returns lifted
  to the line's start) or trace and retrace (the retrace ploughs back).
- :func:`raster`: ``n_lines`` parallel lines Δy apart, each scanned by the
  pattern ``raster`` (every line a trace, with ``retrace`` also a retrace) or
  ``zigzag`` (directions alternate line by line), each line ``passes`` times
  before the tip steps to the next, and the whole image ``frames`` times.
- :func:`raster_batch`, :func:`raster_ensemble`: B such images in one program.

Physics choices
---------------
Transverse profile. The deposit of line m is separable,
``∂h/∂t = N·S(x − x0)·exp(−(y − y_m)²/(2σ²))``, a Gaussian across of the tip's
half-width σ, normalised to 1 on the line's own axis (the line itself sees
the 1-D model). The tip on line m feels ``U_int = (N0/N)·h(x, y_m)`` with
``h(x, y_m) = h₀(x) + Σ_j w(m − j)·H_j(x)``, ``w(d) = exp(−(dΔy)²/(2σ²))`` and
H_j the 1-D deposit of line j (all its strokes). Lines further than
:data:`TRANSVERSE_REACH` σ (w < 1.5e-8) are dropped: an image is a
``lax.scan`` over strokes of the 1-D solver whose carry holds the deposits of
the last K = ⌊6σ/Δy⌋ lines (a ring buffer), not a 2-D grid. Lines more than
6σ apart are each the 1-D model exactly (bit for bit).

Fields carried. Each stroke starts from the solver's exact Ŵ′, Ŵ″ (what the
stroke before on the same line left, or h₀ plus the weighted deposits of
the earlier lines), never from a height profile re-differentiated.

Mirror. The grid is symmetric about the line's centre (node i ↔ node G−1−i),
so a backward stroke is a forward stroke of the mirrored fields
(:func:`rippljax.solvers.field.mirror`: Ŵ′ → −Ŵ′ reversed, Ŵ″ → Ŵ″ reversed),
mirrored back: the tip's motion is the same solver's. A backward stroke over
a flat surface is the mirrored trace exactly.

Start of a stroke. The tip is set down at the stroke's start, with the
support there, and slides into the well downhill of it
(:func:`rippljax.solvers.tracking.starting_equilibrium`). For a retrace this
is the lifted-and-set-down tip at the line's end, not a tip that stayed in
the pit the trace ended in (that pit is ≤ 2σ behind, and the retrace's
first steps catch it); either way only the stroke's start, outside the
steady part, differs.

Start offsets. ``offsets_nm`` moves each line's start along x (jitter, so
that a deterministic raster need not align trivially); offsets are rounded
to the solver's grid (σ/5 by default), and the image spans every line.

Image. The image (``height_nm``) is the final surface along each line's
axis, one row per scan line: what a topography scan after the patterning
shows, as in the paper's figure 2 (patterned in contact mode, imaged in
intermittent contact). ``as_scanned_nm`` is the surface along each line just
after its last stroke (the image an AFM records while it ploughs, before the
later lines pile up on it); ``deposit_nm`` each line's own 1-D profile H_m.
Pixels are at the solver's grid spacing along x from the line's start, the
heights sampled from Ŵ and Ŵ′ by the C¹ Hermite rule.

Viscoplastic rate. With ``indentation_tau_s`` the exposure e(x) (∂e/∂t the
tip's Gaussian, the rate scaled by exp(−e(x0)/τ)) is a choice. ``"reset"``
(the default, as before): each stroke starts on fresh material. ``"carried"``:
a stroke starts from the solver's exact e, e′ the stroke before on its line
ended with (mirrored for a backward stroke: e → e reversed, e′ → −e′
reversed), and a line's first stroke from the scene's ``initial_exposure``
plus Σ_j w(m − j)·E_j, E_j line j's own exposure: the tip's 2-D Gaussian
integrated over time spreads across lines exactly as the deposit (a ring of
the recent lines' exposures beside the deposits'). The law has no recovery, so
carried is its literal reading; reset models a material that recovers between
strokes (figure 7's τ is the transient of a newly applied load) and keeps the
results of the scan programs before the choice existed. Without τ both are the
same program.

Batches. The start offsets enter the compiled program as an argument (the
grid's extent for them, ``Plan.max_offset``, is static), so images that differ
only in where their lines start share one program. :func:`raster_batch` runs B
images, differing in offsets, in the scene's numbers and (with ``neighbours``)
in the spacing, as one ``vmap`` of that program over the grid of the widest
member; each member is :func:`raster` of it alone to float32 rounding (the
vectorised solver rounds its last bits differently). :func:`raster_ensemble`
draws B sets of random offsets for one scene: where the raster is chaotic the
image observables are a distribution over them.

Gradients flow to N, N0, k, v, the spacing Δy and h₀ (the strokes are
checkpointed one by one: backprop stores the carry once per stroke and
recomputes the stroke). Under ``jax.grad`` with respect to Δy pass
``neighbours`` (the ring's size is static). σ and the line length set the
image's pixel count and stay concrete (a single line, :func:`rippljax.simulate`,
is differentiable in them too).
"""

from __future__ import annotations

import functools
import math
import sys
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from . import arguments as arg
from . import image_observables as imobs
from .line_observables import Observables, observables
from .model.limits import MAX_BATCH_NODES, MAX_BATCH_WORK, line_work
from .model.scene import SCENE, Scene, validate_scene
from .simulation import (Simulation, concrete_length_over_sigma, ended_short_message, initial_exposure_fields,
                         initial_surface_on_grid, layout_for)
from .solvers.base import AbstractTipSolver, Line
from .solvers.field import Fields, grid_origin, grid_spacing, mirror, potential, read
from .solvers.hermite import hermite
from .solvers.integrate import integrate
from .solvers.layout import Layout
from .solvers.slips import SlipLog
from .solvers.smooth import SmoothTracker

PATTERNS = ("raster", "zigzag")
EXPOSURES = ("reset", "carried")
#: Lines further apart than this (σ) do not feel each other's deposits: exp(−6²/2) = 1.5e-8.
TRANSVERSE_REACH = 6.0
#: Strokes of one image at most (each a line of the 1-D solver).
MAX_STROKES = 100_000


class Plan(NamedTuple):
    """The static shape of a scan program (hashable: it selects the compiled program).

    line, backward, first, last, node_offset: per stroke of one frame, the scan
    line, its direction, whether it is the line's first or last stroke, and the
    line's start offset in grid nodes; n_lines, frames; neighbours: K, the
    earlier lines a line feels; n_pixels: columns of the image; max_offset: the
    largest start offset (nodes) the program's grid holds (the image's grid is
    the line's and max_offset nodes more); progress: report
    each stroke on stderr; checkpoint: checkpoint every stroke (backprop stores
    the carry once per stroke and recomputes the stroke; off only to measure
    what it saves); carry_exposure: the viscoplastic exposure is carried between
    strokes and across lines (``exposure="carried"`` with a τ; False without τ,
    so a τ-less scene compiles the program it always did).
    """

    line: tuple
    backward: tuple
    first: tuple
    last: tuple
    node_offset: tuple
    n_lines: int
    frames: int
    neighbours: int
    n_pixels: int
    max_offset: int
    progress: bool = False
    checkpoint: bool = True
    carry_exposure: bool = False

    @property
    def n_strokes(self) -> int:
        return len(self.line)

    @property
    def any_backward(self) -> bool:
        return any(self.backward)

    @property
    def one_stroke_per_line(self) -> bool:
        return all(self.first) and all(self.last)

    def without_offsets(self) -> "Plan":
        """The plan less its start offsets: the static key of the compiled program.

        The offsets enter the program as a traced argument (the grid's extent,
        ``max_offset``, stays static), so images that differ only in where their
        lines start share one compiled program, and a batch of them is one ``vmap``.
        """
        return self._replace(node_offset=())


class Strokes(NamedTuple):
    """Every stroke of a scan program, in the order scanned (arrays of leading size n_strokes).

    line, frame, backward: which scan line, which frame, the direction (NumPy);
    observables: the simulator's λ, A, slips, ... of each stroke
    (:func:`rippljax.observables`: λ the mean slip spacing in the steady part,
    A half the peak-to-valley of the surface along the line after the stroke);
    landing_nm: where each slip landed (nm along the image's x; the log's
    unused slots past ``observables.n_slips`` are NaN); profile_nm: the surface
    along the line after the stroke, on the line's own grid (``x_line_nm``);
    complete: whether the stroke reached the line's end with every slip logged;
    lateral_force_nN, support_nm: per step, when the scene records the lateral
    force (F_L = kσ(s − ξ) in the stroke's own direction: positive against the
    motion; the support's position along the image's x), else None;
    exposure_s: with a viscoplastic τ, the exposure e(x) (s) along the line after
    the stroke on its own grid (with ``exposure="reset"`` the stroke's own), else None.
    """

    line: np.ndarray
    frame: np.ndarray
    backward: np.ndarray
    observables: Observables
    landing_nm: jax.Array
    profile_nm: jax.Array
    complete: jax.Array
    lateral_force_nN: jax.Array | None = None
    support_nm: jax.Array | None = None
    exposure_s: jax.Array | None = None


class RasterImage(NamedTuple):
    """A simulated image.

    height_nm: (n_lines, n_pixels) the final surface along each line's axis
    (the image; see the module notes); as_scanned_nm: the surface along each
    line just after its last stroke; deposit_nm: each line's own deposit H_m;
    x_nm: pixel positions along the fast axis (nm from the start of the
    earliest-starting line); y_nm: the lines' positions (m·Δy); pixel_nm,
    spacing_nm: the pixel and line spacings; x_line_nm: the solver's grid of a
    line (margins included), for ``strokes.profile_nm``; offsets_nm: each
    line's start as used (rounded to the grid); strokes: every stroke;
    complete: every stroke complete; scene, pattern, retrace, passes, frames.
    """

    height_nm: jax.Array
    as_scanned_nm: jax.Array
    deposit_nm: jax.Array
    x_nm: jax.Array
    y_nm: jax.Array
    pixel_nm: jax.Array
    spacing_nm: jax.Array
    x_line_nm: jax.Array
    offsets_nm: np.ndarray
    strokes: Strokes
    complete: jax.Array
    scene: Scene
    pattern: str
    retrace: bool
    passes: int
    frames: int

    def observables(self, image: str = "final", *, trim: float = imobs.STEADY_TRIM) -> imobs.ImageObservables:
        """:func:`rippljax.observe_image` of the image (``final``, ``as_scanned`` or ``deposit``)."""
        heights = {"final": self.height_nm, "as_scanned": self.as_scanned_nm, "deposit": self.deposit_nm}
        if image not in heights:
            raise ValueError(f"image: expected one of {tuple(heights)}, got {image!r}")
        return imobs.observe_image(heights[image], self.pixel_nm, self.spacing_nm, trim=trim)


class RasterBatch(NamedTuple):
    """B raster images simulated as one compiled, ``vmap``-ed program (:func:`raster_batch`).

    The members share the number of lines, pattern, retrace, passes, frames, σ and
    the line length (they fix the pixel grid and the program's shapes); they may
    differ in the scene's numbers (N, N0, k, v, τ), in their lines' start offsets
    and, with ``neighbours`` given, in the spacing. The arrays have a leading axis
    B; the pixel grid spans the widest member, and member i's own image is its
    first ``n_pixels[i]`` columns: :meth:`member` gives it as the
    :class:`RasterImage` that :func:`raster` of that member alone returns.

    height_nm, as_scanned_nm, deposit_nm: (B, n_lines, P); x_nm: (B, P), each
    member's pixel positions (nm from its earliest-starting line); y_nm: (B,
    n_lines); pixel_nm: (B,); spacing_nm: each member's Δy as given; x_line_nm:
    (B, G); offsets_nm: (B, n_lines) the start offsets as used; n_pixels: (B,)
    each member's own columns; strokes: every stroke, arrays with a leading B;
    complete: (B,) every stroke of the member complete; scenes: each member's
    scene; pattern, retrace, passes, frames.
    """

    height_nm: jax.Array
    as_scanned_nm: jax.Array
    deposit_nm: jax.Array
    x_nm: jax.Array
    y_nm: jax.Array
    pixel_nm: jax.Array
    spacing_nm: tuple
    x_line_nm: jax.Array
    offsets_nm: np.ndarray
    n_pixels: np.ndarray
    strokes: Strokes
    complete: jax.Array
    scenes: tuple
    pattern: str
    retrace: bool
    passes: int
    frames: int

    @property
    def size(self) -> int:
        """B, the members."""
        return len(self.scenes)

    def member(self, i: int) -> RasterImage:
        """Member ``i`` as a :class:`RasterImage`, cropped to its own pixels."""
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not -self.size <= i < self.size:
            raise ValueError(f"i: expected a member index in [0, {self.size}), got {i!r}")
        i, n = int(i) % self.size, int(self.n_pixels[i])

        def take(a):
            return None if a is None else a[i]

        st = self.strokes
        strokes = st._replace(observables=jax.tree_util.tree_map(take, st.observables), landing_nm=take(st.landing_nm),
                              profile_nm=take(st.profile_nm), complete=take(st.complete),
                              lateral_force_nN=take(st.lateral_force_nN), support_nm=take(st.support_nm),
                              exposure_s=take(st.exposure_s))
        return RasterImage(
            height_nm=self.height_nm[i, :, :n], as_scanned_nm=self.as_scanned_nm[i, :, :n],
            deposit_nm=self.deposit_nm[i, :, :n], x_nm=self.x_nm[i, :n], y_nm=self.y_nm[i], pixel_nm=self.pixel_nm[i],
            spacing_nm=self.spacing_nm[i], x_line_nm=self.x_line_nm[i], offsets_nm=self.offsets_nm[i], strokes=strokes,
            complete=self.complete[i], scene=self.scenes[i], pattern=self.pattern, retrace=self.retrace,
            passes=self.passes, frames=self.frames)

    def observables(self, image: str = "final", *, trim: float = imobs.STEADY_TRIM) -> imobs.ImageObservables:
        """Each member's image observables (of its own pixels, as :meth:`RasterImage.observables`): leaves of
        leading size B. The members of one width are measured together (a compiled, ``vmap``-ed
        :func:`rippljax.observe_image`; equal to the member's own to float32 rounding)."""
        heights = {"final": self.height_nm, "as_scanned": self.as_scanned_nm, "deposit": self.deposit_nm}
        if image not in heights:
            raise ValueError(f"image: expected one of {tuple(heights)}, got {image!r}")
        spacing = jnp.stack([jnp.asarray(dy, self.pixel_nm.dtype) for dy in self.spacing_nm])
        measure = jax.vmap(functools.partial(imobs.jit_observe_image, trim=trim))
        parts, order = [], []
        for width in np.unique(self.n_pixels):
            rows = np.flatnonzero(self.n_pixels == width)
            parts.append(measure(heights[image][rows, :, :width], self.pixel_nm[rows], spacing[rows]))
            order.append(rows)
        back = np.argsort(np.concatenate(order))
        return jax.tree_util.tree_map(lambda *leaves: jnp.concatenate(leaves)[back], *parts)


class Passes(NamedTuple):
    """Repeated passes over one line: every stroke's profile and observables, in order.

    pass_index: the pass of each stroke (0-based); backward: its direction;
    x_nm: the line's grid (as :attr:`rippljax.Simulation.x_nm`); profile_nm:
    the surface after each stroke; observables: each stroke's (λ, A, slips,
    ...); landing_nm: its slips (nm from the line's start); complete;
    exposure_s: with a viscoplastic τ, the exposure e(x) (s) after each stroke
    (:attr:`rippljax.Simulation.exposure_s`; the stroke's own unless carried), else None.
    """

    pass_index: np.ndarray
    backward: np.ndarray
    x_nm: jax.Array
    profile_nm: jax.Array
    observables: Observables
    landing_nm: jax.Array
    complete: jax.Array
    scene: Scene
    retrace: bool
    exposure_s: jax.Array | None = None

    @property
    def wavelength_nm(self):
        return self.observables.wavelength_nm

    @property
    def amplitude_nm(self):
        return self.observables.amplitude_nm

    @property
    def n_slips(self):
        return self.observables.n_slips


# --------------------------------------------------------------------------------------------- planning


def _directions(pattern: str, line: int, retrace: bool, passes: int) -> list[bool]:
    """The strokes of one line, True for backward: the line's own direction, then (retrace) the other, × passes."""
    own = pattern == "zigzag" and line % 2 == 1
    one = [own, not own] if retrace else [own]
    return one * passes


def _node_offsets(offsets_nm, n_lines: int, dx_nm: float):
    """Each line's start offset in grid nodes (from the smallest), and the offsets as used (nm)."""
    if offsets_nm is None:
        return (0,) * n_lines, np.zeros(n_lines)
    try:
        offsets = np.asarray(offsets_nm, dtype=np.float64)
    except (TypeError, ValueError, jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
        raise ValueError("offsets_nm: expected concrete numbers (nm), one per line; start offsets are rounded to "
                         "grid nodes and cannot be traced") from None
    if offsets.shape != (n_lines,):
        raise ValueError(f"offsets_nm: expected one offset per line ({n_lines}), got shape {offsets.shape}")
    if not np.all(np.isfinite(offsets)):
        raise ValueError(f"offsets_nm: must be finite (a NaN or inf at line {int(np.argmax(~np.isfinite(offsets)))})")
    nodes = np.round((offsets - offsets.min()) / dx_nm).astype(np.int64)
    return tuple(int(n) for n in nodes), offsets.min() + nodes * dx_nm


def _concrete_float(value, name):
    """``value`` as a Python float, or None while it is traced; ValueError naming ``name`` if it is no number."""
    if isinstance(value, jax.core.Tracer):
        return None
    try:
        return float(value)
    except (jax.errors.ConcretizationTypeError, jax.errors.TracerArrayConversionError):
        return None
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None


def plan_scan(scene: Scene, layout: Layout, n_lines, spacing_nm, *, pattern="raster", retrace=False, passes=1,
              frames=1, offsets_nm=None, neighbours=None, progress=False, length_over_sigma=None,
              exposure="reset"):
    """The static :class:`Plan` of a scan program and the offsets as used (nm); ValueError naming a bad argument."""
    if isinstance(n_lines, bool) or not isinstance(n_lines, (int, np.integer)) or n_lines < 1:
        raise ValueError(f"n_lines: expected a whole number of lines >= 1, got {n_lines!r}")
    for name, value in (("passes", passes), ("frames", frames)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"{name}: expected a whole number >= 1, got {value!r}")
    if pattern not in PATTERNS:
        raise ValueError(f"pattern: expected one of {PATTERNS}, got {pattern!r}")
    if not isinstance(exposure, str) or exposure not in EXPOSURES:
        raise ValueError(f"exposure: expected one of {EXPOSURES}, got {exposure!r}")
    n_lines, passes, frames = int(n_lines), int(passes), int(frames)
    strokes_per_line = passes * (2 if retrace else 1)
    if n_lines * strokes_per_line * frames > MAX_STROKES:
        raise ValueError(f"n_lines: {n_lines} lines x {strokes_per_line} strokes x {frames} frames is more than "
                         f"the {MAX_STROKES} strokes an image may have")
    spacing = _concrete_float(spacing_nm, "spacing_nm")
    if spacing is not None and not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing_nm: the line spacing must be a positive number of nm, got {spacing:g}")
    sigma = _concrete_float(scene.sigma_nm, "sigma_nm")
    if neighbours is None:
        if spacing is None or sigma is None:
            raise ValueError("spacing_nm: the number of neighbouring lines a line feels is static; when tracing the "
                             "spacing or σ, pass neighbours=floor(6σ/Δy) of the primal values")
        neighbours = int(math.floor(TRANSVERSE_REACH * sigma / spacing + 1e-9))
    if isinstance(neighbours, bool) or not isinstance(neighbours, (int, np.integer)) or neighbours < 0:
        raise ValueError(f"neighbours: expected a whole number >= 0, got {neighbours!r}")
    neighbours = min(int(neighbours), n_lines - 1)
    L = length_over_sigma if length_over_sigma is not None else _concrete_float(scene.length_over_sigma, "length_um")
    if L is None or sigma is None:
        raise ValueError("sigma_nm/length_um: an image's pixel count and its lines' start offsets are static; "
                         "differentiate an image with respect to N, N0, k, v, the spacing or h₀, not σ or the length")
    dx = float(grid_spacing(L, layout.n_nodes))
    nodes, used = _node_offsets(offsets_nm, n_lines, dx * sigma)
    if max(nodes) * dx > L:
        raise ValueError(f"offsets_nm: the lines' starts spread over {max(nodes) * dx * sigma:.6g} nm, more than the "
                         f"line itself ({L * sigma:.6g} nm): an image mostly of untouched surface; jitter the starts by "
                         "less than the line's length")
    n_pixels = int(math.floor((L + max(nodes) * dx) / dx + 1e-6)) + 1
    g_img = layout.n_nodes + max(nodes)
    if n_lines * strokes_per_line * frames * g_img * 6 > 40 * MAX_BATCH_NODES:
        raise ValueError(f"n_lines: {n_lines} lines x {strokes_per_line * frames} strokes of {g_img} nodes are more "
                         "than an image may hold in memory; use fewer lines or passes, or a shorter line")
    work = line_work(layout) * n_lines * strokes_per_line * frames
    if work > 4 * MAX_BATCH_WORK:
        raise ValueError(f"n_lines: the image needs {work:.3g} node-steps (limit {4 * MAX_BATCH_WORK:.3g}); use fewer "
                         "lines or passes, a shorter line or coarser steps")
    line, backward, first, last, offset = [], [], [], [], []
    for m in range(n_lines):
        dirs = _directions(pattern, m, retrace, passes)
        for s, b in enumerate(dirs):
            line.append(m)
            backward.append(bool(b))
            first.append(s == 0)
            last.append(s == len(dirs) - 1)
            offset.append(nodes[m])
    plan = Plan(tuple(line), tuple(backward), tuple(first), tuple(last), tuple(offset), n_lines, frames, neighbours,
                n_pixels, max(nodes), bool(progress),
                carry_exposure=exposure == "carried" and scene.indentation_tau_s is not None)
    return plan, used


# --------------------------------------------------------------------------------------------- the program


def _report(index, total):
    done = int(index) + 1
    if done == total or done % max(1, total // 50) == 0:  # about 50 updates
        sys.stderr.write(f"\rraster: stroke {done}/{total}")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _weights(spacing_nm, sigma_nm, count: int, dtype):
    """w(d) = exp(−(dΔy)²/(2σ²)) for d = 1..count."""
    d = jnp.arange(1, count + 1, dtype=dtype) * (spacing_nm / sigma_nm)
    return jnp.exp(-0.5 * d * d)


def _add(a: Fields, b: Fields) -> Fields:
    return Fields(a.dW + b.dW, a.d2W + b.d2W)


def _sub(a: Fields, b: Fields) -> Fields:
    return Fields(a.dW - b.dW, a.d2W - b.d2W)


def _select(flag, a: Fields, b: Fields) -> Fields:
    return Fields(jnp.where(flag, a.dW, b.dW), jnp.where(flag, a.d2W, b.d2W))


def _embed(local: Fields, start, size: int) -> Fields:
    zero = jnp.zeros(size, local.dW.dtype)
    return Fields(lax.dynamic_update_slice_in_dim(zero, local.dW, start, 0),
                  lax.dynamic_update_slice_in_dim(zero, local.d2W, start, 0))


def _mirror_exposure(fields: Fields) -> Fields:
    """The exposure e, e′ mirrored about the line's centre: e → e reversed, e′ → −e′ reversed (exact)."""
    return Fields(fields.dW[::-1], -fields.d2W[::-1])


def _zeros(n: int, dtype) -> Fields:
    return Fields(jnp.zeros(n, dtype), jnp.zeros(n, dtype))


def _weighted(prior, ring: Fields, m, w, size: int, dtype) -> Fields:
    """What the earlier frames (prior, all lines) and this frame's last K lines (ring, weights w) left along y_m."""
    acc = _zeros(size, dtype) if prior is None else Fields(
        lax.dynamic_index_in_dim(prior.dW, m, keepdims=False), lax.dynamic_index_in_dim(prior.d2W, m, keepdims=False))
    if w.shape[0]:
        acc = _add(acc, Fields(jnp.tensordot(w, ring.dW, 1), jnp.tensordot(w, ring.d2W, 1)))
    return acc


def _push(ring: Fields, own: Fields, last, k, plan: Plan) -> Fields:
    """The ring of the recent lines' own deposits, a line's put first (at its last stroke) and the oldest dropped."""
    if not plan.neighbours:
        return ring
    own = _embed(own, k, ring.dW.shape[1])
    pushed = Fields(jnp.concatenate([own.dW[None], ring.dW[:-1]]), jnp.concatenate([own.d2W[None], ring.d2W[:-1]]))
    return pushed if plan.one_stroke_per_line else _select(last, pushed, ring)


def _start_of(first, zero: Fields, base_acc, acc, current, k, size: int, plan: Plan):
    """The stroke's start on its line's grid: zero + the weighted others' at a line's first stroke, else current."""
    base_acc = acc if plan.one_stroke_per_line else _select(first, acc, base_acc)
    base = _add(read(zero, k, size), read(base_acc, k, size))
    start = base if plan.one_stroke_per_line else _select(first, base, current)
    return base_acc, base, start


def _band(n: int, K: int, spacing_nm, sigma_nm, dtype):
    """The n×n weights w(m − j) = exp(−((m − j)Δy)²/(2σ²)) of line j on line m, zero beyond K lines."""
    j = jnp.arange(n)
    d = (j[:, None] - j[None, :]).astype(dtype) * (spacing_nm / sigma_nm)
    return jnp.where(jnp.abs(j[:, None] - j[None, :]) <= K, jnp.exp(-0.5 * d * d), 0.0)


def _program(scene: Scene, solver: AbstractTipSolver, spacing_nm, layout: Layout, plan: Plan, stroke_offsets=None):
    """The scan program (traced): per-stroke outputs and the deposits of every line, on the image's grid.

    ``stroke_offsets``: each stroke's start offset in grid nodes (int32, at most ``plan.max_offset``;
    traced, so that offsets do not select the program); default ``plan.node_offset``.

    With ``plan.carry_exposure`` the exposure e, e′ (units of σ/v) goes the deposit's way: a ring of the
    recent lines' own exposures, the weighted sum under a line's first stroke, the stroke before's under
    the next (mirrored for a backward stroke), and the lines' totals from frame to frame.
    """
    dtype = jnp.result_type(float)
    G = layout.n_nodes
    Gi = G + plan.max_offset
    K = plan.neighbours
    length = jnp.asarray(scene.length_over_sigma, dtype)
    dx = grid_spacing(length, G)
    Gamma, alpha = jnp.asarray(scene.Gamma, dtype), jnp.asarray(scene.alpha, dtype)
    tau = None if scene.indentation_tau_s is None else jnp.asarray(scene.tau_over_transit, dtype)
    carry_e = plan.carry_exposure
    record = scene.outputs.per_step
    w = _weights(jnp.asarray(spacing_nm, dtype), jnp.asarray(scene.sigma_nm, dtype), K, dtype)
    flat = scene.initial_surface is None
    if flat:
        W0 = None
        F0 = Fields(jnp.zeros(Gi, dtype), jnp.zeros(Gi, dtype))
    else:  # h₀ on the image's grid (G + max offset nodes at the line's spacing)
        W0, F0 = initial_surface_on_grid(scene, length + plan.max_offset * dx, Gi)
    E0 = None
    if carry_e:  # the scene's initial exposure under every line (fresh material without one)
        E0 = Fields(jnp.zeros(Gi, dtype), jnp.zeros(Gi, dtype)) if scene.initial_exposure is None else \
            initial_exposure_fields(scene, length + plan.max_offset * dx, Gi)
    if stroke_offsets is None:
        stroke_offsets = jnp.asarray(plan.node_offset, jnp.int32)
    xs = (jnp.arange(plan.n_strokes), jnp.asarray(plan.line, jnp.int32), jnp.asarray(plan.backward),
          jnp.asarray(plan.first), jnp.asarray(plan.last), stroke_offsets)
    total = plan.n_strokes * plan.frames

    def stroke(prior, frame, carry, x):
        (ring, base_acc, current), ecarry = carry
        index, m, backward, first, last, k = x
        if plan.progress:
            jax.debug.callback(_report, frame * plan.n_strokes + index, total)
        base_acc, base, start = _start_of(first, F0, base_acc, _weighted(prior and prior[0], ring, m, w, Gi, dtype),
                                          current, k, G, plan)
        run = _select(backward, mirror(start), start) if plan.any_backward else start
        erun = None
        if carry_e:
            ering, ebase_acc, ecurrent = ecarry
            eacc = _weighted(prior and prior[1], ering, m, w, Gi, dtype)
            ebase_acc, ebase, estart = _start_of(first, E0, ebase_acc, eacc, ecurrent, k, G, plan)
            erun = _select(backward, _mirror_exposure(estart), estart) if plan.any_backward else estart
        line = Line(Gamma=Gamma, alpha=alpha, length=length, scene=scene, record=record, tau=tau, initial=run,
                    initial_exposure=erun)
        raw = integrate(solver, line, layout)
        out = _select(backward, mirror(raw.fields), raw.fields) if plan.any_backward else raw.fields
        deposit = _sub(out, base)  # the line's own deposit so far (all its strokes), on its grid
        change = _add(base_acc, _embed(deposit, k, Gi))  # what every stroke so far changed along y_m
        W_as = potential(change, dx) if flat else W0 + potential(change, dx)
        dW_as = change.dW + F0.dW
        ring = _push(ring, deposit, last, k, plan)
        complete = (raw.support_end >= length * (1.0 - 1e-5)) & ~raw.slips.overflowed
        ys = {"deposit": deposit, "W": W_as, "dW": dW_as, "landing": raw.slips.landing, "count": raw.slips.count,
              "complete": complete}
        if tau is not None:  # the exposure along the line after the stroke, on its grid (units of σ/v)
            E = raw.exposure_fields
            ys["exposure"] = _select(backward, _mirror_exposure(E), E).dW if plan.any_backward else E.dW
        if carry_e:
            eout = _select(backward, _mirror_exposure(raw.exposure_fields), raw.exposure_fields) \
                if plan.any_backward else raw.exposure_fields
            own = _sub(eout, ebase)  # the line's own exposure so far
            ys["own_exposure"] = own
            ecarry = (_push(ering, own, last, k, plan), ebase_acc, eout)
        if record:
            ys["tip"], ys["support"] = raw.records.tip, raw.records.support
        return ((ring, base_acc, out), ecarry), ys

    def frame_scan(prior, frame):
        ring = Fields(jnp.zeros((K, Gi), dtype), jnp.zeros((K, Gi), dtype))
        carry = (ring, _zeros(Gi, dtype), _zeros(G, dtype))
        carry = (carry, carry if carry_e else None)
        body = functools.partial(stroke, prior, frame)
        body = jax.checkpoint(body) if plan.checkpoint else body
        _, ys = lax.scan(body, carry, xs)
        return ys

    last_stroke = np.flatnonzero(np.asarray(plan.last))  # the last stroke of each line, in line order
    offsets = stroke_offsets[last_stroke]

    def line_totals(d):
        return jax.vmap(lambda a, b, k: _embed(Fields(a, b), k, Gi))(d.dW[last_stroke], d.d2W[last_stroke], offsets)

    def line_deposits(ys):
        return line_totals(ys["deposit"]), (line_totals(ys["own_exposure"]) if carry_e else None)

    ys, T = _frames(frame_scan, line_deposits, plan, _band(plan.n_lines, K, spacing_nm, scene.sigma_nm, dtype), Gi,
                    dtype)
    return ys, T, W0, F0, dx, w


def _frames(frame_scan, line_deposits, plan: Plan, band, size: int, dtype):
    """Every frame's per-stroke outputs (stacked) and the lines' total deposits after the last frame.

    A frame after the first starts from what the frames before left: the lines' totals spread over
    the neighbours by ``band``, the deposit's and (carried) the exposure's alike.
    """
    if plan.frames == 1:
        ys = frame_scan(None, 0)
        T, _ = line_deposits(ys)
        return jax.tree_util.tree_map(lambda a: a[None], ys), T

    def spread(T):
        return None if T is None else Fields(band @ T.dW, band @ T.d2W)

    def frame(totals, f):
        T, TE = totals
        ys = frame_scan((spread(T), spread(TE)), f)
        dT, dTE = line_deposits(ys)
        return (_add(T, dT), None if TE is None else _add(TE, dTE)), ys

    frame = jax.checkpoint(frame) if plan.checkpoint else frame
    n = plan.n_lines
    T0 = Fields(jnp.zeros((n, size), dtype), jnp.zeros((n, size), dtype))
    (T, _), ys = lax.scan(frame, (T0, T0 if plan.carry_exposure else None), jnp.arange(plan.frames))
    return ys, T


def _pixels(W, dW, dx, n_pixels: int):
    """Heights at x = i·dx (i < n_pixels) from Ŵ and Ŵ′ on a grid starting at the grid origin (Hermite)."""
    x = jnp.arange(n_pixels) * dx
    origin = grid_origin(W.dtype)
    return jax.vmap(lambda xi: hermite(W, dW, origin, dx, xi)[0])(x)


def _image_of(scene: Scene, solver: AbstractTipSolver, spacing_nm, stroke_offsets, layout: Layout, plan: Plan):
    """One image's arrays (traced): the program, its pixels and every stroke's observables."""
    ys, T, W0, F0, dx, w = _program(scene, solver, spacing_nm, layout, plan, stroke_offsets)
    dtype = dx.dtype
    sigma, scale = scene.sigma_nm, scene.height_scale_nm
    n, K, G = plan.n_lines, plan.neighbours, layout.n_nodes
    length = jnp.asarray(scene.length_over_sigma, dtype)
    # the final surface along each line's axis: h₀ + Σ_j w(m − j) H_j over the lines within reach
    band = _band(n, K, spacing_nm, scene.sigma_nm, dtype)
    final = Fields(band @ T.dW, band @ T.d2W)
    W_final = jax.vmap(lambda f: potential(f, dx))(final)
    W_dep = jax.vmap(lambda f: potential(f, dx))(T)
    if W0 is not None:
        W_final = W_final + W0[None]
    dW_final = final.dW + F0.dW[None]
    pixels = jax.vmap(lambda a, b: _pixels(a, b, dx, plan.n_pixels))
    height = scale * pixels(W_final, dW_final)
    deposit = scale * pixels(W_dep, T.dW)
    last = np.flatnonzero(np.asarray(plan.last))
    W_as, dW_as = ys["W"][-1][last], ys["dW"][-1][last]  # each line's last stroke in the last frame
    as_scanned = scale * pixels(W_as, dW_as)

    # per stroke (all frames, in order): the surface along the line's own grid and the simulator's observables
    flat_ys = jax.tree_util.tree_map(lambda a: a.reshape((-1,) + a.shape[2:]), ys)
    k_all = jnp.tile(stroke_offsets, plan.frames)
    back_all = jnp.tile(jnp.asarray(plan.backward), plan.frames)
    profile = scale * jax.vmap(lambda W, k: lax.dynamic_slice_in_dim(W, k, G))(flat_ys["W"], k_all)
    xi = grid_origin(dtype) + jnp.arange(G) * dx
    record = scene.outputs.per_step

    def stroke_observables(h, landing, count, tip, support):
        force = support_nm = None
        if record:
            force = scene.force_scale_nN * (support - tip) if scene.outputs.lateral_force else None
            support_nm = support * sigma
        sim = Simulation(scene=scene, x_nm=xi * sigma, height_nm=h, slips=SlipLog(landing, count),
                         support_nm=support_nm, lateral_force_nN=force)
        return observables(sim)

    tips = flat_ys.get("tip", jnp.zeros(flat_ys["count"].shape))
    supports = flat_ys.get("support", jnp.zeros(flat_ys["count"].shape))
    obs = jax.vmap(stroke_observables)(profile, flat_ys["landing"], flat_ys["count"], tips, supports)
    # slips in the image's frame: a backward stroke's own ξ runs from the line's end
    logged = jnp.arange(flat_ys["landing"].shape[1])[None] < flat_ys["count"][:, None]
    own = flat_ys["landing"]
    lab = jnp.where(back_all[:, None], length - own, own) + k_all[:, None] * dx
    landing_nm = jnp.where(logged, lab * sigma, jnp.nan)
    force = support_lab = None
    if record:
        s = flat_ys["support"]
        support_lab = (jnp.where(back_all[:, None], length - s, s) + k_all[:, None] * dx) * sigma
        if scene.outputs.lateral_force:
            force = scene.force_scale_nN * (s - flat_ys["tip"])
    exposure_s = None
    if "exposure" in flat_ys:
        exposure_s = flat_ys["exposure"] * (sigma / (scene.v_um_s * 1e3))
    return dict(height=height, as_scanned=as_scanned, deposit=deposit, x=jnp.arange(plan.n_pixels) * dx * sigma,
                pixel=dx * sigma, x_line=xi * sigma, obs=obs, landing=landing_nm, profile=profile,
                complete=flat_ys["complete"], force=force, support=support_lab, exposure=exposure_s)


_image_jit = jax.jit(_image_of, static_argnames=("layout", "plan"))


def _image(scene: Scene, solver: AbstractTipSolver, spacing_nm, layout: Layout, plan: Plan):
    """One image's arrays: the compiled program of ``plan`` less its offsets, the offsets as an argument."""
    return _image_jit(scene, solver, spacing_nm, jnp.asarray(plan.node_offset, jnp.int32), layout,
                      plan.without_offsets())


def _strokes(plan: Plan, out: dict) -> Strokes:
    """Every stroke's record (all frames, in order) from the plan and the compiled program's outputs."""
    return Strokes(
        line=np.tile(np.asarray(plan.line), plan.frames),
        frame=np.repeat(np.arange(plan.frames), plan.n_strokes),
        backward=np.tile(np.asarray(plan.backward), plan.frames),
        observables=out["obs"], landing_nm=out["landing"], profile_nm=out["profile"], complete=out["complete"],
        lateral_force_nN=out["force"], support_nm=out["support"], exposure_s=out["exposure"],
    )


@arg.accepts(
    "rippljax.raster", scene=SCENE, n_lines=arg.Whole(1), spacing_nm=arg.Number(0.0, math.inf, lo_open=True, unit="nm"),
    pattern=arg.Choice(PATTERNS), retrace=arg.Flag(), passes=arg.Whole(1), frames=arg.Whole(1),
    offsets_nm=arg.Number(unit="nm", optional=True, array=True), solver=arg.SOLVER, layout=arg.LAYOUT,
    neighbours=arg.Whole(0, optional=True), exposure=arg.Choice(EXPOSURES), progress=arg.Flag(), throw=arg.Flag(),
)
def raster(scene: Scene, n_lines: int, spacing_nm, *, pattern: str = "raster", retrace: bool = False,
           passes: int = 1, frames: int = 1, offsets_nm=None, solver: AbstractTipSolver | None = None,
           layout: Layout | None = None, neighbours: int | None = None, exposure: str = "reset",
           progress: bool = False, throw: bool = True) -> RasterImage:
    """Simulate an image of ``n_lines`` parallel lines ``spacing_nm`` apart (see the module notes).

    Arguments:
        scene: every line's scene (:func:`rippljax.make_scene`); its
            ``initial_surface``, if any, is h₀(x) under every line.
        n_lines: the lines, scanned in order (line m at y = m·Δy).
        spacing_nm: Δy (nm); a leaf, differentiable.
        pattern: ``"raster"`` (every line forwards) or ``"zigzag"`` (odd lines backwards).
        retrace: each line also ploughed back, in the opposite direction, at once.
        passes: strokes (trace, or trace and retrace) per line before the next line.
        frames: the whole image scanned this many times, each from the surface the last left.
        offsets_nm: each line's start along x (nm; e.g. random jitter), rounded to the grid.
        solver, layout: as for :func:`rippljax.simulate`.
        neighbours: K, the earlier lines a line feels (default ⌊6σ/Δy⌋; give it when Δy or σ is traced).
        exposure: the viscoplastic exposure between strokes (a scene with ``indentation_tau_s``):
            ``"reset"`` (the default: every stroke starts on fresh material, the scene's
            ``initial_exposure`` unused) or ``"carried"`` (a stroke starts from the exposure the stroke
            before on its line ended with, mirrored for a backward one, and a line's first stroke from the
            scene's ``initial_exposure`` plus Σ_j w(m − j)·E_j, the earlier lines' own exposures with the
            deposit's transverse weights). Without τ both are the same program.
        progress: report each stroke on stderr.
        throw: raise when a stroke ended short (as :func:`rippljax.simulate`).

    Returns:
        A :class:`RasterImage`; ``.observables()`` gives the image observables.
    """
    solver = SmoothTracker() if solver is None else solver
    if not isinstance(exposure, str) or exposure not in EXPOSURES:
        raise ValueError(f"exposure: expected one of {EXPOSURES}, got {exposure!r}")
    validate_scene(scene)
    solver.validate(scene)
    L = None
    if layout is None:
        L = concrete_length_over_sigma(scene)
        layout = layout_for(L, solver)
    plan, used = plan_scan(scene, layout, n_lines, spacing_nm, pattern=pattern, retrace=retrace, passes=passes,
                           frames=frames, offsets_nm=offsets_nm, neighbours=neighbours, progress=progress,
                           length_over_sigma=L, exposure=exposure)
    out = _image(scene, solver, jnp.asarray(spacing_nm, jnp.result_type(float)), layout, plan)
    complete = jnp.all(out["complete"])
    if throw:
        try:
            ok = bool(complete)
        except jax.errors.ConcretizationTypeError:
            ok = True
        if not ok:
            bad = int(np.argmin(np.asarray(out["complete"])))
            raise ValueError(f"length_um: {ended_short_message(f'stroke {bad} of the image')}")
    strokes = _strokes(plan, out)
    return RasterImage(
        height_nm=out["height"], as_scanned_nm=out["as_scanned"], deposit_nm=out["deposit"], x_nm=out["x"] + used.min(),
        y_nm=jnp.arange(plan.n_lines) * spacing_nm, pixel_nm=out["pixel"], spacing_nm=spacing_nm,
        x_line_nm=out["x_line"], offsets_nm=used, strokes=strokes, complete=complete, scene=scene, pattern=pattern,
        retrace=bool(retrace), passes=int(passes), frames=int(frames),
    )


def _per_member(name, value, ndim_one):
    """``value`` as a list of per-member values: ``[value]`` when it is one shared by every member (ndim
    ``ndim_one - 1``), its rows when it has one per member (a list, tuple or array of ndim ``ndim_one``)."""
    if isinstance(value, (list, tuple)) and ndim_one == 1:
        return list(value)
    ndim = np.ndim(value)
    if ndim == ndim_one - 1:
        return [value]
    if ndim != ndim_one:
        raise ValueError(f"{name}: expected one shared by every member or one per member (ndim {ndim_one - 1} or "
                         f"{ndim_one}), got shape {np.shape(value)}")
    return [value[i] for i in range(np.shape(value)[0])]


def _members(scenes, spacing_nm, offsets_nm):
    """Each member's (scene, spacing, offsets), shared ones repeated; ValueError naming a mismatch."""
    scene_list = [scenes] if isinstance(scenes, Scene) else list(scenes) if isinstance(scenes, (list, tuple)) else None
    if not scene_list or not all(isinstance(s, Scene) for s in scene_list):
        raise ValueError(f"scenes: expected a Scene or a non-empty sequence of Scenes, got {type(scenes).__name__}")
    spacings = _per_member("spacing_nm", spacing_nm, 1)
    try:
        offsets = [None] if offsets_nm is None else _per_member("offsets_nm", np.asarray(offsets_nm, np.float64), 2)
    except (TypeError, ValueError, jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError) as e:
        if str(e).startswith("offsets_nm"):
            raise
        raise ValueError("offsets_nm: expected concrete numbers (nm): one offset per line, shared or one row per "
                         "member") from None
    given = {"scenes": len(scene_list), "spacing_nm": len(spacings), "offsets_nm": len(offsets)}
    size = max(given.values())
    for name, count in given.items():
        if count not in (1, size):
            others = ", ".join(f"{n} {c}" for n, c in given.items() if c not in (1, count))
            raise ValueError(f"{name}: gives {count} members where {others} give another number; "
                             "give one per member, or one shared by all")
    return [(scene_list[i % len(scene_list)], spacings[i % len(spacings)], offsets[i % len(offsets)])
            for i in range(size)]


def _stack_scenes(scenes):
    """The members' scenes as one Scene whose leaves have a leading axis B; ValueError if they differ in kind."""
    first = jax.tree_util.tree_structure(scenes[0])
    for i, s in enumerate(scenes):
        if jax.tree_util.tree_structure(s) != first:
            raise ValueError(f"scenes: member {i} differs from member 0 in kind (pile-up law, outputs, or which of "
                             "τ, initial surface, initial exposure it has); a batch shares one program")
    try:
        return jax.tree_util.tree_map(lambda *leaves: jnp.stack([jnp.asarray(x) for x in leaves]), *scenes)
    except (TypeError, ValueError):
        raise ValueError("scenes: the members' initial surfaces or exposures must be sampled on grids of one "
                         "size") from None


@functools.partial(jax.jit, static_argnames=("layout", "plan", "scene_axis"))
def _images(scenes: Scene, solver: AbstractTipSolver, spacing_nm, stroke_offsets, layout: Layout, plan: Plan,
            scene_axis):
    """Every member's image arrays: :func:`_image_of` under ``vmap`` over scenes (``scene_axis`` 0: one per
    member, stacked; None: one shared), spacings and offsets, with each member's line positions (``y``)."""
    def one(scene, dy, k):
        return _image_of(scene, solver, dy, k, layout, plan) | {"y": jnp.arange(plan.n_lines) * dy}

    return jax.vmap(one, in_axes=(scene_axis, 0, 0))(scenes, spacing_nm, stroke_offsets)


@arg.accepts(
    "rippljax.raster_batch", scenes=arg.Instance(("rippljax.model.scene:Scene", "builtins:list", "builtins:tuple")),
    n_lines=arg.Whole(1), spacing_nm=arg.Number(0.0, math.inf, lo_open=True, unit="nm", array=True),
    offsets_nm=arg.Number(unit="nm", optional=True, array=True), pattern=arg.Choice(PATTERNS), retrace=arg.Flag(),
    passes=arg.Whole(1), frames=arg.Whole(1), solver=arg.SOLVER, layout=arg.LAYOUT,
    neighbours=arg.Whole(0, optional=True), exposure=arg.Choice(EXPOSURES), throw=arg.Flag(),
)
def raster_batch(scenes, n_lines: int, spacing_nm, *, offsets_nm=None, pattern: str = "raster",
                 retrace: bool = False, passes: int = 1, frames: int = 1, solver: AbstractTipSolver | None = None,
                 layout: Layout | None = None, neighbours: int | None = None, exposure: str = "reset",
                 throw: bool = True) -> RasterBatch:
    """B images of ``n_lines`` lines as one compiled, ``vmap``-ed program (an ensemble, a stencil of scenes).

    Each member is the image :func:`raster` gives for that member alone (the same
    arguments otherwise). What varies across members is traced: the scenes'
    numbers, the spacing and the start offsets; what fixes the shapes is shared.

    Arguments:
        scenes: a :class:`Scene` shared by every member, or one per member; they
            share σ, the line length, the pile-up law and which of τ, an initial
            surface, an initial exposure they have.
        n_lines, pattern, retrace, passes, frames, solver, layout, exposure: as for
            :func:`raster`, shared.
        spacing_nm: Δy (nm), shared or one per member (then pass ``neighbours``:
            the ring of neighbouring lines is one size for the batch).
        offsets_nm: None (every line at x = 0), one offset per line shared by the
            members, or a (B, n_lines) array: each member's lines' starts (nm).
        neighbours: K, as for :func:`raster`.
        throw: raise when a stroke of a member ended short.

    Returns:
        A :class:`RasterBatch`; ``.observables()`` gives each member's image observables.
    """
    solver = SmoothTracker() if solver is None else solver
    if not isinstance(exposure, str) or exposure not in EXPOSURES:
        raise ValueError(f"exposure: expected one of {EXPOSURES}, got {exposure!r}")
    members = _members(scenes, spacing_nm, offsets_nm)
    distinct = list({id(scene): scene for scene, *_ in members}.values())
    for scene in distinct:
        validate_scene(scene)
        solver.validate(scene)
    L = None
    if layout is None:
        L = concrete_length_over_sigma(members[0][0])
        layout = layout_for(L, solver)
    plans, used = [], []
    for i, (scene, dy, off) in enumerate(members):
        if _concrete_float(scene.sigma_nm, "sigma_nm") != _concrete_float(members[0][0].sigma_nm, "sigma_nm") or \
                _concrete_float(scene.length_um, "length_um") != _concrete_float(members[0][0].length_um, "length_um"):
            raise ValueError(f"sigma_nm/length_um: member {i} has another σ or line length than member 0; they set "
                             "the pixel grid, which the members share")
        plan, offsets = plan_scan(scene, layout, n_lines, dy, pattern=pattern, retrace=retrace, passes=passes,
                                  frames=frames, offsets_nm=off, neighbours=neighbours, length_over_sigma=L,
                                  exposure=exposure)
        plans.append(plan)
        used.append(offsets)
    widest = max(plans, key=lambda p: p.max_offset).without_offsets()
    for i, plan in enumerate(plans):
        if plan.without_offsets()._replace(max_offset=0, n_pixels=0) != widest._replace(max_offset=0, n_pixels=0):
            raise ValueError(f"neighbours: member {i}'s spacing gives {plan.neighbours} neighbouring lines, member "
                             f"0's {plans[0].neighbours}; with spacings that differ pass neighbours")
    dtype = jnp.result_type(float)
    try:
        spacings = jnp.asarray(np.asarray([float(dy) for _, dy, _ in members]), dtype)
    except (TypeError, jax.errors.ConcretizationTypeError, jax.errors.TracerArrayConversionError):
        spacings = jnp.stack([jnp.asarray(dy, dtype) for _, dy, _ in members])
    stroke_offsets = jnp.asarray(np.stack([p.node_offset for p in plans]), jnp.int32)
    shared = len(distinct) == 1
    out = _images(distinct[0] if shared else _stack_scenes([m[0] for m in members]), solver, spacings,
                  stroke_offsets, layout, widest, None if shared else 0)
    complete = jnp.all(out["complete"], axis=1)
    if throw:
        try:
            short = ~np.asarray(complete)
        except jax.errors.ConcretizationTypeError:
            short = np.zeros(len(members), bool)
        if short.any():
            i = int(np.argmax(short))
            bad = int(np.argmin(np.asarray(out["complete"][i])))
            raise ValueError(f"length_um: {ended_short_message(f'stroke {bad} of member {i} of the batch')}")
    strokes = _strokes(widest, out)
    return RasterBatch(
        height_nm=out["height"], as_scanned_nm=out["as_scanned"], deposit_nm=out["deposit"],
        x_nm=out["x"] + np.asarray([u.min() for u in used])[:, None], y_nm=out["y"], pixel_nm=out["pixel"],
        spacing_nm=tuple(dy for _, dy, _ in members), x_line_nm=out["x_line"], offsets_nm=np.stack(used),
        n_pixels=np.asarray([p.n_pixels for p in plans]), strokes=strokes, complete=complete,
        scenes=tuple(m[0] for m in members), pattern=pattern, retrace=bool(retrace), passes=int(passes),
        frames=int(frames),
    )


@arg.accepts(
    "rippljax.raster_ensemble", scene=SCENE, n_lines=arg.Whole(1),
    spacing_nm=arg.Number(0.0, math.inf, lo_open=True, unit="nm"), n_members=arg.Whole(1),
    jitter_nm=arg.Number(0.0, math.inf, unit="nm"), seed=arg.Whole(0),
)
def raster_ensemble(scene: Scene, n_lines: int, spacing_nm, n_members: int, *, jitter_nm, seed: int = 0,
                    **options) -> RasterBatch:
    """An ensemble of ``n_members`` images of one scene whose lines start at random offsets: :func:`raster_batch`.

    Member i's offsets are row i of ``numpy.random.default_rng(seed).uniform(−jitter_nm, jitter_nm,
    (n_members, n_lines))`` (nm, rounded to the grid), so member 0 is the image ``rippljax raster
    --jitter-nm J --seed S`` simulates. Where the raster is chaotic (docs/sections/raster.md, the
    determinism map) the image observables are a distribution over such offsets, and the ensemble
    samples it. ``options``: the other arguments of :func:`raster_batch`.
    """
    if isinstance(n_members, bool) or not isinstance(n_members, (int, np.integer)) or n_members < 1:
        raise ValueError(f"n_members: expected a whole number of members >= 1, got {n_members!r}")
    jitter = _concrete_float(jitter_nm, "jitter_nm")
    if jitter is None or not (math.isfinite(jitter) and jitter >= 0):
        raise ValueError(f"jitter_nm: expected a finite number of nm >= 0, got {jitter_nm!r}")
    if isinstance(n_lines, bool) or not isinstance(n_lines, (int, np.integer)) or n_lines < 1:
        raise ValueError(f"n_lines: expected a whole number of lines >= 1, got {n_lines!r}")
    offsets = np.random.default_rng(seed).uniform(-jitter, jitter, (int(n_members), int(n_lines)))
    return raster_batch(scene, n_lines, spacing_nm, offsets_nm=offsets, **options)


@arg.accepts("rippljax.passes", scene=SCENE, n_passes=arg.Whole(1), retrace=arg.Flag(), solver=arg.SOLVER,
             layout=arg.LAYOUT, exposure=arg.Choice(EXPOSURES), throw=arg.Flag())
def passes(scene: Scene, n_passes: int, *, retrace: bool = False, solver: AbstractTipSolver | None = None,
           layout: Layout | None = None, exposure: str = "reset", throw: bool = True) -> Passes:
    """``n_passes`` passes over one line, each from the surface the last left (the solver's fields, exactly).

    Trace only (``retrace=False``: the tip returns lifted and ploughs +x again) or
    trace and retrace (each pass ploughs +x, then −x). The first stroke is
    :func:`rippljax.simulate` of the scene; a backward stroke over a flat surface
    is the mirrored trace. ``exposure`` as for :func:`raster`: ``"carried"`` starts
    each stroke from the exposure the last ended with (a viscoplastic scene only).
    """
    image = raster(scene, 1, 1.0, retrace=retrace, passes=n_passes, solver=solver, layout=layout,
                   exposure=exposure, throw=throw)
    st = image.strokes
    per_pass = 2 if retrace else 1
    return Passes(pass_index=np.arange(st.line.size) // per_pass, backward=st.backward, x_nm=image.x_line_nm,
                  profile_nm=st.profile_nm, observables=st.observables, landing_nm=st.landing_nm,
                  complete=st.complete, scene=scene, retrace=bool(retrace), exposure_s=st.exposure_s)
