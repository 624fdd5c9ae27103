"""The figure of a study (``wobblejax study``, ``wj.study``): models against trials."""

from __future__ import annotations

import math
import textwrap

import numpy as np

from . import colormap, subplots

PANELS = (("heldout_r2", "held-out R^2", 1.0), ("impact_peak_error", "impact peak error (%)", 100.0),
          ("pinned", "parameters pinned\n(95% CI within x2)", 1.0))  # fmt: skip


def plot_study(rows):
    """Three panels over the trials (x), one marker per model: the held-out R^2, the impact peak error
    against the filtered measured stances (%, model minus measured), and how many shared parameters the
    data pin down (of how many). A failed task, or a score that does not exist, is left out and listed
    under the panels. Returns the figure."""
    trials = list(dict.fromkeys(r["trial"] for r in rows))
    models = list(dict.fromkeys(r["model"] for r in rows))
    fig, axes = subplots(len(PANELS), 1, figsize=(max(6.0, 1.2 * len(trials) + 3), 8.5), sharex=True)
    colors = colormap("tab10")
    width = 0.6 / max(len(models), 1)
    missing = []
    for ax, (key, label, scale) in zip(axes, PANELS):
        for j, model in enumerate(models):
            xs, ys = [], []
            for i, trial in enumerate(trials):
                row = next((r for r in rows if r["trial"] == trial and r["model"] == model), None)
                value = None if row is None or row["status"] != "ok" else row.get(key)
                if value is None or (isinstance(value, float) and not math.isfinite(value)):
                    missing.append(f"{trial} x {model}: {key}" + (" (failed)" if row and row["status"] != "ok" else ""))
                    continue
                xs.append(i + (j - (len(models) - 1) / 2) * width)
                ys.append(float(value) * scale)
            ax.plot(xs, ys, "o", color=colors(j % 10), label=model, markersize=7)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if key == "impact_peak_error":
            ax.axhline(0.0, color="0.5", lw=0.8)
        if key == "pinned":
            shared = [r["shared"] for r in rows if r.get("shared")]
            if shared:
                ax.set_ylim(-0.5, max(shared) + 0.5)
                ax.set_yticks(np.arange(0, max(shared) + 1))
    axes[0].legend(fontsize=8, loc="best")
    axes[-1].set_xlim(-0.5, len(trials) - 0.5)
    axes[-1].set_xticks(range(len(trials)))
    axes[-1].set_xticklabels(trials, rotation=20, ha="right", fontsize=8)
    axes[0].set_title(f"study: {len(trials)} trial(s) x {len(models)} model(s)")
    note = ""
    if missing:
        shown = "; ".join(missing[:6]) + (f"; and {len(missing) - 6} more" if len(missing) > 6 else "")
        note = "\n".join(textwrap.wrap(f"not shown (no value): {shown}", 110))
        fig.text(0.01, 0.005, note, fontsize=7, va="bottom")
    fig.tight_layout(rect=(0, 0.02 * (note.count("\n") + 1) if note else 0, 1, 1))
    return fig
