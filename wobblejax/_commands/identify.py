"""``wobblejax identify``: from a force-plate file to an identified runner (report.md and figures)."""

from __future__ import annotations

import sys
import time

from ._common import UserError, finite_float
from ._forceplate_args import add_lowpass_argument

NAME = "identify"
HELP = "identify a runner from a force-plate file: stances, multi-stance body fit, report.md with figures"


def add_arguments(parser) -> None:
    parser.add_argument("file", help="force-plate file: delimited text, .mot/.sto, CSV or C3D")
    parser.add_argument("--rate", type=finite_float("--rate"), help="sampling rate (Hz), for a sample-index column")
    parser.add_argument("--vertical", metavar="NAME", help="vertical force column (e.g. Fy)")
    parser.add_argument("--unit", choices=("N", "kN", "BW"), default="N", help="force unit (N)")
    parser.add_argument("--mass", type=finite_float("--mass"), help="body mass (kg)")
    parser.add_argument("--threshold", type=finite_float("--threshold"), default=20.0, help="touchdown level (N, 20)")
    parser.add_argument("--stances", default="10", help="stances fitted: a count spread over the trial (10) or 'all'")
    parser.add_argument("--screen", type=int, default=2048,
                        help="candidates screened by the whole curve, the best 3 polished (2048)")
    add_lowpass_argument(parser)
    parser.add_argument("--out", default="wobblejax-identify", metavar="DIR", help="output folder")


def run(args) -> int:
    from .._identify_report import identify
    from .fit_body import parse_stances

    if args.mass is not None and not args.mass > 0:
        raise UserError(f"--mass must be > 0 kg, got {args.mass:g}")
    start = time.perf_counter()

    def progress(message: str) -> None:
        if getattr(args, "no_progress", False):
            return
        print(f"[{time.perf_counter() - start:5.1f} s] {message}", file=sys.stderr, flush=True)

    out, fit = identify(args.file, args.out, rate=args.rate, vertical=args.vertical, unit=args.unit, mass=args.mass,
                        threshold=args.threshold, which=parse_stances(args.stances), screen=max(args.screen, 0),
                        lowpass=args.lowpass, progress=progress)  # fmt: skip
    print(f"wrote {out}/report.md: R^2 {fit.r2:.3f} over {len(fit.stances_used)} stances, RMSE {fit.rmse_BW:.3f} BW")
    return 0
