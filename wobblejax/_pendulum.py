"""The pendulum impact test of section 2: a mass striking the shoe, ``M x'' = -F(x, x')``.

Liu & Nigg (2000) took the shoe parameters a-e of Table 2 from pendulum impact tests (Aerts and
De Clercq, 1993): a mass swings into the heel of the shoe, and the force-deformation curve of the
impact is recorded. Here that test is a one-degree-of-freedom simulation with the same contact law
as the running model (:func:`wobblejax.contact_force`), with contact area ``A_c = 1``.

Physics and conventions
-----------------------
* ``x`` (m) is the displacement of the striking mass since first contact, which is the deformation
  of the shoe while the two touch; ``v = x'`` (m/s) is positive while the shoe is compressed.
* At ``t = 0`` the mass touches the unloaded shoe (``x = 0``) moving at ``v0``.
* **No gravity.** A pendulum strikes at the bottom of its swing, moving horizontally, so gravity
  is perpendicular to the impact. What is left of it, the pendulum's restoring force
  ``M g x / L``, is below 1 N for an 8.5 kg mass on a 1 m arm at 1 cm deformation, 0.1% of the
  ~1 kN impact force, and is neglected. (A drop test would add ``M g``; this is not one.)
* The shoe cannot pull (the contact law is clipped at 0), so the mass **leaves** the shoe when the
  force returns to zero during the rebound; this happens while the shoe is still deformed
  (about 1 mm for Table 2), because the viscous term ``c x^d v^e`` is negative on the way back.
  A diffrax :class:`~diffrax.Event` stops the solve there (root-found, so the contact time is
  exact and differentiable); afterwards the mass flies off freely (``x = x_s + v_s (t - t_s)``,
  ``F = 0``), which is what a fixed sample grid beyond the contact shows.

Default mass and impact velocity
--------------------------------
``mass = 8.5 kg`` and ``v0 = 1.0 m/s``, the standard cushioning-impact test for athletic shoes
(ASTM F1614: an 8.5 kg striker falling 50 mm, i.e. ~0.99 m/s at impact), which was designed to load
the heel as a heel strike does: the kinetic energy (4.25 J) and the velocity are those of the
heel's effective mass (a few kg) at running touchdown (0.6-1 m/s, the paper's v0 = 0.6 m/s).
With Table 2 this gives, with ``A_c = 1``:

=========  ===============  ===========  ============
shoe       max deformation  peak force   contact time
=========  ===============  ===========  ============
hard       6.9 mm           1.10 kN      23 ms
soft       8.8 mm           0.75 kN      30 ms
=========  ===============  ===========  ============

a few mm to about a centimetre and of the order of 1 kN, as heel-impact tests report.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ._contact import contact_force, unclipped_contact_force
from ._names import PENDULUM_MASS, PENDULUM_SAVE_DT, PENDULUM_V0
from ._names import STATUS as STATUS  # the per-run codes of every solve, as simulate's
from ._params import Shoe
from ._simulate import raise_on_failure, save_count
from ._solver import Tsit5

#: Default striking mass (kg) and impact velocity (m/s): ASTM F1614 (8.5 kg dropped 50 mm).
DEFAULT_MASS = PENDULUM_MASS
DEFAULT_V0 = PENDULUM_V0
DEFAULT_AREA = 1.0  # contact-area factor A_c of the pendulum (section 2)
DEFAULT_SAVE_DT = PENDULUM_SAVE_DT  # s: 10 kHz, ~230 samples over a hard-shoe impact
DEFAULT_RTOL = 1e-8
DEFAULT_ATOL = 1e-11
DEFAULT_MAX_STEPS = 4096


class PendulumRun(eqx.Module):
    """One pendulum impact (or a batch, with a leading axis on every field).

    Attributes:
        ts: sample times since first contact (s), shape (n,).
        deformation: displacement of the mass since first contact (m): the shoe's deformation
            while ``in_contact``, the free flight of the mass after it has left.
        velocity: velocity of the mass (m/s), positive towards the shoe.
        force: contact force (N); exactly 0 after the mass has left.
        in_contact: True for samples before the mass leaves the shoe.
        contact_time: when the mass leaves the shoe (s), root-found; NaN if it has not left
            within the window (``separated`` is False).
        separation_velocity: velocity of the mass when it leaves (m/s, negative: moving away).
        separated: whether the mass left within the window.
        status: 0 if the solve succeeded, else a code of :data:`STATUS`.
        num_steps: accepted solver steps.
        shoe, mass, v0, area: the inputs.
    """

    ts: jax.Array
    deformation: jax.Array
    velocity: jax.Array
    force: jax.Array
    in_contact: jax.Array
    contact_time: jax.Array
    separation_velocity: jax.Array
    separated: jax.Array
    status: jax.Array
    num_steps: jax.Array
    shoe: Shoe
    mass: jax.Array
    v0: jax.Array
    area: jax.Array

    @property
    def ok(self) -> jax.Array:
        return self.status == 0

    @property
    def peak_force(self) -> jax.Array:
        """Largest sampled force (N)."""
        return jnp.max(self.force, axis=-1)

    @property
    def max_deformation(self) -> jax.Array:
        """Largest sampled deformation (m)."""
        return jnp.max(self.deformation, axis=-1)

    @property
    def restitution(self) -> jax.Array:
        """Coefficient of restitution, ``-v_leave / v0`` (NaN if the mass has not left)."""
        return -self.separation_velocity / self.v0

    @property
    def energy_absorbed(self) -> jax.Array:
        """Kinetic energy the shoe dissipated (J): ``M (v0^2 - v_leave^2) / 2``."""
        return 0.5 * self.mass * (self.v0**2 - self.separation_velocity**2)


def _vector_field(t, y, args):
    del t
    shoe, mass, area = args
    x, v = y[0], y[1]
    return jnp.stack([v, -contact_force(x, v, shoe, area) / mass])


def _leaves(t, y, args, **kwargs):
    """Event function: positive while in contact, crosses zero when the mass leaves.

    Compressing (v > 0): 1. Rebounding: the unclipped force, which crosses 0 where the shoe stops
    pushing, while still deformed if it is damped; once x <= 0, x itself (so that an undamped
    shoe, whose force only returns to 0 at x = 0, still changes sign there).
    """
    del t, kwargs
    shoe, mass, area = args
    x, v = y[0], y[1]
    return jnp.where(v > 0, 1.0, jnp.where(x > 0, unclipped_contact_force(x, v, shoe, area), x))


def invalid_inputs(shoe: Shoe, mass, v0, area) -> jax.Array:
    """True where the shoe, mass (> 0), impact velocity (> 0) or area (> 0) is out of range."""
    bad = shoe.invalid()
    for value in (mass, v0, area):
        value = jnp.asarray(value)
        bad = bad | ~jnp.isfinite(value) | ~(value > 0)
    return bad


class PendulumSolve(NamedTuple):
    """What :func:`solve_pendulum` returns: the samples at ``ts`` and the impact's outcome."""

    deformation: jax.Array  #: x (m) at ts, positive into the shoe
    velocity: jax.Array  #: dx/dt (m/s) at ts
    force: jax.Array  #: contact force (N) at ts; 0 after the mass has left
    contact_time: jax.Array  #: s; NaN where the mass did not leave (or event=False)
    separation_velocity: jax.Array  #: m/s at the moment the mass left; NaN where it did not
    separated: jax.Array  #: whether the mass left within the window
    status: jax.Array  #: a code of wobblejax.STATUS (0: success)
    num_steps: jax.Array  #: accepted solver steps


