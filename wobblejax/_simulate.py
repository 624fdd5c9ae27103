"""The one solve path: a model (``wobblejax.models``, Liu & Nigg 2000 by default) integrated with diffrax,
returning a Run."""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._names import SHOE_FIELDS
from ._names import STATUS as STATUS  # per-member codes of a Run; 0 is success
from ._params import Body, Shoe
from ._program_hook import store_for
from ._solver import Tsit5
from .models import DEFAULT, Model, get_model


class SolveError(RuntimeError):
    """A solve asked to ``throw`` failed (invalid input, the step limit, a solver failure): one line."""


def raise_on_failure(outputs, status, messages: dict[int, str]):
    """``outputs`` unchanged, after raising :class:`SolveError` if any member's ``status`` is not 0.

    The compiled programs carry no error checks of their own (no host callbacks, so JAX's persistent
    cache can store them): failures come back as status codes and NaN, checked here on the host.
    Under a trace (the caller's own ``jit``/``vmap``/``grad``) the check becomes an equinox runtime
    error in the caller's program instead; ``messages`` maps each non-zero code to its message.
    """
    if isinstance(status, jax.core.Tracer):
        msgs = [messages.get(code, STATUS.get(code, "failed")) for code in range(max(STATUS) + 1)]
        return eqx.branched_error_if(outputs, status != 0, status, msgs, on_error="raise")
    codes = np.asarray(status).ravel()
    failed = np.flatnonzero(codes != 0)
    if failed.size:
        code = int(codes[failed[0]])
        where = f" (member {failed[0]} of {codes.size}, {failed.size} failed)" if codes.size > 1 else ""
        raise SolveError(messages.get(code, STATUS.get(code, "failed")) + where)
    return outputs

# simulate's defaults, kept in _names (plain Python) so the command line reads them without jax.
from ._names import DEFAULT_ATOL as DEFAULT_ATOL  # noqa: E402
from ._names import DEFAULT_MAX_STEPS as DEFAULT_MAX_STEPS  # noqa: E402
from ._names import DEFAULT_RTOL as DEFAULT_RTOL  # noqa: E402
from ._names import DEFAULT_SAVE_DT as DEFAULT_SAVE_DT  # noqa: E402  (s, 0.1 ms)

#: Most saved samples of one run: 1e7 states are 640 MB (t1 up to 1000 s at 0.1 ms).
from ._names import MAX_SAVES as MAX_SAVES  # noqa: E402
from ._names import save_count as save_count  # noqa: E402  (validates t1 and save_dt)

#: First solver step (s). At touchdown the contact law's x^d (d < 1) has an unbounded derivative,
#: and the error estimate of a longer first step understates its error (it grows like the step's
#: length^(1 + d)); a 1 ns first step costs a few steps (benchmarks/RESULTS.md, notes 14 and 17).
INITIAL_STEP = 1e-9
#: ``simulate`` also saves the first FINE_WINDOW s of contact every FINE_DT s (``Run.fine_ts``), for
#: the metrics of an impact within a few 0.1 ms samples of touchdown (``_metrics._fine_window``):
#: 10 us kept them within 1.5e-7 of a tight solve where 0.1 ms missed by 76%.
FINE_WINDOW = 2e-3
FINE_DT = 1e-5
#: ... and FINE_HEAD more in the first of those intervals, geometrically from FINE_FIRST of it: with d < 1
#: the rise ``x^d`` is singular at touchdown (d = 0.375 at 1 m/s reaches 20% of the impact peak at 6 us;
#: d = 0.23 with the impact at 36 us reaches it at ~30 ns, where a head from 0.1 us put the maximum
#: loading rate 14-32% low): from 1 ns, 24 a decade.
FINE_FIRST, FINE_HEAD = 1e-4, 96


