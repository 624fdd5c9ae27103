"""Figures of the body fits: one GRF curve, several stances, a fitted ensemble."""

from __future__ import annotations

import numpy as np

from . import subplots


def plot_fit(fit, title: str):
    """A body fit (``fit-body --plot``): the measured GRF (dots, over the line) and the fitted model
    against time since touchdown (ms), and their difference below. Returns the figure."""
    fig, (ax, ax_r) = subplots(2, 1, figsize=(7, 5.2), sharex=True, height_ratios=(3, 1), layout="constrained")
    t_ms = fit.ts * 1e3
    # the measured dots drawn over the fitted line, in another colour, so the fit never hides them
    ax.plot(t_ms, fit.model_grf, "-", color="C3", lw=1.4, zorder=2, label=f"fitted model (RMSE {fit.rmse:.1f} N)")
    ax.plot(t_ms, fit.grf, ".", ms=3, color="0.2", alpha=0.7, zorder=3, label="measured")
    ax.set_ylabel("vertical GRF (N)")
    caveats = fit_caveats(fit.result.converged, fit.result.reason)
    ax.set_title("\n".join([title, *caveats]), fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(frameon=True, framealpha=1.0, edgecolor="0.6", fontsize=8)
    ax_r.plot(t_ms, fit.model_grf - fit.grf, "-", color="C0", lw=1)
    ax_r.axhline(0, color="k", lw=0.6)
    ax_r.set_xlabel("time since touchdown (ms)")
    ax_r.set_ylabel("model - data (N)")
    ax_r.grid(alpha=0.3)
    return fig


#: At most this many stances get a panel of their own in ``plot_stance_fit`` (spread over those fitted).
MAX_PANELS = 12


def fit_caveats(converged: bool, reason: str, model_has_impact_peak: bool | None = None) -> list[str]:
    """What a fit figure must say beside its curves: a fit that stopped without converging, a model
    without an impact peak (None: not asked)."""
    out = [] if converged else [f"NOT CONVERGED: the fit stopped on '{reason}'"]
    if model_has_impact_peak is False:
        out.append("NO IMPACT PEAK in the fitted model")
    return out


def _legend_box(fig, handles, **kwargs):
    """A figure legend in a frame, so that its markers are not read as data points."""
    return fig.legend(handles=handles, frameon=True, framealpha=1.0, edgecolor="0.6", fontsize=8, **kwargs)


def plot_stance_fit(fit, title: str):
    """A multi-stance fit, one panel per stance (at most ``MAX_PANELS``, spread over the stances fitted):
    its measured samples (dots) and its own fitted model (line), its R^2 in the panel. The title holds
    the pooled R^2 and RMSE, and says when the fit did not converge or the model has no impact peak.
    Returns the figure."""
    from matplotlib.lines import Line2D

    n = len(fit.ts)
    shown = sorted({int(k) for k in np.round(np.linspace(0, n - 1, min(n, MAX_PANELS)))})
    cols = min(4, len(shown))
    rows = -(-len(shown) // cols)
    fig, axes = subplots(rows, cols, figsize=(2.3 * cols + 1.2, 1.9 * rows + 1.5), sharex=True, sharey=True,
                         squeeze=False, layout="constrained")  # fmt: skip
    for ax, k in zip(axes.flat, shown):
        t_ms = fit.ts[k] * 1e3
        ax.plot(t_ms, fit.grf[k], ".", ms=3, color="0.15", zorder=3)
        ax.plot(t_ms, fit.model[k], "-", color="C3", lw=1.3, zorder=2)
        ax.set_title(f"stance {fit.stances_used[k] + 1}: R^2 {fit.r2_per_stance[k]:.3f}", fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    for ax in axes.flat[len(shown):]:
        ax.set_visible(False)
    for k in range(len(shown) - cols, len(shown)):  # the lowest panel of each column carries the time axis
        axes.flat[k].xaxis.set_tick_params(labelbottom=True)
        axes.flat[k].set_xlabel("ms since threshold touchdown", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel("vertical GRF (N)", fontsize=8)
    which = f"{len(shown)} of the {n} stances shown; " if len(shown) < n else ""
    caveats = fit_caveats(fit.result.converged, fit.result.reason, fit.impact.get("model_peak_N") is not None)
    lines = [title, f"{which}pooled R^2 {fit.r2:.3f}, RMSE {fit.rmse_N:.0f} N ({fit.rmse_BW:.3f} BW)", *caveats]
    fig.suptitle("\n".join(lines), fontsize=9)
    _legend_box(fig, [Line2D([], [], ls="none", marker=".", color="0.15", label="measured samples of the stance"),
                      Line2D([], [], color="C3", lw=1.3, label="its fitted model")],
                loc="outside lower center", ncols=2)  # fmt: skip
    return fig


def plot_fitted_ensemble(t, mean, sd, models: dict, title: str):
    """A trial's ensemble (mean +- SD, N, against time since threshold touchdown in s) beside model
    curves on the same times (``{label: curve}``: the first dashed, the last the fitted one, red).
    Returns the figure."""
    fig, ax = subplots(figsize=(7, 4.4), layout="constrained")
    ax.fill_between(t * 1e3, mean - sd, mean + sd, color="0.8", lw=0, label="measured mean +- SD")
    ax.plot(t * 1e3, mean, color="k", lw=1.4, label="measured mean")
    styles = [dict(color="C0", lw=1.4, ls="--")] * (len(models) - 1) + [dict(color="C3", lw=1.6)]
    for (label, curve), style in zip(models.items(), styles, strict=True):
        ax.plot(t * 1e3, curve, label=label, **style)
    ax.set_xlabel("time since threshold touchdown (ms)")
    ax.set_ylabel("vertical GRF (N)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=8)
    return fig
