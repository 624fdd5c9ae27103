"""Helpers shared by the subcommands: model options, --set parsing, JSON, output files.

Nothing here imports jax at module level: input is checked against ``wobblejax._names`` first.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys

from .._atomic import atomic_path as atomic_path  # for the subcommands
from .._atomic import check_output_file, json_safe, landing
from .._names import BODY_FIELDS, BODY_UNITS, SHOE_FIELDS, SHOE_UNITS, check_field, check_range


class UserError(Exception):
    """A problem with the user's input: printed as one line, exit status 2."""


def add_model_arguments(parser: argparse.ArgumentParser, *, v0: bool = True, t1: bool = True) -> None:
    """--shoe, --set, and optionally --v0 and --t1."""
    parser.add_argument("--shoe", choices=("soft", "hard"), default="hard", help="Table 2 shoe (default: hard)")
    parser.add_argument(
        "--set",
        metavar="NAME=VALUE",
        action="append",
        default=[],
        help="change one field, SI units; repeatable. " + field_list(BODY_FIELDS + SHOE_FIELDS),
    )
    if v0:
        parser.add_argument("--v0", type=finite_float("--v0"), default=0.6, help="touchdown velocity, m/s (0.6)")
    if t1:
        parser.add_argument("--t1", type=_t1, default=0.25, help="simulated time, s (0.25)")


#: The output-file options of every command (argparse dest) and the suffix each file must have (None: any).
OUTPUT_FILES = {"csv": None, "plot": ".png", "grf_plot": ".png"}


@contextlib.contextmanager
def outputs(args):
    """Every output file a command was given (``OUTPUT_FILES``) checked before its work, then the block
    (the command) run with those files landing together: each written beside its name and all moved
    into place at the end, or none if the command fails (``wobblejax._atomic.landing``). A path that
    is a FIFO, a device, a socket or a directory, or a link to one (``/dev/stdout`` included: print
    with ``--json`` instead), is refused (ValueError, exit 2), never replaced; a link to a regular
    file is written through. Report and store folders (``--out``) are checked by their commands."""
    given = {f"--{name.replace('_', '-')}": getattr(args, name) for name in OUTPUT_FILES if getattr(args, name, None)}
    targets = {}
    for option, path in given.items():
        target = check_output_file(path, suffix=OUTPUT_FILES[option[2:].replace("-", "_")])
        if target in targets.values():
            twin = next(o for o, t in targets.items() if t == target)
            raise UserError(f"{twin} and {option} name the same file ({path}); give each its own")
        targets[option] = target
    with landing(targets.values()):
        yield


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--workers needs a whole number, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"--workers must be at least 1, got {text}")
    return n


def add_dask_arguments(parser, *, workers_help: str, scheduler_help: str) -> None:
    """--workers N | --scheduler ADDRESS (one of them): where a command's Dask tasks run."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_workers, metavar="N", help=workers_help)
    where.add_argument("--scheduler", metavar="ADDRESS", help=scheduler_help)


def busy(args, what: str):
    """A progress line on stderr while ``what`` runs longer than 2 s (not with --no-progress)."""
    from .._progress import waiting

    return waiting(f"wobblejax {args.command}: {what}", enabled=not getattr(args, "no_progress", False))


def finite_float(option: str):
    """An argparse type: a finite float, with an error naming the option."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{option} needs a number, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{option} must be finite, got {text!r}")
        return value

    return parse


def _t1(text: str) -> float:
    """--t1 (s): at least one 0.1 ms sample step, and few enough samples to allocate."""
    from .._names import DEFAULT_SAVE_DT, MAX_SAVES

    value = finite_float("--t1")(text)
    if not value >= DEFAULT_SAVE_DT:
        raise argparse.ArgumentTypeError(f"--t1 must be at least {DEFAULT_SAVE_DT:g} s (one 0.1 ms sample), got {text}")
    if value / DEFAULT_SAVE_DT >= MAX_SAVES:
        longest = MAX_SAVES * DEFAULT_SAVE_DT
        raise argparse.ArgumentTypeError(f"--t1 must be below {longest:g} s ({MAX_SAVES:.0e} samples), got {text}")
    return value


def parse_assignments(items: list[str], option: str = "--set") -> dict[str, float]:
    """Parse ``NAME=VALUE`` strings (of the CLI ``option``) into a dict, rejecting malformed ones."""
    out = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UserError(f"{option} expects NAME=VALUE, got {item!r}")
        if name in out:
            raise UserError(f"{option} {name} is given twice")
        try:
            out[name] = float(text)
        except ValueError:
            raise UserError(f"{option} {name}: cannot parse value {text!r} as a number") from None
    return out


def field_list(names) -> str:
    """``body: m1 (kg), ...; shoe: a (N/m^b), ...`` for a --set help text."""
    units = {**BODY_UNITS, **SHOE_UNITS}
    shown = lambda group: ", ".join(f"{n} ({units[n]})" if units[n] else n for n in group)  # noqa: E731
    body, shoe = [n for n in names if n in BODY_UNITS], [n for n in names if n in SHOE_UNITS]
    return "; ".join(part for part in (body and f"body: {shown(body)}", shoe and f"shoe: {shown(shoe)}") if part)


def check_changes(changes: dict[str, float], known, what: str = "parameter") -> None:
    """Unknown names and out-of-range values of --set, before anything imports jax."""
    unknown = [n for n in changes if n not in known]
    if unknown:
        raise UserError(f"--set: unknown {what} {unknown[0]!r} (known: {', '.join(known)})")
    for name, value in changes.items():
        check_field(name, value)


