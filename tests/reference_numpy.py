"""Plain-NumPy reference implementation of the AFM nano-rippling model.

This module is a *test oracle*: a deliberately simple, slow, loop-over-time
implementation of the model of Gnecco et al., New J. Phys. 17, 032001 (2015),
section 3, written independently of the JAX solver so that the solver's
numbers can be checked against it.  It uses only NumPy (and SciPy for
``alpha_3d``); no JAX.

Model, dimensionless form (docs/model.md section 2)
-----------------------------------------------
Lengths are in units of the tip half-width sigma, energies in units of
k sigma^2:

    xi = x / sigma                     position on the line
    s  = v t / sigma                   position of the support (the "time")
    W(xi, s) = U_int / (k sigma^2)     interaction potential, W(xi, 0) = 0
    Gamma    = N0 / (k sigma v)        the only rate that matters

    dW/ds = Gamma * S(xi - xi0(s)),
    S(u)  = -g(u) + alpha g(u - 2) + alpha g(u + 2),   g(u) = exp(-u^2 / 2)

    total potential  U(xi, s) = W(xi, s) + (xi - s)^2 / 2
    force balance    dU/dxi = W'(xi) + xi - s = phi(xi) - s = 0,
                     phi(xi) = xi + W'(xi)   (stable where phi' > 0)

    surface height   h = (N sigma / v) * W / Gamma      (eq. 3, flat start)

The tip is overdamped and quasi-static: it stays in the local minimum of U
it sits in (it rides the rising branch of phi through its position).  When
that minimum disappears (a fold: s passes the local maximum of phi on the
tip's branch) the tip slides downhill to the next minimum, i.e. forward to
the next point where phi rises through s.

Numerical scheme (kept deliberately plain)
------------------------------------------
* W and W' live on a uniform grid covering [-margin, L/sigma + margin].
  W' is maintained *analytically* (each deposit also adds its S'), so the
  force field is not polluted by finite differences.  The kernel is
  evaluated exactly (``np.exp``) in a window of +-``window`` sigma around
  the tip (the side lobes sit at +-2, so +-10 drops terms below 1e-14).
* Relaxation: after each deposit the support advances and the tip walks
  downhill on the piecewise-linear interpolant of dU/dxi = phi - s on the
  grid until dU/dxi rises through zero; the root is located by linear
  interpolation inside that cell, so the tip position is continuous.
  A walk that crosses a cell where phi decreases (the descending branch of
  phi, a region with no stable equilibrium) is a slip.
* Time stepping, one loop iteration per support step ds:
  - explicit predictor: deposit Gamma*ds*S(xi - xi0(s_n)) at the step's
    start position, relax;
  - no fold in the step: trapezoid corrector (Heun) - half of the deposit
    is moved to the predicted end position and the tip relaxed again
    (``scheme="left"`` skips this: first order in ds);
  - fold in the step: the fold instant s* is bisected with the potential
    interpolated linearly inside the step, the tip lands in the next
    minimum of the potential at s*, and the rest of the step is simulated
    from the landing point (``locate_folds=False`` skips this: slips
    resolved at step ends, slip instants quantised to ds).

Accuracy (measured, alpha = 1/2, L = 200 sigma): second order in dx (about
-0.05 % in A and -0.01 % in lambda at Gamma = 0.6, -0.17 % in both at
Gamma = 1.5, for dx = 1/25 against the dx -> 0 extrapolation); in ds the
default scheme's error at ds = 1/100 is below 0.02 %.

Raster images (docs/model.md section 8)
-----------------------------------
``raster_reference`` scans parallel lines with the separable deposit (the
1-D kernel times a transverse Gaussian of half-width sigma): a plain loop
over lines and their strokes, each line's strokes started
(``simulate_reference(initial=...)``) from the weighted sum of every earlier
line's deposit, a backward stroke simulated as a forward one over the
mirrored surface.  ``image_observables`` computes the image's lambda, A and
ridge angle from the definitions of rippljax's image observables, written
again (the 2-D spectral peak located on the continuous spectrum).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "kernel",
    "kernel_derivative",
    "reference_grid",
    "simulate_reference",
    "raster_reference",
    "raster_height_nm",
    "image_observables",
    "height_nm",
    "observables",
    "alpha_3d",
    "STEADY_FRACTION",
]

# Fraction of the line dropped at each end to form the "steady part"
# (docs/model.md section 5: the ends carry the start and stop pits).
STEADY_FRACTION = 0.2


# ---------------------------------------------------------------------------
# The indentation kernel and its derivative (exact, via exp)
# ---------------------------------------------------------------------------
def kernel(u, alpha=0.5):
    """S(u) = -g(u) + alpha g(u-2) + alpha g(u+2), g(u) = exp(-u^2/2)."""
    u = np.asarray(u, dtype=float)
    g0 = np.exp(-0.5 * u * u)
    gm = np.exp(-0.5 * (u - 2.0) ** 2)
    gp = np.exp(-0.5 * (u + 2.0) ** 2)
    return -g0 + alpha * (gm + gp)


def kernel_derivative(u, alpha=0.5):
    """S'(u) = u g(u) - alpha (u-2) g(u-2) - alpha (u+2) g(u+2)."""
    u = np.asarray(u, dtype=float)
    g0 = np.exp(-0.5 * u * u)
    gm = np.exp(-0.5 * (u - 2.0) ** 2)
    gp = np.exp(-0.5 * (u + 2.0) ** 2)
    return u * g0 - alpha * ((u - 2.0) * gm + (u + 2.0) * gp)


