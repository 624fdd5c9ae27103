"""Figures of the pendulum test and of the shoe fit: force against deformation and against time."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import colormap, subplots


def plot_pendulum(runs, labels: Sequence[str], *, title: str = "", noisy_forces=None):
    """Force against deformation (the hysteresis loop) and against time, for in-contact samples.

    ``noisy_forces``: optional per-run force arrays (in-contact samples) drawn as dots.
    """
    fig, (ax_x, ax_t) = subplots(1, 2, figsize=(10, 4.2), layout="constrained")
    cmap = colormap("viridis")
    for k, (run, label) in enumerate(zip(runs, labels, strict=True)):
        color = cmap(0.1 + 0.8 * k / max(len(runs) - 1, 1))
        keep = np.asarray(run.in_contact)
        x = np.asarray(run.deformation)[keep] * 1e3
        t = np.asarray(run.ts)[keep] * 1e3
        f = np.asarray(run.force)[keep]
        ax_x.plot(x, f, color=color, lw=1.6, label=label, zorder=2)
        ax_t.plot(t, f, color=color, lw=1.6, label=label, zorder=2)
        if noisy_forces is not None:  # grey dots over the line, so the line never hides them
            noisy = "samples with noise (the CSV)" if k == 0 else None
            ax_x.plot(x, noisy_forces[k], ".", color="0.25", ms=2, alpha=0.6, zorder=3)
            ax_t.plot(t, noisy_forces[k], ".", color="0.25", ms=2, alpha=0.6, zorder=3, label=noisy)
    ax_x.set_xlabel("deformation (mm)")
    ax_t.set_xlabel("time since first contact (ms)")
    for ax in (ax_x, ax_t):
        ax.set_ylabel("force (N)")
        ax.grid(alpha=0.3)
        ax.set_xlim(left=0)
        ax.set_ylim(bottom=min(0.0, ax.get_ylim()[0]))
    ax_t.legend(fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=11)
    return fig


def plot_shoe_fit(shoe_fit, *, title: str = ""):
    """Measured curves (dots) against the fitted pendulum (lines), force against deformation and
    against time, with the force residuals below. Returns the figure."""
    fig, axes = subplots(
        2, 2, figsize=(10, 6), layout="constrained", sharex="col", gridspec_kw={"height_ratios": [3, 1]}
    )
    (ax_x, ax_t), (res_x, res_t) = axes
    cmap = colormap("viridis")
    n = len(shoe_fit.curves)
    for k, curve in enumerate(shoe_fit.curves):
        color = cmap(0.1 + 0.8 * k / max(n - 1, 1))
        model = shoe_fit.predict(k)
        x = np.asarray(curve.deformation) * 1e3
        t = (np.asarray(curve.time) - shoe_fit.t_contact[k]) * 1e3
        fm = np.asarray(model.force)
        label = f"v0 = {shoe_fit.v0[k]:.3g} m/s"
        # data in grey dots drawn over the fitted lines, so the fit never hides them
        ax_x.plot(np.asarray(model.deformation) * 1e3, fm, color=color, lw=1.5, label=label, zorder=2)
        ax_x.plot(x, curve.force, ".", color="0.25", ms=2.5, alpha=0.7, zorder=3)
        ax_t.plot(t, fm, color=color, lw=1.5, label=label, zorder=2)
        ax_t.plot(t, curve.force, ".", color="0.25", ms=2.5, alpha=0.7, zorder=3)
        res_x.plot(x, fm - curve.force, ".", color=color, ms=2)
        res_t.plot(t, fm - curve.force, ".", color=color, ms=2)
    ax_x.set_ylabel("force (N)")
    ax_t.set_ylabel("force (N)")
    res_x.set_ylabel("model - data (N)")
    res_t.set_ylabel("model - data (N)")
    res_x.set_xlabel("deformation (mm)")
    res_t.set_xlabel("time since first contact (ms)")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    ax_t.legend(fontsize=8, frameon=False, title="grey dots: data, lines: fit", title_fontsize=8)
    s = shoe_fit.shoe
    summary = (
        f"a = {float(s.a):.4g} N/m^b, b = {float(s.b):.4g}, c = {float(s.c):.4g} N s^e/m^(d+e), "
        f"d = {float(s.d):.4g}, e = {float(s.e):.4g}; RMS residual {shoe_fit.result.rmse:.3g} N"
    )
    fig.suptitle(f"{title}\n{summary}" if title else summary, fontsize=10)
    return fig
