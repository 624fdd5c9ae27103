"""Every figure of the package, one module a family, and the one way to write a figure to disk.

``grf`` (GRF traces, GRF against displacement, a model's description for titles), ``pendulum`` (the
pendulum test and the shoe fit), ``sensitivity`` (the tornado chart), ``stances`` (a trial's stances and
their ensemble), ``fits`` (a body fit, a stance fit, a fitted ensemble), ``sweep`` (a sweep's metrics),
``paper`` (the figures of ``wobblejax reproduce``). Each function returns its figure; ``save_figure``
writes it (PNG, atomically) and closes it.
"""

from __future__ import annotations

import os

#: Resolution of every saved figure (dots per inch).
DPI = 130


def pyplot():
    """matplotlib.pyplot on the Agg backend (files, no display), or a notebook's inline backend."""
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | os.PathLike, *, fsync: bool = False, close: bool = True) -> None:
    """Write ``fig`` to ``path`` as a PNG, atomically (a killed run leaves no half-written file), and
    close it (``close=False`` keeps it open for a caller that returns it). ``fsync``: flush to disk
    before the file takes its name (sweeps, which resume)."""
    from .._atomic import atomic_path

    try:
        with atomic_path(path, fsync=fsync) as tmp:
            fig.savefig(tmp, dpi=DPI, format="png")
    finally:
        if close:
            pyplot().close(fig)
