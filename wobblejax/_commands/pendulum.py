"""``wobblejax pendulum``: one simulated pendulum impact test, its summary, CSV and plot."""

from __future__ import annotations

import csv

from .._names import PENDULUM_MASS, PENDULUM_SAVE_DT, PENDULUM_V0, SHOE_FIELDS, SHOE_UNITS
from ._common import (
    UserError,
    aligned_rows,
    atomic_path,
    busy,
    check_changes,
    field_list,
    finite_float,
    inputs_record,
    parse_assignments,
    print_json,
)

NAME = "pendulum"
HELP = "simulate a pendulum impact test on a shoe (force-deformation curve, as in Table 2's source)"


def add_arguments(parser) -> None:
    parser.add_argument("--shoe", choices=("soft", "hard"), default="hard", help="Table 2 shoe (default: hard)")
    parser.add_argument(
        "--set", metavar="NAME=VALUE", action="append", default=[],
        help="change one shoe parameter, SI units; repeatable. " + field_list(SHOE_FIELDS),
    )  # fmt: skip
    parser.add_argument(
        "--mass", type=finite_float("--mass"), default=PENDULUM_MASS, help=f"striking mass, kg ({PENDULUM_MASS:g})"
    )
    parser.add_argument(
        "--v0", type=finite_float("--v0"), default=PENDULUM_V0, help=f"impact velocity, m/s ({PENDULUM_V0:g})"
    )
    parser.add_argument("--area", type=finite_float("--area"), default=1.0, help="contact-area factor A_c (1)")
    parser.add_argument(
        "--save-dt", type=finite_float("--save-dt"), default=PENDULUM_SAVE_DT,
        help=f"sample spacing, s ({PENDULUM_SAVE_DT:g})",
    )  # fmt: skip
    parser.add_argument(
        "--noise", type=finite_float("--noise"), default=0.0,
        help="Gaussian force noise in the CSV and plot, as a fraction of the peak force (e.g. 0.01)",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="seed of the noise (0)")
    parser.add_argument(
        "--csv", metavar="PATH", help="write the in-contact samples: time_s, deformation_m, velocity_m_s, force_N"
    )
    parser.add_argument("--no-velocity", action="store_true", help="leave the velocity column out of the CSV")
    parser.add_argument("--plot", metavar="PNG", help="write force against deformation and time")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def shoe_from_args(args):
    """The Shoe that --shoe and --set describe (--set checked before jax is imported)."""
    changes = parse_assignments(args.set)
    check_changes(changes, SHOE_FIELDS, "shoe parameter")
    from .._params import Shoe

    base = Shoe.soft() if args.shoe == "soft" else Shoe.hard()
    values = {n: float(getattr(base, n)) for n in Shoe.FIELDS}
    values.update(changes)
    return Shoe(**values)


def run(args) -> int:
    if args.seed < 0:
        raise UserError(f"--seed must be >= 0, got {args.seed}")
    if args.noise < 0:
        raise UserError(f"--noise must be >= 0, got {args.noise:g}")
    for option, value in (("--mass", args.mass), ("--v0", args.v0), ("--area", args.area), ("--save-dt", args.save_dt)):
        if value <= 0:
            raise UserError(f"{option} must be > 0, got {value:g}")
    shoe = shoe_from_args(args)
    from .._io import PendulumCurve
    from .._pendulum import pendulum

    with busy(args, "solving (a first run also compiles)"):
        result = pendulum(shoe, args.mass, args.v0, area=args.area, save_dt=args.save_dt)
    if not bool(result.separated):
        raise UserError("the mass did not leave the shoe within the simulated window")
    curve = PendulumCurve.from_run(result, noise=args.noise, seed=args.seed)
    summary = {
        "peak_force_N": float(result.peak_force),
        "max_deformation_m": float(result.max_deformation),
        "contact_time_s": float(result.contact_time),
        "separation_velocity_m_s": float(result.separation_velocity),
        "restitution": float(result.restitution),
        "energy_absorbed_J": float(result.energy_absorbed),
        "samples": int(len(curve.time)),
        "mass_kg": args.mass,
        "v0_m_s": args.v0,
        "shoe": {n: float(getattr(shoe, n)) for n in SHOE_FIELDS},
    }
    if args.csv:
        header = ["time_s", "deformation_m"] + ([] if args.no_velocity else ["velocity_m_s"]) + ["force_N"]
        with atomic_path(args.csv) as tmp, open(tmp, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            for i in range(len(curve.time)):
                row = [f"{curve.time[i]:.7f}", f"{curve.deformation[i]:.9e}"]
                if not args.no_velocity:
                    row.append(f"{curve.velocity[i]:.9e}")
                row.append(f"{curve.force[i]:.6f}")
                writer.writerow(row)
    if args.plot:
        from .._plot import save_figure
        from .._plot.pendulum import plot_pendulum

        fig = plot_pendulum(
            [result],
            [f"{args.shoe} shoe, M = {args.mass:g} kg, v0 = {args.v0:g} m/s"],
            title="Simulated pendulum impact",
            noisy_forces=[curve.force] if args.noise else None,
        )
        save_figure(fig, args.plot)
    if args.json:
        from .._pendulum import DEFAULT_ATOL, DEFAULT_RTOL

        inputs = {"mass__kg": args.mass, "v0__m/s": args.v0, "area": args.area, "save_dt__s": args.save_dt,
                  "noise__fraction of the peak force": args.noise, "seed": args.seed, "rtol": DEFAULT_RTOL,
                  "atol": DEFAULT_ATOL}  # fmt: skip
        units = {"peak_force_N": "N", "max_deformation_m": "m", "contact_time_s": "s", "separation_velocity_m_s": "m/s",
                 "restitution": "1", "energy_absorbed_J": "J", "samples": "1", "mass_kg": "kg", "v0_m_s": "m/s",
                 "shoe": dict(SHOE_UNITS)}  # fmt: skip
        print_json({**summary, "units": units, "inputs": inputs_record(None, shoe, **inputs)})
    else:
        rows = [
            ("peak force", summary["peak_force_N"], 1, "N"),
            ("max deformation", summary["max_deformation_m"] * 1e3, 3, "mm"),
            ("contact time", summary["contact_time_s"] * 1e3, 2, "ms"),
            ("separation velocity", summary["separation_velocity_m_s"], 4, "m/s"),
            ("restitution", summary["restitution"], 4, ""),
            ("energy absorbed", summary["energy_absorbed_J"], 4, "J"),
        ]
        print("\n".join(aligned_rows(rows)))
        if args.csv:
            print(f"wrote {summary['samples']} samples to {args.csv}")
    return 0
