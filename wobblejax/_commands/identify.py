"""``wobblejax identify``: from a force-plate file to an identified runner (report.md and figures).

Exit status: the rule of every fitting command (``_common.fit_status``): 0 when the fit converged and
determines a shared parameter, 1 when it did not converge or determines none (the report is written
all the same; the reasons on one line of stderr), 2 for bad input (one line, nothing written).
"""

from __future__ import annotations

import sys
import time

from ._common import UserError, busy, fit_status
from ._forceplate_args import add_reader_arguments
from ._model_option import add_model_option, model_option

NAME = "identify"
HELP = "identify a runner from a force-plate file: stances, multi-stance body fit, report.md with figures"
OUT = "wobblejax-identify"


def add_arguments(parser) -> None:
    from .fit_body import DEFAULT_STARTS

    parser.add_argument("file", help="force-plate file: delimited text, .mot/.sto, CSV or C3D")
    add_reader_arguments(parser)
    add_model_option(parser)
    parser.add_argument("--stances", default="10", help="stances fitted: a count spread over the trial (10) or 'all'")
    parser.add_argument("--screen", type=int, default=2048,
                        help="candidates screened by the whole curve before the fit loop polishes the best --starts; "
                             "0: no screen (2048)")  # fmt: skip
    parser.add_argument("--starts", type=int, default=DEFAULT_STARTS,
                        help=f"starts the fit loop polishes, as in fit-body ({DEFAULT_STARTS})")  # fmt: skip
    parser.add_argument("--out", default=OUT, metavar="DIR", help=f"output folder ({OUT})")


def run(args) -> int:
    from .fit_body import check_counts, parse_stances

    if args.mass is not None and not args.mass > 0:
        raise UserError(f"--mass must be > 0 kg, got {args.mass:g}")
    check_counts(args)
    model = model_option(args)
    which = parse_stances(args.stances)
    from .._identify import identify

    start = time.perf_counter()

    def progress(message: str) -> None:
        if getattr(args, "no_progress", False):
            return
        print(f"[{time.perf_counter() - start:5.1f} s] {message}", file=sys.stderr, flush=True)

    out, fit = identify(args.file, args.out, rate=args.rate, vertical=args.vertical, unit=args.unit, mass=args.mass,
                        threshold=args.threshold, release=args.release, time_column=args.time, plate=args.plate,
                        which=which, screen=args.screen, starts=args.starts,
                        lowpass=args.lowpass, progress=progress, wait=lambda what: busy(args, what),
                        model=model)  # fmt: skip
    print(f"wrote {out}/report.md: R^2 {fit.r2:.3f} over {len(fit.stances_used)} stances, RMSE {fit.rmse_BW:.3f} BW")
    return fit_status(fit.result, "identify", fit.names)
