"""A dynamic tip: overdamped (damping γ) or inertial (mass m and γ), integrated with diffrax.

The quasi-static trackers put the tip in its local minimum at every instant and
let it jump when that minimum vanishes. Here the tip obeys its equation of motion

    m ẍ0 + γ ẋ0 = -∂U/∂x0,   U = U_int + ½ k (x0 - v t)².

In the dimensionless form of docs/model.md section 2 (ξ = x/σ, s = vt/σ,
Ũ = U/(kσ²), so ∂U/∂x0 = kσ ∂Ũ/∂ξ, ẋ0 = v ξ', ẍ0 = (v²/σ) ξ'', ' = d/ds):

    μ ξ'' + ε ξ' = s - φ(ξ),   φ(ξ) = ξ + Ũ_int'(ξ),
    ε = γ v / (k σ)     (the damping time γ/k in units of the support's transit time σ/v),
    μ = m v² / (k σ²)   (the squared ratio of the tip's period √(m/k) to σ/v).

The overdamped tip (``mass_kg=None``, μ = 0) is ξ' = (s - φ(ξ))/ε; as ε → 0 it
becomes the quasi-static tracker (ξ rides φ(ξ) = s and slips at the fold). On a
flat surface (Γ = 0, φ = ξ) the steady state is ξ = s - ε exactly: the spring
force kσε balances the drag γv. The surface still grows as dŨ_int/ds = Γ S(ξ - ξ0(s)).

Scheme. The surface is the solvers' field representation (Ŵ', Ŵ'' on the grid,
the tip's force from their C¹ Hermite interpolant, deposits by the kernel's
analytic derivatives in a window around the tip). ``lax.scan`` runs over support
steps Δs in checkpointed chunks; within each step diffrax integrates the tip
(Tsit5 with a PID controller by default; Kvaerno5 in float64 for very small ε,
where the ODE is stiff with rate φ'/ε), with the fields growing linearly in the step by the deposit at the
step's start position (an O(Δs·Δξ) approximation of the true in-step growth).
The step's deposit is split over ``deposits_per_step`` points along the tip's
actual path (midpoints in s, read from diffrax's dense output), so a slip
deposits where the tip actually is during it.

Slips. A dynamic tip does not jump; it runs. A *slip* is an excursion in which
the tip moves faster than ``slip_speed`` times the support and that carries it
more than ``MIN_SLIP`` (1σ, as for the trackers) beyond the furthest point it had
reached before (so an inertial tip ringing over old ground does not count); its
landing point is where the speed falls back through ``slip_speed``
(interpolated between diffrax's dense-output samples, 2 per deposit point). The
landing points feed the same slip statistics as the trackers, so
:func:`rippljax.observables` gives λ, A, n_slips and ``rippled`` unchanged.
The landing point sits ≈ slip_speed·ε/φ' short of the well's bottom; λ, a
spacing, does not see that offset.

It is a :class:`~rippljax.solvers.base.AbstractTipSolver` like the trackers: the
same fields, window, deposit kernel, slip log and integrate loop. Use it as the
solver of :func:`rippljax.simulate`::

    sim = rj.simulate(scene, rj.DynamicTip(gamma_N_s_m=1e-4))            # overdamped
    sim = rj.simulate(scene, rj.DynamicTip(gamma_N_s_m=1e-4, mass_kg=1e-9))

``gamma_N_s_m`` and ``mass_kg`` are pytree leaves (``jax.grad`` and ``vmap``
apply); whether there is a mass, the resolution and the ODE solver are static.
"""

from __future__ import annotations

import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

from ..model.kernel import KERNEL_REACH, kernel_d1_d2
from ..model.scene import Scene
from . import field, slips
from .base import AbstractTipSolver, Line, StepRecord
from .field import Fields
from .hermite import hermite
from .layout import Layout, line_layout, whole_chunks
from .slips import MIN_SLIP

#: Window (σ) around the step's start position: behind it the kernel's reach plus
#: room for a tip that swings back; ahead of it the reach plus room for a slip
#: (past the window the surface is untouched, so the force there is the spring's alone).
WINDOW_BEHIND = KERNEL_REACH + 1.0
WINDOW_AHEAD = KERNEL_REACH + 1.5
#: Deposit window (σ) around each deposit point.
DEPOSIT_REACH = KERNEL_REACH + 0.5

