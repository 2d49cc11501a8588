"""Figure of a fit in the manner of the paper's figure 5: λ and A (and F_L,max) against F_N or v."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from rippljax import arguments as arg
from rippljax.master import master_curves

from . import accepted
from .models import LoadSeries, OneLoad
from .simulator import line_length_over_sigma, simulate_series


@arg.accepts("fitting.plot_fit", result=accepted.RESULT, series=accepted.SERIES, path=arg.Path(optional=True),
             curves=accepted.CURVES)
def plot_fit(result, series, path=None, curves=None):
    """Data with error bars, model curves from the master curves; x axis F_N (load series) or v.

    Writes the figure to ``path`` (PNG) when given and returns it (a
    ``matplotlib.figure.Figure``; a notebook shows it inline). The figure is
    built without pyplot, so the caller's matplotlib backend is left as it is.
    """
    from matplotlib.figure import Figure

    curves = master_curves(result.pileup) if curves is None else curves
    p = result.raw_values
    model = OneLoad() if result.model == "one_load" else LoadSeries(offset="F_0_nN" in result.names)
    by_load = not series.one_load
    x_data = series.F_N_nN if by_load else series.v_um_s
    lo, hi = float(x_data.min()), float(x_data.max())
    span = hi - lo if hi > lo else max(hi, 1.0)
    x = np.linspace(max(lo - 0.15 * span, 1e-3 * hi), hi + 0.15 * span, 400)
    v_ref = float(np.median(series.v_um_s))
    F_ref = float(np.median(series.F_N_nN))
    F = x if by_load else np.full_like(x, F_ref)
    v = np.full_like(x, v_ref) if by_load else x
    tau = p.get("indentation_tau_s")
    if tau is None:
        N, N0, k, sigma = model.row_parameters(p, jnp.asarray(F), jnp.asarray(v))
        pred = curves.predict(N_nm_s=N, N0_J_s=N0, k_N_m=k, v_um_s=jnp.asarray(v), sigma_nm=sigma)
        rippled = np.asarray(pred.rippled)
        lam, amp, force = (np.asarray(pred.wavelength_nm), np.asarray(pred.amplitude_nm),
                           np.asarray(pred.lateral_force_max_nN))
        source = "master curves"
    else:  # a viscoplastic τ: the model curve through the simulator (40 lines, one batch)
        x = np.geomspace(max(x[0], 1e-3 * hi), x[-1], 40) if not by_load else np.linspace(x[0], x[-1], 40)
        F = x if by_load else np.full_like(x, F_ref)
        v = np.full_like(x, v_ref) if by_load else x
        N, N0, k, sigma = (np.asarray(a) for a in model.row_parameters(p, jnp.asarray(F), jnp.asarray(v)))
        lam_model = result.rows["wavelength_model_nm"] / p["sigma_nm"]
        L = line_length_over_sigma(np.where(result.rows["rippled_model"], lam_model, np.nan))
        sim = simulate_series(N, N0, k, sigma, v, pileup=result.pileup, length_over_sigma=L, tau_s=tau)
        rippled, lam, amp, force = sim.rippled, sim.wavelength_nm, sim.amplitude_nm, sim.lateral_force_max_nN
        source = f"simulator, τ = {tau:.3g} s"
    panels = [("wavelength_nm", "wavelength_err_nm", series.rippled, lam, "wavelength λ (nm)"),
              ("amplitude_nm", "amplitude_err_nm", series.has_amplitude, amp, "amplitude A (nm)")]
    if series.has_lateral_force:
        panels.append(("lateral_force_max_nN", "lateral_force_max_err_nN", series.has_force,
                       force, "max lateral force F_L,max (nN)"))
    fig = Figure(figsize=(4.2 * len(panels), 3.6), layout="constrained")
    axes = fig.subplots(1, len(panels))
    for ax, (col, err, has, model_y, label) in zip(np.atleast_1d(axes), panels):
        ax.errorbar(x_data[has], getattr(series, col)[has], yerr=getattr(series, err)[has], fmt="o", ms=4,
                    capsize=2, color="k", label="data")
        none = ~series.rippled
        if none.any():
            ax.plot(x_data[none], np.zeros(none.sum()), "x", color="tab:red", label="no ripples seen")
        ax.plot(x[rippled], model_y[rippled], "-", color="tab:blue", label=f"fit ({source})")
        if tau is not None and not by_load:
            ax.set_xscale("log")
        ax.set_xlabel("normal load F_N (nN)" if by_load else "scan velocity v (µm/s)")
        ax.set_ylabel(label)
        ax.set_ylim(bottom=0)
    np.atleast_1d(axes)[0].legend(fontsize=8)
    what = f"v = {v_ref:g} µm/s" if by_load else f"F_N = {F_ref:g} nN"
    fig.suptitle(f"rippljax fit ({result.model.replace('_', ' ')}, {what}, pile-up {result.pileup}): "
                 f"χ²/dof = {result.chi2_dof:.3g}", fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig
