"""Figures: GRF traces with their peaks marked, and GRF against displacement (Fig. 2b)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ._metrics import Metrics, metrics
from ._simulate import Run


def _pyplot():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_grf(
    runs: Sequence[Run],
    labels: Sequence[str],
    *,
    title: str = "",
    legend_title: str = "",
    mark_peaks: bool = True,
    ax=None,
    colors=None,
):
    """GRF (N) against time (ms) for several runs; impact and active peaks marked. Returns the figure."""
    plt = _pyplot()
    fig = ax.figure if ax is not None else plt.subplots(figsize=(7, 4.2), layout="constrained")[1].figure
    ax = ax or fig.axes[0]
    cmap = plt.get_cmap("viridis")
    colors = colors or [cmap(0.1 + 0.8 * i / max(len(runs) - 1, 1)) for i in range(len(runs))]
    for run, label, color in zip(runs, labels, colors):
        ax.plot(np.asarray(run.ts) * 1e3, np.asarray(run.grf), color=color, lw=1.6, label=label)
        if mark_peaks:
            m = metrics(run)
            _mark(ax, m, color)
    ax.set_xlabel("time since touchdown (ms)")
    ax.set_ylabel("vertical ground reaction force (N)")
    ax.set_xlim(0, float(np.asarray(runs[0].ts)[-1]) * 1e3)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title, fontsize=11)
    ax.legend(title=legend_title or None, fontsize=8, title_fontsize=8, loc="lower right", frameon=False)
    return fig


def _mark(ax, m: Metrics, color) -> None:
    if bool(m.has_impact_peak):
        ax.plot(float(m.impact_time) * 1e3, float(m.impact_peak), "v", color=color, ms=6, mec="k", mew=0.5)
    if bool(m.has_active_peak):
        ax.plot(float(m.active_time) * 1e3, float(m.active_peak), "o", color=color, ms=5, mec="k", mew=0.5)


def add_peak_legend_note(ax) -> None:
    """A small note explaining the markers."""
    ax.text(
        0.99, 0.99, "▼ impact peak   ● active peak", transform=ax.transAxes, ha="right", va="top", fontsize=8,
        color="0.3",
    )  # fmt: skip


def plot_grf_displacement(run: Run, *, mass_index: int = 2, title: str = "", ax=None):
    """GRF (N) against the downward displacement (mm) of one mass (default m3, Fig. 2b), loading phase."""
    plt = _pyplot()
    fig = ax.figure if ax is not None else plt.subplots(figsize=(6, 4.2), layout="constrained")[1].figure
    ax = ax or fig.axes[0]
    x = np.asarray(run.states[:, mass_index]) * 1e3
    f = np.asarray(run.grf)
    loading = slice(0, int(np.argmax(x)) + 1)  # until the mass reaches its lowest point
    ax.plot(x[loading], f[loading], color="C3", lw=1.8)
    ax.set_xlabel(f"downward displacement of m{mass_index + 1} (mm)")
    ax.set_ylabel("vertical ground reaction force (N)")
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title, fontsize=11)
    return fig
