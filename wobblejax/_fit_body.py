"""Identify a runner from a measured vertical GRF: Body fields (and optionally v0, the shoe, A_c).

A thin layer over the generic fit loop :func:`wobblejax._fit.fit`: the residuals are
``GRF_model(t_i) - GRF_measured(t_i)`` (N), the model being :func:`wobblejax.simulate` from
touchdown (section 2), and every fit reports what the data can and cannot tell apart:

- *structural* non-identifiability, read off the equations of motion (section 2): k4 and k5 act in
  parallel between m3 and m4 (only ``k4 + k5`` enters), and the contact-area factor A_c multiplies
  both ``a`` and ``c`` of the contact law. A fit that frees a whole such group is refused with a
  one-line error; freeing one member fits the combination, and the report says so.
- *practical* non-identifiability: the eigenvalues of the Fisher information (in the fit's log
  coordinates: relative changes), the parameter combination of the smallest, and a warning for
  every free parameter whose 95% interval spans more than a factor ``max_factor``.
- :func:`profile_likelihood`: the cost along one parameter with all the others refitted.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import diffrax
import jax.numpy as jnp
import numpy as np

from . import _fit
from ._names import FIT_UNITS as UNITS
from ._names import FITTABLE, MIN_SAMPLES
from ._params import Body, Shoe, to_columns
from ._simulate import simulate

#: A GRF fit may free any name of ``FITTABLE`` (every Body field, the shoe's a-e, v0 in m/s, the area
#: factor A_c; units ``FIT_UNITS``); by default it frees these:
DEFAULT_FREE = ("k1", "c1", "k2", "c2")
DEFAULT_SAVE_DT = 1e-4  # s: the model's grid when the data are not on a uniform grid from t = 0

#: Groups of parameters that enter the equations only in combination (section 2).
STRUCTURAL = (
    (("k4", "k5"), "k4 + k5", "k4 and k5 act in parallel between m3 and m4: only k4 + k5 enters the equations"),
    (("area", "a", "c"), "A_c a and A_c c",
     "the contact-area factor A_c multiplies both a and c: only A_c a and A_c c enter the contact law"),
)  # fmt: skip

#: Names that must stay positive (log parametrised); the exponents live in (0, 4].
_INTERVALS = {"b": "interval:0:4", "d": "interval:0:4", "e": "interval:0:4", "v0": "log"}


@dataclasses.dataclass(frozen=True)
class SaveGrid:
    """Static (hashable, non-array) description of the model's save grid."""

    t1: float
    save_dt: float


def _model_grf(params, data):
    body = Body(**{n: params[n] for n in Body.FIELDS})
    shoe = Shoe(**{n: params[n] for n in Shoe.FIELDS})
    grid = data["grid"]
    run = simulate(
        body,
        shoe,
        v0=params["v0"],
        area=params["area"],
        t1=grid.t1,
        save_dt=grid.save_dt,
        throw=False,
        adjoint=diffrax.ForwardMode(),
    )
    return jnp.interp(data["ts"], run.ts, run.grf)


def _grf_residuals(params, data):
    """GRF_model(t_i) - GRF_measured(t_i) (N); NaN if the solve fails (the fit rejects the step)."""
    return _model_grf(params, data) - data["grf"]


def _grid_for(ts: np.ndarray, save_dt: float | None) -> SaveGrid:
    if save_dt is not None:
        dt = float(save_dt)
    else:
        steps = np.diff(ts)
        uniform = np.allclose(steps, steps[0], rtol=1e-6, atol=1e-12)
        on_grid = uniform and abs(ts[0] / steps[0] - round(ts[0] / steps[0])) < 1e-6
        dt = float(steps[0]) if on_grid and steps[0] <= 1e-3 else min(DEFAULT_SAVE_DT, float(steps.min()))
    n = int(math.ceil(float(ts[-1]) / dt - 1e-9))
    return SaveGrid(t1=max(n, 1) * dt, save_dt=dt)


def check_structure(free: Sequence[str]) -> list[str]:
    """Structural notes for a set of free names; ValueError if a whole combination is free."""
    notes = []
    free = set(free)
    for group, combo, why in STRUCTURAL:
        inside = [n for n in group if n in free]
        if group == ("area", "a", "c"):
            if "area" in free and "a" in free and "c" in free:
                raise ValueError(f"cannot free area, a and c together: {why}; fix one of them")
            if "area" in free and inside != ["area"]:
                notes.append(f"{why}; with {', '.join(n for n in inside if n != 'area')} free as well, "
                             "their product with A_c is what the data determine")  # fmt: skip
            elif "area" in free:
                notes.append(f"{why}; A_c is identifiable here only because a and c are fixed")
            continue
        if len(inside) == len(group):
            raise ValueError(f"cannot free both k4 and k5: {why}; free one of them (it then stands for the sum)")
        if inside:
            other = [n for n in group if n not in free][0]
            notes.append(f"{why}; fitted {inside[0]} is really the sum {combo} minus the fixed {other}")
    return notes


