"""Options shared by the commands that read a force-plate file (stances, fit-body, identify)."""

from __future__ import annotations

import argparse
import math

from ._common import UserError, finite_float

DEFAULT_LOWPASS_HZ = 50.0  # = _lowpass.DEFAULT_LOWPASS_HZ (pinned by a test): --help needs no scipy import


def _cutoff(text: str) -> float | None:
    if text.strip().lower() == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"takes a cutoff in Hz or 'none', got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a cutoff > 0 Hz (below half the sampling rate) or 'none', "
                        f"got {text!r}")  # fmt: skip
    return value


def add_lowpass_argument(parser) -> None:
    """--lowpass HZ|none: the zero-lag low-pass the stance metrics are read after."""
    parser.add_argument("--lowpass", type=_cutoff, default=DEFAULT_LOWPASS_HZ, metavar="HZ",
                        help=f"cutoff of the 4th-order zero-lag Butterworth low-pass the impact peak and "
                        f"loading rates are read after (Hz, default {DEFAULT_LOWPASS_HZ:g}; 'none': raw)")  # fmt: skip


def lowpass_inputs(args) -> dict:
    """The filter as the JSON's ``inputs`` record it."""
    return {"lowpass_hz__Hz": args.lowpass, "lowpass_order": 4 if args.lowpass is not None else None}


def add_reader_arguments(parser, *, threshold: float | None = 20.0, threshold_help: str | None = None) -> None:
    """The options of every command that reads a force-plate file (stances, fit-body, identify, study):
    --rate, --vertical, --time, --unit, --mass, --plate, --lowpass, --threshold (default ``threshold`` N)
    and --release."""
    parser.add_argument("--rate", type=finite_float("--rate"), help="sampling rate (Hz): needed when the time "
                        "column counts samples; checked against a time column in s or ms")  # fmt: skip
    parser.add_argument("--vertical", metavar="NAME", help="the vertical force column (e.g. Fy, Fz, ground_force_vy)")
    parser.add_argument("--time", metavar="NAME", help="name of the time column (default: the first named like time)")
    parser.add_argument("--unit", choices=("N", "kN", "BW"), default="N", help="unit of the force column (N)")
    parser.add_argument("--mass", type=finite_float("--mass"), help="body mass (kg): body weights, the "
                        "body-weight check, and the body scaled from Table 1")  # fmt: skip
    parser.add_argument("--plate", type=int, default=1, help="C3D force platform, 1-based (default 1)")
    add_lowpass_argument(parser)
    parser.add_argument("--threshold", type=finite_float("--threshold"), default=threshold,
                        help=threshold_help or f"touchdown level (N, default {threshold:g})")  # fmt: skip
    parser.add_argument("--release", type=finite_float("--release"),
                        help="toe-off level (N, default the threshold; lower for hysteresis)")  # fmt: skip


def read_trace(args):
    from .._forceplate import read_force_plate

    if args.mass is not None and not args.mass > 0:
        raise UserError(f"--mass must be > 0 kg, got {args.mass:g}")
    if args.rate is not None and not args.rate > 0:
        raise UserError(f"--rate must be > 0 Hz, got {args.rate:g}")
    try:
        return read_force_plate(args.file, rate=args.rate, vertical=args.vertical, time=args.time, unit=args.unit,
                                body_mass=args.mass, plate=args.plate)  # fmt: skip
    except ImportError as err:
        raise UserError(str(err)) from None


def read_stances(args, threshold: float = 20.0):
    """The stances of ``args.file`` by the shared options (``threshold`` where --threshold was not given)."""
    from .._stances import stances

    level = threshold if args.threshold is None else args.threshold
    return stances(read_trace(args), threshold=level, release=args.release, mass=args.mass,
                   lowpass=args.lowpass)  # fmt: skip
