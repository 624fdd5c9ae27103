"""The batch integrator: every member's adaptive Tsit5 solve in one fused, elementwise loop.

The state of a batch is a struct of arrays: each of the 8 state components, t and the end of the
next step a ``(B,)`` array (the state an ``(8, B)`` array, one contiguous row per component). One
``lax.while_loop`` runs the package's own Tsit5 step (``_solver.Tsit5``, diffrax's tableau; the
vector field and contact law of ``_model`` and ``_contact``, called on ``(B,)`` arrays), the error
norm written out, diffrax's ``PIDController`` rule (an I controller: its defaults) and the
accept/reject ``where`` of every member at once: a few fused kernels an iteration, no step buffer.

The GRF features are found in the loop (``metrics``' definitions): the carry holds what each
feature's refinement needs (the samples around it), and after the loop each is refined once with the
metrics' own quintic Hermite interpolant and Newton polish (``_metrics``):

- impact peak, average and maximum loading rate: the rise to the impact peak is recorded, sample by
  sample, in a short per-member record (``rows`` samples, written while the impact peak may still
  come), and ``_metrics_one`` runs on that record after the loop: the 20-80% band needs the polished
  peak, which is known only after it. A member whose rise outgrows the record is reported (``short``)
  and run again with a longer one.
- active peak: the running maximum of F after the first local minimum that follows the impact peak
  (after touchdown if there is none), with the samples before and after it.
- contact time: the first sample interval where F returns to zero after the impact peak.

``simulate`` stays on diffrax (dense output, events, adjoints); this loop computes the same model
with the same step and controller, so its steps follow ``simulate(..., save_dt)``'s at equal rtol.
"""

from __future__ import annotations

import functools

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

from ._contact import contact_force
from ._metrics import (
    IMPACT_WINDOW,
    _derivatives_at,
    _flow_derivatives,
    _metrics_one,
    _polish_maxima,
    _refine_max,
    _takeoff_time,
)
from ._model import ground_force, vector_field
from ._params import Body, Shoe
from ._simulate import INITIAL_STEP, Run
from ._solver import Tsit5

#: Rows of the record of the rise to the impact peak: touchdown, then one row per loop iteration (a
#: rejected step repeats its sample) until the impact peak of every member of a device is past. A
#: member still rising when it is full is rerun with a 4x longer record.
RECORD_ROWS = 64
#: The longest record a rerun uses (a rise longer still is reported as status 2).
MAX_RECORD_ROWS = 4096

_CONTROLLER = diffrax.PIDController(rtol=0.0, atol=0.0)  # its defaults: safety, factormin, factormax
_ERROR_ORDER = Tsit5().error_order(diffrax.ODETerm(vector_field))  # 5, as diffrax's controller uses
_TERM = diffrax.ODETerm(vector_field)
#: Outputs of the batch, per member, in this order.
OUTPUTS = ("impact_peak", "impact_time", "active_peak", "active_time", "loading_rate", "max_loading_rate",
           "contact_time", "has_impact_peak", "has_active_peak", "took_off", "status", "num_steps", "short")  # fmt: skip

# Counts traces of the local loop (a Python side effect runs only while tracing): for tests.
_TRACES = {"loop": 0}


def _models(values: dict):
    """Body and Shoe with (B,) leaves, unvalidated (tree_unflatten skips __check_init__): bad values
    become status 1 in the loop instead of an exception."""
    body = jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(Body()), [values[n] for n in Body.FIELDS])
    shoe = jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(Shoe.hard()), [values[n] for n in Shoe.FIELDS])
    return body, shoe


def _force_and_rate(y, k, shoe, area):
    """F (N) and dF/dt (N/s) along the flow at states y (8, B) with derivatives k = f(y) (8, B)."""
    return jax.jvp(lambda x, v: contact_force(x, v, shoe, area), (y[0], y[4]), (k[0], k[4]))


def _where(mask, new, old):
    return jax.tree_util.tree_map(lambda a, b: jnp.where(mask, a, b), new, old)