class Run(eqx.Module):
    """The result of one simulation (or a batch, with a leading axis on every field).

    Attributes:
        ts: save times (s), shape (n,).
        states: states at ``ts``, shape (n, len(model.state_names)): for Liu & Nigg x1..x4 (m, downward)
            then v1..v4 (m/s).
        grf: vertical ground reaction force at ``ts`` (N), shape (n,).
        status: 0 if the solve succeeded, else a code of ``wobblejax.STATUS``.
        num_steps: accepted solver steps (``max_steps`` limits the attempted ones, rejected steps too).
        body, shoe, area: the inputs, kept so that metrics can evaluate the vector field.
        fine_ts, fine_states: ``simulate``'s extra samples of the first ``FINE_WINDOW`` s of contact,
            ``FINE_DT`` apart (None in batches): the metrics' impact and loading rate where the impact
            comes within a few samples of touchdown.
        model: the model solved (static: part of the pytree's structure).
    """

    ts: jax.Array
    states: jax.Array
    grf: jax.Array
    status: jax.Array
    num_steps: jax.Array
    body: Body
    shoe: Shoe
    area: jax.Array
    fine_ts: jax.Array | None = None
    fine_states: jax.Array | None = None
    model: Model = eqx.field(static=True, default=DEFAULT)

    @property
    def ok(self) -> jax.Array:
        return self.status == 0


def check_scalar(name, value, unit, *, positive=False, nonnegative=False):
    if isinstance(value, jax.core.Tracer):
        return
    arr = np.asarray(value, dtype=float).ravel()
    bad = ~np.isfinite(arr) | (positive & (arr <= 0)) | (nonnegative & (arr < 0))
    if bad.any():
        want = "finite and > 0" if positive else "finite and >= 0" if nonnegative else "finite"
        raise ValueError(f"{name} must be {want}{' ' + unit if unit else ''}, got {float(arr[bad][0]):g}")


def fine_count(t1: float) -> int:
    """How many uniform fine samples ``simulate`` adds over its first FINE_WINDOW s: on every grid, so
    that the head of geometric samples is there too (on a 10 us grid without it the maximum loading
    rate of ``Shoe(b=0.52, e=0.5)`` at 1 m/s was 32% high)."""
    return int(round(min(FINE_WINDOW, float(t1)) / FINE_DT)) + 1


