"""Features of the vertical GRF: impact and active peaks, loading rates, contact time."""

from __future__ import annotations

import dataclasses
import functools
import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp

from ._names import IMPACT_WINDOW as IMPACT_WINDOW  # s: the impact peak lies in the first 50 ms (section 1)
from ._names import METRIC_KEYS as METRIC_KEYS  # JSON/CSV names of the metrics, in SI units
from ._program_hook import store_for
from ._results import Metrics as Metrics  # the class of what ``metrics`` returns
from ._simulate import Run
from ._solver import Tsit5

LOADING_BAND = (0.2, 0.8)  # fraction of the impact peak over which the maximum loading rate is taken


@functools.partial(jax.jit, static_argnums=(0, 1))
def _flow_series(n: int, model, y, body, shoe, area):
    """(F, dF/dt, ..., d^(n-1)F/dt^(n-1)) at one state (n,) of ``model``, the time derivatives along
    its vector field (exact), from one nested jvp: each level's primal outputs are the orders below its own, so
    the lower orders come free with the highest (traced order by order, they were traced again).

    Jitted per ``n``, so every call site of the metrics reuses one traced (and, under
    differentiation, one linearized) program instead of tracing the nested jvps again."""
    args = (body, shoe, area)

    def next_order(series):
        def fn(y):
            out, tangent = jax.jvp(series, (y,), (model.vector_field(0.0, y, args),))
            return out + (tangent[-1],)

        return fn

    fn = lambda y: (model.ground_force(y, body, shoe, area),)  # noqa: E731
    for _ in range(n - 1):
        fn = next_order(fn)
    return fn(y)


def grf_series(run: Run, n: int):
    """The function of one state (n,) returning (F, ..., d^(n-1)F/dt^(n-1)) for ``run``'s model."""
    return functools.partial(_flow_series, n, run.model, body=run.body, shoe=run.shoe, area=run.area)


def flow_derivatives(run: Run):
    """Functions of one state (n,): F and its 1st to 3rd time derivatives along the vector field
    (exact), one a function (for a call site that needs one order; several orders at one state:
    ``grf_series``)."""
    return tuple(functools.partial(_one_order, run, order) for order in range(4))


def _one_order(run: Run, order: int, y):
    return grf_series(run, order + 1)(y)[order]


def derivatives_at(run: Run):
    """``at(k)``: (F, dF/dt, d2F/dt2, d3F/dt3) at the samples of the index array k.

    The metrics detect features from F and dF/dt at every sample, and need the higher derivatives
    only at the few samples that bracket them: computing those there alone is most of the cost saved.
    """
    series = grf_series(run, 4)
    n = run.states.shape[0]

    def at(k):
        return jax.vmap(series)(run.states[jnp.clip(k, 0, n - 1)])

    return at


def _hermite_coefficients(h, f0, f1, d0, d1, dd0, dd1):
    """Coefficients c0..c5 (in s in [0, 1]) of the quintic matching value, slope, curvature at both ends."""
    c0, c1, c2 = f0, h * d0, 0.5 * h**2 * dd0
    r0 = f1 - c0 - c1 - c2
    r1 = h * d1 - c1 - 2 * c2
    r2 = h**2 * dd1 - 2 * c2
    c3 = 10 * r0 - 4 * r1 + 0.5 * r2
    c4 = -15 * r0 + 7 * r1 - r2
    c5 = 6 * r0 - 3 * r1 + 0.5 * r2
    return jnp.stack([c0, c1, c2, c3, c4, c5])


def _search(step, s, args, iterations: int):
    """``iterations`` of ``s = step(s, *args)`` on stopped gradients: the search carries no derivative
    (see ``_implicit``), which keeps the metrics' derivative programs small."""
    s, args = jax.lax.stop_gradient((s, args))
    return jax.lax.fori_loop(0, iterations, lambda _, s: step(s, *args), s)


def _implicit(s, correction, lo=0.0, hi=1.0):
    """``s`` (a converged search on stopped gradients) with the derivative of one more Newton
    ``correction``: the implicit-function derivative of the root, the value unchanged (``x - x`` is 0
    exactly). A root clipped to an end of its interval [lo, hi] keeps a zero derivative."""
    correction = jnp.where((s > lo) & (s < hi), correction, 0.0)
    return s + (correction - jax.lax.stop_gradient(correction))


