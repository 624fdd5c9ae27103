"""The batch integrator: every member's adaptive Tsit5 solve in one fused, elementwise loop.

The state of a batch is a struct of arrays: each of the model's n state components (8 for Liu &
Nigg 2000), t and the end of the next step a ``(B,)`` array (the state an ``(n, B)`` array, one
contiguous row per component). One ``lax.while_loop`` runs the package's own Tsit5 step
(``_solver.Tsit5``, diffrax's tableau; the model's vector field and the contact law of ``_contact``,
called on ``(B,)`` arrays, their logarithms by ``_fast_log.log_positive``; any model on the seam of
``wobblejax.models``), the error norm written out, diffrax's ``PIDController`` rule
(an I controller: its defaults; its power as an exp and that log) and the
accept/reject ``where`` of every member at once: a few fused kernels an iteration, no step buffer.

The GRF features are found in the loop (``metrics``' definitions, from F and dF/dt at each new
sample, both exact along the flow): the carry holds, for each feature, its bracketing step (start
time, length and start state), and after the loop each is refined once on that step, every trial
state one Tsit5 step from the step's start (as the metrics search):

- impact peak: the first local maximum of F, if it lies within the first 50 ms; active peak: the
  largest local maximum after the first local minimum that follows the impact peak (after
  touchdown if there is none), unless F ends the window higher. Each is found by a few safeguarded
  Newton iterations on dF/dt = 0 from the loop's cubic estimate, and kept where dF/dt changes sign
  within 1e-8 of the step around it; the rest (~5% of wide random draws) are searched again by the
  metrics' bisection (``_metrics.polish_maxima_in``), gathered so that only they pay for it.
- contact time: the first step where F returns to zero after the impact peak, refined by the
  metrics' bisection (``_metrics.take_off_in``) on the members that took off only.
- average and maximum loading rate: the 20-80% band needs the polished impact peak, known only
  after the loop, so the rise is recorded: one row (t, F, dF/dt, state) per loop iteration in a
  short record (``rows`` rows, written at the shared iteration index while any impact peak may still
  come), and after the loop the band edges and the interior maximum of dF/dt are found and polished
  on the few rows around them. A member whose rise outgrows the record is reported (``short``) and
  run again with a longer one.

``simulate`` stays on diffrax (dense output, events, adjoints); this loop computes the same model
with the same step and controller (on the rise to the impact peak at ``RISE_RTOL`` times its rtol).
"""

from __future__ import annotations

import functools

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._fast_log import log_positive
from ._metrics import (
    IMPACT_WINDOW,
    LOADING_BAND,
    band_edges,
    derivatives_at,
    flow_derivatives,
    grf_series,
    polish_feature,
    polish_maxima_in,
    refine_max,
    take_off_in,
)
from ._names import MAX_RECORD_ROWS as MAX_RECORD_ROWS  # the record of the rise (sizes in _names)
from ._names import RECORD_ROWS as RECORD_ROWS
from ._simulate import INITIAL_STEP, Run
from ._solver import Tsit5
from .models import DEFAULT, Model

#: rtol factor of the rise to the impact peak (until it is found, or 50 ms): the maximum loading
#: rate is dF/dt near the x^d singularity of touchdown, more sensitive to the state's error than any
#: other metric (for 1% more steps; the evidence: benchmarks/RESULTS.md, note 17).
RISE_RTOL = 0.1
_CONTROLLER = diffrax.PIDController(rtol=0.0, atol=0.0)  # its defaults: safety, factormin, factormax
_ERROR_ORDER = Tsit5().error_order(diffrax.ODETerm(DEFAULT.vector_field))  # 5 (any term), as diffrax's controller


def _loop_term(model: Model) -> diffrax.ODETerm:
    """The loop's vector field: the model's equations, their logarithms by ``_fast_log.log_positive``, faster
    than XLA's on the CPU. Not in the refinement, ``simulate`` or the metrics: it is ~45 operations where
    XLA's log is one, and in every vector field of those larger programs it made them longer to compile
    and to load from the store (the measurements: benchmarks/RESULTS.md, note 22)."""
    return diffrax.ODETerm(functools.partial(model.vector_field, log=log_positive))

#: Outputs of the batch, per member, in this order.
OUTPUTS = ("impact_peak", "impact_time", "active_peak", "active_time", "loading_rate", "max_loading_rate",
           "contact_time", "has_impact_peak", "has_active_peak", "took_off", "status", "num_steps", "short")  # fmt: skip


def _force_and_rate(y, k, body, shoe, area, model: Model):
    """F (N) and dF/dt (N/s) along the flow at states y (n, B) with derivatives k = f(y) (n, B): the
    model's ``force_and_rate`` with the loop's logarithm (``_fast_log.log_positive``)."""
    return model.force_and_rate(y, k, body, shoe, area, log=log_positive)


def _cubic_maximum(t, h, f0, f1, df0, df1):
    """Time (s) and value (N) of the maximum of F's cubic Hermite interpolant on a step [t, t + h]
    with dF/dt df0 > 0 >= df1 at its ends: at the one root in [0, 1] of the interpolant's quadratic
    slope a s^2 + b s + c (c = h df0 > 0), written as 2c / (-b + sqrt(b^2 - 4ac)), stable for any
    sign of a. The loop decides with it whether a maximum lies in the impact window and which is
    the largest (the polish after the loop then finds it on the solution)."""
    cubic = 2 * (f0 - f1) + h * (df0 + df1)
    square = 3 * (f1 - f0) - h * (2 * df0 + df1)
    a, b, c = 3 * cubic, 2 * square, h * df0
    denominator = -b + jnp.sqrt(jnp.maximum(b * b - 4 * a * c, 0.0))
    s = jnp.where(denominator > 0, jnp.clip(2 * c / jnp.where(denominator > 0, denominator, 1.0), 0.0, 1.0), 1.0)
    return t + h * s, f0 + s * (c + s * (square + s * cubic))


def _where(mask, new, old):
    return jax.tree_util.tree_map(lambda a, b: jnp.where(mask, a, b), new, old)


def _found(mask, new, old):
    """``_where(mask, new, old)`` for a feature's bracket, computed only in an iteration where some
    member found it: a feature is found once or a few times a member, and selecting its 11 rows in
    every iteration was a large share of the loop (benchmarks/RESULTS.md, note 22)."""
    return jax.lax.cond(jnp.any(mask), lambda: _where(mask, new, old), lambda: old)


@eqx.debug.assert_max_traces(max_traces=None)  # counts its traces: eqx.debug.get_num_traces(_loop)
def _loop(values: dict, area, rtol, atol, max_steps, *, t1: float, rows: int, model: Model = DEFAULT):
    """Integrate a (local) batch of ``model`` from touchdown to t1 (s); returns the outputs of ``OUTPUTS``."""
    body, shoe = model.unchecked(values)  # (B,) leaves; bad values become status 1 in the loop
    v0 = values["v0"]
    n = v0.shape[0]
    size = len(model.state_names)
    # Invalid members (status 1) are solved with the defaults so that they do not spin on NaNs.
    invalid = (model.body_invalid(body) | shoe.invalid() | ~(v0 >= 0) | ~jnp.isfinite(v0) | ~(area > 0)
               | ~jnp.isfinite(area))  # fmt: skip
    body = jax.tree_util.tree_map(lambda x, d: jnp.where(invalid, d, x), body, model.default_body())
    shoe = jax.tree_util.tree_map(lambda x, d: jnp.where(invalid, d, x), shoe, model.default_shoe())
    v0 = jnp.where(invalid, 0.6, v0)
    args = (body, shoe, area)
    zero = jnp.zeros(n)
    y = jnp.moveaxis(model.touchdown_state(v0), -1, 0)  # touchdown: (n, B)
    term = _loop_term(model)
    k = term.vector_field(0.0, y, args)
    f, df = _force_and_rate(y, k, body, shoe, area, model)
    solver = Tsit5()
    # diffrax rounds a step end within 100 ulp of t1 to t1 (_integrate._clip_to_end).
    t1_floor = float(t1)
    for _ in range(100):
        t1_floor = float(np.nextafter(t1_floor, -np.inf))
    false = jnp.zeros(n, bool)
    # The record of the rise, one row (t, F, dF/dt, state) per loop iteration (a rejected step
    # repeats the sample): (rows + 1, 3 + size, B); row ``rows`` takes the writes past the record's end.
    record = jnp.zeros((rows + 1, 3 + size, n)).at[0].set(jnp.concatenate([jnp.stack([zero, f, df]), y]))
    # Each feature's bracketing step (its start time, length and state), set when it is found.
    bracket = dict(t=zero, h=zero, y=y, t_est=zero)
    carry = dict(
        it=jnp.int32(0), t=zero, t_next=jnp.full(n, min(INITIAL_STEP, float(t1))), y=y, k=k, f=f, df=df,
        steps=jnp.zeros(n, jnp.int32), accepted=jnp.zeros(n, jnp.int32), status=jnp.where(invalid, 1, 0),
        record=record, short=false, imp=false, minimum=false, act=jnp.full(n, -jnp.inf), off=false,
        imp_at=bracket, act_at=bracket, off_at=bracket,
    )  # fmt: skip

    def running(c):
        return (c["t"] < t1) & (c["status"] == 0) & (c["steps"] < max_steps)

    def body_fn(c):
        go = running(c)
        t, t_next, y0, k0 = c["t"], c["t_next"], c["y"], c["k"]
        y1, y_error, _, k1, _ = solver.step(term, t, t_next, y0, args, k0, False)
        # diffrax.PIDController's error norm (RMS of the scaled error) and I controller, written out.
        nan = functools.reduce(jnp.logical_or, [jnp.isnan(y1[i]) for i in range(size)])
        y1_or_y0 = jnp.where(nan, y0, y1)
        tol = jnp.where(c["imp"] | (t > IMPACT_WINDOW), rtol, RISE_RTOL * rtol)  # the rise: tighter
        err = jnp.sqrt(sum((y_error[i] / (atol + tol * jnp.maximum(jnp.abs(y0[i]), jnp.abs(y1_or_y0[i])))) ** 2
                           for i in range(size)) / size)  # fmt: skip
        keep = err < 1
        failed = go & jnp.isnan(err)  # a NaN state or error estimate: the solver failed (status 3)
        accept = go & keep & ~failed
        # (1 / err)^(icoeff / order) as an exp and a log: XLA's CPU pow is slower (RESULTS.md, note 22);
        # err = 0 and inf give factors beyond the clip, as with pow.
        factor = jnp.clip(
            _CONTROLLER.safety * jnp.exp(-(_CONTROLLER.icoeff / _ERROR_ORDER) * log_positive(err)),
            min=jnp.where(keep, 1.0, _CONTROLLER.factormin),
            max=jnp.where(keep, _CONTROLLER.factormax, _CONTROLLER.safety),
        )
        start = jnp.where(keep, t_next, t)
        end = start + (t_next - t) * factor
        end = jnp.where(end > t1_floor, jnp.where(keep, t1, start + 0.5 * (t1 - start)), end)

        # The GRF features (``run_metrics``'s definitions) on the accepted step (t, y0) -> (t_next, y1).
        f0, df0 = c["f"], c["df"]
        f1, df1 = _force_and_rate(y1, k1, body, shoe, area, model)
        imp_before, min_before = c["imp"], c["minimum"]
        peak = accept & (df0 > 0) & (df1 <= 0)  # a local maximum of F inside the step
        # Impact peak: the first local maximum, if it lies within the first 50 ms.
        t_peak, f_peak = _cubic_maximum(t, t_next - t, f0, f1, df0, df1)
        here = dict(t=t, h=t_next - t, y=y0, t_est=t_peak)
        new_imp = peak & ~imp_before & (t_peak <= IMPACT_WINDOW)
        imp = imp_before | new_imp
        # The first local minimum after it; then the active peak: the largest local maximum after that
        # minimum (after touchdown if there is no impact peak: then every maximum starts past 50 ms).
        new_min = accept & imp_before & ~min_before & (df0 < 0) & (df1 >= 0)
        better = peak & ~new_imp & (~imp_before | min_before) & (f_peak > c["act"])
        # Take-off: F returns to zero, in a step starting after the impact peak (after touchdown if none).
        allowed = imp_before | (~imp & (c["accepted"] >= 1))
        new_off = accept & allowed & ~c["off"] & (f0 > 0) & (f1 <= 0)
        # Record the rise: the sample after this iteration, for every member, until the impact peak
        # of every member is past or the record is full (then a member still rising is `short`).
        rising = ~imp_before & (t <= IMPACT_WINDOW)
        short = c["short"] | (go & rising & (c["it"] + 1 >= rows))
        t_new, y_new, f_new, df_new = (jnp.where(accept, a, b) for a, b in ((t_next, t), (y1, y0), (f1, f0), (df1, df0)))
        row = jnp.concatenate([jnp.stack([t_new, f_new, df_new]), y_new])
        at = (jnp.minimum(c["it"] + 1, rows), jnp.int32(0), jnp.int32(0))
        # Written while some member still rises (no row after a member's impact peak is read).
        record = jax.lax.cond(jnp.any(go & rising), lambda: jax.lax.dynamic_update_slice(c["record"], row[None], at),
                              lambda: c["record"])  # fmt: skip
        return dict(
            it=c["it"] + 1, t=t_new, t_next=jnp.where(go, end, t_next), y=y_new, k=_where(accept, k1, k0),
            f=f_new, df=df_new, steps=c["steps"] + go, accepted=c["accepted"] + accept,
            status=jnp.where(failed, 3, c["status"]), record=record, short=short, imp=imp,
            minimum=min_before | new_min, act=jnp.where(better, f_peak, c["act"]),
            off=(c["off"] | new_off) & ~new_imp, imp_at=_found(new_imp, here, c["imp_at"]),
            act_at=_found(better, here, c["act_at"]), off_at=_found(new_off, here, c["off_at"]),
        )  # fmt: skip

    c = jax.lax.while_loop(lambda c: jnp.any(running(c)), body_fn, carry)
    status = jnp.where((c["status"] == 0) & (c["t"] < t1), 2, c["status"])  # the step limit
    del c["it"]
    # Every leaf with the batch axis first (for shard_map's specs); the features run in a second program.
    return jax.tree_util.tree_map(lambda x: jnp.moveaxis(x, -1, 0), (c, body, shoe, status))


