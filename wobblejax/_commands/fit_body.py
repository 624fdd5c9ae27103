"""``wobblejax fit-body``: fit Body fields (and optionally v0) to a measured vertical GRF curve.

Exit status (``_common.fit_status``, the rule of every fitting command): 0 on a converged fit that
determines at least one of the parameters asked for, 1 if it did not converge or determines none (the
results are still printed; the reasons on one line of stderr), 2 for bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .._names import FITTABLE, GRAVITY
from ._common import (
    UserError,
    add_model_arguments,
    busy,
    finite_float,
    fit_status,
    inputs_record,
    model_from_args,
    parse_assignments,
    print_json,
)
from ._forceplate_args import add_reader_arguments, lowpass_inputs, read_stances
from ._model_option import add_model_option, model_option

NAME = "fit-body"
HELP = (
    "fit body parameters (and optionally v0) to a vertical GRF curve (CSV or C3D), with identifiability; "
    "exit 1 if not converged or nothing is determined"
)
#: Starts the fit loop polishes, in both of fit-body's paths and in identify.
DEFAULT_STARTS = 4


def add_arguments(parser) -> None:
    add_model_option(parser)
    parser.add_argument("file", help="GRF curve: CSV (time_s, force_N | force_kN | force_BW) or a C3D force-plate file")
    add_model_arguments(parser, t1=False)
    names = ",".join(FITTABLE)
    parser.add_argument(
        "--free", help=f"comma-separated names to fit (default k1,c1,k2,c2; with --stances m1,k1,c1,k2,c2,a,c; any of "
        f"{names})"
    )
    parser.add_argument("--fit-v0", action="store_true", help="also fit the touchdown velocity v0 (m/s)")
    add_reader_arguments(parser, threshold=None, threshold_help="touchdown level (N): with --stances 20 by default; "
                         "for one curve, keep its first stance phase and re-time it from touchdown (default: 20 N "
                         "for C3D; CSV times are taken as time since touchdown)")  # fmt: skip
    # the single-curve path's name for --mass (a force_BW column's body mass), kept so old command lines run
    parser.add_argument("--body-mass", dest="mass", type=finite_float("--body-mass"), help=argparse.SUPPRESS)
    parser.add_argument("--stances", help="fit several stances of a force-plate file at once: 'all', a count "
                        "(spread over the trial) or a list of 1-based indices (1,5,9); per-stance v0 and "
                        "touchdown offset are fitted as nuisances")  # fmt: skip
    parser.add_argument("--window", type=finite_float("--window"), help="with --stances: fit each stance from "
                        "touchdown to this time (s) instead of to its active peak")  # fmt: skip
    parser.add_argument("--screen", type=int, default=2048, help="with --stances: candidates screened in one batch "
                        "before the fit loop polishes the best --starts (2048)")  # fmt: skip
    parser.add_argument("--starts", type=int, default=DEFAULT_STARTS,
                        help=f"number of starts of the multi-start fit ({DEFAULT_STARTS})")  # fmt: skip
    parser.add_argument("--json", action="store_true", help="print the fit as one JSON object")
    parser.add_argument("--plot", metavar="PNG", help="write a plot of data and fitted GRF")


def _read(args):
    from .._io import check_stance_times

    ts, force = _read_trace(args)
    check_stance_times(ts, str(args.file), since_touchdown=True)
    return ts, force


def _read_trace(args):
    path = str(args.file)
    if path.lower().endswith(".c3d"):
        from .._c3d import read_grf_c3d, trim_to_contact

        try:
            ts, force = read_grf_c3d(path, plate=args.plate)[:2]
        except ImportError as err:
            raise UserError(str(err)) from None
        return trim_to_contact(ts, force, threshold=20.0 if args.threshold is None else args.threshold)
    from .._io import read_grf_csv

    curve = read_grf_csv(path, body_mass=args.mass)
    import numpy as np

    ts, force = np.asarray(curve.time, float), np.asarray(curve.force, float)
    if args.threshold is not None:
        from .._c3d import trim_to_contact

        return trim_to_contact(ts, force, threshold=args.threshold)
    if ts[0] < 0:
        raise UserError(f"{path}: time starts at {ts[0]:g} s; times must be since touchdown (or give --threshold)")
    return ts, force


def _model_tolerances() -> dict:
    """The model's solver tolerances (``simulate``'s defaults, which the body fits use), for --json."""
    from .._simulate import DEFAULT_ATOL, DEFAULT_RTOL

    return {"rtol": DEFAULT_RTOL, "atol": DEFAULT_ATOL}


def parse_stances(text: str):
    text = text.strip()
    if text == "all":
        return "all"
    try:
        if "," not in text:
            return int(text)
        picks = [int(k) for k in text.split(",") if k.strip()]
    except ValueError:
        raise UserError(f"--stances takes 'all', a count or a list of 1-based indices, got {text!r}") from None
    if not picks or min(picks) < 1:
        raise UserError(f"--stances: a list of stance numbers counts from 1, got {text!r}")
    return [k - 1 for k in picks]


def run_stances(args, free) -> int:
    from .._fit_stances import DEFAULT_FREE, fit_stances
    from .._names import FIT_UNITS as UNITS
    from .._params import Body

    if args.mass is not None and not args.mass > 0:
        raise UserError(f"--mass must be > 0 kg, got {args.mass:g}")
    which = parse_stances(args.stances or "all")
    found = read_stances(args)
    _, shoe = model_from_args(args)
    changes = {k: v for k, v in parse_assignments(args.set).items() if k in Body.FIELDS}
    if args.mass is None and not math.isfinite(found.body_weight_N):
        many = "s" if len(found) != 1 else ""
        raise UserError(f"{args.file}: give the body mass (--mass KG): with {len(found)} stance{many} the body "
                        "weight cannot be read from whole strides")  # fmt: skip
    mass = args.mass if args.mass is not None else found.body_weight_N / GRAVITY
    body = Body.for_mass(mass, **changes)
    model = model_option(args)
    if model.name != "liu_nigg_2000":
        body, shoe, free = model.body_for_mass(mass), model.default_shoe(), free or model.free_default()
    with busy(args, "screening candidates, then fitting (a first run also compiles)") as line:
        fit = fit_stances(found, body=body, shoe=shoe, mass=mass, free=free or DEFAULT_FREE, which=which,
                          window="active" if args.window is None else args.window, screen=args.screen,
                          starts=args.starts, progress=line.steps("start"), model=model)  # fmt: skip
    used = f"{len(fit.stances_used)} stance{'s' if len(fit.stances_used) != 1 else ''}"
    if args.plot:
        from .._plot import save_figure
        from .._plot.fits import plot_stance_fit

        save_figure(plot_stance_fit(fit, f"fit-body {Path(args.file).name}: {used}"), args.plot)
    if args.json:
        out = fit.to_dict()
        out["units"].update(r2="1", rmse_N="N", rmse_BW="body weights", wall_time_s="s",
                            fixed={n: UNITS.get(n, "") for n in out["fixed"]})  # fmt: skip
        inputs = {"file": str(args.file), "free": list(free or DEFAULT_FREE), "stances": args.stances or "all",
                  "rate__Hz": args.rate, "vertical": args.vertical, "unit": args.unit, "mass__kg": mass,
                  "threshold__N": found.threshold, "release__N": found.release, "time": args.time,
                  "plate": args.plate, "window__s": args.window,
                  "screen": args.screen, "starts": args.starts, "area": fit.area,
                  "model": model.name, **_model_tolerances(),
                  **lowpass_inputs(args)}  # fmt: skip
        print_json({**out, "inputs": inputs_record(body, shoe, **inputs)})
    else:
        print(f"{'parameter':10s} {'value':>12s} {'95% interval':>27s}  unit   (Table 1 scaled)")
        for n in fit.names:
            lo, hi = fit.ci95[n]
            interval = f"[{lo:.5g}, {hi:.5g}]" if math.isfinite(lo) and math.isfinite(hi) else "not identifiable"
            ref = getattr(body, n, None) if n in Body.FIELDS else getattr(shoe, n, None)
            print(f"{n:10s} {fit.values[n]:12.5g} {interval:>27s}  {UNITS[n]:6s} {float(ref):.5g}")
        print(f"{used}; R^2 {fit.r2:.4f} (per stance {fit.r2_per_stance.min():.4f} to "
              f"{fit.r2_per_stance.max():.4f}); RMSE {fit.rmse_N:.1f} N = {fit.rmse_BW:.3f} BW; "
              f"{fit.result.iterations} iterations, {fit.result.reason}")  # fmt: skip
        from .._identify import bound_sentence

        for n, side in getattr(fit, "at_bound", {}).items():
            print(bound_sentence(n, side, fit.values[n], fit.result.transforms[n]))
        imp = fit.impact
        if imp["measured_peak_N"] is None:
            print("impact peak: none in the measured stances; the fitted model "
                  + ("has none either" if imp["model_peak_N"] is None else f"has {imp['model_peak_N']:.0f} N"))
        elif imp["model_peak_N"] is None:
            print(f"impact peak: measured {imp['measured_peak_N']:.0f} N at {imp['measured_time_s'] * 1e3:.1f} ms; "
                  "the fitted model has none")  # fmt: skip
        else:
            print(f"impact peak: measured {imp['measured_peak_N']:.0f} N at {imp['measured_time_s'] * 1e3:.1f} ms, "
                  f"model {imp['model_peak_N']:.0f} N ({100 * imp['peak_error_rel']:+.1f}%) at "
                  f"{imp['model_time_s'] * 1e3:.1f} ms ({imp['time_error_s'] * 1e3:+.1f} ms)")  # fmt: skip
        print(f"measured impact peaks read after the {found.filter['kind']} (an impact peak in "
              f"{found.summary()['n_with_impact_peak']} of {len(found)} stances); the fit fits the raw samples")
        for note in fit.notes:
            print(f"note: {note}")
    for n in fit.poorly_determined:
        lo, hi = fit.ci95[n]
        print(f"wobblejax fit-body: warning: {n}: not pinned down by the data (95% interval {lo:.4g} to {hi:.4g})",
              file=sys.stderr)  # fmt: skip
    return fit_status(fit.result, "fit-body", fit.names)


def check_counts(args) -> None:
    """--starts (at least one) and --screen (0: no screen) of a stance fit, before any work."""
    if args.starts < 1:
        raise UserError(f"--starts must be >= 1, got {args.starts}")
    if args.screen < 0:
        raise UserError(f"--screen must be >= 0 (0: no screen), got {args.screen}")


def run(args) -> int:
    free = tuple(n.strip() for n in (args.free or "").split(",") if n.strip())
    if args.free is not None and not free:
        raise UserError("--free needs at least one parameter name")
    if args.stances is not None or args.rate is not None or args.vertical is not None:
        model = model_option(args)
        known = [n for n in FITTABLE if n != "v0"] if model.name == "liu_nigg_2000" else [
            p.name for p in model.parameters()]
        unknown = [n for n in free if n not in known]
        if unknown:
            raise UserError(f"--free: unknown parameter {unknown[0]!r} (known: {', '.join(known)}; per-stance v0 "
                            "is always fitted)")  # fmt: skip
        check_counts(args)
        return run_stances(args, free)
    free = free or ("k1", "c1", "k2", "c2")
    if not free:
        raise UserError("--free needs at least one parameter name")
    unknown = [n for n in free if n not in FITTABLE]
    if unknown:
        raise UserError(f"--free: unknown parameter {unknown[0]!r} (known: {', '.join(FITTABLE)})")
    if args.starts < 1:
        raise UserError(f"--starts must be >= 1, got {args.starts}")
    if args.mass is not None and not args.mass > 0:
        raise UserError(f"--mass must be > 0 kg, got {args.mass:g}")
    if args.threshold is not None and not args.threshold >= 0:
        raise UserError(f"--threshold must be >= 0 N, got {args.threshold:g}")
    body, shoe = model_from_args(args)
    ts, force = _read(args)
    from .._fit_body import fit_body
    from .._names import FIT_UNITS as UNITS

    with busy(args, "fitting (a first run also compiles)") as line:
        fit = fit_body(ts, force, shoe, free=free, body=body, v0=args.v0, fit_v0=args.fit_v0, starts=args.starts,
                       progress=line.steps("start"))  # fmt: skip
    if args.plot:
        shown = ", ".join(f"{n} = {fit.values[n]:.4g} {UNITS[n]}".rstrip() for n in fit.names)
        from .._plot import save_figure
        from .._plot.fits import plot_fit

        save_figure(plot_fit(fit, f"fit-body {Path(args.file).name} ({args.shoe} shoe)\n{shown}"), args.plot)
    if args.json:
        out = fit.to_dict()
        fixed_units = {n: UNITS[n] for n in fit.result.fixed}
        out["units"].update(rmse_N="N", residual_sd_N="N", wall_time_s="s", fixed=fixed_units)
        inputs = {"file": str(args.file), "free": list(free), "fit_v0": args.fit_v0, "v0__m/s": args.v0,
                  "area": 2.0, "starts": args.starts, "threshold__N": args.threshold, "body_mass__kg": args.mass,
                  **_model_tolerances()}
        print_json({**out, "inputs": inputs_record(body, shoe, **inputs)})  # fmt: skip
        for warning in fit.warnings:
            print(f"wobblejax fit-body: warning: {warning}", file=sys.stderr)
        return fit_status(fit.result, "fit-body")
    print(f"{'parameter':10s} {'value':>12s} {'95% interval':>27s}  unit")
    for n in fit.names:
        lo, hi = fit.ci95[n]
        interval = f"[{lo:.5g}, {hi:.5g}]" if math.isfinite(lo) and math.isfinite(hi) else "not identifiable"
        print(f"{n:10s} {fit.values[n]:12.5g} {interval:>27s}  {UNITS[n]}")
    print(f"RMS residual {fit.rmse:.3g} N over {fit.result.n_obs} samples; {fit.result.iterations} iterations, "
          f"{fit.result.reason}")  # fmt: skip
    from .._identify import bound_sentence

    for n, side in getattr(fit.result, "at_bound", {}).items():
        print(bound_sentence(n, side, fit.values[n], fit.result.transforms[n]))
    ident = fit.identifiability()
    eig = ", ".join(f"{x:.3g}" for x in ident["fisher_eigenvalues"])
    print(f"Fisher information eigenvalues (log coordinates): {eig}")
    weakest = sorted(ident["weakest_direction"].items(), key=lambda kv: -abs(kv[1]))
    print("least determined combination: " + " ".join(f"{w:+.2f} log {n}" for n, w in weakest if abs(w) >= 0.05))
    for note in fit.structural:
        print(f"note: {note}")
    for warning in fit.warnings:
        print(f"wobblejax fit-body: warning: {warning}", file=sys.stderr)
    return fit_status(fit.result, "fit-body")