def _polyval(c, s):
    return sum(c[k] * s**k for k in range(6))


def refine_max(ts, j, at):
    """Refine a sampled maximum near sample j to the maximum of the local quintic Hermite interpolant.

    ``at(k)`` gives (value, slope, curvature) at the samples k. Brackets [j, j+1] if the value is
    still rising at j, else [j-1, j]; a bracket without a sign change of the slope (a maximum at the
    edge of the data) returns the sample itself. Newton on the interpolant's slope (``_search``), its
    derivative that of the root (``_implicit``). Returns (time, value, i, bracketed): the bracket is [i, i+1], for
    ``polish_feature`` to finish.
    """
    n = ts.shape[0]
    f_j, df_j, _ = at(j[None])
    i = jnp.clip(jnp.where(df_j[0] > 0, j, j - 1), 0, n - 2)
    f, df, ddf = at(jnp.stack([i, i + 1]))
    h = ts[i + 1] - ts[i]
    c = _hermite_coefficients(h, f[0], f[1], df[0], df[1], ddf[0], ddf[1])
    slope = jnp.stack([k * c[k] for k in range(1, 6)] + [jnp.zeros_like(c[0])])
    curve = jnp.stack([k * slope[k] for k in range(1, 6)] + [jnp.zeros_like(c[0])])
    bracketed = (df[0] > 0) & (df[1] <= 0)
    denom = jnp.where(bracketed, df[0] - df[1], 1.0)

    def newton(s, slope, curve):
        return s - _polyval(slope, s) / jnp.where(_polyval(curve, s) < 0, _polyval(curve, s), -1.0)

    s = _search(lambda s, slope, curve: jnp.clip(newton(s, slope, curve), 0.0, 1.0), jnp.clip(df[0] / denom, 0.0, 1.0),
                (slope, curve), 8)  # fmt: skip
    s = _implicit(s, newton(s, slope, curve) - s)
    t_ref, f_ref = ts[i] + s * h, _polyval(c, s)
    return jnp.where(bracketed, t_ref, ts[j]), jnp.where(bracketed, f_ref, f_j[0]), i, bracketed


def _state_at(run: Run, i, t):
    """The state at time t (s), ``ts[i] <= t <= ts[i+1]``, by one Tsit5 step from sample i.

    As accurate as the solver's own steps (the step is no longer than an accepted one), where an
    interpolant between samples is not: near an impact peak the solver's steps can be a millisecond
    apart and the interpolant misses the peak (benchmarks/RESULTS.md, note 14). The metrics find a feature on the interpolant, then polish it.
    """
    return _step(run, run.ts[i], run.states[i], t)


def _step(run: Run, t0, y0, t):
    """The state at time t (s) by one Tsit5 step from the state y0 (n,) at t0, in ``run``'s model."""
    args, field = (run.body, run.shoe, run.area), run.model.vector_field
    y1, *_ = Tsit5().step(diffrax.ODETerm(field), t0, t, y0, args, field(t0, y0, args), False)
    return y1


def polish_feature(run: Run, i, t_est, target, order: int):
    """Polish a feature found on the interpolant of samples [i, i+1] near t_est (s).

    Solves ``d^order F / dt^order = target`` (order 0: where F crosses a level; order 2, target 0:
    a maximum of dF/dt; the maxima of F: ``_polish_maxima``) by Newton on the Taylor series of F
    about t_est, built from the exact derivatives of F at the state one Tsit5 step from sample i:
    up to order + 1 (the interpolant's maximum is microseconds off, so the next term is negligible),
    and up to the third for a crossing, whose slope there is the result and whose estimate can be
    further off near the touchdown singularity (without it: 4e-6 instead of 7e-8 in the maximum
    loading rate at rtol 1e-7). The time stays within the samples' interval. Returns (time (s),
    F (N), dF/dt (N/s)) there.
    """
    y = _state_at(run, i, t_est)
    n = 4 if order == 0 else order + 2  # how many derivatives of F (from the 0th) the series uses
    derivatives = grf_series(run, n)(y)

    def taylor(k, tau, derivatives=derivatives):  # d^k F / dt^k at t_est + tau
        return sum(derivatives[k + m] * tau**m / math.factorial(m) for m in range(n - k))

    def newton(tau, derivatives, target):
        slope = taylor(order + 1, tau, derivatives)
        step = (taylor(order, tau, derivatives) - target) / jnp.where(slope != 0, slope, 1.0)
        return tau - jnp.where(slope != 0, step, 0.0)

    lo, hi = run.ts[i] - t_est, run.ts[i + 1] - t_est
    tau = jnp.clip(_search(newton, jnp.zeros_like(t_est), (derivatives, target), 3), lo, hi)
    tau = _implicit(tau, newton(tau, derivatives, target) - tau, lo, hi)
    return t_est + tau, taylor(0, tau), taylor(1, tau)


