"""Features of the vertical GRF: impact and active peaks, loading rates, contact time."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ._model import ground_force, vector_field
from ._simulate import Run

IMPACT_WINDOW = 0.050  # s: the impact peak lies in the first 50 ms of contact (section 1)
LOADING_BAND = (0.2, 0.8)  # fraction of the impact peak over which the maximum loading rate is taken

#: JSON/CSV names of the metrics, in SI units.
METRIC_KEYS = {
    "impact_peak": "impact_peak_N",
    "impact_time": "impact_time_s",
    "active_peak": "active_peak_N",
    "active_time": "active_time_s",
    "loading_rate": "loading_rate_N_per_s",
    "max_loading_rate": "max_loading_rate_N_per_s",
    "contact_time": "contact_time_s",
}


class Metrics(eqx.Module):
    """GRF features of a Run; NaN where a feature does not exist, with the flag saying so.

    Attributes:
        impact_peak, impact_time: first local maximum of the GRF within 50 ms (N, s).
        active_peak, active_time: largest GRF after the first local minimum that follows the
            impact peak (N, s); the largest GRF of the window if there is no impact peak.
        loading_rate: average loading rate, impact_peak / impact_time (N/s).
        max_loading_rate: largest dF/dt while the GRF rises from 20% to 80% of the impact peak
            (N/s). The contact law's ``x^d`` with d < 1 makes dF/dt infinite at touchdown, so the
            maximum over the whole rise would be unbounded; the 20-80% band is the usual remedy.
        contact_time: first return of the GRF to zero after the impact (s); NaN if none in the
            window ("no take-off": passive model, section 2).
        has_impact_peak, has_active_peak, took_off: whether each feature exists.
    """

    impact_peak: jax.Array
    impact_time: jax.Array
    active_peak: jax.Array
    active_time: jax.Array
    loading_rate: jax.Array
    max_loading_rate: jax.Array
    contact_time: jax.Array
    has_impact_peak: jax.Array
    has_active_peak: jax.Array
    took_off: jax.Array

    def to_dict(self) -> dict:
        """The metrics as plain Python numbers keyed by their SI names (``impact_peak_N`` ...)."""
        out = {key: float(getattr(self, name)) for name, key in METRIC_KEYS.items()}
        out.update(
            has_impact_peak=bool(self.has_impact_peak),
            has_active_peak=bool(self.has_active_peak),
            took_off=bool(self.took_off),
        )
        return out


def _grf_derivatives(run: Run):
    """F, dF/dt, d2F/dt2, d3F/dt3 at every saved sample, exact along the vector field."""
    args = (run.body, run.shoe, run.area)

    def force(y):
        return ground_force(y, run.body, run.shoe, run.area)

    def along_flow(fn):
        return lambda y: jax.jvp(fn, (y,), (vector_field(0.0, y, args),))[1]

    d1 = along_flow(force)
    d2 = along_flow(d1)
    d3 = along_flow(d2)
    return tuple(jax.vmap(fn)(run.states) for fn in (force, d1, d2, d3))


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


def _polyval(c, s):
    return sum(c[k] * s**k for k in range(6))


def _refine_max(ts, f, df, ddf, dddf, j):
    """Refine a sampled maximum near sample j to the maximum of the local quintic Hermite interpolant.

    Brackets [j, j+1] if f is still rising at j, else [j-1, j]; a bracket without a sign change of
    df (a maximum at the edge of the data) returns the sample itself. Newton on the interpolant's
    slope, unrolled, so the result is differentiable.
    """
    n = ts.shape[0]
    i = jnp.clip(jnp.where(df[j] > 0, j, j - 1), 0, n - 2)
    h = ts[i + 1] - ts[i]
    c = _hermite_coefficients(h, f[i], f[i + 1], df[i], df[i + 1], ddf[i], ddf[i + 1])
    slope = jnp.stack([k * c[k] for k in range(1, 6)] + [jnp.zeros_like(c[0])])
    curve = jnp.stack([k * slope[k] for k in range(1, 6)] + [jnp.zeros_like(c[0])])
    bracketed = (df[i] > 0) & (df[i + 1] <= 0)
    denom = jnp.where(bracketed, df[i] - df[i + 1], 1.0)
    s = jnp.clip(df[i] / denom, 0.0, 1.0)
    for _ in range(8):
        step = _polyval(slope, s) / jnp.where(_polyval(curve, s) < 0, _polyval(curve, s), -1.0)
        s = jnp.clip(s - step, 0.0, 1.0)
    t_ref, f_ref = ts[i] + s * h, _polyval(c, s)
    return jnp.where(bracketed, t_ref, ts[j]), jnp.where(bracketed, f_ref, f[j])


def _first(mask):
    """Index of the first True and whether there is one."""
    return jnp.argmax(mask), jnp.any(mask)


def _metrics_one(run: Run) -> Metrics:
    ts = run.ts
    f, df, ddf, dddf = _grf_derivatives(run)
    idx = jnp.arange(ts.shape[0])
    nan = jnp.nan

    # Impact peak: first sign change + -> - of dF/dt within the first 50 ms.
    rising_then_falling = (df[:-1] > 0) & (df[1:] <= 0)
    rising_then_falling = jnp.concatenate([rising_then_falling, jnp.zeros(1, bool)])
    i_imp, has_imp = _first(rising_then_falling & (ts <= IMPACT_WINDOW))
    j_imp = jnp.where(f[i_imp + 1] > f[i_imp], i_imp + 1, i_imp)
    impact_time, impact_peak = _refine_max(ts, f, df, ddf, dddf, j_imp)

    # First local minimum after the impact peak, then the largest GRF after it.
    falling_then_rising = (df[:-1] < 0) & (df[1:] >= 0)
    falling_then_rising = jnp.concatenate([falling_then_rising, jnp.zeros(1, bool)])
    i_min, has_min = _first(falling_then_rising & (idx > i_imp))
    start = jnp.where(has_imp, jnp.where(has_min, i_min, ts.shape[0]), 0)
    j_act = jnp.argmax(jnp.where(idx > start, f, -jnp.inf))
    has_act = (j_act < ts.shape[0] - 1) & (start < ts.shape[0]) & (j_act > 0)
    active_time, active_peak = _refine_max(ts, f, df, ddf, dddf, j_act)

    # Loading rates up to the impact peak.
    lo, hi = LOADING_BAND
    in_band = (ts <= impact_time) & (f >= lo * impact_peak) & (f <= hi * impact_peak)
    j_rate = jnp.argmax(jnp.where(in_band, df, -jnp.inf))
    _, max_rate = _refine_max(ts, df, ddf, dddf, jnp.zeros_like(dddf), j_rate)
    # d4F/dt4 is not needed to better than the save step: the band edge usually bounds it anyway.
    max_rate = jnp.where(jnp.any(in_band), jnp.maximum(max_rate, df[j_rate]), nan)

    # Take-off: the GRF returns to zero after the impact; refined by a 2nd-order Taylor root.
    lands = (f[:-1] > 0) & (f[1:] <= 0)
    lands = jnp.concatenate([lands, jnp.zeros(1, bool)])
    i_off, took_off = _first(lands & (idx > jnp.where(has_imp, i_imp, 0)))
    tau = jnp.clip(-f[i_off] / jnp.where(df[i_off] < 0, df[i_off], -1.0), 0.0, ts[1] - ts[0])
    for _ in range(4):
        val = f[i_off] + df[i_off] * tau + 0.5 * ddf[i_off] * tau**2
        slope = df[i_off] + ddf[i_off] * tau
        tau = jnp.clip(tau - val / jnp.where(slope < 0, slope, -1.0), 0.0, ts[1] - ts[0])
    contact_time = ts[i_off] + tau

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


@jax.jit
def _metrics_jit(run: Run) -> Metrics:
    fn = _metrics_one
    for _ in range(run.grf.ndim - 1):
        fn = jax.vmap(fn)
    return fn(run)


def metrics(run: Run) -> Metrics:
    """Impact and active peaks, their times, loading rates and contact time of a Run (batched too).

    Peaks are refined between saved samples with a quintic Hermite interpolant built from the exact
    time derivatives of the GRF along the vector field, so they do not depend on the save step and
    are differentiable. A feature that does not exist is NaN, with its flag False.
    """
    return _metrics_jit(run)
