"""The figures of ``wobblejax reproduce``: Fig. 2a, Fig. 2b and the families of Fig. 3 (Liu & Nigg 2000)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._metrics import metrics
from .._reproduce import STRAIGHT_FACTOR, V0, Family, Results
from . import save_figure
from .grf import loading_end, plot_grf, plot_grf_displacement

#: The paper's hard-shoe impact peak (section 3, Fig. 2a): 1353 N at about 23 ms.
PAPER_IMPACT = (0.023, 1353.0)


def figure_2a(r: Results):
    """The soft and hard shoes' GRF, with the paper's hard-shoe impact peak beside them."""
    t, f = PAPER_IMPACT
    return plot_grf([r.soft, r.hard], ["soft shoe", "hard shoe"], colors=["C0", "C3"],
                    points=[(t, f, f"paper, hard shoe: {f:.0f} N at about {1e3 * t:.0f} ms")],
                    title=f"Fig. 2a: soft vs hard shoe (Table 1 body, v0 = {V0} m/s)")  # fmt: skip


def figure_2b(r: Results):
    """GRF against m3's displacement over the loading phase; each region's fitted line drawn across
    the region (black, cut at the top of the axes), over the stretch it was fitted to (grey band).
    The first region (touchdown to the impact peak, a few mm of 90) is repeated in a zoomed inset so
    that its fit can be seen. Returns the figure."""
    fig = plot_grf_displacement(r.hard, title="Fig. 2b: GRF vs m3 displacement, loading phase, hard shoe")
    ax = fig.axes[0]
    m = metrics(r.hard)
    end = loading_end(r.hard, m)
    x3 = np.asarray(r.hard.states[: end + 1, 2])
    grf = np.asarray(r.hard.grf)[: end + 1]
    impact_x = float(np.interp(float(m.impact_time), np.asarray(r.hard.ts)[: len(x3)], x3))
    top = 1.08 * float(np.max(grf))
    regions = ((0.0, impact_x), (r.stiffness[1][2], float(x3[-1])))  # touchdown to impact; on to the end
    inset = ax.inset_axes([0.14, 0.63, 0.26, 0.31])  # above the dip, left of the second band
    inset.plot(x3 * 1e3, grf, color="C3", lw=1.5)
    for (slope, intercept, lo, hi), (a, b), ls in zip(r.stiffness, regions, ("--", ":"), strict=True):
        band = np.linspace(lo, hi, 20)
        x = np.linspace(min(a, lo), max(b, hi), 200)
        x = x[slope * x + intercept <= top]  # the line ends where it leaves the axes
        for where in (ax, inset):
            where.plot(band * 1e3, slope * band + intercept, "-", color="0.5", lw=7, alpha=0.35,
                       solid_capstyle="butt", zorder=1)  # fmt: skip
        ax.plot(x * 1e3, slope * x + intercept, ls, color="k", lw=1.3, zorder=3,
                label=f"slope {slope / 1e3:.0f} kN/m, fitted over {1e3 * lo:.1f}-{1e3 * hi:.1f} mm")  # fmt: skip
        inset.plot(x * 1e3, slope * x + intercept, ls, color="k", lw=1.1, zorder=3)
    peak = float(m.impact_peak)
    inset.set_xlim(0, 1.25 * impact_x * 1e3)
    inset.set_ylim(0, 1.15 * peak)
    inset.set_title("zoom: touchdown to the impact peak", fontsize=7)
    inset.tick_params(labelsize=7)
    inset.grid(alpha=0.3)
    ax.indicate_inset_zoom(inset, edgecolor="0.4")
    ax.set_ylim(0, top)
    ax.legend(frameon=False, fontsize=8, loc="lower right", title_fontsize=8,
              title=f"grey: the straight part (dF/dx3 varies by under a factor {STRAIGHT_FACTOR:g})")  # fmt: skip
    return fig


def figure_family(key: str, fam: Family):
    """One sweep's GRF curves, the Table 1 member thicker, a mass ratio's constant sum named."""
    held = f" ({fam.held})" if fam.held else ""
    return plot_grf(fam.runs, [fam.value_label(k) for k in range(len(fam.runs))], legend_title=fam.label,
                    highlight=fam.table1, title=f"Fig. {key[3:]}: {fam.label}, hard shoe{held}")  # fmt: skip


def save_figures(r: Results, out: Path) -> dict[str, str]:
    """Every figure of the report, written into ``out``: ``{figure: file name}``."""
    files = {}

    def save(fig, name):
        save_figure(fig, out / name)
        files[name.split(".")[0]] = name

    save(figure_2a(r), "fig2a.png")
    save(figure_2b(r), "fig2b.png")
    for key, fam in r.families.items():
        save(figure_family(key, fam), f"{key}.png")
    return files