ODE_SOLVERS = ("kvaerno5", "tsit5")
#: The dimensionless damping ε = γv/(kσ) and inertia μ = m v²/(kσ²) accepted
#: (docs/sections/dynamic.md): toward ε = 1e-3 (tested) the ODE turns stiff, its cost grows as 1/ε and
#: diffrax's step budget per support step runs out; below μ = 1e-6 the tip is the overdamped
#: one (μ = 1e-5 matches it to 0.1 %) and a stiff ODE; above ε = 100 or μ = 1 it lags or
#: rings over tens of σ, far from any measured tip.
EPSILON_RANGE = (5e-4, 1e2)
MU_RANGE = (1e-6, 1.0)
#: The inertial tip's velocity relaxes at the rate ε/μ per unit s, which Tsit5 must resolve:
#: Δs·ε/μ support-step units of it per step. Measured (figure 3(a), Δs σ/50, 256 ODE steps
#: allowed per support step): 200 and 500 run, 2000 ran out of steps.
MAX_STIFFNESS = 500.0


class DynamicState(eqx.Module):
    """The dynamic tip's state between support steps.

    fields: Ŵ′, Ŵ″ over the grid; slips: the slip log; steps: support steps
    taken; tip, speed: ξ and dξ/ds at the step's start; in_slip, slip_start,
    reach: the excursion being watched (see the module docstring); dt:
    diffrax's first trial step for the next support step.
    """

    fields: Fields
    slips: slips.SlipLog
    steps: jax.Array
    tip: jax.Array
    speed: jax.Array
    in_slip: jax.Array
    slip_start: jax.Array
    reach: jax.Array
    dt: jax.Array