# ---------------------------------------------------------------------------
# The simulation
# ---------------------------------------------------------------------------
def _find_equilibrium(Wp, x, s, xi_old, x_start, dx):
    """Relax the tip from ``xi_old`` to the nearest minimum of U downhill.

    Works on the piecewise-linear interpolant of F(xi) = W'(xi) + xi - s
    (= dU/dxi) between grid nodes.  A minimum of U is a point where F rises
    through zero.  The tip moves in the direction of -F (downhill) until it
    meets one.

    Returns ``(xi_new, crossed_fold)`` where ``crossed_fold`` is True when the
    path from ``xi_old`` to ``xi_new`` contains a cell on which phi = xi + W'
    decreases, i.e. the tip left its (vanished) minimum: a slip.
    """
    n = x.size
    j = int((xi_old - x_start) / dx)          # cell [x[j], x[j+1]] holding the tip
    j = min(max(j, 0), n - 2)
    Fj = Wp[j] + x[j] - s
    Fj1 = Wp[j + 1] + x[j + 1] - s
    t = (xi_old - x[j]) / dx
    F_tip = Fj + (Fj1 - Fj) * t                # F at the old tip position

    if F_tip <= 0.0:
        # Force pushes the tip forward (or zero): walk right.
        if Fj1 > 0.0:
            # Fast path (the stick phase): root inside the same cell.  Here
            # F_tip <= 0 < Fj1, so the cell is rising between xi_old and x[j+1].
            m = j + 1
        else:
            # Root is further ahead: first node m > j+1 with F[m] > 0.
            m = -1
            lo = j + 1
            chunk = 64
            while lo < n:
                hi = min(n, lo + chunk)
                F = Wp[lo:hi] + x[lo:hi] - s
                pos = np.flatnonzero(F > 0.0)
                if pos.size:
                    m = lo + int(pos[0])
                    break
                lo = hi
                chunk *= 2
            if m < 0:
                raise RuntimeError(
                    "tip ran off the right end of the grid; increase margin")
        # Root in cell [m-1, m]: F[m-1] <= 0 < F[m].
        Fa = Wp[m - 1] + x[m - 1] - s
        Fb = Wp[m] + x[m] - s
        xi_new = x[m - 1] + dx * Fa / (Fa - Fb)
        if m - 1 == j:
            xi_new = max(xi_new, xi_old)       # guard rounding; stay monotone
            crossed = False
        else:
            # Cells traversed: j .. m-1.  A decreasing cell = a fold crossed.
            F = Wp[j:m + 1] + x[j:m + 1]       # phi on nodes j..m
            crossed = bool(np.any(np.diff(F) < 0.0))
        return float(xi_new), crossed

    # F_tip > 0: force pushes the tip backward: walk left.
    if Fj <= 0.0:
        m = j                                  # root inside the same cell
    else:
        m = -1
        hi = j                                 # search nodes < j, nearest first
        chunk = 64
        while hi > 0:
            lo = max(0, hi - chunk)
            F = Wp[lo:hi] + x[lo:hi] - s
            pos = np.flatnonzero(F <= 0.0)
            if pos.size:
                m = lo + int(pos[-1])
                break
            hi = lo
            chunk *= 2
        if m < 0:
            raise RuntimeError(
                "tip ran off the left end of the grid; increase margin")
    # Root in cell [m, m+1]: F[m] <= 0 < F[m+1].
    Fa = Wp[m] + x[m] - s
    Fb = Wp[m + 1] + x[m + 1] - s
    xi_new = x[m] + dx * Fa / (Fa - Fb)
    if m == j:
        xi_new = min(xi_new, xi_old)
        crossed = False
    else:
        F = Wp[m:j + 2] + x[m:j + 2]
        crossed = bool(np.any(np.diff(F) < 0.0))
    return float(xi_new), crossed