def solve_pendulum(
    shoe: Shoe,
    mass,
    v0,
    area,
    ts,
    rtol=DEFAULT_RTOL,
    atol=DEFAULT_ATOL,
    *,
    max_steps: int = DEFAULT_MAX_STEPS,
    adjoint: diffrax.AbstractAdjoint | None = None,
    event: bool = True,
):
    """The pendulum impact sampled at ``ts`` (s, non-decreasing, >= 0): a pure JAX function.

    The building block of :func:`pendulum` and of the shoe fit; jit-, vmap- and differentiable
    (pass ``adjoint=diffrax.ForwardMode()`` for ``jax.jacfwd``). No validation beyond masking:
    invalid inputs are solved with the defaults and reported with status 1 (NaN outputs).

    With ``event=True`` the solve stops where the mass leaves (root-found), which gives the contact
    time; with ``event=False`` it runs through the whole window, where the clipped contact law
    makes the force 0 and the flight free after the mass has left: the same samples (to the
    solver tolerance) at half the cost, and what the fit uses (``contact_time`` is then NaN).

    Returns:
        A :class:`PendulumSolve` (a named tuple: ``(x, v, force, contact_time, separation_velocity,
        separated, status, num_steps)``).
    """
    ts = jnp.asarray(ts, jnp.float64)
    invalid = invalid_inputs(shoe, mass, v0, area)
    safe_shoe = jax.tree_util.tree_map(lambda p, d: jnp.where(invalid, d, p), shoe, Shoe.hard())
    safe_mass = jnp.where(invalid, DEFAULT_MASS, mass)
    safe_v0 = jnp.where(invalid, DEFAULT_V0, v0)
    safe_area = jnp.where(invalid, DEFAULT_AREA, area)
    args = (safe_shoe, safe_mass, safe_area)
    t1 = ts[-1]
    solution = diffrax.diffeqsolve(
        diffrax.ODETerm(_vector_field),
        Tsit5(),
        t0=0.0,
        t1=t1,
        dt0=None,
        y0=jnp.stack([jnp.zeros_like(safe_v0), safe_v0]),
        args=args,
        saveat=diffrax.SaveAt(ts=ts, t1=True),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        event=diffrax.Event(_leaves, root_finder=optx.Newton(rtol=1e-10, atol=1e-12)) if event else None,
        max_steps=max_steps,
        throw=False,  # failures are status codes (no host callbacks: the program can be cached)
        adjoint=diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint,
    )
    # With a terminating event diffrax packs the samples before the event, then the final
    # (event) state, then inf. Unpack: the state at the end of the solve is the last finite entry.
    n = ts.shape[0]
    n_done = jnp.sum(jnp.isfinite(solution.ts)) - 1  # samples strictly before the end of the solve
    t_end = solution.ts[n_done]
    y_end = solution.ys[n_done]
    ys = solution.ys[:n]
    separated = solution.event_mask if event else jnp.asarray(False)
    before = jnp.arange(n) < n_done
    flight = y_end[None, :] + jnp.stack([y_end[1] * (ts - t_end), jnp.zeros_like(ts)], axis=-1)
    ys = jnp.where(before[:, None], ys, flight)
    x, v = ys[:, 0], ys[:, 1]
    force = jnp.where(before, contact_force(x, v, safe_shoe, safe_area), 0.0)
    result = solution.result
    ok = (result == diffrax.RESULTS.successful) | (result == diffrax.RESULTS.event_occurred)
    status = jnp.where(invalid, 1, jnp.where(ok, 0, jnp.where(result == diffrax.RESULTS.max_steps_reached, 2, 3)))
    bad = status != 0
    x, v, force = (jnp.where(bad, jnp.nan, arr) for arr in (x, v, force))
    contact_time = jnp.where(separated & ~bad, t_end, jnp.nan)
    separation_velocity = jnp.where(separated & ~bad, y_end[1], jnp.nan)
    return PendulumSolve(x, v, force, contact_time, separation_velocity, separated, status,
                         solution.stats["num_accepted_steps"])  # fmt: skip