@dataclasses.dataclass(frozen=True)
class BodyFit:
    """A body fit to one GRF curve, with its identifiability report.

    Attributes:
        values: fitted value of each free name (SI units: kg, N/m, N s/m, m/s).
        result: the full :class:`wobblejax._fit.FitResult` (ci95, correlation, Fisher, starts ...).
        body, shoe, v0, area: the fitted model, every field (free and fixed).
        ts, grf, model_grf: the data (s, N) and the fitted model at the same times (N).
        structural: notes on parameters that enter only in combination.
        poorly_determined: free names whose 95% interval spans more than ``max_factor``.
        warnings: every identifiability warning, human readable.
    """

    values: dict[str, float]
    result: _fit.FitResult
    body: Body
    shoe: Shoe
    v0: float
    area: float
    ts: np.ndarray
    grf: np.ndarray
    model_grf: np.ndarray
    structural: list[str]
    poorly_determined: list[str]
    warnings: list[str]

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    @property
    def names(self) -> tuple[str, ...]:
        return self.result.names

    @property
    def ci95(self) -> dict[str, tuple[float, float]]:
        return self.result.ci95

    @property
    def rmse(self) -> float:
        """RMS residual (N)."""
        return self.result.rmse

    def identifiability(self) -> dict:
        """Structural notes, Fisher eigenvalues (ascending, log coordinates), the weakest combination."""
        r = self.result
        return {
            "structural": list(self.structural),
            "fisher_eigenvalues": [float(x) for x in r.fisher_eigenvalues],
            "weakest_direction": r.weakest_direction(),
            "condition_number": r.condition_number,
            "identifiable": dict(r.identifiable),
            "poorly_determined": list(self.poorly_determined),
            "warnings": list(self.warnings),
        }

    def to_dict(self) -> dict:
        """JSON-ready: every free name, ``ci95``, ``correlation``, ``rmse_N``, ``identifiability`` ..."""
        r = self.result
        out = {n: self.values[n] for n in r.names}
        out.update(
            ci95={n: list(r.ci95[n]) for n in r.names},
            correlation=r.correlation_dict(),
            rmse_N=r.rmse,
            residual_sd_N=r.residual_sd,
            units={n: UNITS[n] for n in r.names},
            n_obs=r.n_obs,
            iterations=r.iterations,
            converged=r.converged,
            reason=r.reason,
            at_bound=dict(r.at_bound),
            wall_time_s=r.wall_time_s,
            fixed=dict(r.fixed),
            identifiability=self.identifiability(),
        )
        return out


def _check_curve(ts, grf):
    ts, grf = np.asarray(ts, float).ravel(), np.asarray(grf, float).ravel()
    if ts.shape != grf.shape:
        raise ValueError(f"time and force must have the same length, got {ts.size} and {grf.size}")
    if ts.size < MIN_SAMPLES:
        raise ValueError(f"a GRF curve needs at least {MIN_SAMPLES} samples, got {ts.size}")
    if not (np.all(np.isfinite(ts)) and np.all(np.isfinite(grf))):
        raise ValueError("time and force must be finite (no NaN)")
    if ts[0] < 0 or np.any(np.diff(ts) <= 0):
        raise ValueError("time must start at touchdown (t >= 0 s) and increase")
    return ts, grf


