"""Helpers shared by the subcommands: model options, --set parsing, JSON, atomic writes."""

from __future__ import annotations

import argparse
import json
import math
import sys

from .._atomic import atomic_path  # noqa: F401  (re-exported for the subcommands)
from .._params import Body, Shoe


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
        help="change one Body (m1..c4) or Shoe (a..e) field, SI units; repeatable",
    )
    if v0:
        parser.add_argument("--v0", type=finite_float("--v0"), default=0.6, help="touchdown velocity, m/s (0.6)")
    if t1:
        parser.add_argument("--t1", type=_t1, default=0.25, help="simulated time, s (0.25)")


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
    from .._simulate import DEFAULT_SAVE_DT, MAX_SAVES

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


def model_from_args(args) -> tuple[Body, Shoe]:
    """The Body and Shoe that --shoe and --set describe."""
    changes = parse_assignments(args.set)
    unknown = [n for n in changes if n not in Body.FIELDS + Shoe.FIELDS]
    if unknown:
        known = ", ".join(Body.FIELDS + Shoe.FIELDS)
        raise UserError(f"--set: unknown parameter {unknown[0]!r} (known: {known})")
    base = Shoe.soft() if args.shoe == "soft" else Shoe.hard()
    shoe_values = {n: getattr(base, n) for n in Shoe.FIELDS}
    shoe_values.update({n: v for n, v in changes.items() if n in Shoe.FIELDS})
    body = Body(**{n: v for n, v in changes.items() if n in Body.FIELDS})
    return body, Shoe(**shoe_values)


def json_safe(value):
    """NaN and infinities as null, numpy scalars as Python numbers, recursively."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if hasattr(value, "item") and getattr(value, "ndim", 1) == 0:
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def print_json(obj) -> None:
    print(json.dumps(json_safe(obj), indent=2, allow_nan=False))


#: A free parameter whose 95% interval spans more than this factor (six decades) is not determined by the data.
UNDETERMINED_FACTOR = 1e6


def determined(result) -> list[str]:
    """The free parameters of a ``FitResult`` that the data determine: identifiable (Fisher information),
    with a finite 95% interval spanning at most ``UNDETERMINED_FACTOR`` (for positive parameters)."""
    out = []
    for n in result.names:
        lo, hi = result.ci95[n]
        if not (result.identifiable[n] and math.isfinite(lo) and math.isfinite(hi)):
            continue
        if lo > 0 and hi / lo > UNDETERMINED_FACTOR:
            continue
        if lo <= 0 < hi and result.transforms[n] != "identity":
            continue  # a positive parameter whose interval reaches 0
        out.append(n)
    return out


def fit_status(result, command: str) -> int:
    """Exit status of a fit command: 0 for a converged fit that determines at least one free
    parameter; else 1, with a line on stderr when none is determined."""
    if not determined(result):
        print(f"wobblejax {command}: error: no free parameter is determined by these data (every 95% interval "
              f"is infinite or spans a factor over {UNDETERMINED_FACTOR:g})", file=sys.stderr)  # fmt: skip
        return 1
    return 0 if result.converged else 1
