"""``wobblejax simulate``: one run, its metrics, optionally its trace and a plot."""

from __future__ import annotations

import csv

from .. import _programs  # no jax at import
from .._names import (
    BODY_FIELDS,
    DEFAULT_ATOL,
    DEFAULT_MAX_STEPS,
    DEFAULT_RTOL,
    DEFAULT_SAVE_DT,
    METRIC_KEYS,
    SHOE_FIELDS,
)
from ._common import (
    UserError,
    add_model_arguments,
    aligned_rows,
    atomic_path,
    busy,
    model_from_args,
    print_json,
    solve_inputs,
)
from ._model_option import DEFAULT_NAME, add_model_option, check_model_option, model_option

NAME = "simulate"
HELP = "simulate one heel strike and print its impact and active peaks"


def add_arguments(parser) -> None:
    add_model_arguments(parser)
    add_model_option(parser)
    parser.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    parser.add_argument("--csv", metavar="PATH", help="write the trace: time_s, grf_N, x1_m..x4_m, v1_m_s..v4_m_s")
    parser.add_argument("--plot", metavar="PNG", help="write a plot of the GRF")


def write_trace(run, path) -> None:
    import numpy as np

    from .._model import STATE_NAMES

    states = np.asarray(run.states)
    header = ["time_s", "grf_N"] + [f"{n}_m" for n in STATE_NAMES[:4]] + [f"{n}_m_s" for n in STATE_NAMES[4:]]
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        for t, f, row in zip(np.asarray(run.ts), np.asarray(run.grf), states):
            writer.writerow([f"{t:.6f}", f"{f:.6f}"] + [f"{v:.9e}" for v in row])


def run_model(args, model) -> int:
    """A model other than the default: its default body and shoe at ``--v0`` and ``--t1``, its metrics."""
    from .._metrics import metrics
    from .._names import METRIC_UNITS
    from .._simulate import simulate

    with busy(args, "solving (a first run also compiles)"):
        m = metrics(simulate(model.default_body(), model.default_shoe(), v0=args.v0, t1=args.t1, model=model))
    values = {METRIC_KEYS[k]: float(getattr(m, k)) for k in METRIC_KEYS}
    if args.json:
        print_json({**values, "units": {METRIC_KEYS[k]: METRIC_UNITS[k] for k in METRIC_KEYS},
                    "inputs": {"model": model.name, "v0__m_s": args.v0, "t1__s": args.t1}})  # fmt: skip
    else:
        print(f"model {model.name} (its default parameters)")
        print("\n".join(aligned_rows([(k, v, 4, "") for k, v in values.items()])))
    return 0


def simulate_with_metrics(body, shoe, *, v0: float, t1: float, area: float = 2.0) -> dict:
    """``wj.simulate`` (the command line's settings) and ``wj.metrics`` of one run as ONE program of
    the program store (``_programs``): a warm command loads it and neither traces nor compiles.

    Returns numpy arrays: ``ts``, ``states``, ``grf``, ``status``, ``num_steps``, ``fine_ts``,
    ``fine_states`` and ``metrics`` ({Metrics field: value}). On a failed solve (status != 0) it
    raises the error ``simulate`` raises (by running it), so the messages stay those of the API.
    """
    import dataclasses

    import numpy as np

    from .._params import Body, Shoe  # jax: not at the command line's start-up

    settings = dict(t1=float(t1), save_dt=DEFAULT_SAVE_DT, max_steps=DEFAULT_MAX_STEPS)

    def build():  # only where the program is not stored yet: a warm command imports neither diffrax nor the solve
        from .._metrics import run_metrics
        from .._simulate import simulate

        def program(body_values, shoe_values, v0, area, rtol, atol):
            body = Body(**dict(zip(BODY_FIELDS, body_values, strict=True)))
            shoe = Shoe(**dict(zip(SHOE_FIELDS, shoe_values, strict=True)))
            run = simulate(body, shoe, v0=v0, area=area, rtol=rtol, atol=atol, throw=False, **settings)
            found = run_metrics(run)
            return dict(
                ts=run.ts, states=run.states, grf=run.grf, status=run.status, num_steps=run.num_steps,
                fine_ts=run.fine_ts, fine_states=run.fine_states,
                metrics={f.name: getattr(found, f.name) for f in dataclasses.fields(found)},
            )  # fmt: skip

        return program

    body_values = np.array([float(getattr(body, n)) for n in BODY_FIELDS])
    shoe_values = np.array([float(getattr(shoe, n)) for n in SHOE_FIELDS])
    args = (body_values, shoe_values, float(v0), float(area), DEFAULT_RTOL, DEFAULT_ATOL)
    out = _programs.run("simulate", build, args, **settings)
    if int(out["status"]) != 0:  # the API's own error (and message), from the API's own solve
        from .._simulate import simulate

        simulate(body, shoe, v0=v0, area=area, **settings)
        raise RuntimeError(f"the solve failed with status {int(out['status'])}")  # not reached
    return out