def _loop(values: dict, area, rtol, atol, max_steps, *, t1: float, rows: int):
    """Integrate a (local) batch from touchdown to t1 (s); returns the outputs of ``OUTPUTS``."""
    _TRACES["loop"] += 1
    body, shoe = _models(values)
    v0 = values["v0"]
    n = v0.shape[0]
    # Invalid members (status 1) are solved with the defaults so that they do not spin on NaNs.
    invalid = body.invalid() | shoe.invalid() | ~(v0 >= 0) | ~jnp.isfinite(v0) | ~(area > 0) | ~jnp.isfinite(area)
    body = jax.tree_util.tree_map(lambda x, d: jnp.where(invalid, d, x), body, Body())
    shoe = jax.tree_util.tree_map(lambda x, d: jnp.where(invalid, d, x), shoe, Shoe.hard())
    v0 = jnp.where(invalid, 0.6, v0)
    args = (body, shoe, area)
    zero = jnp.zeros(n)
    y = jnp.stack([zero] * 4 + [v0] * 4)  # touchdown (section 2), as _model.touchdown_state: (8, B)
    k = vector_field(0.0, y, args)
    f, df = _force_and_rate(y, k, shoe, area)
    solver = Tsit5()
    # diffrax rounds a step end within 100 ulp of t1 to t1 (_integrate._clip_to_end).
    t1_floor = float(t1)
    for _ in range(100):
        t1_floor = float(np.nextafter(t1_floor, -np.inf))
    neg = jnp.full(n, -jnp.inf)
    false = jnp.zeros(n, bool)
    # The record of the rise, one row per loop iteration (a rejected step repeats the sample): (rows + 1, 9, B).
    record = jnp.zeros((rows + 1, 9, n)).at[0].set(jnp.concatenate([zero[None], y]))
    nine = jnp.zeros((9, n))
    carry = dict(
        it=jnp.int32(0), t=zero, t_next=jnp.full(n, min(INITIAL_STEP, float(t1))), y=y, k=k, f=f, df=df,
        steps=jnp.zeros(n, jnp.int32), accepted=jnp.zeros(n, jnp.int32), status=jnp.where(invalid, 1, 0),
        record=record, short=false, imp=false, minimum=false,
        act_max=neg, act_next_due=false, act_prev=nine, act_cur=nine, act_next=nine,
        off=false, off_t=zero, off_h=zero, off_y=y,
    )  # fmt: skip

    def running(c):
        return (c["t"] < t1) & (c["status"] == 0) & (c["steps"] < max_steps)

    def body_fn(c):
        go = running(c)
        t, t_next, y0, k0 = c["t"], c["t_next"], c["y"], c["k"]
        y1, y_error, _, k1, _ = solver.step(_TERM, t, t_next, y0, args, k0, False)
        # diffrax.PIDController's error norm (RMS of the scaled error) and I controller, written out.
        nan = jnp.isnan(y1).any(axis=0)
        scale = atol + rtol * jnp.maximum(jnp.abs(y0), jnp.abs(jnp.where(nan, y0, y1)))
        err = jnp.sqrt(sum((y_error[i] / scale[i]) ** 2 for i in range(8)) / 8)
        keep = err < 1
        failed = go & jnp.isnan(err)  # a NaN state or error estimate: the solver failed (status 3)
        accept = go & keep & ~failed
        factor = jnp.clip(
            _CONTROLLER.safety * (1 / err) ** (_CONTROLLER.icoeff / _ERROR_ORDER),
            min=jnp.where(keep, 1.0, _CONTROLLER.factormin),
            max=jnp.where(keep, _CONTROLLER.factormax, _CONTROLLER.safety),
        )
        start = jnp.where(keep, t_next, t)
        end = start + (t_next - t) * factor
        end = jnp.where(end > t1_floor, jnp.where(keep, t1, start + 0.5 * (t1 - start)), end)

        # The GRF features, on the pair of samples (t, y0) -> (t_next, y1) of an accepted step.
        f0, df0 = c["f"], c["df"]
        f1, df1 = _force_and_rate(y1, k1, shoe, area)
        imp_before = c["imp"]
        new_imp = accept & ~imp_before & (df0 > 0) & (df1 <= 0) & (t <= IMPACT_WINDOW)
        imp = imp_before | new_imp
        new_min = accept & imp_before & ~c["minimum"] & (df0 < 0) & (df1 >= 0)
        minimum = c["minimum"] | new_min
        # Record the rise: the sample after this iteration, for every member, until the impact peak
        # of every member is past or the record is full (then a member still rising is `short`).
        rising = ~imp_before & (t <= IMPACT_WINDOW)
        short = c["short"] | (go & rising & (c["it"] + 1 >= rows))
        sample = jnp.concatenate([t_next[None], y1], axis=0)  # (9, B)
        kept = jnp.where(accept, sample, jnp.concatenate([t[None], y0], axis=0))
        row = jnp.minimum(c["it"] + 1, rows)  # row `rows` takes the writes past the record's end
        record = jax.lax.dynamic_update_slice(c["record"], kept[None], (row, jnp.int32(0), jnp.int32(0)))
        # Active peak: largest F after the first minimum past the impact peak (every sample if none yet).
        candidate = accept & (~imp | minimum)
        better = candidate & (f1 > c["act_max"]) & ~new_imp
        previous = jnp.concatenate([t[None], y0], axis=0)
        act_prev = jnp.where(better, previous, c["act_prev"])
        act_cur = jnp.where(better, sample, c["act_cur"])
        act_next = jnp.where(accept & c["act_next_due"] & ~better, sample, c["act_next"])
        act_max = jnp.where(new_imp, -jnp.inf, jnp.where(better, f1, c["act_max"]))
        act_next_due = jnp.where(better, True, jnp.where(accept | new_imp, False, c["act_next_due"]))
        # Take-off: F returns to zero, in an interval starting after the impact peak (after touchdown if none).
        allowed = imp_before | (~imp & (c["accepted"] >= 1))
        new_off = accept & allowed & ~c["off"] & (f0 > 0) & (f1 <= 0)
        off = (c["off"] | new_off) & ~new_imp

        status = jnp.where(failed, 3, c["status"])
        return dict(
            it=c["it"] + 1, t=jnp.where(accept, t_next, t), t_next=jnp.where(go, end, t_next),
            y=_where(accept, y1, y0), k=_where(accept, k1, k0), f=jnp.where(accept, f1, f0),
            df=jnp.where(accept, df1, df0), steps=c["steps"] + go, accepted=c["accepted"] + accept,
            status=status, record=record, short=short, imp=imp, minimum=minimum,
            act_max=act_max, act_next_due=act_next_due, act_prev=act_prev, act_cur=act_cur, act_next=act_next,
            off=off, off_t=jnp.where(new_off, t, c["off_t"]), off_h=jnp.where(new_off, t_next - t, c["off_h"]),
            off_y=_where(new_off, y0, c["off_y"]),
        )  # fmt: skip

    c = jax.lax.while_loop(lambda c: jnp.any(running(c)), body_fn, carry)
    status = jnp.where((c["status"] == 0) & (c["t"] < t1), 2, c["status"])  # the step limit
    return _features(c, body, shoe, area, status, rows)


