"""Every figure of the package, one module a family, and the one way to write a figure to disk.

``grf`` (GRF traces, GRF against displacement, a model's description for titles), ``pendulum`` (the
pendulum test and the shoe fit), ``sensitivity`` (the tornado chart), ``stances`` (a trial's stances and
their ensemble), ``fits`` (a body fit, a stance fit, a fitted ensemble), ``sweep`` (a sweep's metrics),
``paper`` (the figures of ``wobblejax reproduce``). Each function returns its figure; ``save_figure``
writes it (PNG, atomically) and closes it.
"""

from __future__ import annotations

import os
import sys

from .._atomic import atomic_path

#: Resolution of every saved figure (dots per inch).
DPI = 130


def pyplot():
    """matplotlib.pyplot on the Agg backend (files, no display), or a notebook's inline backend."""
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _pyplot_in_use() -> bool:
    """A notebook or a script with pyplot: the package's figures are pyplot's too (they show inline
    and in ``plt.show()`` as before)."""
    return any(name in sys.modules for name in ("matplotlib.pyplot", "IPython"))


def subplots(nrows: int = 1, ncols: int = 1, **kwargs):
    """``plt.subplots(nrows, ncols, **kwargs)`` for the package's figures. Without pyplot in use (the
    command line) a bare ``matplotlib.figure.Figure``: importing pyplot and resolving its backend
    is a noticeable part of a short command, and a figure that is only written to a file needs neither."""
    if _pyplot_in_use():
        return pyplot().subplots(nrows, ncols, **kwargs)
    from matplotlib.figure import Figure

    grid_keys = ("sharex", "sharey", "squeeze", "width_ratios", "height_ratios", "subplot_kw", "gridspec_kw")
    grid = {key: kwargs.pop(key) for key in grid_keys if key in kwargs}
    fig = Figure(**kwargs)
    return fig, fig.subplots(nrows, ncols, **grid)


def colormap(name: str):
    """The matplotlib colormap ``name`` (``plt.get_cmap`` without pyplot)."""
    import matplotlib

    return matplotlib.colormaps[name]


def save_figure(fig, path: str | os.PathLike, *, fsync: bool = False, close: bool = True) -> None:
    """Write ``fig`` to ``path`` as a PNG, atomically (a killed run leaves no half-written file), and
    close it (``close=False`` keeps it open for a caller that returns it). ``fsync``: flush to disk
    before the file takes its name (sweeps, which resume)."""

    try:
        with atomic_path(path, fsync=fsync) as tmp:
            fig.savefig(tmp, dpi=DPI, format="png")
    finally:
        if close and "matplotlib.pyplot" in sys.modules:  # a bare Figure has nothing to close
            pyplot().close(fig)
