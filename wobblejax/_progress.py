"""Progress on stderr for the waits a command would otherwise sit through in silence (tqdm)."""

from __future__ import annotations

import contextlib
import sys
import threading

#: Seconds a wait runs before its line appears (a module constant, so tests can set it to 0).
DELAY = 2.0


class Line:
    """The text of one waiting line: ``desc``, then the step the wait is at (``note``)."""

    def __init__(self, desc: str):
        self.desc, self.step = desc, ""
        self.bar = None
        self._lock = threading.Lock()

    @property
    def text(self) -> str:
        return f"{self.desc}, {self.step}" if self.step else self.desc

    def note(self, step: str) -> None:
        """Say what step the wait is at (e.g. ``start 2 of 4``); shown at once if the line is up."""
        with self._lock:
            self.step = step
            if self.bar is not None:
                self.bar.set_description_str(self.text)

    def steps(self, what: str):
        """A ``(k, n)`` callback that notes ``{what} k of n`` (for ``fit(..., progress=)``)."""
        return lambda k, n: self.note(f"{what} {k} of {n}")


@contextlib.contextmanager
def waiting(desc: str, enabled: bool = True, delay: float | None = None, every: float = 0.5):
    """While the block runs, after ``delay`` s (``DELAY``), a line ``desc: 00:03`` on stderr,
    updated every ``every`` s and removed at the end. For one long call (a compile, a fit) that
    cannot report steps of its own, or that reports them through the yielded :class:`Line`
    (``line.note("start 2 of 4")``); nothing is shown if it ends within ``delay``."""
    line = Line(desc)
    if not enabled:
        yield line
        return
    delay = DELAY if delay is None else delay
    stop = threading.Event()

    def open_bar():
        from tqdm import tqdm

        with line._lock:
            line.bar = tqdm(total=None, desc=line.text, bar_format="{desc}: {elapsed}", file=sys.stderr, leave=False)

    def show():
        if line.bar is None:
            if stop.wait(delay):
                return
            open_bar()
        while not stop.wait(every):
            line.bar.refresh()
        with line._lock:
            line.bar.close()
            line.bar = None

    if delay <= 0:
        open_bar()  # at once, before the block's first step

    thread = threading.Thread(target=show, daemon=True)
    thread.start()
    try:
        yield line
    finally:
        stop.set()
        thread.join()


def chunk_bar(total: int, enabled, desc: str):
    """A tqdm bar over a batch's chunks; None where ``enabled`` is False, for one chunk, and by
    default (``enabled=None``) for fewer than 4."""
    if enabled is False or total <= 1:
        return None
    if enabled is None and total < 4:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="chunk")
