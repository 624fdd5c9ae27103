"""The figure of a trial's stances and their ensemble (``wobblejax stances --plot``)."""

from __future__ import annotations

import os

import numpy as np

from . import subplots


def _title(result) -> str:
    name = os.path.basename(result.trace.source)
    with_peak = sum(bool(s.metrics["has_impact_peak"]) for s in result)
    return (f"{name}: {len(result)} stances (touchdown at {result.threshold:g} N); metrics of the "
            f"{result.filter['kind']}; an impact peak in {with_peak} of {len(result)}")  # fmt: skip


def plot_stances(result, title: str | None = None):
    """A trial's stances (grey) and their ensemble mean +- SD (red), against time since touchdown
    (ms) and against stance (%), impact peaks marked; and the first 80 ms of one typical stance as
    measured and as filtered, with its impact peak and 20-80% loading band.
    ``title``: default the file's name, the stance count and the filter. Returns the figure."""
    fig, (ax, ax_n, ax_z) = subplots(1, 3, figsize=(15, 4.4), layout="constrained")
    for k, s in enumerate(result):
        label = f"each stance ({len(result)})" if k == 0 else None
        ax.plot(s.t * 1e3, s.force, color="0.75", lw=0.6, label=label)
        ax_n.plot(100 * s.t / s.contact_time, s.force, color="0.75", lw=0.6, label=label)
    t, mean, sd, _ = result.ensemble_curves()
    ax.fill_between(t * 1e3, mean - sd, mean + sd, color="C3", alpha=0.4, lw=0, zorder=3)
    ax.plot(t * 1e3, mean, color="C3", lw=1.6, zorder=4, label="mean +- SD over the stances in contact")
    imp_t, imp_f = result.metric("impact_time_s"), result.metric("impact_peak_N")
    seen = np.isfinite(imp_f)
    ax.plot(imp_t * 1e3, imp_f, "o", color="C0", ms=3, zorder=5,
            label=f"impact peaks ({int(seen.sum())} of {len(result)} stances)")  # fmt: skip
    frac, nmean, nsd, _ = result.normalised_curves()
    ax_n.fill_between(100 * frac, nmean - nsd, nmean + nsd, color="C3", alpha=0.4, lw=0, zorder=3)
    ax_n.plot(100 * frac, nmean, color="C3", lw=1.6, zorder=4, label="mean +- SD")
    ax.set_xlabel("time since touchdown (ms)")
    ax_n.set_xlabel("stance (% of contact time)")
    ax.set_title("stances against time", fontsize=10)
    ax_n.set_title("stances against stance fraction", fontsize=10)
    _one_stance(ax_z, result)
    for a in (ax, ax_n, ax_z):
        a.set_ylabel("vertical GRF (N)")
        a.grid(alpha=0.3)
        a.set_ylim(bottom=0)
        a.legend(fontsize=8, loc="upper left" if a is ax_z else "lower center")
    fig.suptitle(title or _title(result), fontsize=10)
    return fig


def _one_stance(ax, result) -> None:
    """The first 80 ms of a typical stance (of median impact peak among those with one, else of median
    contact time): raw samples, the filtered force, its metrics."""
    with_peak = [s for s in result if s.metrics["has_impact_peak"]]
    pool, key = (with_peak, "impact_peak_N") if with_peak else (list(result), "contact_time_s")
    s = sorted(pool, key=lambda s: s.metrics[key])[len(pool) // 2]
    what = "median impact peak" if with_peak else "median contact time"
    keep = s.t <= 0.08
    t_ms = s.t[keep] * 1e3
    ax.plot(t_ms[1:], s.measured_force[keep][1:], ".", color="k", ms=4, label="measured samples")
    if result.lowpass_hz is not None:
        ax.plot(t_ms, s.force[keep], color="C0", lw=1.5, label=f"low-pass {result.lowpass_hz:g} Hz")
    m = s.metrics
    if m["has_impact_peak"]:
        ax.plot(m["impact_time_s"] * 1e3, m["impact_peak_N"], "o", mfc="none", mec="C3", ms=9,
                label=f"impact peak {m['impact_peak_N']:.0f} N at {m['impact_time_s'] * 1e3:.1f} ms")  # fmt: skip
        for level in (0.2, 0.8):
            ax.axhline(level * m["impact_peak_N"], color="C2", lw=0.8, ls="--")
        ax.plot([], [], color="C2", lw=0.8, ls="--",
                label=f"20-80% band: max {m['max_loading_rate_N_per_s'] / 1e3:.0f} kN/s")  # fmt: skip
    else:
        ax.plot([], [], " ", label="no impact peak")
    ax.set_xlabel("time since touchdown (ms)")
    ax.set_title(f"stance {s.index + 1} ({what}), first 80 ms", fontsize=10)