def _run(ts, states, body, shoe, area, model: Model, grf=None):
    """A Run of a few samples of one member (the metrics' helpers read their fields)."""
    grf = model.ground_force(states, body, shoe, area) if grf is None else grf
    return Run(ts=ts, states=states, grf=grf, status=jnp.int32(0), num_steps=jnp.int32(0), body=body, shoe=shoe,
               area=area, model=model)  # fmt: skip


#: Safeguarded Newton iterations of a maximum's search on its step (each one Tsit5 step from the
#: step's start, as the metrics' bisection takes); a search whose root is not then confirmed is
#: redone by the metrics' own search (``polish_maxima_in``: 24 halvings).
NEWTON_ITERATIONS = 4
#: A root is confirmed when the function's sign changes between this fraction of the step before it
#: and as much after it (the bisection's final bracket is 2^-24 = 6e-8 of the step).
NEWTON_TOL = 1e-8


def _steps_to(t0, y0, t, body, shoe, area, model: Model):
    """The states (P, n) at times t (P,) (s), each one Tsit5 step from its state y0 (P, n) at t0 (P,):
    the metrics' ``_step`` of every member at once, computed as the loop steps (the batch along the
    last axis; vmapped over members, the same step ran slower: RESULTS.md, note 22)."""
    args = (body, shoe, area)
    y = y0.T
    return Tsit5().step(diffrax.ODETerm(model.vector_field), t0, t, y, args, model.vector_field(0.0, y, args),
                        False)[0].T  # fmt: skip


def _member_run(t0, y0, body, shoe, area, model: Model):
    """A one-sample Run of one member: the model the metrics' searches step in."""
    return _run(t0[None], y0[None], body, shoe, area, model)


def _newton_update(tau, lo, hi, positive, value, slope):
    """One safeguarded Newton update of a root in [lo, hi] (s) of a function that is positive before
    it and not after: the bracket shrinks to tau's side, then tau moves to the Newton trial of
    ``value``'s root if it decreases there and the trial lies in the bracket, else to the bracket's
    middle. Returns (tau, lo, hi)."""
    lo, hi = jnp.where(positive, tau, lo), jnp.where(positive, hi, tau)
    trial = tau - value / jnp.where(slope < 0, slope, -1.0)
    newton = (slope < 0) & (trial >= lo) & (trial <= hi)
    return jnp.where(newton, trial, 0.5 * (lo + hi)), lo, hi


def _maxima(t0, h, y0, t_est, body, shoe, area, model: Model):
    """Maxima of F inside steps (one a member: start t0 (s), length h (s), state y0 (P, n), the
    loop's cubic estimate t_est (s)): Newton on dF/dt = 0 at the solution one Tsit5 step from the
    step's start, kept inside the shrinking bracket. Returns (time (s), F there (N), confirmed: dF/dt
    changes sign from + to - within ``NEWTON_TOL`` of the step around it)."""

    def evaluate(tau):
        def one(y, body, shoe):
            return grf_series(_member_run(jnp.zeros(()), y, body, shoe, area, model), 3)(y)

        return jax.vmap(one)(_steps_to(t0, y0, t0 + tau, body, shoe, area, model), body, shoe)

    def iteration(_, c):
        tau, lo, hi = c
        _, rate, curvature = evaluate(tau)
        return _newton_update(tau, lo, hi, rate > 0, rate, curvature)

    start = (jnp.clip(t_est - t0, 0.0, h), jnp.zeros_like(h), h)
    tau = jax.lax.fori_loop(0, NEWTON_ITERATIONS, iteration, start)[0]
    delta = NEWTON_TOL * h
    force, rate, _ = jax.vmap(evaluate)(jnp.stack([tau - delta, tau, tau + delta]))
    return t0 + tau, force[1], (rate[0] > 0) & (rate[2] <= 0)