#: Halvings of a maximum's or a take-off's interval: its time to 2^-24 of the interval (< 1 ns for a 10 ms step).
BISECTIONS = 24


def _polish_maxima(run: Run, *found):
    """Maxima of F found by ``refine_max`` (time, value, interval, bracketed), finished on the
    solution in one vmapped call (one traced copy of the step: compile time); a maximum its interval
    did not bracket keeps the interpolant's (time, value). Returns [(time, value), ...].

    Bisection on the sign of dF/dt inside the interval (each trial state one Tsit5 step from its
    start, ``_state_at``), one Newton step inside the bracket, F at the state found: near a peak F
    is far from a polynomial where the damping term's sign(v)|v|^e (e < 2) has an unbounded
    derivative as v1 changes sign, and Newton on F's Taylor series there went 1.9 us astray and
    reported a value 2.1e-5 above the maximum (b = 0.51, e = 1.81 at 2.3 m/s, a 3.7 us step). The
    search runs on stopped gradients; the time's derivative is the root's (``_implicit``)."""
    times, values = _polish_found(run, [(run, maximum) for maximum in found])
    return list(zip(times, values, strict=True))


def _polish_found(model: Run, pairs):
    """``polish_maxima_in`` of [(run, (time, value, i, bracketed)), ...]: maxima found on the
    samples of several runs of one model (the grid and the fine window), in one call."""
    t0 = jnp.stack([run.ts[found[2]] for run, found in pairs])
    h = jnp.stack([run.ts[found[2] + 1] - run.ts[found[2]] for run, found in pairs])
    y0 = jnp.stack([run.states[found[2]] for run, found in pairs])
    t, f, bracketed = (jnp.stack([found[k] for _, found in pairs]) for k in (0, 1, 3))
    return polish_maxima_in(model, t0, h, y0, t, f, bracketed)


def polish_maxima_in(run: Run, t0, h, y0, t, f, bracketed):
    """``_polish_maxima`` of maxima given by their intervals (stacked): start t0 (s), length h (s),
    state y0 (k, 8) at t0, and the interpolant's (time, value, bracketed); the intervals may come
    from different grids of one model (``run_metrics``: the 0.1 ms grid and the fine window, in one
    vmapped call: one traced copy of the search). Returns (times, values)."""
    still = jax.lax.stop_gradient(run)
    rate_s = flow_derivatives(still)[1]

    def one(t0, h, y0):
        t0_s, y0_s = jax.lax.stop_gradient((t0, y0))

        def halve(_, bracket):
            lo, hi = bracket
            mid = 0.5 * (lo + hi)
            rising = rate_s(_step(still, t0_s, y0_s, t0 + mid)) > 0
            return jnp.where(rising, mid, lo), jnp.where(rising, hi, mid)

        def newton(tau, run, t0x, y0x):  # a Newton step on dF/dt = 0 at the solution, and F there
            force, rate, curvature = grf_series(run, 3)(_step(run, t0x, y0x, t0 + tau))
            bend = jax.lax.stop_gradient(curvature)
            return -rate / jnp.where(bend < 0, bend, -1.0), force

        lo, hi = jax.lax.fori_loop(0, BISECTIONS, halve, jax.lax.stop_gradient((jnp.zeros_like(h), h)))
        # One Newton step from the bracket's middle, kept inside it: the time to rounding, not to
        # the bracket's width (which a one-ulp difference in a trial's sign could shift).
        mid = 0.5 * (lo + hi)
        tau = jnp.clip(mid + newton(mid, still, t0_s, y0_s)[0], lo, hi)
        # The root's derivative is -(d rate) / curvature (rate = 0 there): the curvature's own
        # derivative is not needed, and not differentiating it keeps the gradient programs small.
        correction, force = newton(tau, run, t0, y0)
        tau = _implicit(tau, correction, 0.0, jax.lax.stop_gradient(h))
        return t0 + tau, force  # dF/dt = 0 there: the time's derivative does not move F

    polished_t, polished_f = jax.vmap(one)(t0, h, y0)
    return jnp.where(bracketed, polished_t, t), jnp.where(bracketed, polished_f, f)


