"""The figure of a sweep (``SweepResult.plot``, ``wobblejax sweep --plot``)."""

from __future__ import annotations

import numpy as np

from .._names import GRID_UNITS as UNITS
from .._names import METRIC_KEYS
from .._params import member_model
from ..models import DEFAULT
from . import colormap, subplots
from .grf import describe_model, plot_grf, wrap


def axis_label(name: str) -> str:
    """A grid axis's label with its unit; a mass ratio says which sum it holds."""
    if name == "r_lm":
        return "r_lm = m1/m2 (m1 + m2 constant)"
    if name == "r_um":
        return "r_um = m3/m4 (m3 + m4 constant)"
    unit = UNITS.get(name, "")
    return f"{name} ({unit})" if unit else name


def plot_sweep(result, *, kind: str = "metrics", metrics=("impact_peak", "active_peak"), max_curves: int = 7):
    """``kind="metrics"``: each metric (N, s or N/s) against the first grid axis, one line per value of
    the second axis (others at their first value). ``kind="grf"``: a family of GRF curves like Fig. 3,
    re-simulated for up to ``max_curves`` values along the first axis. Returns the figure."""
    names = list(result.grid)
    first = names[0]
    label = axis_label(first)
    swept = result.model
    default = swept is None or swept.name == "liu_nigg_2000"
    model = (describe_model(result.body, result.shoe) if default else f"model {swept.name}, its defaults") + (
        "" if "v0" in names else f", v0 = {result.v0:g} m/s")
    if kind == "grf":
        from .._simulate import simulate  # diffrax: only for GRF curves (a warm --plot imports none)

        values = result.grid[first]
        pick = np.unique(np.linspace(0, len(values) - 1, min(max_curves, len(values))).round().astype(int))
        runs, labels = [], []
        for i in pick:
            index = (i,) + (0,) * (len(names) - 1)
            point = {k: v[index] for k, v in result.points().items()}
            body, shoe, v0 = member_model(result.body, result.shoe, result.v0, point, swept or DEFAULT)
            runs.append(simulate(body, shoe, v0=v0, t1=result.t1, area=result.area, model=swept or DEFAULT))
            labels.append(f"{first} = {values[i]:.4g} {UNITS.get(first, '')}".rstrip())
        fixed = ", ".join(f"{n} = {result.grid[n][0]:.4g} {UNITS.get(n, '')}".rstrip() for n in names[1:])
        title = f"GRF while {first} varies" + (f" ({fixed})" if fixed else "") + f"\n{model}"
        fig = plot_grf(runs, labels, title=title)
    elif kind == "metrics":
        metrics = [metrics] if isinstance(metrics, str) else list(metrics)
        unknown = [m for m in metrics if m not in METRIC_KEYS]
        if unknown:
            raise ValueError(f"unknown metric {unknown[0]!r} (known: {', '.join(METRIC_KEYS)})")
        fig, axes = subplots(
            1, len(metrics), figsize=(5.2 * len(metrics), 4), layout="constrained", squeeze=False
        )
        second = names[1] if len(names) > 1 else None
        lines = range(min(len(result.grid[second]), max_curves)) if second else [None]
        cmap = colormap("viridis")
        for ax, metric in zip(axes[0], metrics, strict=True):
            data = getattr(result.metrics, metric)
            for j, line in enumerate(lines):
                index = (slice(None),) + ((line,) if second else ()) + (0,) * max(len(names) - 2, 0)
                tag = f"{second} = {result.grid[second][line]:.4g} {UNITS.get(second, '')}" if second else None
                color = cmap(0.1 + 0.8 * j / max(len(lines) - 1, 1)) if second else "C0"
                ax.plot(result.grid[first], data[index], marker="o", ms=3, lw=1.5, color=color, label=tag)
            key = METRIC_KEYS[metric]
            unit = key.rsplit("_", 1)[-1] if not key.endswith("per_s") else "N/s"
            ax.set_xlabel(label)
            ax.set_ylabel(f"{metric.replace('_', ' ')} ({unit})")
            absent = int(np.sum(np.isnan(data) & (result.status == 0)))  # a feature that does not exist
            none = f" (none at {absent} of {data.size} points: not drawn)" if absent else ""
            ax.set_title(metric.replace("_", " ") + none, fontsize=11)
            ax.grid(alpha=0.3)
            if second:
                ax.legend(fontsize=8, frameon=False)
        failed = int((result.status != 0).sum())
        if failed:
            model += f"\n{failed} failed member{'s' if failed > 1 else ''} not shown (NaN)"
        fig.suptitle(wrap(model, 40 + 60 * len(metrics)), fontsize=10)
    else:
        raise ValueError(f"plot kind must be 'metrics' or 'grf', got {kind!r}")
    return fig