def _redo(pending, search, inputs, outputs, share: int):
    """``outputs`` with the problems where ``pending`` replaced by ``search(*inputs)`` of each
    (vmapped), gathered 1/share of the problems at a time: a search that only a few need costs
    only theirs (under ``vmap`` every member would run it)."""
    size = max(1, pending.shape[0] // share)

    def again(c):
        pending, outputs = c
        idx = jnp.nonzero(pending, size=size, fill_value=pending.shape[0])[0]  # past the end: dropped
        found = jax.vmap(search)(*jax.tree_util.tree_map(lambda a: a.at[idx].get(mode="clip"), inputs))
        outputs = jax.tree_util.tree_map(lambda o, r: o.at[idx].set(r, mode="drop"), outputs, found)
        return pending.at[idx].set(False, mode="drop"), outputs

    return jax.lax.while_loop(lambda c: jnp.any(c[0]), again, (pending, outputs))[1]


def _max_loading_rate(record, impact_peak, impact_end, body, shoe, area, rows: int, model: Model):
    """The largest dF/dt over the 20-80% band of the impact peak on the record of the rise
    (``run_metrics``'s band edges, interior maximum and polish, at the recorded samples)."""
    ts, f, df, states = record[:, 0], record[:, 1], record[:, 2], record[:, 3:]
    run = _run(ts, states, body, shoe, area, model, grf=f)
    curvature = flow_derivatives(run)[2]
    idx = jnp.arange(ts.shape[0])
    valid = idx < rows  # row `rows` took the writes past the record's end
    ddf_at = lambda k: jax.vmap(curvature)(states[jnp.clip(k, 0, rows - 1)])  # noqa: E731
    # Intervals [i, i+1] of the rise up to the impact peak's step (a repeated sample never crosses).
    rise = (idx < rows - 1) & (ts < impact_end)
    lo, hi = LOADING_BAND
    (t_lo, t_hi), _, (has_lo, has_hi), (i_lo, i_hi) = band_edges(ts, f, df, ddf_at, impact_peak, rise)
    level = jnp.stack([lo * impact_peak, hi * impact_peak])
    t_edge, _, rate_edge = jax.vmap(lambda *a: polish_feature(run, *a, order=0))(
        jnp.stack([i_lo, i_hi]), jnp.stack([t_lo, t_hi]), level
    )
    (t_lo, t_hi), (rate_lo, rate_hi) = t_edge, jnp.where(jnp.stack([has_lo, has_hi]), rate_edge, -jnp.inf)
    # An interior maximum of dF/dt near the largest sampled one, between its distinct neighbours.
    in_band = (ts >= t_lo) & (ts <= t_hi) & valid
    j = jnp.argmax(jnp.where(in_band, df, -jnp.inf))
    before = jnp.max(jnp.where((idx < j) & (ts < ts[j]), idx, 0))
    later = (idx > j) & (ts > ts[j]) & valid
    after = jnp.where(jnp.any(later), jnp.argmax(later), j)
    three = jnp.stack([before, j, after])
    near = _run(ts[three], states[three], body, shoe, area, model, grf=f[three])
    at = derivatives_at(near)
    t_in, rate_in, i, bracketed = refine_max(near.ts, jnp.int32(1), lambda k: at(k)[1:])
    inside = lambda t, rate: jnp.where((t >= t_lo) & (t <= t_hi), rate, -jnp.inf)  # noqa: E731
    rate_in = inside(t_in, rate_in)
    t_polished, _, rate_polished = polish_feature(near, i, t_in, order=2, target=0.0)
    rate_polished = inside(t_polished, rate_polished)
    rate_in = jnp.where(bracketed, rate_polished, jnp.maximum(rate_in, rate_polished))
    rate_in = jnp.where(jnp.any(in_band), jnp.maximum(rate_in, df[j]), -jnp.inf)
    max_rate = jnp.maximum(jnp.maximum(rate_lo, rate_hi), rate_in)
    return jnp.where(has_lo & has_hi, max_rate, jnp.nan)


def _features(c, body, shoe, area, status, rows, model: Model):
    """Refine the features found by the loop (every leaf member-first): the maxima by Newton searches
    on their steps (the few left unconfirmed by the metrics' bisection), the take-off by that
    bisection on the members that took off, the maximum loading rate on the record of the rise."""
    nan = jnp.nan
    ok = status == 0
    n = status.shape[0]
    has_imp, found_act, took_off = c["imp"] & ok, (c["act"] > -jnp.inf) & ok, c["off"] & ok
    twice = lambda a, b: jnp.concatenate([a, b])  # noqa: E731
    # The impact and active peaks: one search over 2B steps.
    steps = jax.tree_util.tree_map(twice, c["imp_at"], c["act_at"])
    models = jax.tree_util.tree_map(lambda x: twice(x, x), (body, shoe))
    inputs = (steps["t"], steps["h"], steps["y"], steps["t_est"], *models)
    times, peaks, converged = _maxima(*inputs, area, model)

    def maximum(t0, h, y0, t_est, body, shoe):  # the metrics' bisection on one step
        run = _member_run(t0, y0, body, shoe, area, model)
        found = polish_maxima_in(run, t0[None], h[None], y0[None], t_est[None],
                                  jnp.zeros(1), jnp.ones(1, bool))  # fmt: skip
        return found[0][0], found[1][0]

    times, peaks = _redo(twice(has_imp, found_act) & ~converged, maximum, inputs, (times, peaks), 16)
    (impact_time, active_time), (impact_peak, active_peak) = times.reshape(2, n), peaks.reshape(2, n)
    max_rate = jax.vmap(lambda *a: _max_loading_rate(*a, area, rows, model))(
        c["record"], impact_peak, c["imp_at"]["t"] + c["imp_at"]["h"], body, shoe
    )
    # The take-off: the metrics' bisection, on the members that took off only.
    off = c["off_at"]
    search = lambda t0, h, y0, body, shoe: take_off_in(_member_run(t0, y0, body, shoe, area, model), t0, h, y0)  # noqa: E731
    contact_time = _redo(took_off, search, (off["t"], off["h"], off["y"], body, shoe), jnp.zeros(n), 4)
    # A maximum is the active peak only if F does not end the window higher (the metrics' argmax).
    has_act = found_act & (active_peak > c["f"]) & (active_peak > 0)
    return dict(
        impact_peak=jnp.where(has_imp, impact_peak, nan),
        impact_time=jnp.where(has_imp, impact_time, nan),
        active_peak=jnp.where(has_act, active_peak, nan),
        active_time=jnp.where(has_act, active_time, nan),
        loading_rate=jnp.where(has_imp, impact_peak / jnp.where(has_imp, impact_time, 1.0), nan),
        max_loading_rate=jnp.where(has_imp, max_rate, nan),
        contact_time=jnp.where(took_off, contact_time, nan),
        has_impact_peak=has_imp,
        has_active_peak=has_act,
        took_off=took_off,
        status=status,
        num_steps=c["accepted"],
        short=c["short"] & c["imp"] & ok,
    )


def _refine(state, area, *, rows: int, model: Model = DEFAULT):
    """The second program: the features of a (local) batch from the loop's final carry."""
    c, body, shoe, status = state
    return _features(c, body, shoe, area, status, rows, model)


@functools.cache
def compiled(mesh, t1: float, rows: int, model: Model = DEFAULT):
    """The batch function for a mesh (one axis, ``batch``): every device runs its own loop on its
    block of members (``shard_map``, no collective in the loop), results in member order.

    The loop and the refinement after it are two compiled programs: compiled as one, the loop ran
    slower than the two apart (benchmarks/RESULTS.md, note 16)."""
    spec = jax.sharding.PartitionSpec("batch")
    scalar = jax.sharding.PartitionSpec()
    integrate = jax.jit(jax.shard_map(functools.partial(_loop, t1=float(t1), rows=int(rows), model=model), mesh=mesh,
                                      in_specs=(spec, scalar, scalar, scalar, scalar), out_specs=spec,
                                      check_vma=False))  # fmt: skip
    refine = jax.jit(jax.shard_map(functools.partial(_refine, rows=int(rows), model=model), mesh=mesh,
                                   in_specs=(spec, scalar),
                                   out_specs=spec, check_vma=False))  # fmt: skip

    def run(values: dict, area, rtol, atol, max_steps) -> dict:
        return refine(integrate(values, area, rtol, atol, max_steps), area)

    return run