def _kernel_window(x, xi0, x_start, dx, half, alpha):
    """Exact kernel S(x - xi0) and S'(x - xi0) on the nodes within +-half of xi0.

    Returns (lo, hi, S, Sp): the values apply to the grid slice [lo:hi].
    """
    k0 = int(round((xi0 - x_start) / dx))
    lo = max(0, k0 - half)
    hi = min(x.size, k0 + half + 1)
    u = x[lo:hi] - xi0
    um = u - 2.0
    up = u + 2.0
    g0 = np.exp(-0.5 * u * u)
    gm = np.exp(-0.5 * um * um)
    gp = np.exp(-0.5 * up * up)
    S = alpha * (gm + gp) - g0                       # S(u)
    Sp = u * g0 - alpha * (um * gm + up * gp)        # S'(u)
    return lo, hi, S, Sp


def _fold_point(Wp, x, xi_pre, x_start, dx):
    """Sub-grid position of the fold (the local maximum of phi = xi + W').

    At the fold instant the tip, at ``xi_pre``, sits just below the node k
    where the piecewise-linear phi peaks.  The dynamics use that node, but
    reporting it would quantise slip positions to dx; instead return the
    vertex of the parabola through phi at nodes k-1, k, k+1 (the continuum
    fold point to O(dx^2)).  Only reported, never fed back.
    """
    j = int((xi_pre - x_start) / dx)
    cand = [k for k in (j, j + 1, j + 2) if 1 <= k <= x.size - 2]
    k = max(cand, key=lambda m: Wp[m] + x[m])
    p0, p1, p2 = (Wp[k - 1] + x[k - 1], Wp[k] + x[k], Wp[k + 1] + x[k + 1])
    curv = p0 - 2.0 * p1 + p2
    if not curv < 0.0:                        # not a strict peak: keep node
        return float(x[k])
    offset = 0.5 * (p0 - p2) / curv           # in (-1/2, 1/2] cells at a peak
    return float(x[k] + dx * offset)


def reference_grid(length_over_sigma, dx=1.0 / 25.0, margin=8.0):
    """The nodes (units of sigma) of a line's grid: [-margin, L + margin] every dx.

    The grid is symmetric about L/2 (node k <-> node n-1-k), which is what lets
    a backward stroke be simulated as a forward one of the mirrored surface.
    """
    n_nodes = int(round((float(length_over_sigma) + 2.0 * margin) / dx)) + 1
    return -float(margin) + dx * np.arange(n_nodes)


