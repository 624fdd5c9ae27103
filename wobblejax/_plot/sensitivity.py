"""The tornado chart of a local sensitivity table (``wobblejax sensitivity --plot``)."""

from __future__ import annotations

import math
from collections.abc import Sequence

from .._names import BODY_FIELDS, METRIC_UNITS, SHOE_FIELDS
from . import subplots

_METRIC_LABELS = {
    "impact_peak": "impact peak",
    "impact_time": "time of impact peak",
    "active_peak": "active peak",
    "active_time": "time of active peak",
    "loading_rate": "average loading rate",
    "max_loading_rate": "max loading rate (20-80%)",
    "contact_time": "contact time",
}


def _owned(parameter: str) -> str:
    """A tornado label naming who owns the parameter: ``body k1``, ``shoe c``, ``shoe b*``, ``v0``."""
    if parameter in BODY_FIELDS:
        return f"body {parameter}"
    if parameter in SHOE_FIELDS:
        return f"shoe {parameter}" + ("*" if parameter in ("b", "d", "e") else "")
    return parameter


def plot_tornado(table, *, metrics: Sequence[str] | None = None, top: int = 18, title: str = ""):
    """Tornado chart of the elasticities (d ln metric / d ln parameter), one panel per metric.

    Bars are sorted by magnitude, largest on top; ``top`` keeps the largest ones. Returns the figure.
    """
    names = list(metrics or table.elasticities)
    fig, axes = subplots(1, len(names), figsize=(3.3 * len(names) + 0.8, 0.26 * min(top, 18) + 1.6),
                             layout="constrained", squeeze=False)  # fmt: skip
    for ax, m in zip(axes[0], names, strict=True):
        row = {p: v for p, v in table.elasticities[m].items() if math.isfinite(v)}
        order = sorted(row, key=lambda p: abs(row[p]))[-top:]
        vals = [row[p] for p in order]
        colors = ["C3" if v > 0 else "C0" for v in vals]
        ax.barh(range(len(order)), vals, color=colors)
        ax.set_yticks(range(len(order)), [_owned(p) for p in order], fontsize=8)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel("elasticity  d ln(metric) / d ln(parameter)", fontsize=8)
        value = table.values[m]
        unit = METRIC_UNITS[m]
        if unit == "s":
            shown = f"{value * 1e3:.2f} ms"
        elif unit == "N/s":
            shown = f"{value / 1e3:.4g} kN/s"
        else:
            shown = f"{value:.4g} {unit}"
        ax.set_title(f"{_METRIC_LABELS[m]} ({shown})", fontsize=9)
        ax.grid(axis="x", alpha=0.3)
        ax.tick_params(axis="x", labelsize=8)
    note = ("+1% in a parameter changes the metric by (elasticity)%; red: metric rises, blue: metric falls\n"
            "* exponents b, d, e: their elasticities depend on the unit of x1 (here m), since x^b = (x/1 m)^b")  # fmt: skip
    fig.suptitle(f"{title or 'Local sensitivity'}\n{note}", fontsize=9)
    return fig