def model_from_args(args):
    """The Body and Shoe that --shoe and --set describe (--set, --v0 and --t1 checked first)."""
    changes = parse_assignments(args.set)
    check_changes(changes, BODY_FIELDS + SHOE_FIELDS)
    if getattr(args, "v0", None) is not None:
        check_range("v0", args.v0, "m/s", low=0.0, low_open=False)  # touchdown: moving down (or at rest)
    if getattr(args, "t1", None) is not None:
        check_range("t1", args.t1, "s", low=0.0, low_open=True)
    from .._params import Body, Shoe

    base = Shoe.soft() if args.shoe == "soft" else Shoe.hard()
    shoe_values = {n: getattr(base, n) for n in Shoe.FIELDS}
    shoe_values.update({n: v for n, v in changes.items() if n in Shoe.FIELDS})
    body = Body(**{n: v for n, v in changes.items() if n in Body.FIELDS})
    return body, Shoe(**shoe_values)


def inputs_record(body=None, shoe=None, **values) -> dict:
    """What a --json output was computed from, with the package version and the units of every
    number: ``{"body": {...}, "shoe": {...}, **values, "version": ..., "units": {...}}``.

    ``values`` are named ``name`` or ``name__unit`` (e.g. ``v0__m/s``): the unit goes to "units".
    """
    from .. import __version__

    out, units = {}, {}
    if body is not None:
        out["body"] = {n: float(getattr(body, n)) for n in BODY_FIELDS}
        units["body"] = dict(BODY_UNITS)
    if shoe is not None:
        out["shoe"] = {n: float(getattr(shoe, n)) for n in SHOE_FIELDS}
        units["shoe"] = dict(SHOE_UNITS)
    for key, value in values.items():
        name, _, unit = key.partition("__")
        out[name] = value
        units[name] = unit
    out["version"] = __version__
    out["units"] = units
    return out


def solve_inputs(body, shoe, args) -> dict:
    """``inputs_record`` of one running simulation: body, shoe, v0, t1, area and simulate's tolerances."""
    from .._names import DEFAULT_ATOL, DEFAULT_RTOL, DEFAULT_SAVE_DT

    solver = {"rtol": DEFAULT_RTOL, "atol": DEFAULT_ATOL, "save_dt__s": DEFAULT_SAVE_DT}
    return inputs_record(body, shoe, **{"v0__m/s": args.v0, "t1__s": args.t1, "area": 2.0}, **solver)


def aligned_rows(rows) -> list[str]:
    """``(label, value, decimals, unit)`` rows as text lines whose decimal points share one column
    (a non-finite value shows as ``n/a``, without its unit)."""
    cells = []
    for label, value, decimals, unit in rows:
        text = f"{value:.{decimals}f}" if math.isfinite(value) else "n/a"
        whole, dot, frac = text.partition(".")
        cells.append((label, whole, dot + frac, unit if math.isfinite(value) else ""))
    widths = [max(len(c[i]) for c in cells) for i in range(3)]
    return [f"{label:{widths[0]}s}  {whole:>{widths[1]}s}{frac:{widths[2]}s}  {unit}".rstrip()
            for label, whole, frac, unit in cells]  # fmt: skip


def print_json(obj) -> None:
    print(json.dumps(json_safe(obj), indent=2, allow_nan=False))


#: A free parameter whose 95% interval spans more than this factor (six decades) is not determined by the data.
UNDETERMINED_FACTOR = 1e6


def determined(result, names=None) -> list[str]:
    """The parameters among ``names`` (default: every free parameter of the ``FitResult``) that the
    data determine: identifiable (Fisher information), with a finite 95% interval spanning at most
    ``UNDETERMINED_FACTOR`` (for positive parameters)."""
    out = []
    for n in result.names if names is None else names:
        lo, hi = result.ci95[n]
        if not (result.identifiable[n] and math.isfinite(lo) and math.isfinite(hi)):
            continue
        if lo > 0 and hi / lo > UNDETERMINED_FACTOR:
            continue
        if lo <= 0 < hi and result.transforms[n] != "identity":
            continue  # a positive parameter whose interval reaches 0
        out.append(n)
    return out


def fit_status(result, command: str, names=None) -> int:
    """The exit status of every fitting command (``fit-shoe``, ``fit-body``, ``identify``), one rule:
    0 when the fit converged and the data determine at least one of ``names`` (the parameters the
    user asked for: a stance fit's shared ones, not its per-stance v0 and offsets; default every free
    parameter); 1 when it ran but did not converge or determines none of them, with the reasons on one
    line of stderr (the results are printed or written all the same). Bad input is exit 2, raised
    before any fit (``UserError``)."""
    reasons = []
    if not result.converged:
        reasons.append(f"the fit did not converge (its best start stopped on '{result.reason}' after "
                       f"{result.iterations} iterations)")  # fmt: skip
    if not determined(result, names):
        which = "no free parameter" if names is None else f"none of {', '.join(names)}"
        reasons.append(f"{which} is determined by these data (every 95% interval is infinite or spans a "
                       f"factor over {UNDETERMINED_FACTOR:g})")  # fmt: skip
    if reasons:
        print(f"wobblejax {command}: error: {'; '.join(reasons)}; exit status 1", file=sys.stderr)
    return 1 if reasons else 0