def simulate_reference(Gamma, alpha=0.5, length_over_sigma=200.0,
                       dx=1.0 / 25.0, ds=1.0 / 100.0, margin=8.0,
                       window=10.0, scheme="trapezoid", locate_folds=True,
                       bisect_iters=40, initial=None):
    """Simulate one scan line of the dimensionless rippling model.

    Parameters
    ----------
    Gamma : float
        N0 / (k sigma v), the dimensionless indentation rate.
    alpha : float
        Pile-up factor of the kernel (1/2 in 1D, ``alpha_3d()`` in 3D).
    length_over_sigma : float
        Scan length L / sigma: the support moves from s = 0 to s = L/sigma.
    dx : float
        Grid spacing in units of sigma.
    ds : float
        Support step in units of sigma.
    margin : float
        The grid covers [-margin, L/sigma + margin].
    window : float
        Half-width (in sigma) of the window around the tip in which each
        deposit is evaluated.  The kernel's side lobes are centred at +-2,
        so window = 10 neglects terms below ~1e-14.
    scheme : {"trapezoid", "left"}
        Quadrature of the deposit over a step in which the tip sticks
        (moves continuously).  "left": the whole step's deposit
        Gamma*ds*S(xi - xi0(s_n)) is made at the step's start position
        (first order in ds).  "trapezoid" (default): predictor-corrector
        (Heun): half at the start position, half at the end position
        predicted by the "left" step, then the tip is relaxed again (about
        second order away from folds; twice the cost).  Steps that contain
        a fold always use "left" up to the fold (see ``locate_folds``).
    locate_folds : bool
        If False, a slip is resolved at the end of the step in which it is
        detected, so slip instants are quantised to ds and a steady ripple
        period locks to an integer number of steps (lambda becomes a
        staircase in Gamma with risers of ds).  If True (default), a step in
        which a slip happens is split at the fold instant s*, found by
        bisection on the fraction of the step with the potential
        interpolated linearly in s inside the step (exact for the
        left-Riemann deposit): the deposit up to s* stays at the old
        position, the tip lands in the next minimum of the potential at s*,
        and the rest of the step is simulated from there.
    bisect_iters : int
        Bisection iterations for the fold instant (2**-40 ds by default).
    initial : (W, Wp) or None
        The surface the line starts on, as U_int / (k sigma^2) and its
        xi-derivative on the grid (``reference_grid``), e.g. what earlier
        strokes left.  None: a flat start.  The tip is set down at xi = 0
        with the support there and slides downhill into the nearest well
        (the walk of ``_find_equilibrium``).

    Returns
    -------
    dict with
        'xi'       grid (units of sigma), covering [-margin, L/sigma + margin]
        'W'        final U_int / (k sigma^2) on the grid
        'Wp'       its xi-derivative (maintained analytically)
        's'        support position at each step (length n_steps + 1, s[0] = 0)
        'tip'      equilibrium tip position xi0 at each s
        'slip_s'   support value at each slip: the fold instant
                   (locate_folds=True) or the end of the step in which the
                   slip was detected (locate_folds=False)
        'slip_from', 'slip_to'  tip position just before / after each slip
                   (with locate_folds=True, slip_from is the fold point,
                   the peak of phi refined to sub-grid by a parabola
                   through three nodes; with False, the tip position at
                   the start of the step of the slip)
        'Gamma', 'alpha', 'length_over_sigma', 'dx', 'ds'  the inputs
    """
    Gamma = float(Gamma)
    alpha = float(alpha)
    L = float(length_over_sigma)
    if not (dx > 0 and ds > 0 and L > 0 and margin >= 0):
        raise ValueError("dx, ds, length_over_sigma must be > 0, margin >= 0")
    if scheme not in ("trapezoid", "left"):
        raise ValueError("scheme must be 'trapezoid' or 'left'")
    trapezoid = scheme == "trapezoid"

    # Grid: node k at x_start + k*dx, covering [-margin, L + margin].
    x_start = -float(margin)
    x = reference_grid(L, dx, margin)
    n_nodes = x.size
    W = np.zeros(n_nodes)
    Wp = np.zeros(n_nodes)
    if initial is not None:
        W0, Wp0 = (np.asarray(a, dtype=float) for a in initial)
        if W0.shape != (n_nodes,) or Wp0.shape != (n_nodes,):
            raise ValueError(f"initial: expected two arrays of {n_nodes} nodes (the grid), "
                             f"got shapes {W0.shape} and {Wp0.shape}")
        W[:], Wp[:] = W0, Wp0
    work = np.zeros(n_nodes)                  # scratch copy of Wp for bisection

    n_steps = int(round(L / ds))
    s_hist = ds * np.arange(n_steps + 1)
    tip_hist = np.empty(n_steps + 1)
    half = int(math.ceil(window / dx))        # window half-width in nodes

    slip_s, slip_from, slip_to = [], [], []

    def equilibrium(Wp_field, s, xi_start):
        return _find_equilibrium(Wp_field, x, s, xi_start, x_start, dx)

    def deposit(c, amount):
        """Add amount * S(xi - c) to W (and S' to W'); return the pieces."""
        lo, hi, S, Sp = _kernel_window(x, c, x_start, dx, half, alpha)
        W[lo:hi] += amount * S
        Wp[lo:hi] += amount * Sp
        return lo, hi, S, Sp

    # Flat start: W = 0, support at 0, so phi(xi) = xi and the tip is at 0.
    # Over an initial surface the tip set down at 0 slides downhill.
    xi0 = 0.0
    if initial is not None:
        xi0, _ = equilibrium(Wp, 0.0, 0.0)
    tip_hist[0] = xi0

    for n in range(n_steps):
        s_end = s_hist[n + 1]
        # A step is one sub-step, or several when a slip splits it.
        s_a, xi_a = s_hist[n], xi0            # start of the (sub-)step
        while True:
            span = s_end - s_a                # support travel in this sub-step
            amount = Gamma * span
            # -- 1. deposit over [s_a, s_end] at the tip position xi_a
            #       (left Riemann), exact kernel in a window around the tip;
            #       advance the support and relax the tip downhill.
            lo, hi, S, Sp = deposit(xi_a, amount)
            xi_b, crossed = equilibrium(Wp, s_end, xi_a)

            if not crossed:
                # -- 2. the tip stuck (no fold).  Trapezoid corrector: move
                #       half of the deposit to the predicted end position.
                if trapezoid:
                    W[lo:hi] -= 0.5 * amount * S
                    Wp[lo:hi] -= 0.5 * amount * Sp
                    lo2, hi2, S2, Sp2 = deposit(xi_b, 0.5 * amount)
                    xi_c, crossed_c = equilibrium(Wp, s_end, xi_a)
                    if crossed_c:
                        # The corrected potential folds inside this step
                        # while the predicted one did not: keep the left
                        # step (the fold is then found in the next step).
                        W[lo2:hi2] -= 0.5 * amount * S2
                        Wp[lo2:hi2] -= 0.5 * amount * Sp2
                        W[lo:hi] += 0.5 * amount * S
                        Wp[lo:hi] += 0.5 * amount * Sp
                    else:
                        xi_b = xi_c
                break

            if not locate_folds:
                slip_s.append(s_end)
                slip_from.append(xi_a)
                slip_to.append(xi_b)
                break

            # -- 3. a fold lies inside (s_a, s_end]: find its instant.
            #       Potential at fraction th of the sub-step:
            #       Wp(th) = Wp_a + th * amount * Sp, support s_a + th * span.
            #       crossed(0) is False (xi_a is an equilibrium at s_a),
            #       crossed(1) is True (just found).
            work[:] = Wp
            th_lo, th_hi = 0.0, 1.0
            xi_pre = xi_a
            for _ in range(bisect_iters):
                th = 0.5 * (th_lo + th_hi)
                work[lo:hi] = Wp[lo:hi] - (1.0 - th) * amount * Sp
                xi_t, c = equilibrium(work, s_a + th * span, xi_a)
                if c:
                    th_hi = th
                else:
                    th_lo, xi_pre = th, xi_t
            th = th_hi
            s_fold = s_a + th * span
            # Land in the next minimum of the potential at the fold instant.
            work[lo:hi] = Wp[lo:hi] - (1.0 - th) * amount * Sp
            xi_land, _ = equilibrium(work, s_fold, xi_a)
            slip_s.append(s_fold)
            slip_from.append(_fold_point(work, x, xi_pre, x_start, dx))
            slip_to.append(xi_land)
            # Take back the part of the deposit after the fold; the next
            # pass of the loop simulates [s_fold, s_end] from the landing
            # position.
            W[lo:hi] -= (1.0 - th) * amount * S
            Wp[lo:hi] -= (1.0 - th) * amount * Sp
            s_a, xi_a = s_fold, xi_land
        xi0 = xi_b
        tip_hist[n + 1] = xi0

    return {
        "xi": x,
        "W": W,
        "Wp": Wp,
        "s": s_hist,
        "tip": tip_hist,
        "slip_s": np.asarray(slip_s, dtype=float),
        "slip_from": np.asarray(slip_from, dtype=float),
        "slip_to": np.asarray(slip_to, dtype=float),
        "Gamma": Gamma,
        "alpha": alpha,
        "length_over_sigma": L,
        "dx": float(dx),
        "ds": float(ds),
    }


