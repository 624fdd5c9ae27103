"""``wobblejax reproduce``: rerun every simulation of the paper and write a report."""

from __future__ import annotations

import sys
import time

NAME = "reproduce"
HELP = "rerun sections 2 and 3 of Liu & Nigg (2000) and write a markdown report with figures"


def add_arguments(parser) -> None:
    parser.add_argument("--out", default="wobblejax-report", metavar="DIR", help="output folder (wobblejax-report)")


def run(args) -> int:
    from .._report import reproduce
    from .._reproduce import claims_console

    start = time.perf_counter()

    def progress(message: str) -> None:
        if getattr(args, "no_progress", False):
            return
        print(f"[{time.perf_counter() - start:5.1f} s] {message}", file=sys.stderr, flush=True)

    results = reproduce(args.out, progress)
    agree = sum(c.agrees for c in results.claims)
    print(f"wrote {args.out}/report.md: {agree} of {len(results.claims)} published statements met by the model")
    print(claims_console(results.claims))
    return 0
