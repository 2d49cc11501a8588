"""The dimensionless groups of the model (docs/model.md section 2), in the paper's units, in one place.

With ξ = x/σ, s = vt/σ and Ũ = U/(kσ²) the tip's motion depends on Γ alone
(given the pile-up α and L/σ); heights scale with Nσ/v and forces with kσ.
Every conversion between the paper's units (σ nm, N nm/s, N0 J/s, k N/m,
v µm/s, L µm) and the solver's goes through these functions. They work on
Python floats, NumPy and JAX arrays alike.
"""

from __future__ import annotations


def gamma(N0_J_s, k_N_m, sigma_nm, v_um_s):
    """Γ = N0 / (k σ v): the one group that sets the tip's motion."""
    return N0_J_s * 1e15 / (k_N_m * sigma_nm * v_um_s)


def n0_for_gamma(Gamma, k_N_m, sigma_nm, v_um_s):
    """The N0 (J/s) that gives Γ at this k, σ and v (the inverse of :func:`gamma`)."""
    return Gamma * k_N_m * sigma_nm * v_um_s * 1e-15


def length_over_sigma(length_um, sigma_nm):
    """L/σ: the line length in units of the tip half-width."""
    return length_um * 1e3 / sigma_nm


def height_scale_nm(N_nm_s, sigma_nm, v_um_s):
    """N σ / v in nm: h = (Nσ/v) · Ŵ, with Ŵ the dimensionless potential per unit Γ."""
    return N_nm_s * sigma_nm / (v_um_s * 1e3)


def force_scale_nN(k_N_m, sigma_nm):
    """k σ in nN per unit of dimensionless spring extension (s − ξ)."""
    return k_N_m * sigma_nm


def time_s(support_nm, v_um_s):
    """The time (s) at which the support has travelled ``support_nm``."""
    return support_nm / (v_um_s * 1e3)


def tau_over_transit(tau_s, v_um_s, sigma_nm):
    """vτ/σ: the viscoplastic time constant τ in units of the transit time σ/v (the group τ adds)."""
    return tau_s * v_um_s * 1e3 / sigma_nm