# ---------------------------------------------------------------------------
# Observables (docs/model.md section 5)
# ---------------------------------------------------------------------------
def height_nm(result, N_nm_s, sigma_nm, v_um_s):
    """Surface height h (nm) on the grid: h = (N sigma / v) W / Gamma."""
    v_nm_s = 1e3 * float(v_um_s)
    Gamma = result["Gamma"]
    if Gamma == 0.0:
        return np.zeros_like(result["W"])
    return (float(N_nm_s) * float(sigma_nm) / v_nm_s) * result["W"] / Gamma


#: A slip is a jump of the tip of more than this (units of sigma) from where it
#: left its pit (the fold point with ``locate_folds=True``): the definition of
#: rippljax (``rippljax.solvers.slips.MIN_SLIP``), restated here so that both
#: count the same events. Near the onset the folds first give jumps shorter than
#: a half-width, which leave no ripple; 0 counts every fold.
MIN_SLIP = 1.0


def observables(result, N_nm_s, sigma_nm, v_um_s, min_slip=MIN_SLIP):
    """Ripple observables of one simulated line, in nm.

    Steady part: xi in [0.2 L/sigma, 0.8 L/sigma] (the line [0, L] without
    its first and last 20 %). Slips: the jumps longer than ``min_slip``
    (sigma) from where the tip left its pit.

    Returns dict with
        'wavelength_nm'  mean spacing of consecutive slip positions
                         ('slip_from', where the tip leaves its pit) lying in
                         the steady part, times sigma; None if < 2 such slips
        'amplitude_nm'   half of (max - min) of h over the steady part
        'max_height_nm'  max of h over the steady part
        'n_slips'        total number of slips (longer than min_slip) on the line
        'rippled'        True if at least 2 slips lie in the steady part
    """
    L = result["length_over_sigma"]
    a, b = STEADY_FRACTION * L, (1.0 - STEADY_FRACTION) * L
    xi = result["xi"]
    h = height_nm(result, N_nm_s, sigma_nm, v_um_s)
    steady = (xi >= a) & (xi <= b)
    hs = h[steady]

    counted = result["slip_to"] - result["slip_from"] > min_slip
    slips = result["slip_from"][counted]
    pos = slips[(slips >= a) & (slips <= b)]
    if pos.size >= 2:
        wavelength = float(np.mean(np.diff(np.sort(pos)))) * float(sigma_nm)
    else:
        wavelength = None

    return {
        "wavelength_nm": wavelength,
        "amplitude_nm": 0.5 * float(hs.max() - hs.min()),
        "max_height_nm": float(hs.max()),
        "n_slips": int(slips.size),
        "rippled": bool(pos.size >= 2),
    }