class DynamicTip(AbstractTipSolver):
    """A damped tip, optionally with mass, instead of the quasi-static one (see the module docstring).

    gamma_N_s_m: damping γ (N·s/m), > 0; ε = γv/(kσ). mass_kg: effective mass m
    (kg), > 0, or ``None`` for the overdamped tip (m = 0); μ = m v²/(kσ²).
    support_step, grid_step: Δs and the grid spacing (σ). deposits_per_step:
    points along the tip's path over which each step's deposit is split.
    rtol, atol: diffrax's PID tolerances on the tip's displacement within a step (σ)
    (and its speed, in units of v, for the inertial tip). ode_solver: "tsit5"
    (explicit; its step shrinks to ~3ε/φ' where the ODE is stiff, fine for ε ≳ 1e-4)
    or "kvaerno5" (implicit, L-stable, for smaller ε; float64 only).
    max_ode_steps: per support step (diffrax raises if exceeded). slip_speed:
    tip speed, in units of v, above which the tip is slipping.
    """

    gamma_N_s_m: float | jax.Array
    mass_kg: float | jax.Array | None = None
    support_step: float = eqx.field(static=True, default=0.02)
    grid_step: float = eqx.field(static=True, default=0.04)
    deposits_per_step: int = eqx.field(static=True, default=4)
    rtol: float = eqx.field(static=True, default=1e-4)
    atol: float = eqx.field(static=True, default=1e-5)
    ode_solver: str = eqx.field(static=True, default="tsit5")
    max_ode_steps: int = eqx.field(static=True, default=256)
    slip_speed: float = eqx.field(static=True, default=3.0)

    @classmethod
    def from_numbers(cls, scene: Scene, epsilon, mu=None, **options) -> "DynamicTip":
        """The tip with dimensionless damping ε = γv/(kσ) (and μ = m v²/(kσ²)) in ``scene``."""
        k, sigma_m, v_m_s = scene.k_N_m, scene.sigma_nm * 1e-9, scene.v_um_s * 1e-6
        gamma = epsilon * k * sigma_m / v_m_s
        mass = None if mu is None else mu * k * sigma_m**2 / v_m_s**2
        return cls(gamma_N_s_m=gamma, mass_kg=mass, **options)

    def epsilon(self, scene: Scene):
        """ε = γ v / (k σ): the damping time γ/k over the transit time σ/v."""
        return self.gamma_N_s_m * (scene.v_um_s * 1e-6) / (scene.k_N_m * scene.sigma_nm * 1e-9)

    def mu(self, scene: Scene):
        """μ = m v² / (k σ²), 0 for the overdamped tip."""
        if self.mass_kg is None:
            return 0.0
        return self.mass_kg * (scene.v_um_s * 1e-6) ** 2 / (scene.k_N_m * (scene.sigma_nm * 1e-9) ** 2)

    def layout(self, length_over_sigma: float) -> Layout:
        L = float(length_over_sigma)
        n_steps = whole_chunks(math.ceil(L / self.support_step))
        return line_layout(L, self.grid_step, WINDOW_BEHIND, WINDOW_AHEAD, n_steps, n_steps)

    def init(self, line: Line, layout: Layout) -> DynamicState:
        if line.tau is not None:
            raise ValueError("indentation_tau_s: the dynamic tip has no viscoplastic rate; use a tracker "
                             "(SmoothTracker or QuasistaticTracker) for a scene with τ")
        dtype = line.length.dtype
        zero = jnp.zeros((), dtype)
        fields = field.zeros(layout.n_nodes, dtype) if line.initial is None else line.initial
        return DynamicState(
            fields=fields, slips=slips.empty(layout.n_slip_slots, dtype),
            steps=jnp.zeros((), jnp.int32), tip=zero, speed=zero, in_slip=jnp.zeros((), bool), slip_start=zero,
            reach=zero, dt=line.length / layout.n_steps / 4,
        )

    def support(self, line, layout, state):
        return state.steps.astype(line.length.dtype) * (line.length / layout.n_steps)

    def fields(self, state):
        return state.fields

    def slips(self, state):
        return state.slips

    def step(self, line: Line, layout: Layout, state: DynamicState):
        return _step(self, line, layout, state)

    def validate(self, scene: Scene | None = None) -> None:
        """ValueError naming the first bad parameter (concrete values only; traced ones pass).

        With ``scene``, also the dimensionless ε and μ it gives and the inertial tip's stiffness.
        """
        checks = [("gamma_N_s_m", self.gamma_N_s_m)]
        if self.mass_kg is not None:
            checks.append(("mass_kg", self.mass_kg))
        for name, value in checks:
            try:
                value = float(jnp.asarray(value))
            except (jax.errors.ConcretizationTypeError, TypeError):
                continue
            if not math.isfinite(value) or value <= 0:
                hint = " (use mass_kg=None for the overdamped tip)" if name == "mass_kg" else ""
                raise ValueError(f"{name}: must be a finite positive number, got {value}{hint}")
        for name, value, low, high in [
            ("support_step", self.support_step, 0.0, 0.1),
            ("grid_step", self.grid_step, 0.0, 0.2),
            ("rtol", self.rtol, 0.0, 0.1),
            ("atol", self.atol, 0.0, 0.1),
            ("slip_speed", self.slip_speed, 1.0, math.inf),
        ]:
            if not (low < value <= high):
                raise ValueError(f"{name}: must be in ({low}, {high}], got {value}")
        if int(self.deposits_per_step) < 1:
            raise ValueError(f"deposits_per_step: must be at least 1, got {self.deposits_per_step}")
        if int(self.max_ode_steps) < 4:
            raise ValueError(f"max_ode_steps: must be at least 4, got {self.max_ode_steps}")
        if self.ode_solver not in ODE_SOLVERS:
            raise ValueError(f"ode_solver: expected one of {ODE_SOLVERS}, got {self.ode_solver!r}")
        if self.ode_solver == "kvaerno5" and jnp.result_type(float) != jnp.float64:
            # measured: in float32 its Newton iterations miss the tolerances and every
            # other step is rejected (50 000 rejections on a 40σ line at ε = 0.01)
            raise ValueError("ode_solver: 'kvaerno5' needs float64 (jax_enable_x64); use 'tsit5' in float32")
        if scene is not None:
            self._validate_numbers(scene)

    def _validate_numbers(self, scene: Scene) -> None:
        try:
            epsilon = float(self.epsilon(scene))
            mu = None if self.mass_kg is None else float(self.mu(scene))
        except (jax.errors.ConcretizationTypeError, TypeError):
            return
        if not math.isfinite(epsilon):
            return  # the scene's own checks name the parameter
        lo, hi = EPSILON_RANGE
        if not lo <= epsilon <= hi:
            k, sigma, v = float(scene.k_N_m), float(scene.sigma_nm), float(scene.v_um_s)
            raise ValueError(f"gamma_N_s_m: ε = γv/(kσ) = {epsilon:.3g} lies outside [{lo:g}, {hi:g}] "
                             f"(γ from {lo * k * sigma / (v * 1e3):.3g} to {hi * k * sigma / (v * 1e3):.3g} N·s/m here)")
        if mu is not None:
            lo, hi = MU_RANGE
            if not lo <= mu <= hi:
                raise ValueError(f"mass_kg: μ = m v²/(kσ²) = {mu:.3g} lies outside [{lo:g}, {hi:g}]"
                                 + (" (leave the mass out for the overdamped tip)" if mu < lo else ""))
            if self.support_step * epsilon / mu > MAX_STIFFNESS:
                raise ValueError(f"mass_kg: the tip's velocity relaxes {epsilon / mu:.3g} times per σ of support "
                                 f"(ε/μ = {epsilon:.3g}/{mu:.3g}), too stiff for a support step of "
                                 f"{self.support_step:.3g}σ (at most {MAX_STIFFNESS:g} per step); use a larger mass, "
                                 "a smaller damping or a smaller support step")