@eqx.filter_jit
def solve(
    body, shoe, y0, area, t1, rtol, atol, *, n_save: int, max_steps: int, adjoint, ts=None, save_steps: bool = False,
    n_fine: int = 0, model: Model = DEFAULT,
):
    """The solve behind ``simulate`` and the batch path.

    ``ts``: optional save times (s), increasing from 0 to t1; default ``n_save`` uniform times.
    ``save_steps``: save the state at t0 and at every accepted solver step instead (``max_steps + 1``
    rows; rows after the last step repeat the final time and state). Metrics refine between samples
    with exact derivatives, so the solver's own steps are enough samples for them, and saving there
    skips all dense-output interpolation: the batch path's choice.
    ``n_fine``: also save ``n_fine`` uniform times over [0, min(FINE_WINDOW, t1)] (``Run.fine_ts``).
    Failures are status codes and NaN, never errors raised inside the program (``raise_on_failure``).
    """
    invalid = model.body_invalid(body) | shoe.invalid() | ~jnp.all(jnp.isfinite(y0)) | ~(area > 0) | ~jnp.isfinite(area)
    # Solve invalid members with the defaults so a batch does not spin on NaNs; outputs are masked below.
    safe_body = jax.tree_util.tree_map(lambda x, d: jnp.where(invalid, d, x), body, model.default_body())
    safe_shoe = jax.tree_util.tree_map(lambda x, d: jnp.where(invalid, d, x), shoe, model.default_shoe())
    safe_y0 = jnp.where(invalid, model.touchdown_state(0.6), y0)
    safe_area = jnp.where(invalid, 2.0, area)
    ts = jnp.linspace(0.0, t1, n_save) if ts is None else jnp.asarray(ts)
    saveat = diffrax.SaveAt(t0=True, steps=True) if save_steps else diffrax.SaveAt(ts=ts)
    if n_fine:
        uniform = jnp.linspace(0.0, jnp.minimum(FINE_WINDOW, t1), n_fine)
        head = jnp.geomspace(FINE_FIRST, 1.0, FINE_HEAD + 1)[:-1] * uniform[1]
        fine_ts = jnp.concatenate([uniform[:1], head, uniform[1:]])
        saveat = diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts), diffrax.SubSaveAt(ts=fine_ts)])
    solution = diffrax.diffeqsolve(
        diffrax.ODETerm(model.vector_field),
        Tsit5(),
        t0=0.0,
        t1=t1,
        dt0=jnp.minimum(INITIAL_STEP, t1),
        y0=safe_y0,
        args=(safe_body, safe_shoe, safe_area),
        saveat=saveat,
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        max_steps=max_steps,
        throw=False,
        adjoint=adjoint,
    )
    result = solution.result
    ys, fine_states = (solution.ys[0], solution.ys[1]) if n_fine else (solution.ys, None)
    sol_ts = solution.ts[0] if n_fine else solution.ts
    if save_steps:  # pad the unused rows with the final time and state
        used = jnp.isfinite(sol_ts)
        last = jnp.maximum(jnp.sum(used) - 1, 0)
        ts = jnp.where(used, sol_ts, sol_ts[last])
        ys = jnp.where(used[:, None], ys, ys[last])
    status = jnp.where(
        invalid,
        1,
        jnp.where(
            result == diffrax.RESULTS.successful,
            0,
            jnp.where(result == diffrax.RESULTS.max_steps_reached, 2, 3),
        ),
    )
    states = jnp.where(status == 0, ys, jnp.nan)
    if n_fine:
        fine_states = jnp.where(status == 0, fine_states, jnp.nan)
    grf = model.ground_force(states, body, shoe, area)  # the metrics' own expression: computed once
    return Run(
        ts=ts,
        states=states,
        grf=grf,
        status=status,
        num_steps=solution.stats["num_accepted_steps"],
        body=body,
        shoe=shoe,
        area=jnp.asarray(area),
        fine_ts=fine_ts if n_fine else None,
        fine_states=fine_states,
        model=model,
    )



_RUN_ARRAYS = ("ts", "states", "grf", "status", "num_steps", "fine_ts", "fine_states")


def _stored_solve(store, inputs, model: Model, settings: dict) -> Run:
    """``solve`` of concrete inputs through the installed program store (``_program_hook``), as a
    program of flat arrays: the body and shoe as vectors of their fields. The same Run."""
    body, shoe, *arrays = inputs  # y0, area, t1, rtol, atol
    body_fields = model.body_fields

    def build():
        def program(body_values, shoe_values, y0, area, t1, rtol, atol):
            body = model.make_body(dict(zip(body_fields, body_values, strict=True)))
            shoe = Shoe(**dict(zip(SHOE_FIELDS, shoe_values, strict=True)))
            run = solve(body, shoe, y0, area, t1, rtol, atol, adjoint=diffrax.RecursiveCheckpointAdjoint(),
                         model=model, **settings)  # fmt: skip
            return {n: getattr(run, n) for n in _RUN_ARRAYS}

        return program

    body_values = np.stack([np.asarray(getattr(body, n)) for n in body_fields])
    shoe_values = np.stack([np.asarray(getattr(shoe, n)) for n in SHOE_FIELDS])
    key = {} if model == DEFAULT else {"model": repr(model)}  # the default's key as before
    out = store("solve", build, (body_values, shoe_values, *arrays), **settings, **key)
    saved = {n: None if out[n] is None else jnp.asarray(out[n]) for n in _RUN_ARRAYS}
    return Run(body=body, shoe=shoe, area=jnp.asarray(arrays[1]), model=model, **saved)