# ---------------------------------------------------------------------------
# 3D pile-up factor, eq. (4) of the paper, solved numerically
# ---------------------------------------------------------------------------
def alpha_3d():
    """Solve eq. (4) for alpha by quadrature + root finding (units sigma = 1).

        int_0^inf ( -g(r) + alpha g(r-2) + alpha g(r+2) ) pi r dr = 0

    (volume conservation of an axisymmetric indent with a ring of pile-up at
    r = 2 sigma).  Independent of the closed form
    alpha = (e^2/2) / (1 + e^2 sqrt(2 pi) erf(sqrt 2)).
    """
    from scipy.integrate import quad
    from scipy.optimize import brentq

    def g(u):
        return math.exp(-0.5 * u * u)

    def pit(r):
        return -g(r) * math.pi * r

    def ring(r):
        return (g(r - 2.0) + g(r + 2.0)) * math.pi * r

    # The integrands are negligible beyond r = 40 (g(38) ~ 1e-314).
    I_pit = quad(pit, 0.0, 40.0, epsabs=1e-14, epsrel=1e-13, limit=200,
                 points=[1.0, 2.0, 4.0])[0]
    I_ring = quad(ring, 0.0, 40.0, epsabs=1e-14, epsrel=1e-13, limit=200,
                  points=[1.0, 2.0, 4.0])[0]

    def volume(alpha):
        return I_pit + alpha * I_ring

    return brentq(volume, 0.0, 1.0, xtol=1e-15, rtol=4 * np.finfo(float).eps)


# ---------------------------------------------------------------------------
# The separable raster (docs/model.md section 8): a loop over lines and strokes
# ---------------------------------------------------------------------------
def _stroke_directions(pattern, line, retrace):
    """The strokes of scan line ``line``, True for backward (-x).

    raster: every line forwards; zigzag: odd lines backwards.  With a
    retrace each line is ploughed back at once, in the other direction.
    """
    if pattern == "raster":
        own = False
    elif pattern == "zigzag":
        own = line % 2 == 1
    else:
        raise ValueError(f"pattern: expected 'raster' or 'zigzag', got {pattern!r}")
    return [own, not own] if retrace else [own]


