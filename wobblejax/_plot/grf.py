"""Figures: GRF traces with their peaks marked, and GRF against displacement (Fig. 2b)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .._names import BODY_UNITS, SHOE_UNITS
from .._params import Body, Shoe
from . import colormap, subplots

if TYPE_CHECKING:  # the metrics and the solve are imported where a GRF is drawn (a sweep's figure needs neither)
    from .._results import Metrics
    from .._simulate import Run

#: Legend labels of the peak markers (▼, ● in ``plot_grf``): the key sits in the legend, not over a curve.
IMPACT_KEY, ACTIVE_KEY = "impact peak", "active peak"


def plot_grf(
    runs: Sequence[Run],
    labels: Sequence[str],
    *,
    title: str = "",
    legend_title: str = "",
    mark_peaks: bool = True,
    ax=None,
    colors=None,
    highlight: int | None = None,
    points: Sequence[tuple[float, float, str]] = (),
):
    """GRF (N) against time (ms) for several runs; impact (▼) and active (●) peaks marked, their key
    in the legend. ``highlight``: index of a run drawn thicker (e.g. the Table 1 member of a family);
    ``points``: ``(t s, F N, label)`` reference values (e.g. the paper's) drawn as black stars.
    Returns the figure."""
    from matplotlib.lines import Line2D

    from .._metrics import metrics  # diffrax: a warm sweep's figure (no GRF curve) imports none

    fig = ax.figure if ax is not None else subplots(figsize=(7, 4.2), layout="constrained")[1].figure
    ax = ax or fig.axes[0]
    cmap = colormap("viridis")
    colors = colors or [cmap(0.1 + 0.8 * i / max(len(runs) - 1, 1)) for i in range(len(runs))]
    for k, (run, label, color) in enumerate(zip(runs, labels, colors, strict=True)):
        thick = k == highlight
        ax.plot(np.asarray(run.ts) * 1e3, np.asarray(run.grf), color=color, lw=2.6 if thick else 1.4, label=label,
                zorder=3 if thick else 2)  # fmt: skip
        if mark_peaks:
            _mark(ax, metrics(run), color)
    for t, f, label in points:
        ax.plot(t * 1e3, f, "*", color="k", ms=11, zorder=5, label=label)
    ax.set_xlabel("time since touchdown (ms)")
    ax.set_ylabel("vertical ground reaction force (N)")
    ax.set_xlim(0, float(np.asarray(runs[0].ts)[-1]) * 1e3)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(wrap(title), fontsize=10)
    handles, names = ax.get_legend_handles_labels()
    if mark_peaks:
        key = dict(color="0.45", ls="none", mec="k", mew=0.5)
        handles += [Line2D([], [], marker="v", ms=6, **key), Line2D([], [], marker="o", ms=5, **key)]
        names += [IMPACT_KEY, ACTIVE_KEY]
    ax.legend(handles, names, title=legend_title or None, fontsize=8, title_fontsize=8, loc="lower right",
              frameon=True, framealpha=0.9, edgecolor="none")  # fmt: skip
    return fig


def wrap(text: str, width: int = 90) -> str:
    """Each line of a title wrapped at ``width`` characters (a long model description stays in the figure)."""
    import textwrap

    return "\n".join(textwrap.fill(line, width) for line in text.split("\n"))


def _mark(ax, m: Metrics, color) -> None:
    if bool(m.has_impact_peak):
        ax.plot(float(m.impact_time) * 1e3, float(m.impact_peak), "v", color=color, ms=6, mec="k", mew=0.5, zorder=4)
    if bool(m.has_active_peak):
        ax.plot(float(m.active_time) * 1e3, float(m.active_peak), "o", color=color, ms=5, mec="k", mew=0.5, zorder=4)


def loading_end(run: Run, m: Metrics | None = None) -> int:
    """Index of the last sample of the loading phase (Fig. 2b): the active peak, the GRF's maximum
    after the impact; without one, the lowest point of m3."""
    from .._metrics import metrics  # diffrax: a warm sweep's figure (no GRF curve) imports none

    m = metrics(run) if m is None else m
    ts = np.asarray(run.ts)
    if bool(m.has_active_peak):
        return int(min(np.searchsorted(ts, float(m.active_time)), len(ts) - 1))
    return int(np.argmax(np.asarray(run.states[:, 2])))


def plot_grf_displacement(run: Run, *, mass_index: int = 2, title: str = "", ax=None):
    """GRF (N) against the downward displacement (mm) of one mass (default m3, Fig. 2b), over the
    loading phase (touchdown to the active peak, :func:`loading_end`), peaks marked as in
    :func:`plot_grf`."""
    from .._metrics import metrics  # diffrax: a warm sweep's figure (no GRF curve) imports none

    fig = ax.figure if ax is not None else subplots(figsize=(6.4, 4.4), layout="constrained")[1].figure
    ax = ax or fig.axes[0]
    m = metrics(run)
    end = loading_end(run, m)
    ts = np.asarray(run.ts)
    x = np.asarray(run.states[: end + 1, mass_index]) * 1e3
    f = np.asarray(run.grf)[: end + 1]
    ax.plot(x, f, color="C3", lw=1.8, label="model, touchdown to the active peak")
    for has, t, marker, name in ((m.has_impact_peak, m.impact_time, "v", IMPACT_KEY),
                                 (m.has_active_peak, m.active_time, "o", ACTIVE_KEY)):  # fmt: skip
        if bool(has):
            xs = np.interp(float(t), ts[: end + 1], x)
            fs = np.interp(float(t), ts[: end + 1], f)
            ax.plot(xs, fs, marker, color="C3", mec="k", mew=0.5, ms=6, ls="none", label=name, zorder=4)
    ax.set_xlabel(f"downward displacement of m{mass_index + 1} (mm)")
    ax.set_ylabel("vertical ground reaction force (N)")
    ax.set_xlim(left=min(0.0, float(x.min())))
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title, fontsize=11)
    return fig


def describe_model(body, shoe) -> str:
    """``Table 1 body, hard shoe (Table 2)``, naming every field that differs from the tables, for a
    figure's title (e.g. ``Table 1 body with k1 = 7000 N/m, soft shoe (Table 2) with b = 1.4``)."""

    def changed(obj, ref, units):
        out = [f"{n} = {float(getattr(obj, n)):.4g} {units[n]}".rstrip() for n in units
               if not np.isclose(float(getattr(obj, n)), float(getattr(ref, n)), rtol=1e-9, atol=0)]  # fmt: skip
        return f" with {', '.join(out)}" if out else ""

    def n_diff(ref):
        return sum(not np.isclose(float(getattr(shoe, n)), float(getattr(ref, n))) for n in SHOE_UNITS)

    hard, soft = Shoe.hard(), Shoe.soft()
    base, name = (soft, "soft") if n_diff(soft) < n_diff(hard) else (hard, "hard")  # the nearer table shoe
    return f"Table 1 body{changed(body, Body(), BODY_UNITS)}, {name} shoe (Table 2){changed(shoe, base, SHOE_UNITS)}"