def _crossing(ts, f, df, ddf_at, level, allowed):
    """First upward crossing of ``level`` by F among the allowed intervals [i, i+1].

    Returns (time, dF/dt there, found, i), from the local quintic Hermite interpolant (Newton,
    ``_search``; the derivative of the root, ``_implicit``).
    """
    n = ts.shape[0]
    up = (f[:-1] < level) & (f[1:] >= level) & allowed[:-1]
    i, found = _first(up)
    i = jnp.clip(i, 0, n - 2)
    h = ts[i + 1] - ts[i]
    ddf = ddf_at(jnp.stack([i, i + 1]))
    c = _hermite_coefficients(h, f[i], f[i + 1], df[i], df[i + 1], ddf[0], ddf[1])
    slope = jnp.stack([k * c[k] for k in range(1, 6)] + [jnp.zeros_like(c[0])])
    gap = f[i + 1] - f[i]
    def newton(s, c, slope, level):
        return s - (_polyval(c, s) - level) / jnp.where(_polyval(slope, s) > 0, _polyval(slope, s), 1.0)

    s0 = jnp.clip((level - f[i]) / jnp.where(found & (gap > 0), gap, 1.0), 0.0, 1.0)
    s = _search(lambda s, *a: jnp.clip(newton(s, *a), 0.0, 1.0), s0, (c, slope, level), 8)
    s = _implicit(s, newton(s, c, slope, level) - s)
    return ts[i] + s * h, jnp.where(found, _polyval(slope, s) / h, -jnp.inf), found, i


def band_edges(ts, f, df, ddf_at, impact_peak, allowed):
    """``_crossing`` of the loading band's two levels (20% and 80% of ``impact_peak``), in one
    vmapped call (one traced copy: compile time); each output stacked (20%, 80%)."""
    levels = jnp.asarray(LOADING_BAND) * impact_peak
    return jax.vmap(lambda level: _crossing(ts, f, df, ddf_at, level, allowed))(levels)


def _rises(f, df):
    """Where F rises at each sample: dF/dt > 0, and at touchdown (sample 0, x1 = 0, where dF/dt is
    computed as 0 though x^d makes it unbounded) wherever F rises to the next sample: an impact peak
    before the first 0.1 ms sample (soft contact, d < 0.3) was missed without it."""
    return (df > 0).at[0].set(f[1] > f[0])


def _first(mask):
    """Index of the first True and whether there is one."""
    return jnp.argmax(mask), jnp.any(mask)