def raster_reference(Gamma, n_lines, spacing_over_sigma, pattern="raster",
                     retrace=False, offsets_over_sigma=None, alpha=0.5,
                     length_over_sigma=100.0, dx=1.0 / 25.0, ds=1.0 / 100.0,
                     margin=8.0, transverse_width=1.0):
    """Simulate an image of ``n_lines`` parallel lines, the separable model.

    Line m lies at y_m = m * Delta y and ploughs with a deposit that is the
    1-D kernel times exp(-(y - y_m)^2 / (2 (transverse_width sigma)^2)), so
    the surface along line m's axis is

        W(x, y_m) = sum_j  w(m - j) H_j(x),
        w(d) = exp(-(d Delta y)^2 / (2 transverse_width^2 sigma^2)),

    with H_j the 1-D deposit line j made (all its strokes).  Lines are
    scanned in order; each line's strokes (see ``_stroke_directions``) start
    from what every earlier line left along its axis: every earlier line,
    not a truncated neighbourhood (w underflows to exactly 0 beyond ~38
    sigma, so the sum is the model's, with no cut-off to choose).  A
    backward stroke is ``simulate_reference`` of the mirrored surface
    (xi -> L - xi: W reversed, W' negated and reversed; the grid is symmetric
    about L/2), mirrored back.

    The image grid is the lines' grid extended by the largest start offset:
    node k at -margin + k dx; line m occupies nodes off_m .. off_m + G - 1,
    its start (xi = 0 on its own grid) at x = off_m dx.  Offsets (units of
    sigma) are taken from the smallest and must be whole grid nodes.

    Returns dict with
        'x'        image grid (units of sigma), x = 0 the earliest line start
        'W'        (n_lines, n) the final surface along each line's axis
        'deposit'  (n_lines, n) each line's own deposit H_m
        'offset_nodes'  each line's start in nodes from the smallest
        'strokes'  list of (line, backward, number of slips) in scan order
        and the inputs ('Gamma', 'length_over_sigma', 'spacing_over_sigma',
        'dx', 'margin').
    """
    L = float(length_over_sigma)
    x_line = reference_grid(L, dx, margin)
    G = x_line.size
    if offsets_over_sigma is None:
        off = np.zeros(n_lines, dtype=int)
    else:
        o = np.asarray(offsets_over_sigma, dtype=float)
        if o.shape != (n_lines,):
            raise ValueError(f"offsets_over_sigma: expected {n_lines} offsets, got shape {o.shape}")
        nodes = (o - o.min()) / dx
        off = np.round(nodes).astype(int)
        if np.max(np.abs(nodes - off)) > 1e-6:
            raise ValueError("offsets_over_sigma: offsets must be whole grid nodes (multiples of dx)")
    n_img = G + int(off.max())
    x = -float(margin) + dx * np.arange(n_img)

    def weight(d):
        return np.exp(-0.5 * (d * spacing_over_sigma / transverse_width) ** 2)

    under = np.zeros((n_lines, n_img))        # what earlier lines left along each line
    under_p = np.zeros((n_lines, n_img))
    deposit = np.zeros((n_lines, n_img))
    deposit_p = np.zeros((n_lines, n_img))
    strokes = []
    for m in range(n_lines):
        cols = slice(off[m], off[m] + G)
        start_W, start_Wp = under[m, cols].copy(), under_p[m, cols].copy()
        W, Wp = start_W, start_Wp
        for backward in _stroke_directions(pattern, m, retrace):
            if backward:
                W, Wp = W[::-1], -Wp[::-1]
            res = simulate_reference(Gamma, alpha=alpha, length_over_sigma=L, dx=dx, ds=ds,
                                     margin=margin, initial=(W, Wp))
            W, Wp = res["W"], res["Wp"]
            if backward:
                W, Wp = W[::-1], -Wp[::-1]
            strokes.append((m, backward, int(res["slip_s"].size)))
        deposit[m, cols] = W - start_W
        deposit_p[m, cols] = Wp - start_Wp
        for j in range(m + 1, n_lines):
            under[j] += weight(j - m) * deposit[m]
            under_p[j] += weight(j - m) * deposit_p[m]

    lines = np.arange(n_lines)
    weights = weight(lines[:, None] - lines[None, :])
    return {
        "x": x,
        "W": weights @ deposit,
        "deposit": deposit,
        "offset_nodes": off,
        "strokes": strokes,
        "Gamma": float(Gamma),
        "length_over_sigma": L,
        "spacing_over_sigma": float(spacing_over_sigma),
        "dx": float(dx),
        "margin": float(margin),
    }


