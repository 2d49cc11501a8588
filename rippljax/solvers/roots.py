"""The roots a quasi-static tip step needs, each found without gradients and given its implicit tangent.

φ(ξ) = ξ + W′(ξ) is the support position at which the tip sits at ξ (force
balance, docs/model.md section 4); the tip rides a rising branch of φ and slips
when the branch ends at a fold (φ′ = 0). Every root here (the tip's
equilibrium, the fold, the landing point) is located by a bracketed search on
the C¹ Hermite interpolant of the window's fields, with ``stop_gradient``, and
then passed through a ``custom_jvp`` that attaches the implicit-function
derivative of the root, so AD never differentiates the search itself.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax

from ..model.kernel import kernel_d1_d2
from .hermite import hermite


def newton_bracketed(Pw, Qw, xa, dx, target, lo, hi, guess, iterations, once=False):
    """Root of ξ + P(ξ) = target in [lo, hi] (f(lo) <= 0 <= f(hi)); Newton, bisection if it strays.

    Runs without gradients: the caller attaches the implicit derivative. With
    ``once`` the root is :func:`computed_once` (for a step that is differentiated).

    A Newton step that leaves the bracket by rounding only (a few ulps) is
    clipped to it, not replaced by a bisection. At a converged iterate that has
    just become the bracket's end, f is rounding noise of either sign (a recorded
    f and the bracket test were seen to disagree in sign), so the step can
    overshoot by an ulp; bisecting there threw the root away, and the remaining
    iterations left it up to 1e-3σ off. Which roots hit this depended on the
    rounding of the compiled program, which vmap over the line length changes:
    batched lines disagreed with unbatched ones in value (1e-5, float64) and in
    gradient (1e-4).
    """
    x = jnp.clip(guess, lo, hi)
    eps = jnp.finfo(x.dtype).eps
    for _ in range(iterations):
        p, dp, _ = hermite(Pw, Qw, xa, dx, x)
        f = x + p - target
        fp = 1.0 + dp
        below = f < 0
        lo = jnp.where(below, x, lo)
        hi = jnp.where(below, hi, x)
        step = x - f / jnp.where(fp > 0, fp, 1.0)
        tol = 4 * eps * (1.0 + jnp.abs(x))
        ok = (fp > 0) & (step >= lo - tol) & (step <= hi + tol)
        x = jnp.where(ok, jnp.clip(step, lo, hi), 0.5 * (lo + hi))
    return computed_once(x, dx) if once else x


def computed_once(x, scale):
    """``x`` divided by 1 (``max(scale/scale, 1)``, without gradient) in a form XLA cannot see through.

    XLA counts a division as expensive, so it computes the quotient once and hands
    it to every consumer instead of fusing a copy of the whole chain that made x
    (a root search of a dozen Hermite evaluations, say) into each one. A
    gradient's backward pass recomputes the step and consumes a root, the step's
    length and its fold instant θ in many places; with the copies its program was
    longer, and compiling it took more memory. The solvers use it only in the
    step a derivative sees (``Frame.for_derivative``): x/1 is x, but the changed
    fusion rounds the step's other arithmetic differently, and a forward line
    keeps the arithmetic it had. (The divisor is not a bare ``scale/scale``: XLA's
    simplifier may rewrite x/(s/s) as x·s/s, which rounds, and with it the values
    moved further.) ``scale``: any nonzero finite number in the computation (the
    grid spacing).
    """
    s = lax.stop_gradient(scale)
    return x / jnp.maximum(s / s, 1.0)


@jax.custom_jvp
def implicit_root(Pw, Qw, xa, dx, x_hat, target):
    """x̂ (a root of ξ + P(ξ) = target found without gradients) with the implicit gradient.

    The value is x̂ exactly; the tangent is -(∂P - ∂target)/φ', the
    implicit-function derivative of the root. (A plain Newton step here would
    also move the value, and by a lot where φ' is near zero.) A custom JVP, so
    the forward pass computes nothing here.
    """
    return lax.stop_gradient(x_hat)


@implicit_root.defjvp
def _implicit_root_jvp(primals, tangents):
    Pw, Qw, xa, dx, x_hat, target = primals
    tPw, tQw, txa, tdx, _, ttarget = tangents
    x_hat = lax.stop_gradient(x_hat)
    (_, dp, _), (tp, _, _) = jax.jvp(lambda P, Q, a, d: hermite(P, Q, a, d, x_hat), (Pw, Qw, xa, dx), (tPw, tQw, txa, tdx))
    # A root its bracket pinned at a fold (the end-of-step root of a step that slips,
    # the tip at a missed fold) has φ' = 0 to rounding, in float32 often exactly 0.0.
    # Its caller discards it (jnp.where), but backprop still divides the zero
    # cotangent by φ': 0/0 = NaN in the gradient. There is no derivative there; give 0.
    slope = lax.stop_gradient(1.0 + dp)
    ok = slope != 0
    return x_hat, jnp.where(ok, -(tp - ttarget) / jnp.where(ok, slope, 1.0), 0.0)


def fold_ahead(Pw, Qw, xa, dx, tip, idx):
    """The fold of the tip's rising branch: first φ' = 0 ahead of the tip (no gradient).

    Returns whether there is one in the window and its position (the window's end
    if none). φ' of the Hermite interpolant is a quadratic A t² + B t + C in each
    cell (t in [0, 1]), so a fold is found where φ' turns negative at a node *or*
    dips below zero inside a cell between two positive nodes: a fold is born as a
    tangency, first inside one cell. (Read off the nodes alone, a young fold was
    missed until it spanned a node, Δx = 0.2σ: the tip's Newton step then went
    across it without a slip, leaving a root 0.9σ off equilibrium and a deposit
    3σ behind the tip; near the 3D onset this set off spurious bursts of slips.)
    """
    n = Pw.shape[0]
    t_tip = (tip - xa) / dx
    q0, q1 = 1.0 + Qw[:-1], 1.0 + Qw[1:]
    A, B = _cell_quadratic(Pw[:-1], Pw[1:], Qw[:-1], Qw[1:], dx)
    cell = idx[:-1].astype(Pw.dtype)
    up = A > 0
    # where φ' is convex, the vertex of the quadratic (else 2: none in the cell); one user
    # of the division (the select), so that it fuses into the reduction below
    t_min = jnp.where(up, -B / jnp.where(up, 2.0 * A, 1.0), 2.0)
    dip = up & (t_min > 0) & (t_min < 1) & (q0 - B * B / jnp.where(up, 4.0 * A, 1.0) <= 0.0)
    mask = ((q1 <= 0.0) & (cell + 1.0 > jnp.floor(t_tip))) | (dip & (cell + t_min > t_tip))
    # the first cell of the mask by one reduction that the window-wide terms fuse into
    # (any + argmax kept A, B, t_min and the mask in memory: 8 thunks, now 1); the
    # chosen cell's coefficients are recomputed from its two nodes by the same formula
    c, found = first_true(mask)
    P0, P1 = lax.dynamic_slice(Pw, (c,), (2,))
    Q0, Q1 = lax.dynamic_slice(Qw, (c,), (2,))
    a_c, b_c = _cell_quadratic(P0, P1, Q0, Q1, dx)
    q_c = 1.0 + Q0
    # the first zero of φ' in the cell, 2C/(−B + √(B² − 4AC)) (the node case included)
    den = -b_c + jnp.sqrt(jnp.maximum(b_c * b_c - 4.0 * a_c * q_c, 0.0))
    t = jnp.where((q_c > 0) & (den > 0), 2.0 * q_c / jnp.where(den > 0, den, 1.0), 0.0)
    left = xa + c * dx
    x = left + dx * jnp.clip(t, 0.0, 1.0)
    x = polish_fold(Pw, Qw, xa, dx, x, jnp.maximum(left, tip), left + dx)
    end = xa + (n - 1) * dx
    return found, lax.stop_gradient(jnp.where(found, x, end))


def _cell_quadratic(P0, P1, Q0, Q1, dx):
    """φ' of the Hermite interpolant on the cell [node 0, node 1] as A t² + B t + (1 + Q0), t in [0, 1]: (A, B)."""
    D6 = 6.0 * ((P0 - P1) / dx)
    # -(6D), the same number as (-6)·D, so that the division has one user (XLA fuses
    # a division only into a single consumer; with two the window's D was kept in memory)
    return D6 + 3.0 * (Q0 + Q1), -D6 - 4.0 * Q0 - 2.0 * Q1


def first_true(mask):
    """(index of the first True of ``mask``, whether there is one); index 0 if none, as argmax gives.

    One min-reduction of the selected indices, into whose first kernel the mask's
    computation fuses: ``any`` + ``argmax`` were two reductions (each a reduce-window
    and a reduce on XLA:CPU) of a mask kept in memory.
    """
    n = mask.shape[0]
    first = jnp.min(jnp.where(mask, lax.iota(jnp.int32, n), n))
    found = first < n
    return jnp.where(found, first, 0), found


@jax.custom_jvp
def implicit_fold(Pw, Qw, xa, dx, x_hat, found):
    """x̂ (a zero of φ' found without gradients) with the implicit gradient -∂φ'/φ''.

    φ at the fold is stationary in ξ only for the fields whose fold it is (the
    step's end prediction); θ also reads φ there with the step's *start* fields,
    where φ' = O(Δs) ≠ 0, so the fold's own motion with the parameters matters.
    A custom JVP, so the forward pass computes nothing here.
    """
    return lax.stop_gradient(x_hat)


@implicit_fold.defjvp
def _implicit_fold_jvp(primals, tangents):
    Pw, Qw, xa, dx, x_hat, found = primals
    tPw, tQw, txa, tdx, _, _ = tangents
    x_hat = lax.stop_gradient(x_hat)
    (_, _, d2p), (_, tdp, _) = jax.jvp(lambda P, Q, a, d: hermite(P, Q, a, d, x_hat), (Pw, Qw, xa, dx), (tPw, tQw, txa, tdx))
    curvature = lax.stop_gradient(d2p)
    ok = found & (curvature < 0)
    return x_hat, -jnp.where(ok, tdp / jnp.where(ok, curvature, -1.0), 0.0)


def polish_fold(Pw, Qw, xa, dx, x, lo, hi, Pb=None, Qb=None, weight=None):
    """One Newton step on φ' = 0 within [lo, hi] (φ* is stationary there, so one suffices).

    With (Pb, Qb, weight) the fields are (1 − weight)·(Pw, Qw) + weight·(Pb, Qb),
    interpolated at the point only: the interpolant is linear in the fields, so no
    window-wide blend is formed.
    """
    x = jnp.clip(x, lo, hi)
    _, dp, d2p = hermite(Pw, Qw, xa, dx, x)
    if weight is not None:
        _, dp_b, d2p_b = hermite(Pb, Qb, xa, dx, x)
        dp, d2p = dp + weight * (dp_b - dp), d2p + weight * (d2p_b - d2p)
    return jnp.clip(x - (1.0 + dp) / jnp.where(d2p < 0, d2p, -1.0), lo, hi)


def landing_point(Pw, Qw, xa, dx, xn, target, after, idx, iterations, once=False):
    """Where φ next rises through ``target`` beyond ``after``; ξ = target if past the window."""
    phi = xn + Pw
    phi_prev = jnp.concatenate([phi[:1], phi[:-1]])
    # The first node past the fold is on the falling branch (φ' < 0), where φ is below
    # s* by only φ''δ²/2; rounding can put it above, which read as a landing at the
    # fold itself (a jump of zero, seen in float32). A rise through s* needs φ' > 0
    # at the node unless the whole cell lies past the fold.
    rising = (1.0 + Qw > 0.0) | (jnp.concatenate([xn[:1], xn[:-1]]) > after)
    cross = (xn > after) & (phi >= target) & (phi_prev < target) & rising
    found = jnp.any(cross)
    j = jnp.clip(jnp.argmax(cross), 1, Pw.shape[0] - 1)
    lo, hi = xn[j - 1], xn[j]
    f0, f1 = phi[j - 1] - target, phi[j] - target
    guess = lo + (hi - lo) * f0 / jnp.where(f0 - f1 != 0, f0 - f1, -1.0)
    x_hat = newton_bracketed(
        lax.stop_gradient(Pw), lax.stop_gradient(Qw), lax.stop_gradient(xa), lax.stop_gradient(dx),
        lax.stop_gradient(target), lo, hi, guess, iterations, once,
    )
    x_hat = lax.stop_gradient(x_hat)
    inside = implicit_root(Pw, Qw, xa, dx, x_hat, target)
    return jnp.where(found, inside, target)


def mean_offset(Pa, Qa, Pb, Qb, xa, dx, x_start, x_end, s_start, s_end, amount, x_dep, alpha):
    """The ride [s_start, s_end] of a step that deposits ``amount`` at x_dep: its mean
    position minus x_start, its variance and κ = d(mean)/d(x_dep), by Simpson in ξ.

    The tip at ξ is reached at the fraction t(ξ) = (φ_a − s_start)/(span − D(ξ)) of
    the ride, D being what the step has deposited by then (φ_b − φ_a at the end), and
    ∫ξ dt = x_end − ∫t dξ: the offset is ∫(1 − t) dξ over [x_start, x_end] (t = 0
    and 1 at the ends, since φ_a(x_start) = s_start and φ_b(x_end) = s_end), the
    second moment ∫2(ξ − x_start)(1 − t) dξ. Reading the ride off the end fields
    alone (φ_a = φ_b) would be first-order wrong in the step. Mid-ride, D is the
    deposit so far, centred on the ride so far (halfway to x_dep), not the whole
    step's at x_dep: that would be a first-order error too, as would leaving the
    deposit point at the mean of the ride a deposit at the tip leads to.
    """
    span = s_end - s_start
    width = x_end - x_start
    x_mid = x_start + 0.5 * width
    h_a = [hermite(Pa, Qa, xa, dx, x) for x in (x_start, x_mid, x_end)]
    h_b = [hermite(Pb, Qb, xa, dx, x) for x in (x_start, x_end)]
    p_a = [h[0] for h in h_a]
    S1_mid, S2_mid = kernel_d1_d2(x_mid - 0.5 * (x_start + x_dep), alpha)
    D = [h_b[0][0] - p_a[0], amount * S1_mid, h_b[1][0] - p_a[2]]
    r, den = [], []
    for x, pa, d in zip((x_start, x_mid, x_end), p_a, D):
        dn = span - d
        ok = dn > 0
        r.append(jnp.where(ok, (s_end - x - pa - d) / jnp.where(ok, dn, 1.0), 0.0))
        den.append(jnp.where(ok, dn, jnp.inf))
    live = span > 0
    mean = jnp.where(live, width / 6.0 * (r[0] + 4.0 * r[1] + r[2]), 0.0)
    second = jnp.where(live, width / 6.0 * (4.0 * width * r[1] + 2.0 * width * r[2]), 0.0)
    var = jnp.maximum(second - mean * mean, 0.0)
    # κ: moving the deposit by δ moves the deposit so far by (its share of the ride)·δ,
    # which changes t(ξ) by t·amount·S''·share/den·δ (t = 1, share 1 at the end)
    # (at the end, amount·S'' is the fields' own difference in φ')
    kappa = 2.0 * amount * (1.0 - r[1]) * S2_mid / den[1] + (h_b[1][1] - h_a[2][1]) / den[2]
    kappa = jnp.where(live, width / 6.0 * kappa, 0.0)
    return mean, var, kappa


def split_bits(value):
    """value = hi + lo with hi of few mantissa bits (no gradient) and lo carrying the gradient.

    An integer below 2^17 times hi is then exact, so n·Δs - a·dx can be formed
    without the rounding of the two products (each ~200σ: float32 keeps them to
    1.5e-5σ, i.e. 1e-3 of a support step). The mask is applied to the bits, so no
    algebraic simplification can undo it.
    """
    v = lax.stop_gradient(value)
    if v.dtype == jnp.float32:
        bits = lax.bitcast_convert_type(v, jnp.uint32) & jnp.uint32(0xFFFE0000)  # 6 mantissa bits
        hi = lax.bitcast_convert_type(bits, jnp.float32)
    else:
        bits = lax.bitcast_convert_type(v, jnp.uint64) & jnp.uint64(0xFFFFFFFFF0000000)  # 24 mantissa bits
        hi = lax.bitcast_convert_type(bits, v.dtype)
    return hi, value - hi