def run_metrics(run: Run, polish: bool = False) -> Metrics:
    """Metrics of one run. The maxima are finished on the solution (``_polish_maxima``); ``polish``
    (static) also finishes the loading band's edges and its interior maximum (``polish_feature``), for
    samples far apart (the batch path saves at the solver's steps); on a save grid (0.1 ms in
    ``simulate``) the interpolant is accurate there (and the fine window covers an early impact)."""
    ts = run.ts
    f, df = run.grf, jax.vmap(flow_derivatives(run)[1])(run.states)
    at = derivatives_at(run)
    peak_at = lambda k: (f[jnp.clip(k, 0, f.shape[0] - 1)], df[jnp.clip(k, 0, f.shape[0] - 1)], at(k)[2])  # noqa: E731
    rate_at = lambda k: at(k)[1:]  # dF/dt, its slope and curvature  # noqa: E731
    ddf_at = lambda k: at(k)[2]  # noqa: E731
    idx = jnp.arange(ts.shape[0])
    nan = jnp.nan

    # Impact peak: first sign change + -> - of dF/dt within the first 50 ms.
    rising_then_falling = _rises(f, df)[:-1] & (df[1:] <= 0)
    rising_then_falling = jnp.concatenate([rising_then_falling, jnp.zeros(1, bool)])
    i_imp, has_imp = _first(rising_then_falling & (ts <= IMPACT_WINDOW))
    j_imp = jnp.where(f[i_imp + 1] > f[i_imp], i_imp + 1, i_imp)
    impact = refine_max(ts, j_imp, peak_at)
    has_imp = has_imp & (impact[0] <= IMPACT_WINDOW)  # the maximum itself, not its interval, in the window

    # First local minimum after the impact peak, then the largest GRF after it.
    falling_then_rising = (df[:-1] < 0) & (df[1:] >= 0)
    falling_then_rising = jnp.concatenate([falling_then_rising, jnp.zeros(1, bool)])
    i_min, has_min = _first(falling_then_rising & (idx > i_imp))
    start = jnp.where(has_imp, jnp.where(has_min, i_min, ts.shape[0]), 0)
    j_act = jnp.argmax(jnp.where(idx > start, f, -jnp.inf))
    last = jnp.argmax(ts >= ts[-1])  # the end of the window (rows after it may repeat it)
    has_act = (j_act < last) & (start < ts.shape[0]) & (j_act > 0) & (f[j_act] > 0)  # a GRF of 0 has no peak
    active = refine_max(ts, j_act, peak_at)
    # Both maxima finished on the solution, on any save grid: with e < 1 (a cusp where v1 changes
    # sign) or a sharp maximum the 0.1 ms grid's interpolant was 2-2.5e-5 off (an impact peak at
    # 3 ms with e = 0.7; an active peak at 1 ms with b = 0.65). The fine window's impact with them,
    # in one call (one traced copy of the search: compile time).
    window = None if run.fine_ts is None else _fine_samples(run)
    found = [(run, impact), (run, active)] + ([] if window is None else [(window["run"], window["impact"])])
    times, values = _polish_found(run, found)
    (impact_time, active_time), (impact_peak, active_peak) = times[:2], values[:2]

    # Loading rates up to the impact peak. The largest dF/dt over the 20-80% band is the largest of:
    # the slope where F crosses each band edge (located, not sampled, so independent of the save
    # step), and an interior maximum of dF/dt inside the band.
    lo, hi = LOADING_BAND
    rising = idx < jnp.where(f[i_imp + 1] > f[i_imp], i_imp + 1, i_imp)
    edges = band_edges(ts, f, df, ddf_at, impact_peak, rising)
    (t_lo, t_hi), (rate_lo, rate_hi), (has_lo, has_hi), (i_lo, i_hi) = edges
    if polish:
        i, t_edge = jnp.stack([i_lo, i_hi]), jnp.stack([t_lo, t_hi])
        level = jnp.stack([lo * impact_peak, hi * impact_peak])
        t_edge, _, rate_edge = jax.vmap(lambda *a: polish_feature(run, *a, order=0))(i, t_edge, level)
        (t_lo, t_hi), (rate_lo, rate_hi) = t_edge, jnp.where(jnp.stack([has_lo, has_hi]), rate_edge, -jnp.inf)
    in_band = (ts >= t_lo) & (ts <= t_hi)
    j_rate = jnp.argmax(jnp.where(in_band, df, -jnp.inf))
    # d4F/dt4 is taken as 0: the interior candidate only has to be found, the edges bound it anyway.
    # Polished also where the ends of the interval show no maximum of dF/dt: between samples ~1.5 ms
    # apart an interval can hold a minimum and a maximum of it. A polished value is dF/dt at a point
    # of the solution, so the largest candidate inside the band is kept.
    t_in, rate_in, i, bracketed = refine_max(ts, j_rate, rate_at)
    inside = lambda t, rate: jnp.where((t >= t_lo) & (t <= t_hi), rate, -jnp.inf)  # noqa: E731
    rate_in = inside(t_in, rate_in)
    if polish:
        t_polished, _, rate_polished = polish_feature(run, i, t_in, order=2, target=0.0)
        rate_polished = inside(t_polished, rate_polished)
        rate_in = jnp.where(bracketed, rate_polished, jnp.maximum(rate_in, rate_polished))
    if run.fine_ts is not None:  # the grid's candidates after the fine window, for _fine_window
        t_w = run.fine_ts[-1]
        late = in_band & (ts >= t_w)
        rate_late = jnp.maximum(jnp.where(t_in >= t_w, rate_in, -jnp.inf), jnp.max(jnp.where(late, df, -jnp.inf)))
        rate_late = jnp.where(has_hi & (t_hi >= t_w), jnp.maximum(rate_late, rate_hi), rate_late)
    rate_in = jnp.where(jnp.any(in_band), jnp.maximum(rate_in, df[j_rate]), -jnp.inf)
    max_rate = jnp.maximum(jnp.maximum(rate_lo, rate_hi), rate_in)
    max_rate = jnp.where(has_lo & has_hi, max_rate, nan)

    # Take-off: the GRF returns to zero after the impact; found on the solution (bisection), with the
    # fine window's first landing after its impact in the same vmapped call.
    i_off, took_off = _landing(f, idx > jnp.where(has_imp, i_imp, 0))
    starts = [(ts, run.states, i_off)] + ([] if window is None else [(run.fine_ts, run.fine_states, window["i_off"])])
    t0, h = (jnp.stack(column) for column in zip(*(_interval(t, i) for t, _, i in starts), strict=True))
    y0 = jnp.stack([states[i] for _, states, i in starts])
    offs = jax.vmap(lambda t0, h, y0: take_off_in(run, t0, h, y0))(t0, h, y0)
    contact_time = offs[0]

    if window is not None:
        grid = (impact_time, impact_peak, max_rate, rate_late, contact_time)
        impact_time, impact_peak, max_rate, contact_time, took_off = _fine_window(
            window, times[2], values[2], offs[1], has_imp, took_off, *grid)

    ok = run.status == 0
    has_imp, has_act, took_off = has_imp & ok, has_act & ok, took_off & ok
    return Metrics(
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
    )


