"""``wobblejax fit-shoe``: fit the contact law a-e to measured pendulum curves.

Exit status: 0 on a converged fit, 1 if the best start did not converge (the results are still
printed, with a warning on stderr), 2 for bad input (one line on stderr: ``PATH:LINE: problem``).
"""

from __future__ import annotations

import sys

from .._names import SHOE_FIELDS as FIELDS
from .._names import SHOE_UNITS as UNITS
from ._common import (
    UserError,
    busy,
    finite_float,
    fit_status,
    inputs_record,
    parse_assignments,
    print_json,
)

NAME = "fit-shoe"
HELP = "fit the shoe parameters a-e to pendulum force-deformation curves (CSV); exit 1 if not converged"



def add_arguments(parser) -> None:
    parser.add_argument(
        "files",
        metavar="FILE.csv",
        nargs="+",
        help="pendulum curves: time_s, deformation_m|mm, force_N|kN[, velocity_m_s]",
    )
    parser.add_argument("--mass", type=finite_float("--mass"), required=True, help="striking mass of the pendulum, kg")
    parser.add_argument("--area", type=finite_float("--area"), default=1.0, help="contact-area factor A_c (1)")
    parser.add_argument(
        "--start", metavar="NAME=VALUE", action="append", default=[],
        help="start value of a parameter (a..e), else a data-driven guess; repeatable",
    )  # fmt: skip
    parser.add_argument(
        "--fix", metavar="NAME", default="", help="comma-separated parameters to hold at their start (e.g. e)"
    )
    parser.add_argument("--fit-v0", action="store_true", help="also fit each curve's impact velocity")
    parser.add_argument("--starts", type=int, default=4, help="number of starts (4)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the extra starts (0)")
    parser.add_argument("--method", choices=("lm", "lbfgs"), default="lm",
                        help="optimiser: lm (Levenberg-Marquardt, the default) or lbfgs")  # fmt: skip
    parser.add_argument("--max-iter", type=int, default=100, help="iteration limit per start (100)")
    parser.add_argument("--json", action="store_true", help="print the fit as one JSON object")
    parser.add_argument("--plot", metavar="PNG", help="write data against the fitted curves")


def run(args) -> int:
    from .._io import read_pendulum_csv  # numpy only: a bad file is refused before jax is imported

    if args.seed < 0:
        raise UserError(f"--seed must be >= 0, got {args.seed}")

    if args.mass <= 0:
        raise UserError(f"--mass must be > 0, got {args.mass:g}")
    if args.starts < 1:
        raise UserError(f"--starts must be >= 1, got {args.starts}")
    if args.max_iter < 1:
        raise UserError(f"--max-iter must be >= 1, got {args.max_iter}")
    start = parse_assignments(args.start, option="--start")
    unknown = [n for n in start if n not in FIELDS]
    if unknown:
        raise UserError(f"--start: unknown shoe parameter {unknown[0]!r} (known: a, b, c, d, e)")
    fixed = [n.strip() for n in args.fix.split(",") if n.strip()]
    bad = [n for n in fixed if n not in FIELDS]
    if bad:
        raise UserError(f"--fix: unknown shoe parameter {bad[0]!r} (known: a, b, c, d, e)")
    free = [n for n in FIELDS if n not in fixed]
    if not free:
        raise UserError("--fix: nothing left to fit")
    curves = [read_pendulum_csv(path) for path in args.files]
    from .._fit_shoe import fit_shoe, initial_shoe_guess

    init = None
    if start:
        impacts = [c.impact(args.mass)[0] for c in curves]
        init = {**initial_shoe_guess(curves, args.mass, impacts), **start}
    with busy(args, "fitting (a first run also compiles)") as line:
        result = fit_shoe(
            curves, args.mass, init, free=free, fit_v0=args.fit_v0, area=args.area, starts=args.starts,
            seed=args.seed, method=args.method, max_iter=args.max_iter, progress=line.steps("start"),
        )  # fmt: skip
    out = result.to_dict()
    if args.plot:
        from .._plot import save_figure
        from .._plot.pendulum import plot_shoe_fit

        curves_shown = f"{len(curves)} pendulum curve{'s' if len(curves) > 1 else ''}"
        fig = plot_shoe_fit(result, title=f"Shoe fit to {curves_shown}, M = {args.mass:g} kg")
        save_figure(fig, args.plot)
    if args.json:
        import inspect

        solver = {k: inspect.signature(fit_shoe).parameters[k].default for k in ("rtol", "atol")}  # its defaults
        inputs = {"files": list(args.files), "mass__kg": args.mass, "area": args.area, "fixed": fixed,
                  "start": start, "fit_v0": args.fit_v0, "starts": args.starts, "seed": args.seed,
                  "method": args.method, "max_iter": args.max_iter, **solver}  # fmt: skip
        units = {**{n: UNITS[n] for n in FIELDS}, "rmse_N": "N", "wall_time_s": "s"}
        print_json({**out, "units": units, "inputs": inputs_record(**inputs)})
    else:
        res = result.result
        print(f"{'':4s}{'value':>12s}   {'95% interval':^27s}")
        for n in FIELDS:
            value = out[n]
            if n in res.ci95:
                lo, hi = res.ci95[n]
                print(f"{n:4s}{value:12.6g}   [{lo:11.6g}, {hi:11.6g}]  {UNITS[n]}")
            else:
                print(f"{n:4s}{value:12.6g}   (fixed){'':19s}  {UNITS[n]}")
        for k, (curve, v0, src) in enumerate(zip(result.curves, result.v0, result.v0_source, strict=True)):
            ci = res.ci95.get(f"v0_{k + 1}")
            extra = f" [{ci[0]:.6g}, {ci[1]:.6g}]" if ci else ""
            print(f"v0 of {curve.source}: {v0:.6g} m/s{extra} ({src})")
        print(f"RMS residual {out['rmse_N']:.4g} N over {res.n_obs} samples")
        print(
            f"{res.iterations} iterations, {res.wall_time_s:.2f} s, {'converged' if res.converged else 'NOT converged'}"
        )
        names = list(res.names)
        print("correlation:")
        print("      " + "".join(f"{n:>8s}" for n in names))
        for i, n in enumerate(names):
            print(f"{n:6s}" + "".join(f"{res.correlation[i, j]:8.3f}" for j in range(len(names))))
    for note in result.result.warnings:
        print(f"wobblejax fit-shoe: warning: {note}", file=sys.stderr)
    return fit_status(result.result, "fit-shoe")