def _features(c, body, shoe, area, status, rows):
    """Refine the features tracked by the loop, once per member (the metrics' own refinement)."""
    nan = jnp.nan
    ok = status == 0

    def one(record, act, act_max, act_next_due, off, off_t, off_h, off_y, status, body, shoe):
        # The rise: its distinct samples in order (a rejected step repeated one), then the last repeated.
        new = jnp.concatenate([jnp.ones(1, bool), record[1:, 0] != record[:-1, 0]])
        new = new & (jnp.arange(rows + 1) < rows)  # the last row takes the writes past the end
        order = jnp.argsort(~new, stable=True)
        count = jnp.sum(new)
        order = jnp.where(jnp.arange(rows + 1) < count, order, order[count - 1])
        record = record[order]
        states = record[:, 1:]
        run = Run(ts=record[:, 0], states=states, grf=ground_force(states, body, shoe, area), status=status,
                  num_steps=jnp.int32(0), body=body, shoe=shoe, area=area)  # fmt: skip
        rise = _metrics_one(run, polish=True)
        # The active peak on its three samples (before, at and after the running maximum).
        peak = Run(ts=act[:, 0], states=act[:, 1:], grf=ground_force(act[:, 1:], body, shoe, area),
                   status=status, num_steps=jnp.int32(0), body=body, shoe=shoe, area=area)  # fmt: skip
        at = _derivatives_at(peak)
        found = _refine_max(peak.ts, jnp.int32(1), lambda i: at(i)[:3])
        ((active_time, active_peak),) = _polish_maxima(peak, _flow_derivatives(peak), found)
        has_act = (act_max > -jnp.inf) & ~act_next_due
        # Take-off on its interval.
        fns = _flow_derivatives(run)
        contact_time = _takeoff_time(off_t, off_h, *(fn(off_y) for fn in fns[:3]))
        return rise, active_time, active_peak, has_act, contact_time

    act = jnp.stack([c["act_prev"], c["act_cur"], c["act_next"]]).transpose(2, 0, 1)  # (B, 3, 9)
    rise, active_time, active_peak, has_act, contact_time = jax.vmap(one)(
        c["record"].transpose(2, 0, 1), act, c["act_max"], c["act_next_due"], c["off"], c["off_t"], c["off_h"],
        c["off_y"].T, status, body, shoe,
    )
    has_imp = rise.has_impact_peak & ok & c["imp"]
    has_act = has_act & ok
    took_off = c["off"] & ok
    out = dict(
        impact_peak=jnp.where(has_imp, rise.impact_peak, nan),
        impact_time=jnp.where(has_imp, rise.impact_time, nan),
        active_peak=jnp.where(has_act, active_peak, nan),
        active_time=jnp.where(has_act, active_time, nan),
        loading_rate=jnp.where(has_imp, rise.loading_rate, nan),
        max_loading_rate=jnp.where(has_imp, rise.max_loading_rate, nan),
        contact_time=jnp.where(took_off, contact_time, nan),
        has_impact_peak=has_imp,
        has_active_peak=has_act,
        took_off=took_off,
        status=status,
        num_steps=c["accepted"],
        short=c["short"] & c["imp"] & ok,
    )
    return out


@functools.lru_cache(maxsize=None)
def compiled(mesh, t1: float, rows: int):
    """The batch function for a mesh (one axis, ``batch``): every device runs its own loop on its
    block of members (``shard_map``, no collective in the loop), results in member order."""
    spec = jax.sharding.PartitionSpec("batch")
    scalar = jax.sharding.PartitionSpec()
    local = functools.partial(_loop, t1=float(t1), rows=int(rows))
    sharded = jax.shard_map(local, mesh=mesh, in_specs=(spec, scalar, scalar, scalar, scalar), out_specs=spec,
                            check_vma=False)  # fmt: skip
    return jax.jit(sharded)