@eqx.filter_jit
def _pendulum(shoe, mass, v0, area, ts, rtol, atol, *, max_steps, adjoint):
    x, v, force, t_leave, v_leave, separated, status, steps = solve_pendulum(
        shoe, mass, v0, area, ts, rtol, atol, max_steps=max_steps, adjoint=adjoint
    )
    in_contact = jnp.where(separated, ts < t_leave, True) & (status == 0)
    return PendulumRun(
        ts=ts,
        deformation=x,
        velocity=v,
        force=force,
        in_contact=in_contact,
        contact_time=t_leave,
        separation_velocity=v_leave,
        separated=separated,
        status=status,
        num_steps=steps,
        shoe=shoe,
        mass=mass,
        v0=v0,
        area=area,
    )


def elastic_contact_time(shoe: Shoe, mass: float, v0: float, area: float = DEFAULT_AREA) -> float:
    """Contact time (s) of the undamped impact (c = 0), in closed form; a window estimate.

    The mass compresses ``a x^b`` until its energy is stored, ``x_m = ((b+1) M v0^2 / (2 A_c a))^(1/(b+1))``,
    and returns; the round trip takes ``2 x_m / v0 * B(1/n, 1/2) / n`` with ``n = b + 1``.
    """
    a, b = float(shoe.a), float(shoe.b)
    if not (a > 0 and v0 > 0):
        raise ValueError(f"the pendulum needs a > 0 and v0 > 0 to size its time window (got a={a:g}, v0={v0:g})")
    n = b + 1.0
    x_max = (n * mass * v0**2 / (2.0 * area * a)) ** (1.0 / n)
    beta = math.exp(math.lgamma(1.0 / n) + math.lgamma(0.5) - math.lgamma(1.0 / n + 0.5))
    return 2.0 * x_max / v0 * beta / n