def _take_off(run: Run, f, allowed):
    """First return of F to zero among the allowed samples: (time (s), found).

    Found on the solution inside the interval: bisection (each trial state one Tsit5 step from the
    sample before, ``_state_at``), then a Newton step from its last point with F > 0, on x1 or on the
    unclipped law, whichever has the simple root there (and so the right derivative); near take-off F
    is far from a polynomial (F ~ x^b as x1 -> 0, a cusp where v1 changes sign if e < 1), and the root
    of its Taylor series at the sample was up to 13 us off on 0.1 ms samples (2.7 ms on a batch's
    3.6 ms step). The search runs on stopped gradients; the derivative is the root's (``_implicit``)."""
    i_off, took_off = _landing(f, allowed)
    t0, h = _interval(run.ts, i_off)
    return take_off_in(run, t0, h, run.states[i_off]), took_off


def _landing(f, allowed):
    """The first allowed sample after which F returns to zero, and whether there is one."""
    lands = (f[:-1] > 0) & (f[1:] <= 0)
    return _first(jnp.concatenate([lands, jnp.zeros(1, bool)]) & allowed)


def _interval(ts, i):
    """Start (s) and length (s) of the interval after sample i (0 after the last: samples may be
    unevenly spaced)."""
    return ts[i], ts[jnp.minimum(i + 1, ts.shape[0] - 1)] - ts[i]


def take_off_in(run: Run, t0, h, y0):
    """The time (s) F returns to zero inside the interval [t0, t0 + h] that starts at state y0 (8,),
    in ``run``'s model (``_take_off``'s search; vmapped over intervals of several grids in
    ``run_metrics``)."""
    still = jax.lax.stop_gradient(run)
    t0_s, y0_s = jax.lax.stop_gradient((t0, y0))
    force_s = flow_derivatives(still)[0]

    def halve(_, bracket):
        lo, hi = bracket
        mid = 0.5 * (lo + hi)
        positive = force_s(_step(still, t0_s, y0_s, t0 + mid)) > 0
        return jnp.where(positive, mid, lo), jnp.where(positive, hi, mid)

    lo, hi = jax.lax.fori_loop(0, BISECTIONS, halve, jax.lax.stop_gradient((jnp.zeros_like(h), h)))
    # The foot leaves the ground one of two ways: x1 returns to 0 (F ~ x1^b there, a root of order b:
    # Newton on F would give 1/b of the root's derivative), or the damping term cancels the elastic
    # one at x1 > 0 (a simple root of the unclipped law). The bracket's far end tells which.
    through_ground = run.model.contact_gap(_step(still, t0_s, y0_s, t0 + hi), still.body)[0] <= 0

    def newton(tau, run, t0x, y0x):  # a Newton step on the function whose simple root the take-off is
        y = _step(run, t0x, y0x, t0 + tau)
        x, v = run.model.contact_gap(y, run.body)  # the contact point's displacement, and v = dx/dt
        law = lambda y: run.model.unclipped_ground_force(y, run.body, run.shoe, run.area)  # noqa: E731
        value, slope = jax.jvp(law, (y,), (run.model.vector_field(0.0, y, (run.body, run.shoe, run.area)),))
        value, slope = jnp.where(through_ground, x, value), jnp.where(through_ground, v, slope)
        return -value / jax.lax.stop_gradient(jnp.where(slope < 0, slope, -1.0))

    tau = jax.lax.stop_gradient(jnp.clip(lo + newton(lo, still, t0_s, y0_s), lo, hi))
    tau = _implicit(tau, newton(tau, run, t0, y0), 0.0, jax.lax.stop_gradient(h))
    return t0 + tau


