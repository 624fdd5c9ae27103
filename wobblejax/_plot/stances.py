"""The figure of a trial's stances and their ensemble (``wobblejax stances --plot``)."""

from __future__ import annotations

from . import subplots


def plot_stances(result, title: str):
    """A trial's stances (grey) and their ensemble mean +- SD (red), against time since touchdown
    (ms) and against stance (%), impact peaks marked. Returns the figure."""
    fig, (ax, ax_n) = subplots(1, 2, figsize=(10, 4), layout="constrained")
    for s in result:
        ax.plot(s.t * 1e3, s.force, color="0.75", lw=0.6)
        ax_n.plot(100 * s.t / s.contact_time, s.force, color="0.75", lw=0.6)
    t, mean, sd, _ = result.ensemble_curves()
    ax.fill_between(t * 1e3, mean - sd, mean + sd, color="C3", alpha=0.4, lw=0, zorder=3)
    ax.plot(t * 1e3, mean, color="C3", lw=1.6, zorder=4, label=f"mean +- SD of {len(result)} stances")
    imp_t, imp_f = result.metric("impact_time_s"), result.metric("impact_peak_N")
    ax.plot(imp_t * 1e3, imp_f, ".", color="C0", ms=3, label="impact peaks")
    frac, nmean, nsd, _ = result.normalised_curves()
    ax_n.fill_between(100 * frac, nmean - nsd, nmean + nsd, color="C3", alpha=0.4, lw=0, zorder=3)
    ax_n.plot(100 * frac, nmean, color="C3", lw=1.6, zorder=4)
    ax.set_xlabel("time since touchdown (ms)")
    ax_n.set_xlabel("stance (%)")
    for a in (ax, ax_n):
        a.set_ylabel("vertical GRF (N)")
        a.grid(alpha=0.3)
        a.set_ylim(bottom=0)
    ax.legend(frameon=False, fontsize=8)
    fig.suptitle(title, fontsize=10)
    return fig
