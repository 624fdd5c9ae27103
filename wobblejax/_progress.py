"""Progress on stderr for the waits a command would otherwise sit through in silence (tqdm)."""

from __future__ import annotations

import contextlib
import sys
import threading


@contextlib.contextmanager
def waiting(desc: str, enabled: bool = True, delay: float = 2.0, every: float = 0.5):
    """While the block runs, after ``delay`` s, a line ``desc: 00:03`` on stderr, updated every
    ``every`` s and removed at the end. For one long call (a compile, a fit) that cannot report
    steps of its own; nothing is shown if it ends within ``delay``."""
    if not enabled:
        yield
        return
    stop = threading.Event()

    def show():
        if stop.wait(delay):
            return
        from tqdm import tqdm

        bar = tqdm(total=None, desc=desc, bar_format="{desc}: {elapsed}", file=sys.stderr, leave=False)
        while not stop.wait(every):
            bar.refresh()
        bar.close()

    thread = threading.Thread(target=show, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()
