"""Local (derivatives, elasticities) and global (Sobol) sensitivity of the GRF metrics.

The gradients flow through the one solve path, ``metrics(simulate(...))``: no second model, no finite
differences. Both diffrax adjoints differentiate the solver's own steps (discretise-then-optimise),
so a derivative is the exact derivative of the computed metric, which is what the finite-difference
tests check. Which one to use is a question of cost, and was measured (benchmarks/RESULTS.md):

* ``jax.jacfwd`` with ``diffrax.ForwardMode()``, the default here (``gradient``, ``sensitivity``):
  forward mode carries one tangent per input along the one forward solve, so all metrics come from
  the same pass and no solution history is stored or recomputed. With 18 inputs and an 8-component
  state, the 18 tangents are cheap next to the per-step cost of the solve: one full gradient costs
  a few forward simulations on the CPU (benchmarks/RESULTS.md, "Gradients").
* ``jax.grad`` with ``diffrax.RecursiveCheckpointAdjoint()`` (the default adjoint of ``simulate``,
  and ``gradient(mode="reverse")``): one backward sweep for any number of inputs, which is the right
  choice for a scalar metric of many inputs; here its sweep re-runs and transposes every step
  through checkpoints and costs several times more than forward mode, so it loses to 18 tangents. It stays the
  default of ``simulate``, so that a plain ``jax.grad`` through the API works; it does not support
  forward mode, which is why forward derivatives pass ``ForwardMode``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._metrics import METRIC_KEYS, metrics
from ._names import METRIC_UNITS, PARAMETERS
from ._names import PARAMETER_UNITS as PARAMETER_UNITS
from ._names import SENSITIVITY_METRICS as DEFAULT_METRICS
from ._params import Body, Shoe, to_columns, unchecked
from ._program_hook import store_for
from ._simulate import (
    DEFAULT_ATOL,
    DEFAULT_MAX_STEPS,
    DEFAULT_RTOL,
    DEFAULT_SAVE_DT,
    check_scalar,
    raise_on_failure,
    simulate,
)
from ._sweep import simulate_batch

#: Metrics that can be differentiated (the flags are booleans).
DIFFERENTIABLE = tuple(METRIC_KEYS)

#: Ranges (uniform) of the global analysis, with their source. The paper gives ranges only for the
#: masses and v0 (its sweeps, section 2); the others are assumptions, stated as such. This model has
#: no distinct impact peak when m1 is light and m2 heavy (m1 < ~3.7 kg with m1/m2 < ~0.45: 85 of
#: 40960 draws with m1 from 2.15 kg) or v0 slow (~10% of draws at 0.4-0.5 m/s), and such draws are
#: dropped from the estimators (see ``sobol``); so m1 starts at the sweep's second value (4.15 kg)
#: and v0 at 0.5 m/s, which leaves ~1 in 10^4 draws without a peak, and the assumed ranges are +-30%.
SOBOL_RANGES: dict[str, tuple[float, float, str]] = {
    "m1": (4.15, 10.15, "paper's m1 sweep (2.15-10.15 kg) from its 2nd value, section 2 / Fig. 3a"),
    "m2": (2.0, 10.0, "paper's m2 sweep, section 2 / Fig. 3b"),
    "m3": (6.58, 18.58, "paper's m3 sweep, section 2 / Fig. 3d"),
    "m4": (38.34, 62.34, "paper's upper wobbling-mass sweep, section 2 / Fig. 3e"),
    **{
        name: (0.7 * value, 1.3 * value, "Table 1 +-30% (assumed; the paper gives no range)")
        for name, value in zip(
            Body.SPRINGS + Body.DAMPERS, (6e3, 6e3, 10e3, 10e3, 18e3, 300.0, 650.0, 1900.0), strict=True
        )
    },
    "a": (0.7e6, 1.3e6, "Table 2 +-30% (assumed)"),
    "b": (1.38, 1.56, "Table 2: hard (1.38) to soft (1.56)"),
    "c": (1.4e4, 2.6e4, "Table 2 +-30% (assumed)"),
    "d": (0.73, 0.75, "Table 2: soft (0.73) to hard (0.75)"),
    "e": (0.9, 1.1, "Table 2 (1.0) +-10% (assumed)"),
    "v0": (0.5, 1.0, "upper part of the paper's v0 sweep (0.2-1.0 m/s), section 2 / Fig. 2c"),
}


def _check_metrics(names: Sequence[str]) -> tuple[str, ...]:
    names = (names,) if isinstance(names, str) else tuple(names)
    if not names:
        raise ValueError("metrics must name at least one metric")
    for name in names:
        if name not in DIFFERENTIABLE:
            raise ValueError(f"unknown metric {name!r} (known: {', '.join(DIFFERENTIABLE)})")
    return names


def _metric_vector(body, shoe, v0, names, area, rtol, atol, *, t1, save_dt, max_steps, adjoint):
    """The metrics ``names`` of one solve (NaN where it failed), and its status."""
    run = simulate(body, shoe, v0=v0, t1=t1, area=area, save_dt=save_dt, rtol=rtol, atol=atol,
                   max_steps=max_steps, adjoint=adjoint, throw=False)  # fmt: skip
    m = metrics(run)
    return jnp.stack([getattr(m, n) for n in names]), run.status


@eqx.filter_jit
def _jacobian_forward(body, shoe, v0, area, rtol, atol, names, t1, save_dt, max_steps):
    def f(body, shoe, v0):
        out, status = _metric_vector(body, shoe, v0, names, area, rtol, atol, t1=t1, save_dt=save_dt,
                                     max_steps=max_steps, adjoint=diffrax.ForwardMode())  # fmt: skip
        return out, (out, status)

    (d_body, d_shoe, d_v0), (values, status) = jax.jacfwd(f, argnums=(0, 1, 2), has_aux=True)(body, shoe, v0)
    return values, d_body, d_shoe, d_v0, status


@eqx.filter_jit
def _gradient_forward(body, shoe, v0, area, rtol, atol, name, t1, save_dt, max_steps):
    values, d_body, d_shoe, d_v0, status = _jacobian_forward(body, shoe, v0, area, rtol, atol, (name,), t1, save_dt,
                                                             max_steps)  # fmt: skip
    first = lambda x: x[..., 0]  # noqa: E731  (the one metric's row)
    out = first(values), jax.tree_util.tree_map(first, d_body), jax.tree_util.tree_map(first, d_shoe), first(d_v0)
    return out, status


@eqx.filter_jit
def _gradient_reverse(body, shoe, v0, area, rtol, atol, name, t1, save_dt, max_steps):
    def f(body, shoe, v0):
        out, status = _metric_vector(body, shoe, v0, (name,), area, rtol, atol, t1=t1, save_dt=save_dt,
                                     max_steps=max_steps, adjoint=diffrax.RecursiveCheckpointAdjoint())  # fmt: skip
        return out[0], (out[0], status)

    (d_body, d_shoe, d_v0), (value, status) = jax.grad(f, argnums=(0, 1, 2), has_aux=True)(body, shoe, v0)
    return (value, d_body, d_shoe, d_v0), status


def _stored_jacobian_forward(store, inputs, names, t1, save_dt, max_steps):
    """``_jacobian_forward`` of concrete scalar inputs through the installed program store, as a
    program of flat arrays; the same ``(values, d_body, d_shoe, d_v0, status)``."""
    body, shoe, *scalars = inputs  # v0, area, rtol, atol
    settings = dict(names=tuple(names), t1=float(t1), save_dt=float(save_dt), max_steps=int(max_steps))

    def build():
        def program(body_values, shoe_values, v0, area, rtol, atol):
            body = Body(**dict(zip(Body.FIELDS, body_values, strict=True)))
            shoe = Shoe(**dict(zip(Shoe.FIELDS, shoe_values, strict=True)))
            values, d_body, d_shoe, d_v0, status = _jacobian_forward(body, shoe, v0, area, rtol, atol,
                                                                     *settings.values())  # fmt: skip
            d_body = {n: getattr(d_body, n) for n in Body.FIELDS}
            return values, d_body, {n: getattr(d_shoe, n) for n in Shoe.FIELDS}, d_v0, status

        return program

    body_values = np.array([float(getattr(body, n)) for n in Body.FIELDS])
    shoe_values = np.array([float(getattr(shoe, n)) for n in Shoe.FIELDS])
    args = (body_values, shoe_values) + tuple(np.asarray(x, np.float64) for x in scalars)
    values, d_body, d_shoe, d_v0, status = store("jacobian_forward", build, args, **settings)
    return values, *unchecked({**d_body, **d_shoe}), d_v0, status  # derivatives: no range check


def _solve_messages(max_steps: int) -> dict[int, str]:
    return {1: "invalid input: a parameter or v0 is out of range",
            2: f"maximum number of solver steps reached (max_steps={max_steps})"}  # fmt: skip


def _arrays(v0, area, rtol, atol):
    check_scalar("v0", v0, "m/s", nonnegative=True)  # simulate's checks (skipped for traced values)
    for name, value in (("area", area), ("rtol", rtol), ("atol", atol)):
        check_scalar(name, value, "", positive=True)
    f64 = jnp.float64
    return tuple(jnp.asarray(x, f64) for x in (v0, area, rtol, atol))  # arrays: a new value does not recompile


def gradient(
    body: Body,
    shoe: Shoe,
    v0=0.6,
    metric: str = "impact_peak",
    *,
    mode: str = "forward",
    t1: float = 0.25,
    area=2.0,
    save_dt: float = DEFAULT_SAVE_DT,
    rtol=DEFAULT_RTOL,
    atol=DEFAULT_ATOL,
    max_steps: int = DEFAULT_MAX_STEPS,
):
    """Value and gradient of one metric: ``(value, d_body, d_shoe, d_v0)``.

    ``d_body`` is a :class:`Body` whose fields are d metric / d field (metric unit per field unit),
    ``d_shoe`` a :class:`Shoe` likewise, ``d_v0`` per m/s. ``mode="forward"`` (default: 18 tangents
    along one solve, the cheaper here) or ``"reverse"`` (one backward sweep); both give the same
    derivatives (see the module docstring for the measured costs). jit-compiled once per metric,
    mode and shape; vmap-able over batched Body/Shoe/v0 (a batch of gradients).
    """
    (name,) = _check_metrics(metric)
    arrays = _arrays(v0, area, rtol, atol)
    if mode not in ("forward", "reverse"):
        raise ValueError(f"mode must be 'forward' or 'reverse', got {mode!r}")
    program = _gradient_reverse if mode == "reverse" else _gradient_forward
    out, status = program(body, shoe, *arrays, name, t1, save_dt, max_steps)
    return raise_on_failure(out, status, _solve_messages(max_steps))


class SensitivityTable:
    """Local sensitivity of GRF metrics at one parameter set (section 2 model).

    Attributes:
        values: {metric: value} at the parameter set, SI units (N, s, N/s).
        derivatives: {metric: {parameter: d metric / d parameter}}, SI units per parameter unit
            (e.g. N/kg for ``impact_peak``/``m1``); parameters are ``PARAMETERS`` (m1..c4, a..e, v0).
        elasticities: {metric: {parameter: d ln metric / d ln parameter}} (dimensionless): the
            relative change of the metric per relative change of the parameter.
        parameters: {parameter: value} where the derivatives were taken.
    """

    def __init__(self, values, derivatives, parameters):
        self.values = values
        self.derivatives = derivatives
        self.parameters = parameters
        self.elasticities = {
            m: {p: _elasticity(d, parameters[p], values[m]) for p, d in row.items()} for m, row in derivatives.items()
        }

    def to_json(self) -> dict:
        """``{"impact_peak_N": {"m1": ..., "v0": ...}, ..., "elasticities": {"impact_peak_N": {...}},
        "units": {"impact_peak_N": {"m1": "N/kg", ...}, "elasticities": "1"}, "values": {...}}``."""
        out = {METRIC_KEYS[m]: dict(row) for m, row in self.derivatives.items()}
        out["elasticities"] = {METRIC_KEYS[m]: dict(row) for m, row in self.elasticities.items()}
        out["values"] = {METRIC_KEYS[m]: v for m, v in self.values.items()}
        out["units"] = {METRIC_KEYS[m]: {p: derivative_unit(m, p) for p in row} for m, row in self.derivatives.items()}
        out["units"]["elasticities"] = "1 (d ln metric / d ln parameter; for b, d, e it depends on the unit of x1, m)"
        out["units"]["values"] = {METRIC_KEYS[m]: METRIC_UNITS[m] for m in self.values}
        return out

    def __repr__(self) -> str:
        lines = [f"{'parameter':10s}" + "".join(f"{m:>24s}" for m in self.derivatives)]
        for p in PARAMETERS:
            lines.append(f"{p:10s}" + "".join(f"{self.elasticities[m][p]:24.4g}" for m in self.derivatives))
        return "SensitivityTable (elasticities)\n" + "\n".join(lines)


def derivative_unit(metric: str, parameter: str) -> str:
    """The unit of d metric / d parameter, e.g. ``N/kg``, ``s/(N/m)``, ``N`` (per exponent)."""
    top, below = METRIC_UNITS[metric], PARAMETER_UNITS[parameter]
    if not below:
        return top
    return f"{top}/{below}" if " " not in below and "/" not in below and "^" not in below else f"{top}/({below})"


def _elasticity(derivative: float, parameter: float, value: float) -> float:
    if parameter == 0.0:
        return 0.0  # a parameter at 0 has no relative change
    if not math.isfinite(value) or value == 0.0:
        return math.nan
    return derivative * parameter / value


def sensitivity(
    body: Body,
    shoe: Shoe,
    v0=0.6,
    metrics: Sequence[str] = DEFAULT_METRICS,
    *,
    t1: float = 0.25,
    area=2.0,
    save_dt: float = DEFAULT_SAVE_DT,
    rtol=DEFAULT_RTOL,
    atol=DEFAULT_ATOL,
    max_steps: int = DEFAULT_MAX_STEPS,
) -> SensitivityTable:
    """Derivatives and elasticities of GRF metrics with respect to all 18 inputs (12 body, 5 shoe, v0).

    Forward mode (``jax.jacfwd`` with ``diffrax.ForwardMode()``): all metrics from one solve carrying
    18 tangents. A metric that does not exist for this parameter set (e.g. no impact peak) has NaN
    derivatives.
    """
    names = _check_metrics(metrics)
    inputs = (body, shoe, *_arrays(v0, area, rtol, atol))
    settings = (names, t1, save_dt, max_steps)
    store = store_for(inputs)  # a program store, installed from above (``_program_hook``)
    if store is None:
        *out, status = _jacobian_forward(*inputs, *settings)
    else:
        *out, status = _stored_jacobian_forward(store, inputs, *settings)
    values, d_body, d_shoe, d_v0 = raise_on_failure(out, status, _solve_messages(max_steps))
    columns = {n: np.asarray(getattr(d_body, n)) for n in Body.FIELDS}
    columns.update({n: np.asarray(getattr(d_shoe, n)) for n in Shoe.FIELDS})
    columns["v0"] = np.asarray(d_v0)
    values = np.asarray(values)
    table_values = {m: float(values[i]) for i, m in enumerate(names)}
    derivatives = {m: {p: float(columns[p][i]) for p in PARAMETERS} for i, m in enumerate(names)}
    return SensitivityTable(table_values, derivatives, to_columns(body, shoe, v0=v0))


# --------------------------------------------------------------------------------------- global


class SobolResult:
    """Sobol indices of GRF metrics over ``ranges``.

    Attributes:
        S1, S1_conf, ST, ST_conf: {metric: {parameter: value}}: first-order and total indices and
            the half-widths of their bootstrap confidence intervals (``conf_level``).
        ranges: {parameter: (low, high)} sampled uniformly.
        n_base: base sample size N; ``n_evaluations = N (D + 2)`` simulations were run.
        mean, std: {metric: value} of the output over the samples (N).
        n_dropped: base-sample blocks dropped because a member lacked a metric (see ``sobol``).
    """

    def __init__(self, S1, S1_conf, ST, ST_conf, ranges, n_base, n_evaluations, conf_level, mean, std, n_dropped):
        self.S1, self.S1_conf, self.ST, self.ST_conf = S1, S1_conf, ST, ST_conf
        self.ranges, self.n_base, self.n_evaluations, self.conf_level = ranges, n_base, n_evaluations, conf_level
        self.mean, self.std, self.n_dropped = mean, std, n_dropped

    def to_json(self) -> dict:
        return {
            METRIC_KEYS[m]: {
                p: {k: getattr(self, k)[m][p] for k in ("S1", "S1_conf", "ST", "ST_conf")} for p in self.ranges
            }
            for m in self.S1
        }


def evaluate_batch(
    samples: np.ndarray,
    names: Sequence[str] = ("impact_peak", "active_peak"),
    *,
    columns: Sequence[str] = PARAMETERS,
    chunk: int | None = None,
    t1: float = 0.25,
    save_dt: float | None = None,
    rtol=None,
    atol=DEFAULT_ATOL,
    max_steps: int | None = None,
    progress: bool = False,
) -> np.ndarray:
    """Metrics (n, len(names)) of n parameter rows (columns named by ``columns``), NaN where absent.

    The package's one batch path, :func:`wobblejax.simulate_batch` (at the solver's steps by default,
    ``rtol`` ``BATCH_RTOL``; ``save_dt``, ``chunk`` (members per compiled call), ``max_steps`` as there);
    a member that fails (``throw=False`` semantics) gives NaN.
    """

    names = _check_metrics(names)
    samples = np.asarray(samples, dtype=np.float64)
    columns = tuple(columns)
    if samples.ndim != 2 or samples.shape[1] != len(columns):
        raise ValueError(f"samples must have shape (n, {len(columns)}), got {samples.shape}")
    unknown = set(columns) - set(PARAMETERS)
    if unknown:
        raise ValueError(f"unknown parameter {sorted(unknown)[0]!r}")
    defaults = to_columns(Body(), Shoe.hard(), v0=0.6)
    col = {p: samples[:, i] for i, p in enumerate(columns)}
    values = {p: col[p] if p in col else float(defaults[p]) for p in PARAMETERS}
    body, shoe = unchecked(values)  # an out-of-range row is a failed member (NaN), not an error
    res = simulate_batch(body, shoe, values["v0"], t1=t1, save_dt=save_dt, rtol=rtol, atol=atol, max_steps=max_steps,
                         chunk_size=chunk, progress=progress or False)  # fmt: skip
    return np.stack([np.asarray(getattr(res.metrics, m), dtype=np.float64) for m in names], axis=1)


def sobol(
    n: int = 1024,
    metrics: Sequence[str] = ("impact_peak", "active_peak"),
    *,
    ranges: Mapping[str, tuple] | None = None,
    seed: int = 0,
    num_resamples: int = 1000,
    conf_level: float = 0.95,
    chunk: int | None = None,
    save_dt: float | None = None,
    max_missing: float = 0.01,
    progress: bool = False,
) -> SobolResult:
    """First-order and total Sobol indices of GRF metrics over uniform parameter ranges.

    Saltelli sampling of a scrambled Sobol' sequence and the Saltelli (2010) / Jansen estimators
    with bootstrap confidence intervals, both from SALib (extra ``sobol``); ``n`` (a power of 2)
    base samples cost ``n (D + 2)`` simulations, run by the batch path (:func:`evaluate_batch`).

    Args:
        n: base sample size (power of 2).
        metrics: metric names (``impact_peak``, ``active_peak``, ...).
        ranges: {parameter: (low, high[, source])}; ``SOBOL_RANGES`` by default. Parameters not
            named are held at Table 1 / hard-shoe / 0.6 m/s values.
        seed: seed of the scrambled sequence and the bootstrap.
        num_resamples, conf_level: bootstrap of the confidence intervals.
        chunk, save_dt: as in :func:`evaluate_batch` (members per compiled call; None: at the solver's steps).
        max_missing: largest fraction of the ``n`` base-sample blocks that may be dropped.

    A draw without the feature (e.g. no distinct impact peak: light m1, heavy m2, slow v0) has no
    value; its whole Saltelli block (the D + 2 rows built from one base point) is dropped, so the
    indices are those of the population that has the feature. ``result.n_dropped`` says how many.

    Raises:
        ValueError: if more than ``max_missing`` of the blocks had to be dropped.
    """
    try:
        from SALib.analyze import sobol as salib_analyze
        from SALib.sample import sobol as salib_sample
    except ImportError:
        raise ImportError("sobol needs SALib: pip install 'wobblejax[sobol]'") from None
    names = _check_metrics(metrics)
    if n < 2 or n & (n - 1):
        raise ValueError(f"n must be a power of 2 >= 2, got {n!r}")
    ranges = {p: tuple(r[:2]) for p, r in (SOBOL_RANGES if ranges is None else ranges).items()}
    for p, (lo, hi) in ranges.items():
        if p not in PARAMETERS:
            raise ValueError(f"unknown parameter {p!r} in ranges")
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"range of {p} must be finite with low < high, got ({lo!r}, {hi!r})")
    problem = {"num_vars": len(ranges), "names": list(ranges), "bounds": [list(r) for r in ranges.values()]}
    samples = salib_sample.sample(problem, n, calc_second_order=False, seed=seed)
    outputs = evaluate_batch(samples, names, columns=tuple(ranges), chunk=chunk, save_dt=save_dt, progress=progress)
    # Saltelli rows come in N blocks of D + 2 (A_j, the D mixed rows, B_j); the estimators average over
    # blocks, so a block with a missing metric is dropped whole and the design stays valid (N - k blocks).
    step = len(ranges) + 2
    missing_row = ~np.all(np.isfinite(outputs), axis=1)
    blocks = missing_row.reshape(n, step).any(axis=1)
    n_dropped = int(blocks.sum())
    if n_dropped > max_missing * n:
        raise ValueError(
            f"{n_dropped} of {n} sample blocks have a member without {' or '.join(names)} "
            f"(more than max_missing = {max_missing:g}); narrow the ranges"
        )
    keep = np.repeat(~blocks, step)
    outputs = outputs[keep]
    S1, S1c, ST, STc = {}, {}, {}, {}
    for i, m in enumerate(names):
        res = salib_analyze.analyze(problem, outputs[:, i], calc_second_order=False, num_resamples=num_resamples,
                                    conf_level=conf_level, seed=seed)  # fmt: skip
        for store, key in ((S1, "S1"), (S1c, "S1_conf"), (ST, "ST"), (STc, "ST_conf")):
            store[m] = {p: float(v) for p, v in zip(ranges, res[key], strict=True)}
    mean = {m: float(np.mean(outputs[:, i])) for i, m in enumerate(names)}
    std = {m: float(np.std(outputs[:, i])) for i, m in enumerate(names)}
    return SobolResult(S1, S1c, ST, STc, ranges, n, len(samples), conf_level, mean, std, n_dropped)
