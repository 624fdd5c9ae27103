"""``wobblejax sensitivity``: derivatives and elasticities of the GRF metrics w.r.t. all 18 inputs."""

from __future__ import annotations

import math

from .._names import METRIC_KEYS, PARAMETER_UNITS, PARAMETERS
from .._names import SENSITIVITY_METRICS as DEFAULT_METRICS
from ._common import UserError, add_model_arguments, busy, model_from_args, print_json, solve_inputs

NAME = "sensitivity"
HELP = "derivatives and elasticities of impact/active peaks etc. w.r.t. every body, shoe parameter and v0"

_BY_KEY = {key: name for name, key in METRIC_KEYS.items()}


def add_arguments(parser) -> None:
    add_model_arguments(parser)
    parser.add_argument(
        "--metrics",
        default=",".join(DEFAULT_METRICS),
        help=f"comma-separated metrics (default: {','.join(DEFAULT_METRICS)}; known: {','.join(METRIC_KEYS)})",
    )
    parser.add_argument(
        "--json", action="store_true", help="print derivatives (SI per parameter unit) and elasticities"
    )
    parser.add_argument("--plot", metavar="PNG", help="write a tornado chart of the elasticities")


def _metric_names(text: str) -> tuple[str, ...]:
    names = []
    for item in text.split(","):
        item = item.strip()
        name = _BY_KEY.get(item, item)  # accept impact_peak or impact_peak_N
        if name not in METRIC_KEYS:
            raise UserError(f"--metrics: unknown metric {item!r} (known: {', '.join(METRIC_KEYS)})")
        if name not in names:
            names.append(name)
    if not names:
        raise UserError("--metrics needs at least one metric")
    return tuple(names)


def run(args) -> int:
    names = _metric_names(args.metrics)
    body, shoe = model_from_args(args)
    from .._sensitivity import sensitivity

    with busy(args, "derivatives along one solve (a first run also compiles)"):
        table = sensitivity(body, shoe, v0=args.v0, metrics=names, t1=args.t1)
    if args.plot:
        from .._plot import save_figure
        from .._plot.grf import describe_model
        from .._plot.sensitivity import plot_tornado

        fig = plot_tornado(table, title=f"Elasticities at v0 = {args.v0:g} m/s: {describe_model(body, shoe)}")
        save_figure(fig, args.plot)
    if args.json:
        out = table.to_json()
        out["inputs"] = solve_inputs(body, shoe, args)
        print_json(out)
        return 0
    missing = [METRIC_KEYS[m] for m, v in table.values.items() if not math.isfinite(v)]
    print("elasticity d ln(metric)/d ln(parameter); derivative in SI per parameter unit")
    header = f"{'param':6s} {'unit':14s}" + "".join(f" {METRIC_KEYS[m]:>26s}" for m in names)
    print(header)
    for p in PARAMETERS:
        cells = "".join(f" {table.elasticities[m][p]:+9.3g} ({table.derivatives[m][p]:+10.3e})" for m in names)
        print(f"{p:6s} {PARAMETER_UNITS[p] or '-':14s}{cells}")
    if missing:
        print(f"(not defined for this parameter set: {', '.join(missing)})")
    return 0