def _fine_samples(run: Run) -> dict:
    """What the fine window's samples (``run.fine_ts``: ``simulate`` saves the first 2 ms of contact
    there, ``FINE_DT`` apart) show before anything is polished: the impact peak on their
    interpolant and the first landing after it. ``run_metrics`` polishes these with the grid's
    (one vmapped call each); ``_fine_window`` takes what lies inside the window."""
    ts, states = run.fine_ts, run.fine_states
    n = ts.shape[0]
    # Every derivative at every fine sample, once: one traced copy of each (compile time of gradients).
    derivatives = jax.vmap(grf_series(run, 4))(states)
    f, df = derivatives[0], derivatives[1]
    at = lambda k: tuple(d[jnp.clip(k, 0, n - 1)] for d in derivatives)  # noqa: E731
    peak_at = lambda k: (f[jnp.clip(k, 0, n - 1)], df[jnp.clip(k, 0, n - 1)], at(k)[2])  # noqa: E731
    rising_then_falling = jnp.concatenate([_rises(f, df)[:-1] & (df[1:] <= 0), jnp.zeros(1, bool)])
    i_imp, found = _first(rising_then_falling)
    j_imp = jnp.where(f[i_imp + 1] > f[i_imp], i_imp + 1, i_imp)
    i_off, lands = _landing(f, jnp.arange(n) > i_imp)
    return dict(run=eqx.tree_at(lambda r: (r.ts, r.states), run, (ts, states)), f=f, df=df, at=at, i_imp=i_imp,
                found=found, j_imp=j_imp, impact=refine_max(ts, j_imp, peak_at), i_off=i_off, lands=lands)  # fmt: skip


def _fine_window(window: dict, t_fine, peak_fine, t_off, has_imp, took_off, impact_time, impact_peak, max_rate,
                 rate_late, contact_time):  # fmt: skip
    """The impact peak, its time, the maximum loading rate and the contact time (and whether the
    foot took off) again on the fine window's samples (``_fine_samples``; the impact polished at
    ``t_fine``, ``peak_fine``, the landing's take-off at ``t_off``), where they lie inside it.

    When the impact comes within a few samples of touchdown the grid's interpolant cannot follow the
    rise (``x^d``, d < 1, has unbounded derivatives at touchdown): with the impact at 0.75 ms the
    maximum loading rate was 76% off on the 0.1 ms grid, and within 1.5e-7 on 10 us samples. A
    feature outside the window keeps the grid's value (its rise spans many samples there). The
    loading band is taken here wherever its 20% edge lies in the window, even with the impact after
    it (d = 0.5625 at 1 m/s: 20% inside the first 0.1 ms, the impact at 3.8 ms; the grid alone was
    1.2e-4 low), with the grid's candidates after the window (``rate_late``). The impact is polished
    on the solution: with e < 1 the damping term's |v|^e has an unbounded derivative where v1 changes
    sign, just after the maximum, which the interpolant does not follow (Shoe(b=0.52, e=0.5) at
    1 m/s: 1.1e-4 high on 10 us samples).
    """
    fine, f, df, i_imp, j_imp = (window[k] for k in ("run", "f", "df", "i_imp", "j_imp"))
    n = f.shape[0]
    inside = has_imp & window["found"] & (i_imp + 2 < n)  # the peak, with a sample after it, in the window
    impact_time, impact_peak = jnp.where(inside, t_fine, impact_time), jnp.where(inside, peak_fine, impact_peak)
    rising = jnp.where(inside, jnp.arange(n) < j_imp, True)  # an impact after the window: all still rise
    rate, has_lo, has_hi = _band_rate(fine, f, df, window["at"], impact_peak, rising)
    rate = jnp.where(inside & has_hi, rate, jnp.maximum(rate, rate_late))
    # A take-off in the window is the first, whether the grid saw it or not: a flight shorter than
    # the grid's spacing falls between two samples.
    off_fine = inside & window["lands"]
    contact_time = jnp.where(off_fine, t_off, contact_time)
    return impact_time, impact_peak, jnp.where(has_imp & has_lo, rate, max_rate), contact_time, took_off | off_fine