def _metrics_dict(found: dict) -> dict:
    """``Metrics.to_dict()`` of a program's {field: value}: plain numbers keyed by their SI names."""
    out = {key: float(found[name]) for name, key in METRIC_KEYS.items()}
    out.update({flag: bool(found[flag]) for flag in ("has_impact_peak", "has_active_peak", "took_off")})
    return out


def _as_run(out: dict, body, shoe, area: float = 2.0):
    """A :class:`wobblejax.Run` of ``simulate_with_metrics``'s outputs (imports the solver's module)."""
    import jax.numpy as jnp

    from .._simulate import Run

    fields = ("ts", "states", "grf", "status", "num_steps", "fine_ts", "fine_states")
    return Run(body=body, shoe=shoe, area=jnp.asarray(area), **{n: jnp.asarray(out[n]) for n in fields})


def run(args) -> int:
    if check_model_option(args) != DEFAULT_NAME:
        model = model_option(args)
        if args.csv or args.plot or args.set or args.shoe != "hard":
            raise UserError("--csv, --plot, --set and --shoe are for the default model (liu_nigg_2000)")
        return run_model(args, model)
    body, shoe = model_from_args(args)
    with busy(args, "solving (a first run also compiles)"):
        out = simulate_with_metrics(body, shoe, v0=args.v0, t1=args.t1)  # one stored program
        values = _metrics_dict(out["metrics"])
    result = _as_run(out, body, shoe) if args.csv or args.plot else None
    if args.csv:
        write_trace(result, args.csv)
    if args.plot:
        from .._plot import save_figure
        from .._plot.grf import describe_model, plot_grf

        title = f"Simulated vertical GRF\n{describe_model(body, shoe)}"
        fig = plot_grf([result], [f"model, v0 = {args.v0:g} m/s"], title=title)
        save_figure(fig, args.plot)
    if args.json:
        from .._names import METRIC_UNITS

        out = {key: values[key] for key in METRIC_KEYS.values()}
        out["units"] = {METRIC_KEYS[m]: METRIC_UNITS[m] for m in METRIC_KEYS}
        out["inputs"] = solve_inputs(body, shoe, args)
        print_json(out)
    else:
        rows = [
            ("impact peak", values["impact_peak_N"], 2, "N"),
            ("impact time", values["impact_time_s"] * 1e3, 2, "ms"),
            ("active peak", values["active_peak_N"], 2, "N"),
            ("active time", values["active_time_s"] * 1e3, 2, "ms"),
            ("loading rate (average)", values["loading_rate_N_per_s"] / 1e3, 2, "kN/s"),
            ("loading rate (max, 20-80%)", values["max_loading_rate_N_per_s"] / 1e3, 2, "kN/s"),
            ("contact time", values["contact_time_s"] * 1e3, 2, "ms"),
        ]
        print("\n".join(aligned_rows(rows)))
        if not values["took_off"]:
            print(f"(no take-off within t1 = {args.t1:g} s: the GRF does not return to zero)")
    return 0