def raster_height_nm(result, N_nm_s, sigma_nm, v_um_s, pixel_nm, field="W"):
    """The image (nm): h = (N sigma / v) W / Gamma along each line, sampled every ``pixel_nm``.

    Pixels run from x = 0 (the earliest line start) to the end of the latest
    line, L + the largest offset, sampled by linear interpolation of the
    reference's grid (``field``: 'W', the final image, or 'deposit').
    """
    x_nm = result["x"] * float(sigma_nm)
    extent = (result["length_over_sigma"] + result["offset_nodes"].max() * result["dx"]) * float(sigma_nm)
    px = float(pixel_nm) * np.arange(int(np.floor(extent / float(pixel_nm) + 1e-6)) + 1)
    scale = float(N_nm_s) * float(sigma_nm) / (1e3 * float(v_um_s)) / result["Gamma"]
    return np.stack([scale * np.interp(px, x_nm, row) for row in result[field]])


# ---------------------------------------------------------------------------
# Image observables (the definitions of rippljax/image_observables.py)
# ---------------------------------------------------------------------------
def image_observables(height_nm, pixel_nm, spacing_nm, trim=STEADY_FRACTION):
    """lambda (2-D spectral), A (sqrt 2 x tapered RMS) and the ridge angle of an image.

    The definitions, written again: each row's steady columns (positions in
    [trim W, (1 - trim) W], W the rows' extent), detrended by a least-squares
    line, minus their sin^2-tapered mean; A = sqrt(2 * mean over rows of the
    tapered variance).  lambda = 1 / f_x at the maximum of the continuous
    2-D power |sum_m sum_p wy_m w_p y_mp exp(-2 pi i (f_x p dx + f_y m dy))|^2
    (w_p the sin^2 taper along the row, wy_m = sin^2(pi (m + 1/2) / rows))
    over f_x >= 2 cycles per segment: found on an 8-fold zero-padded FFT and
    refined by Nelder-Mead on the power itself (no parabola through bins,
    which is how rippljax finds it).  Orientation -atan2(f_y, f_x), degrees.
    """
    from scipy.optimize import minimize

    h = np.asarray(height_nm, dtype=float)
    n_rows, n_cols = h.shape
    extent = n_cols - 1
    first = int(math.ceil(trim * extent - 1e-9))
    last = int(math.floor((1.0 - trim) * extent + 1e-9))
    seg = h[:, first:last + 1]
    n = seg.shape[1]
    p = np.arange(n, dtype=float)
    design = np.stack([np.ones(n), p], axis=1)
    coef, *_ = np.linalg.lstsq(design, seg.T, rcond=None)
    seg = seg - (design @ coef).T
    w = np.sin(np.pi * np.linspace(0.0, 1.0, n)) ** 2
    y = seg - (seg @ w / w.sum())[:, None]
    variance = (y * y) @ w / w.sum()
    amplitude = math.sqrt(2.0 * float(np.mean(variance)))

    wy = np.sin(np.pi * (np.arange(n_rows) + 0.5) / n_rows) ** 2
    g = y * w[None, :] * wy[:, None]
    pad_x, pad_y = 8 * n, 8 * n_rows
    power = np.abs(np.fft.fft2(g, s=(pad_y, pad_x))) ** 2
    fx = np.fft.fftfreq(pad_x, d=float(pixel_nm))
    fy = np.fft.fftfreq(pad_y, d=float(spacing_nm))
    f_min = 2.0 / (n * float(pixel_nm))
    power[:, fx < f_min] = -1.0
    iy, ix = np.unravel_index(np.argmax(power), power.shape)
    bin_x, bin_y = 1.0 / (pad_x * float(pixel_nm)), 1.0 / (pad_y * float(spacing_nm))
    rows = np.arange(n_rows, dtype=float) * float(spacing_nm)
    cols = p * float(pixel_nm)

    def minus_log_power(b):
        f_x, f_y = fx[ix] + b[0] * bin_x, fy[iy] + b[1] * bin_y
        value = np.exp(-2j * np.pi * f_y * rows) @ g @ np.exp(-2j * np.pi * f_x * cols)
        return -math.log(abs(value) ** 2 + 1e-300)

    best = minimize(minus_log_power, [0.0, 0.0], method="Nelder-Mead",
                    options={"xatol": 1e-6, "fatol": 1e-12, "initial_simplex": [[0, 0], [0.5, 0], [0, 0.5]]})
    f_x, f_y = fx[ix] + best.x[0] * bin_x, fy[iy] + best.x[1] * bin_y
    return {
        "wavelength_nm": 1.0 / f_x,
        "amplitude_nm": amplitude,
        "orientation_deg": -math.degrees(math.atan2(f_y, f_x)),
    }
