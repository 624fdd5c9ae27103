"""Figures of the body fits: one GRF curve, several stances, a fitted ensemble."""

from __future__ import annotations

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
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=8)
    ax_r.plot(t_ms, fit.model_grf - fit.grf, "-", color="C0", lw=1)
    ax_r.axhline(0, color="k", lw=0.6)
    ax_r.set_xlabel("time since touchdown (ms)")
    ax_r.set_ylabel("model - data (N)")
    ax_r.grid(alpha=0.3)
    return fig


def plot_stance_fit(fit, title: str):
    """A multi-stance fit: each stance's samples (dots) and its fitted model (lines), with R^2 and
    RMSE in the title. Returns the figure."""
    fig, ax = subplots(figsize=(7, 4.4), layout="constrained")
    for k, (t, f, m) in enumerate(zip(fit.ts, fit.grf, fit.model)):
        ax.plot(t * 1e3, m, "-", color="C3", lw=0.9, alpha=0.8, zorder=2, label="fitted model" if k == 0 else None)
        ax.plot(t * 1e3, f, ".", ms=2.5, color="0.2", alpha=0.6, zorder=3, label="measured" if k == 0 else None)
    ax.set_xlabel("time since threshold touchdown (ms)")
    ax.set_ylabel("vertical GRF (N)")
    ax.set_title(f"{title}\nR^2 {fit.r2:.3f}, RMSE {fit.rmse_N:.0f} N ({fit.rmse_BW:.3f} BW)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=8)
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