def default_window(shoe: Shoe, mass: float, v0: float, area: float = DEFAULT_AREA) -> float:
    """A window (s) long enough for the mass to leave: 2.5x the undamped contact time.

    Damping slows the rebound (Table 2: 1.0x-1.3x the undamped time), so 2.5x leaves room.
    """
    return 2.5 * elastic_contact_time(shoe, mass, v0, area)


def _concrete_float(name: str, value, *, positive: bool = True) -> float | None:
    if isinstance(value, jax.core.Tracer):
        return None
    arr = np.asarray(value, dtype=float)
    if arr.ndim:
        return None
    out = float(arr)
    if not math.isfinite(out) or (positive and out <= 0):
        raise ValueError(f"{name} must be finite and > 0, got {out!r}")
    return out


def pendulum(
    shoe: Shoe,
    mass=DEFAULT_MASS,
    v0=DEFAULT_V0,
    *,
    area=DEFAULT_AREA,
    t1: float | None = None,
    save_dt: float = DEFAULT_SAVE_DT,
    ts=None,
    rtol=DEFAULT_RTOL,
    atol=DEFAULT_ATOL,
    max_steps: int = DEFAULT_MAX_STEPS,
    throw: bool = True,
    adjoint: diffrax.AbstractAdjoint | None = None,
) -> PendulumRun:
    """Simulate a pendulum impact test: mass ``mass`` strikes ``shoe`` at ``v0`` (no gravity).

    jit-, vmap- and grad-able in ``shoe``, ``mass``, ``v0`` and ``area`` (with ``t1`` or ``ts`` given).

    Args:
        shoe: contact parameters a-e (``Shoe.hard()``, ``Shoe.soft()``: Table 2).
        mass: striking mass M (kg); 8.5 kg by default (see the module docstring).
        v0: impact velocity (m/s); 1.0 m/s by default.
        area: contact-area factor A_c; 1 for the pendulum (section 2).
        t1: length of the sampled window (s). Default: at least 2.5x the undamped contact time,
            which the mass leaves within for Table 2-like shoes (``run.separated`` says if it did),
            rounded up to a power of two samples.
            Must be given under jit (the window sets the output shape).
        save_dt: sample spacing (s) on ``[0, t1]``; 0.1 ms by default.
        ts: sample times (s) instead of ``t1``/``save_dt``: non-decreasing, from >= 0 (padded
            internally to a power of two, so that nearby lengths share one compilation).
        rtol, atol: tolerances of the adaptive Tsit5 solver.
        max_steps: solver step limit (status 2 when reached).
        throw: raise on invalid input or solver failure; if False, report it in ``run.status``.
        adjoint: how gradients flow (default reverse mode; ``diffrax.ForwardMode()`` for jacfwd).

    Returns:
        A :class:`PendulumRun`: ``ts``, ``deformation`` (m), ``velocity`` (m/s), ``force`` (N),
        ``in_contact``, ``contact_time`` (s), ...
    """
    if not isinstance(max_steps, int) or max_steps <= 0:
        raise ValueError(f"max_steps must be a positive integer, got {max_steps!r}")
    m = _concrete_float("mass", mass)
    u = _concrete_float("v0", v0)
    ar = _concrete_float("area", area)
    _concrete_float("rtol", rtol)
    _concrete_float("atol", atol)
    given_ts = ts is not None
    if ts is None:
        if t1 is None:
            concrete = all(not isinstance(getattr(shoe, n), jax.core.Tracer) for n in Shoe.FIELDS)
            if m is None or u is None or ar is None or not concrete or np.ndim(shoe.a):
                raise ValueError("pass t1 (or ts) when the shoe, mass, v0 or area are traced or batched")
            # Round the sample count up to a power of two, so that nearby impacts share one
            # compiled solve (the samples after the mass has left cost nothing: free flight).
            n_window = max(64, 1 << math.ceil(math.log2(default_window(shoe, m, u, ar) / save_dt + 1)))
            t1 = save_dt * (n_window - 1)
        ts = jnp.linspace(0.0, float(t1), save_count(t1, save_dt))
    else:
        ts = jnp.asarray(ts, jnp.float64)
        if ts.ndim != 1 or ts.shape[0] < 2:
            raise ValueError(f"ts must be a 1-d array of at least 2 times, got shape {ts.shape}")
        if not isinstance(ts, jax.core.Tracer):
            arr = np.asarray(ts)
            if not np.all(np.isfinite(arr)) or arr[0] < 0 or np.any(np.diff(arr) < 0) or arr[-1] <= 0:
                raise ValueError("ts must be finite, non-decreasing, start at >= 0 s and end after 0 s")
    n = ts.shape[0]
    padded = n
    if given_ts and not isinstance(ts, jax.core.Tracer):
        # Given sample times are padded (repeating the last) to a power of two, so that curves of
        # nearby lengths share one compiled solve; the padding is cut off again below.
        padded = max(64, 1 << (n - 1).bit_length())
        ts = jnp.concatenate([ts, jnp.full(padded - n, ts[-1])])
    dtype = jnp.float64
    run = _pendulum(
        shoe,
        jnp.asarray(mass, dtype),
        jnp.asarray(v0, dtype),
        jnp.asarray(area, dtype),
        ts,
        jnp.asarray(rtol, dtype),
        jnp.asarray(atol, dtype),
        max_steps=max_steps,
        adjoint=diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint,
    )
    if throw:
        messages = {
            1: "invalid input: a shoe parameter, the mass, v0 or the area is out of range",
            2: f"maximum number of solver steps reached (max_steps={max_steps})",
        }
        run = raise_on_failure(run, run.status, messages)
    if padded != n:
        run = eqx.tree_at(
            lambda r: (r.ts, r.deformation, r.velocity, r.force, r.in_contact),
            run,
            tuple(getattr(run, f)[..., :n] for f in ("ts", "deformation", "velocity", "force", "in_contact")),
        )
    return run