def fit_body(
    ts,
    grf,
    shoe: Shoe | None = None,
    *,
    free: Sequence[str] = DEFAULT_FREE,
    body: Body | None = None,
    init: Mapping[str, float] | None = None,
    v0: float | None = None,
    fit_v0: bool = False,
    area: float = 2.0,
    starts: int | Sequence[Mapping[str, float]] = 4,
    seed: int = 0,
    max_iter: int = 60,
    save_dt: float | None = None,
    max_factor: float = 2.0,
    extra_fixed: Mapping[str, float] | None = None,
    progress=None,
) -> BodyFit:
    """Fit Body fields (and optionally v0, shoe fields, A_c) to a vertical GRF curve.

    Args:
        ts: sample times (s) from touchdown (t = 0 is first contact, section 2), increasing.
        grf: vertical ground reaction force (N) at ``ts``.
        shoe: the contact law (Table 2 hard shoe by default); its fields can be freed too.
        free: names to fit: Body fields (m1..c4), a..e, ``"area"``, ``"v0"``.
        body: the fixed values of the other Body fields (Table 1 by default).
        init: start values of free names (default: ``body``/``shoe``/``v0`` values).
        v0: touchdown velocity (m/s, downward); 0.6 (section 2) if None.
        fit_v0: also fit v0 (same as adding ``"v0"`` to ``free``).
        area: contact-area factor A_c (2, section 2).
        starts, seed, max_iter: multi-start and iteration limit of :func:`wobblejax._fit.fit`.
        save_dt: the model's save grid (s); by default the data's own step if they are uniformly
            sampled from t = 0 (at most 1 ms), else 0.1 ms with linear interpolation to ``ts``.
        max_factor: a free parameter whose 95% interval spans more than this factor (high/low) is
            reported as not pinned down by the data.
        extra_fixed: overrides of fixed values (e.g. for a profile likelihood).
        progress: ``progress(k, n)`` before start k of n (:func:`wobblejax._fit.fit`).

    Returns:
        A :class:`BodyFit`.
    """
    ts, grf = _check_curve(ts, grf)
    shoe = Shoe.hard() if shoe is None else shoe
    body = Body() if body is None else body
    free = tuple(dict.fromkeys(tuple(free) + (("v0",) if fit_v0 else ())))
    if not free:
        raise ValueError("free must name at least one parameter")
    unknown = [n for n in free if n not in FITTABLE]
    if unknown:
        raise ValueError(f"unknown free parameter {unknown[0]!r} (fittable: {', '.join(FITTABLE)})")
    structural = check_structure(free)
    if v0 is not None and not (math.isfinite(v0) and v0 >= 0):
        raise ValueError(f"v0 must be finite and >= 0 m/s (downward at touchdown), got {v0:g}")
    base = to_columns(body, shoe, v0=0.6 if v0 is None else v0, area=area)
    for name, value in dict(extra_fixed or {}).items():
        if name not in base:
            raise ValueError(f"unknown fixed parameter {name!r}")
        base[name] = float(value)
    start = {n: float(base[n]) for n in free}
    for name, value in dict(init or {}).items():
        if name not in free:
            raise ValueError(f"init given for {name!r}, which is not free")
        start[name] = float(value)
    for name, value in start.items():
        if name in Shoe.FIELDS[1:2] + Shoe.FIELDS[3:] and not 0 < value < 4:
            raise ValueError(f"{name}: start value must be inside (0, 4), got {value!r}")
        if name not in ("b", "d", "e") and not value > 0:
            raise ValueError(f"{name}: start value must be > 0 {UNITS[name]}, got {value!r}")
    fixed = {n: v for n, v in base.items() if n not in free}
    transforms = {n: _INTERVALS.get(n, "log") for n in free}
    grid = _grid_for(ts, save_dt)
    data = {"ts": jnp.asarray(ts), "grf": jnp.asarray(grf), "grid": grid}
    result = _fit.fit(
        _grf_residuals,
        start,
        data,
        transforms=transforms,
        fixed=fixed,
        starts=starts,
        seed=seed,
        max_iter=max_iter,
        progress=progress,
    )
    values = dict(base)
    values.update(result.values)
    fitted_body = Body(**{n: values[n] for n in Body.FIELDS})
    fitted_shoe = Shoe(**{n: values[n] for n in Shoe.FIELDS})
    model = np.asarray(grf) + np.asarray(result.residuals)
    poorly, warnings = [], list(result.warnings)
    for n in result.names:
        lo, hi = result.ci95[n]
        if not result.identifiable[n]:
            poorly.append(n)
            continue
        factor = hi / lo if lo > 0 else math.inf
        if factor > max_factor:
            poorly.append(n)
            if not any(w.startswith(f"{n}:") for w in warnings):
                warnings.append(f"{n}: the data cannot pin it down (95% interval {lo:.4g} to {hi:.4g} "
                                f"{UNITS[n]}, a factor of {factor:.3g})")  # fmt: skip
    weakest = result.weakest_direction()
    combo = " ".join(
        f"{w:+.2f} log {n}" for n, w in sorted(weakest.items(), key=lambda kv: -abs(kv[1])) if abs(w) > 0.05
    )
    if poorly:
        warnings.append(f"weakest combination (Fisher eigenvalue {result.fisher_eigenvalues[0]:.3g}): {combo}")
    return BodyFit(
        values={n: result.values[n] for n in result.names},
        result=result,
        body=fitted_body,
        shoe=fitted_shoe,
        v0=values["v0"],
        area=values["area"],
        ts=ts,
        grf=grf,
        model_grf=model,
        structural=structural,
        poorly_determined=poorly,
        warnings=warnings,
    )