def simulate(
    body: Body,
    shoe: Shoe,
    *,
    model: Model | str | None = None,
    v0=0.6,
    t1: float = 0.25,
    area=None,
    y0=None,
    save_dt: float = DEFAULT_SAVE_DT,
    rtol=DEFAULT_RTOL,
    atol=DEFAULT_ATOL,
    max_steps: int = DEFAULT_MAX_STEPS,
    throw: bool = True,
    adjoint: diffrax.AbstractAdjoint | None = None,
) -> Run:
    """Simulate heel-strike running from touchdown (section 2), jit-, vmap- and grad-able.

    Args:
        body: masses, springs, dampers (Table 1 by default); for another ``model``, its body record.
        shoe: contact-law parameters a-e (Table 2).
        model: the model (a ``wobblejax.models.Model`` or a registered name); default Liu & Nigg (2000).
        v0: touchdown velocity of all masses (m/s, downward); ignored if ``y0`` is given.
        t1: simulated duration (s); 0.25 s in the paper. Sets the output shape, so it is static.
        area: contact-area factor A_c (default the model's ``default_area``: 2 for running, as in the paper).
        y0: optional initial state (n,) of the model's ``state_names``: x1..x4 (m, downward), v1..v4 (m/s).
        save_dt: spacing of the saved samples (s); metrics refine peaks between samples.
        rtol, atol: tolerances of the adaptive Tsit5 solver (passed as arrays: no recompile).
        max_steps: solver step limit, of attempted steps (accepted and rejected; ``Run.num_steps`` counts
            the accepted ones); reaching it sets ``status = 2`` (or raises if ``throw``).
        throw: raise :class:`SolveError` on invalid input or solver failure (inside a ``jit`` of
            the caller's, an equinox runtime error); if False, report it in ``run.status``
            and NaN-fill the failed member's outputs (for batches, where one failure must not
            hide the others).
        adjoint: how gradients flow through the solve. The default,
            ``diffrax.RecursiveCheckpointAdjoint()``, is reverse mode: right for ``jax.grad`` of a
            scalar metric. Use ``diffrax.ForwardMode()`` for ``jax.jacfwd`` (many outputs, few inputs).

    Returns:
        A :class:`Run` with ``ts`` (s), ``states`` and ``grf`` (N).
    """
    model = DEFAULT if model is None else get_model(model)
    area = model.default_area if area is None else area
    n_save = save_count(t1, save_dt)
    if not isinstance(max_steps, int) or max_steps <= 0:
        raise ValueError(f"max_steps must be a positive integer, got {max_steps!r}")
    check_scalar("area", area, "", positive=True)
    check_scalar("rtol", rtol, "", positive=True)
    check_scalar("atol", atol, "", positive=True)
    if y0 is None:
        check_scalar("v0", v0, "m/s", nonnegative=True)  # touchdown: moving down (or at rest)
        # Under jit/vmap (a traced v0) the check above cannot see it: v0 < 0 makes the state NaN,
        # which the solve reports as invalid input (status 1, or the error with throw=True).
        y0 = jnp.where(jnp.asarray(v0) >= 0, model.touchdown_state(v0), jnp.nan)
    else:
        y0 = jnp.asarray(y0, dtype=jnp.float64)
        size = len(model.state_names)
        if y0.shape[-1:] != (size,):
            raise ValueError(f"y0 must have shape ({size},), got {y0.shape}")
        check_scalar("y0", y0, "")
    dtype = jnp.float64
    inputs = (body, shoe, y0, jnp.asarray(area, dtype), jnp.asarray(t1, dtype), jnp.asarray(rtol, dtype),
              jnp.asarray(atol, dtype))  # fmt: skip
    settings = dict(n_save=n_save, max_steps=max_steps, n_fine=fine_count(t1))
    adjoint = diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint
    store = store_for(inputs, model)
    # The default adjoint only: another is an object the store's key would have to hold.
    if store is None or type(adjoint) is not diffrax.RecursiveCheckpointAdjoint or adjoint.checkpoints is not None:
        run = solve(*inputs, adjoint=adjoint, model=model, **settings)
    else:
        run = _stored_solve(store, inputs, model, settings)
    if not throw:
        return run
    messages = {
        1: "invalid input: a parameter, v0 or the initial state is out of range",
        2: f"maximum number of solver steps reached (max_steps={max_steps})",
    }
    return raise_on_failure(run, run.status, messages)