def _band_rate(run: Run, f, df, at, impact_peak, rising):
    """The largest dF/dt over the part of the 20-80% band of the rise that ``run``'s samples cover
    (to their end if the 80% level is not among them), whether the 20% and 80% levels were found.

    The band's edges are polished on the solution (``polish_feature``): the 20% level can lie inside the
    first sample interval after touchdown, where ``x^d`` (d < 1) leaves no interpolant accurate.
    """
    ts = run.ts
    lo, hi = LOADING_BAND
    ddf_at = lambda k: at(k)[2]  # noqa: E731
    (t_lo, t_hi), _, (has_lo, has_hi), (i_lo, i_hi) = band_edges(ts, f, df, ddf_at, impact_peak, rising)
    i, t_edge = jnp.stack([i_lo, i_hi]), jnp.stack([t_lo, t_hi])
    level = jnp.stack([lo * impact_peak, hi * impact_peak])
    t_edge, _, rate_edge = jax.vmap(lambda *a: polish_feature(run, *a, order=0))(i, t_edge, level)
    (t_lo, t_hi), (rate_lo, rate_hi) = t_edge, jnp.where(jnp.stack([has_lo, has_hi]), rate_edge, -jnp.inf)
    t_hi = jnp.where(has_hi, t_hi, jnp.inf)
    in_band = (ts >= t_lo) & (ts <= t_hi)
    j_rate = jnp.argmax(jnp.where(in_band, df, -jnp.inf))
    t_in, rate_in, *_ = refine_max(ts, j_rate, lambda k: at(k)[1:])
    rate_in = jnp.where((t_in >= t_lo) & (t_in <= t_hi), rate_in, -jnp.inf)
    rate_in = jnp.where(jnp.any(in_band), jnp.maximum(rate_in, df[j_rate]), -jnp.inf)
    rate = jnp.maximum(jnp.maximum(rate_lo, rate_hi), rate_in)
    return jnp.where(has_lo, rate, jnp.nan), has_lo, has_hi


@jax.jit
def _metrics_jit(run: Run) -> Metrics:
    fn = run_metrics
    for _ in range(run.grf.ndim - 1):
        fn = jax.vmap(fn)
    return fn(run)


def metrics(run: Run) -> Metrics:
    """Impact and active peaks, their times, loading rates and contact time of a Run (batched too).

    Features are located between saved samples with a quintic Hermite interpolant built from the
    exact time derivatives of the GRF along the vector field; peaks and the take-off are then found
    on the solution itself, and all are differentiable; an impact within the first 2 ms is located on
    ``run.fine_ts`` (10 us apart), so peaks, their times and the maximum loading rate do not depend on
    the save step. (Batches saved at the solver's steps, far apart, also polish the loading band on
    the solution: ``simulate_batch``.) A feature that does not exist is NaN, with its flag False.
    """
    store = store_for(run, run.model)  # a program store, installed from above (``_program_hook``)
    if store is None:
        return _metrics_jit(run)
    leaves, treedef = jax.tree_util.tree_flatten(run)

    def build():
        def program(*leaves):
            found = _metrics_jit(jax.tree_util.tree_unflatten(treedef, leaves))
            return {f.name: getattr(found, f.name) for f in dataclasses.fields(found)}

        return program

    out = store("metrics", build, leaves, tree=str(treedef))
    return Metrics(**{name: jnp.asarray(value) for name, value in out.items()})