@dataclasses.dataclass(frozen=True)
class Profile:
    """A profile likelihood: the cost along one parameter, the other free ones refitted.

    Attributes:
        name: the profiled parameter; ``values`` its grid (SI units).
        cost: ``0.5 sum r^2`` of each refit (N^2).
        delta: ``2 (cost - cost_best) / s^2``, s the residual SD of the full fit: asymptotically
            chi-square with 1 degree of freedom, so ``delta <= 3.84`` is the 95% profile interval.
        ci95: the profile interval (NaN at a side where the profile does not cross 3.84 in the grid).
        others: per grid point, the refitted values of the other free names.
        best: the full fit.
    """

    name: str
    values: np.ndarray
    cost: np.ndarray
    delta: np.ndarray
    ci95: tuple[float, float]
    others: list[dict[str, float]]
    best: BodyFit

    THRESHOLD = 3.841458820694124  # chi-square(1) 95% quantile


def profile_likelihood(
    ts,
    grf,
    shoe: Shoe | None = None,
    name: str = "k1",
    values: Sequence[float] | None = None,
    *,
    free: Sequence[str] = DEFAULT_FREE,
    best: BodyFit | None = None,
    n: int = 9,
    span: float = 3.0,
    **kwargs,
) -> Profile:
    """Profile likelihood of ``name`` (one of ``free``): refit the other free names on a grid.

    Args:
        ts, grf, shoe, free, kwargs: as for :func:`fit_body` (``kwargs`` goes to every refit).
        name: the parameter to profile.
        values: its grid (SI units); by default ``n`` points spanning ``+- span`` Laplace standard
            deviations (in log space) about the best fit.
        best: the full fit, if already done.

    Returns:
        A :class:`Profile`.
    """
    free = tuple(free) + (("v0",) if kwargs.pop("fit_v0", False) else ())
    if name not in free:
        raise ValueError(f"profile parameter {name!r} must be one of the free names {free}")
    if best is None:
        best = fit_body(ts, grf, shoe, free=free, **kwargs)
    i = best.names.index(name)
    centre = best.values[name]
    if values is None:
        sd = float(np.sqrt(best.result.covariance_u[i, i]))
        sd = min(max(sd if np.isfinite(sd) else 1.0, 1e-3), 2.0)
        values = centre * np.exp(np.linspace(-span, span, n) * sd)
    values = np.asarray(values, float)
    others = tuple(f for f in free if f != name)
    kwargs = dict(kwargs)
    kwargs.pop("init", None)
    kwargs.setdefault("starts", 1)
    extra = dict(kwargs.pop("extra_fixed", None) or {})
    cost, refits = [], []
    for value in values:
        if others:
            fit = fit_body(ts, grf, shoe, free=others, init={o: best.values[o] for o in others},
                           extra_fixed={**extra, name: value}, **kwargs)  # fmt: skip
            cost.append(fit.result.cost)
            refits.append(dict(fit.values))
        else:
            fixed = {**to_columns(best.body, best.shoe, v0=best.v0, area=best.area), **extra, name: float(value)}
            data = {
                "ts": jnp.asarray(best.ts),
                "grf": jnp.asarray(best.grf),
                "grid": _grid_for(best.ts, kwargs.get("save_dt")),
            }
            r = np.asarray(_grf_residuals({k: jnp.asarray(v) for k, v in fixed.items()}, data))
            cost.append(0.5 * float(np.sum(r**2)))
            refits.append({})
    cost = np.asarray(cost)
    s2 = best.result.residual_sd**2
    delta = 2.0 * (cost - min(cost.min(), best.result.cost)) / max(s2, 1e-300)
    inside = delta <= Profile.THRESHOLD
    lo = hi = math.nan
    if inside.any():
        k_lo, k_hi = int(np.argmax(inside)), len(inside) - 1 - int(np.argmax(inside[::-1]))
        if k_lo > 0:
            lo = float(np.interp(Profile.THRESHOLD, [delta[k_lo], delta[k_lo - 1]], [values[k_lo], values[k_lo - 1]]))
        if k_hi < len(values) - 1:
            hi = float(np.interp(Profile.THRESHOLD, [delta[k_hi], delta[k_hi + 1]], [values[k_hi], values[k_hi + 1]]))
    return Profile(name, values, cost, delta, (lo, hi), refits, best)


def synthetic_grf(
    body: Body | None = None,
    shoe: Shoe | None = None,
    *,
    v0: float = 0.6,
    t1: float = 0.08,
    dt: float = 5e-4,
    area: float = 2.0,
    noise: float = 0.0,
    seed: int = 0,
):
    """A simulated GRF curve (s, N) sampled every ``dt`` from touchdown, optionally with Gaussian
    noise of SD ``noise`` times the curve's peak (e.g. 0.01 = 1%)."""
    body = Body() if body is None else body
    shoe = Shoe.hard() if shoe is None else shoe
    run = simulate(body, shoe, v0=v0, t1=t1, save_dt=dt, area=area)
    ts, f = np.asarray(run.ts), np.asarray(run.grf)
    if noise:
        f = f + noise * np.max(np.abs(f)) * np.random.default_rng(seed).standard_normal(f.size)
    return ts, f