def _ode_solver(name):
    return diffrax.Kvaerno5() if name == "kvaerno5" else diffrax.Tsit5()


def _step(tip_model: DynamicTip, line: Line, layout: Layout, c: DynamicState):
    """One support step: diffrax integrates the tip over it, its path deposits, slips are watched."""
    sg = lax.stop_gradient
    dtype = line.length.dtype
    Gamma, alpha = line.Gamma, line.alpha
    eps = jnp.asarray(tip_model.epsilon(line.scene), dtype)
    inertial = tip_model.mass_kg is not None
    mu = jnp.asarray(tip_model.mu(line.scene), dtype)
    G, Wn, n_behind = layout.n_nodes, layout.n_window, layout.n_behind
    ds = line.length / layout.n_steps
    x0 = field.grid_origin(dtype)
    dx = field.grid_spacing(line.length, G)
    d_behind = math.ceil(DEPOSIT_REACH / tip_model.grid_step)
    Dn = min(G, 2 * d_behind + 1)
    didx = jnp.arange(Dn)
    K = tip_model.deposits_per_step
    threshold = jnp.asarray(tip_model.slip_speed, dtype)
    # local time t = s - s0 in (0, Δs]: 2K samples; the odd ones (midpoints of K sub-intervals)
    # are the deposit points, all of them are read for slips; the last is the step's end
    t_save = jnp.arange(1, 2 * K + 1, dtype=dtype) / (2 * K) * ds
    dt_sample = ds / (2 * K)

    def window(position, behind, size):
        a = field.window_start(0, position - x0, dx, behind, G, size)
        return a, x0 + a.astype(dtype) * dx

    s0 = c.steps.astype(dtype) * ds
    tip0 = c.tip
    a, xa = window(sg(tip0), n_behind, Wn)
    Pw = Gamma * lax.dynamic_slice(c.fields.dW, (a,), (Wn,))
    Qw = Gamma * lax.dynamic_slice(c.fields.d2W, (a,), (Wn,))
    # coordinates relative to the step's start position (float32 keeps its digits)
    args = dict(P=Pw, Q=Qw, origin=xa - tip0, span=(Wn - 1) * dx, dx=dx, gap=s0 - tip0,
                Gamma=Gamma, alpha=alpha, eps=eps, mu=mu)
    y0 = (jnp.zeros((), dtype), c.speed) if inertial else jnp.zeros((), dtype)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_vector_field_inertial if inertial else _vector_field), _ode_solver(tip_model.ode_solver),
        0.0, ds, sg(c.dt), y0, args, saveat=diffrax.SaveAt(ts=t_save),
        stepsize_controller=diffrax.PIDController(rtol=tip_model.rtol, atol=tip_model.atol),
        max_steps=tip_model.max_ode_steps,
    )
    ys = sol.ys[0] if inertial else sol.ys
    tip1 = tip0 + ys[-1]
    speeds = sol.ys[1] if inertial else jax.vmap(lambda t, y: _vector_field(t, y, args))(t_save, ys)
    accepted = sol.stats["num_accepted_steps"]

    # deposits along the path: Δs/K at each midpoint position
    dW, d2W = c.fields.dW, c.fields.d2W
    for j in range(K):
        xj = tip0 + ys[2 * j]
        b, xb = window(sg(xj), d_behind, Dn)
        S1, S2 = kernel_d1_d2(xb + didx * dx - xj, alpha)
        dW = lax.dynamic_update_slice(dW, lax.dynamic_slice(dW, (b,), (Dn,)) + (ds / K) * S1, (b,))
        d2W = lax.dynamic_update_slice(d2W, lax.dynamic_slice(d2W, (b,), (Dn,)) + (ds / K) * S2, (b,))

    # slips, sample by sample: an interval is fast if the tip's speed at its end, or its
    # mean speed over it (a slip shorter than the sample spacing), exceeds the threshold;
    # an excursion ends at the first slow sample, and counts if it carried the tip > MIN_SLIP
    in_slip, slip_start, reach = c.in_slip, c.slip_start, c.reach
    found = jnp.zeros((), bool)
    landing = jnp.zeros((), dtype)
    y_a, v_a = jnp.zeros((), dtype), c.speed
    for j in range(2 * K):
        y_b, v_b = ys[j], speeds[j]
        fast = (v_b > threshold) | ((y_b - y_a) > threshold * dt_sample)
        starts = ~in_slip & fast
        # measured from the furthest point reached: a ringing tip that swings back and
        # forth over old ground is not slipping (it would otherwise count each swing)
        slip_start = jnp.where(starts, jnp.maximum(tip0 + y_a, reach), slip_start)
        reach = jnp.maximum(reach, tip0 + y_b)
        in_slip = in_slip | starts
        ends = in_slip & (v_b <= threshold)
        # where the speed falls through the threshold: near a landing the speed is linear
        # in the distance to the well's bottom, so interpolate the position in the speed
        frac = jnp.where(v_a > threshold, (v_a - threshold) / jnp.where(v_a > v_b, v_a - v_b, 1.0), 1.0)
        land_j = tip0 + y_a + jnp.clip(frac, 0.0, 1.0) * (y_b - y_a)
        counted = ends & (land_j - slip_start > MIN_SLIP) & ~found
        landing = jnp.where(counted, land_j, landing)
        found = found | counted
        in_slip = in_slip & ~ends
        y_a, v_a = y_b, v_b
    new = DynamicState(
        fields=Fields(dW, d2W),
        slips=slips.record(c.slips, found, landing),
        steps=c.steps + 1,
        tip=tip1,
        speed=speeds[-1],
        in_slip=in_slip,
        slip_start=slip_start,
        reach=reach,
        dt=sg(jnp.minimum(ds / jnp.maximum(accepted, 1).astype(dtype) * 1.5, ds)),
    )
    return new, (StepRecord(tip=tip0, support=s0) if line.record else None)


def _force(y, t, args):
    """W'(ξ, s) at ξ = tip0 + y, s = s0 + t: the window's Hermite field plus the step's growth so far."""
    u = y - args["origin"]
    inside = (u >= 0) & (u <= args["span"])
    p, _, _ = hermite(args["P"], args["Q"], 0.0, args["dx"], jnp.clip(u, 0.0, args["span"]))
    growth = t * args["Gamma"] * kernel_d1_d2(y, args["alpha"])[0]
    return jnp.where(inside, p, 0.0) + growth


def _vector_field(t, y, args):
    """Overdamped tip: dξ/ds = (s - φ(ξ))/ε with s - ξ = gap + t - y."""
    return (args["gap"] + t - y - _force(y, t, args)) / args["eps"]


def _vector_field_inertial(t, y, args):
    """Inertial tip: ξ' = η, μ η' = s - φ(ξ) - ε η."""
    pos, vel = y
    acc = (args["gap"] + t - pos - _force(pos, t, args) - args["eps"] * vel) / args["mu"]
    return vel, acc