def impact_from_data(time, deformation, force, mass: float, velocity=None) -> tuple[float, float]:
    """Impact velocity v0 (m/s) and time of first contact t_c (s) of a measured curve.

    First the velocity at the first sample, ``v(t0)``: with a velocity column, its first value.
    Without one, momentum gives ``x(t) + (1/M) int_t0^t int_t0^s F = x(t0) + v(t0) (t - t0)``, a
    straight line in t whose slope is fitted by least squares over the whole curve (exact for a
    rigid striker, up to the trapezoidal quadrature, and far more robust to noise than the initial
    slope of x). If the curve starts at x = 0, that is v0 and ``t_c = t0``. If it starts already
    compressed (``x(t0) > 0``), the force is taken to have risen linearly from 0 over the
    ``x(t0) / v`` before t0: v0 adds back that impulse, and t_c is that much earlier.
    """
    t = np.asarray(time, float)
    x = np.asarray(deformation, float)
    f = np.asarray(force, float)
    if velocity is not None:
        v_first = float(np.asarray(velocity, float)[0])
    else:
        dt = np.diff(t)
        impulse = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * dt)]) / mass  # m/s
        displacement = np.concatenate([[0.0], np.cumsum(0.5 * (impulse[1:] + impulse[:-1]) * dt)])
        design = np.stack([np.ones_like(t), t - t[0]], axis=1)
        (_, v_first), *_ = np.linalg.lstsq(design, x + displacement, rcond=None)
        v_first = float(v_first)
    if not (math.isfinite(v_first) and v_first > 0):
        raise ValueError(f"cannot estimate a positive impact velocity from the curve (got {v_first!r} m/s)")
    x0 = max(float(x[0]), 0.0)
    before = x0 / v_first  # time in contact before the first sample (s)
    v0 = v_first + 0.5 * max(float(f[0]), 0.0) * before / mass
    return v0, float(t[0] - x0 / (0.5 * (v0 + v_first)))
