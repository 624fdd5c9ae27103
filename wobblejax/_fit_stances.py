"""Fit one runner to several measured stances at once: shared body and shoe, per-stance nuisances.

Every stance k is modelled by :func:`wobblejax.simulate` from touchdown (section 2) with the shared
Body and Shoe fields and its own touchdown velocity ``v0_k`` (m/s) and touchdown offset ``dt_k``
(s): the model's t = 0 is first contact, which precedes the measured threshold crossing by ``dt_k``
(at 300 Hz up to a few ms), so the residual of sample j is ``GRF_model(t_j + dt_k) - F_j``.

The window: by default each stance's touchdown to its measured active peak. The passive model
cannot take off (no push-off: section 2), so the fall to toe-off lies outside every fit, and the
result says so. ``window=0.1`` fits the first 100 ms of each stance instead.

Starts (a parallel multistart): ``screen`` candidate parameter sets, log-uniform about the start,
are simulated in vmapped chunks of :func:`wobblejax.simulate` on the fit's own grid (the batch path
``simulate_batch`` returns metrics, not curves) and ranked by the whole fitted curve: the pooled
squared residual over every stance's window, each stance at its best touchdown offset. Ranking by
the curve, not by the peaks: a candidate with the right peaks can miss the rise between them. The
best ``starts`` are polished by the fit loop :func:`wobblejax._fit.fit`; the best of them is the result.
The screen also records each candidate's impact peak (the first local maximum within 50 ms, as
:func:`wobblejax.metrics`, on the screen's grid) against the measured one, so that a result can say
what the best candidate meeting an impact-peak goal reaches (``StanceFit.screen_impact_error``).

The model is ``model=`` (``wobblejax.models``, Liu & Nigg 2000 by default): its body fields, the
contact law's a-e, ``area`` and its touchdown options are the fittable names. Liu & Nigg's touchdown
option, not fitted by default: ``"v_lower_ratio"`` in ``free`` fits the lower body's (m1, m2)
touchdown velocity as a shared multiple of each stance's ``v0_k``, the upper body (m3, m4) at
``v0_k``; the paper moves every mass at the same velocity (section 2) and varies the lower body's in
its Fig. 2c.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from typing import ClassVar

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

from . import _fit
from ._fit_body import check_structure
from ._metrics import IMPACT_WINDOW, metrics
from ._params import GRAVITY, Body, Shoe
from ._simulate import DEFAULT_ATOL, DEFAULT_MAX_STEPS, DEFAULT_RTOL, simulate, solve
from .models import DEFAULT, Model, get_model
from .models.liu_nigg_2000 import LOWER_RATIO as _LOWER

DEFAULT_FREE = ("m1", "k1", "c1", "k2", "c2", "a", "c")
SAVE_DT = 2.5e-4  # s: the screen's grid, linearly interpolated to the samples (the fit saves at them)
DT_RANGE = (-0.004, 0.012)  # s: first contact to the threshold crossing (< 0 where the linear
# interpolation between a sample before contact and one far above the threshold lands before contact)
V0_RANGE = (0.05, 4.0)  # m/s
SCREEN_MAX_STEPS = 1024  # a screened candidate needing more solver steps is dropped (Table 1: ~100 to 0.12 s);
# in a vmapped chunk the slowest member sets the pace of all of them
LOWER_RATIO = _LOWER.name  # Liu & Nigg's touchdown option: the lower body's touchdown velocity / v0_k
STOL = 1e-2  # the fit loop's stol: stop once a step is below 0.01 standard deviations (Fisher metric)
OUTSIDE_NOTE = ("the fall from the active peak to toe-off is outside the fit: the passive model has no "
                "push-off and cannot take off (section 2)")  # fmt: skip


#: Size classes of the fit's compiled programs, so that trials of other lengths reuse them (a study
#: compiles a model's fit once, not once a trial): the stances' samples are padded to a power of two (at
#: least ``MIN_SAMPLES_CLASS``), and the screen's solves end at a multiple of ``SCREEN_T1_CLASS`` (s). The
#: fit's own solves end at the data's exact ``t1``, an input of the program, not a constant of it.
MIN_SAMPLES_CLASS = 64
SCREEN_T1_CLASS = 0.025


@dataclasses.dataclass(frozen=True)
class StanceGrid:
    save_dt: float
    n_stances: int
    model: Model = DEFAULT


def _stance_data(ts, fs, model: Model):
    """The fit's data of stances with samples ``ts`` (s) and forces ``fs`` (N): padded to one length, a
    power of two (``MIN_SAMPLES_CLASS``; padding weighs 0), and ``t1``, the solves' end (s) past the last
    sample and the largest offset; returns ``(data, F, W)``, F and W the padded forces and weights as
    numpy arrays."""
    n_k, n_max = len(ts), max(len(t) for t in ts)
    n_pad = max(MIN_SAMPLES_CLASS, 1 << (n_max - 1).bit_length())
    T, F, W = np.zeros((n_k, n_pad)), np.zeros((n_k, n_pad)), np.zeros((n_k, n_pad))
    for k, (t, f) in enumerate(zip(ts, fs)):
        T[k, : len(t)], F[k, : len(t)], W[k, : len(t)] = t, f, 1.0
        T[k, len(t) :] = t[-1]
    t1 = float(np.ceil((T.max() + DT_RANGE[1]) / SAVE_DT + 2) * SAVE_DT)
    data = {"ts": jnp.asarray(T), "grf": jnp.asarray(F), "weight": jnp.asarray(W), "t1": jnp.asarray(t1),
            "grid": StanceGrid(save_dt=SAVE_DT, n_stances=n_k, model=model)}  # fmt: skip
    return data, F, W


def _screen_t1(data) -> float:
    """The screen's end (s): the data's ``t1`` rounded up to its size class (``SCREEN_T1_CLASS``)."""
    return float(np.ceil(float(data["t1"]) / SCREEN_T1_CLASS - 1e-9) * SCREEN_T1_CLASS)


def _fittable(model: Model) -> tuple[str, ...]:
    """The names ``fit_stances`` can fit for ``model``: its parameter space (body, a-e, area, touchdown
    options), ``v0`` excluded (it is per stance)."""
    return tuple(p.name for p in model.parameters())


def _touchdown(params, v0k, model: Model = DEFAULT) -> jax.Array:
    """A stance's touchdown state: the model's at ``v0_k`` (m/s, down), with the model's touchdown
    options that ``params`` holds (Liu & Nigg's ``v_lower_ratio``: m1 and m2 at ``v_lower_ratio * v0_k``)."""
    return model.touchdown_state(v0k, **{n: params[n] for n in model.touchdown_options if n in params})


def _stance_grf(params, v0k, dtk, ts, t1, model: Model = DEFAULT):
    """Model GRF (N) of one stance at its samples ``ts`` (s since the threshold crossing): the solve
    of :func:`wobblejax.simulate` (section 2) saved at exactly ``ts + dt_k`` (no interpolation; before
    first contact the force is 0)."""
    body = model.make_body(params)
    shoe = model.make_shoe(params)
    area = jnp.asarray(params["area"], jnp.float64)
    tols = jnp.asarray(DEFAULT_RTOL, jnp.float64), jnp.asarray(DEFAULT_ATOL, jnp.float64)
    run = solve(body, shoe, _touchdown(params, v0k, model), area, jnp.asarray(t1, jnp.float64), *tols,
                 n_save=ts.shape[0], max_steps=DEFAULT_MAX_STEPS, adjoint=diffrax.ForwardMode(),
                 ts=jnp.maximum(ts + dtk, 0.0), model=model)  # fmt: skip
    return run.grf


def _per_stance(params, n_stances: int):
    return (jnp.stack([params[f"v0_{k + 1}"] for k in range(n_stances)]),
            jnp.stack([params[f"dt_{k + 1}"] for k in range(n_stances)]))  # fmt: skip


def _model(params, data):
    """Model GRF (N) of every stance at its samples, (K, N) (``_stance_grf`` of each)."""
    grid = data["grid"]
    v0, dt = _per_stance(params, grid.n_stances)
    return jax.vmap(lambda v0k, dtk, ts: _stance_grf(params, v0k, dtk, ts, data["t1"], grid.model))(v0, dt, data["ts"])


def _residuals(params, data):
    """Weighted GRF residuals (N) of every stance, flattened (K * N,); padding weighs 0."""
    return jnp.ravel(data["weight"] * (_model(params, data) - data["grf"]))


def _jacobian(params, data, names):
    """The residuals and their Jacobian (K * N, len(names)) in physical units, block by block: stance
    k's rows depend on the shared parameters and on its own v0_k and dt_k only, so each stance's solve
    carries S + 2 tangents (S shared free parameters) instead of S + 2K (forward mode over every
    parameter): for K = 81 stances and S = 7, 9 instead of 169."""
    grid = data["grid"]
    n_k = grid.n_stances
    shared = [n for n in names if not (n.startswith("v0_") or n.startswith("dt_"))]
    v0, dt = _per_stance(params, n_k)

    def one(v0k, dtk, ts, grf, weight):
        def residual(values, v0k, dtk):
            return weight * (_stance_grf({**params, **dict(zip(shared, values))}, v0k, dtk, ts, data["t1"], grid.model)
                             - grf)  # fmt: skip

        values = jnp.stack([params[n] for n in shared]) if shared else jnp.zeros(0)
        r = residual(values, v0k, dtk)
        j_shared, j_v0, j_dt = jax.jacfwd(residual, argnums=(0, 1, 2))(values, v0k, dtk)
        return r, j_shared, j_v0, j_dt

    r, j_shared, j_v0, j_dt = jax.vmap(one)(v0, dt, data["ts"], data["grf"], data["weight"])  # (K, N), (K, N, S) ...
    own = jnp.eye(n_k)[:, None, :]  # stance k's rows, column k
    columns = {n: j_shared[..., i] for i, n in enumerate(shared)}
    per_v0, per_dt = j_v0[..., None] * own, j_dt[..., None] * own  # (K, N, K)
    columns.update({f"v0_{k + 1}": per_v0[..., k] for k in range(n_k)})
    columns.update({f"dt_{k + 1}": per_dt[..., k] for k in range(n_k)})
    return jnp.ravel(r), jnp.stack([jnp.ravel(columns[n]) for n in names], axis=1)


@dataclasses.dataclass(frozen=True)
class StanceFit:
    """A multi-stance body fit.

    Attributes:
        values: the fitted shared parameters (SI); ``v0`` and ``dt`` per stance (m/s, s).
        result: the :class:`wobblejax._fit.FitResult` (intervals, correlations, Fisher ...).
        body, shoe, area: the fitted model's parameters (``body``: the model's body record).
        stances_used: indices (0-based) of the stances fitted.
        ts, grf, model: per stance, the fitted samples (s since threshold touchdown, N) and the model.
        r2, r2_per_stance, rmse_N, rmse_BW: goodness of fit over the window (pooled and per stance).
        impact: measured vs model impact peak (N) and time (ms since first contact), means over stances.
        screened, screen_r2: candidates screened, and the pooled R^2 of each over the window (each
            stance at its best touchdown offset, the shared v0), best first.
        screen_r2_worst: each screened candidate's R^2 on its worst stance (same order).
        screen_impact_error: (screened, 2), each candidate's impact peak against the measured
            stances' mean, model minus measured: relative peak error and time error (s, each stance
            at the candidate's best offset); NaN where the candidate has no impact peak (same order).
        screen_values, screen_dt: each screened candidate's free values and its v0 ({name: (screened,)};
            every stance at that v0) and its best touchdown offset per stance (screened, K; s), same order.
        notes: what lies outside the fit, structural notes.
        model_spec: the model fitted (a ``wobblejax.models.Model``; ``model`` is its curves).
        at_bound: ``{name: "lower" | "upper"}``, the shared parameters the fit held at a bound of their
            transform (``FitResult.at_bound``: a damping run to 0, say); the per-stance nuisances at a
            bound of ``V0_RANGE``/``DT_RANGE`` are named in ``notes``.

    Class attributes: ``DEFAULT_FREE`` (the shared parameters fitted by default), ``V0_RANGE``
    (m/s) and ``DT_RANGE`` (s: first contact to the threshold crossing), the bounds of each
    stance's nuisance parameters.
    """

    DEFAULT_FREE: ClassVar[tuple[str, ...]] = DEFAULT_FREE
    V0_RANGE: ClassVar[tuple[float, float]] = V0_RANGE
    DT_RANGE: ClassVar[tuple[float, float]] = DT_RANGE

    values: dict[str, float]
    v0: np.ndarray
    dt: np.ndarray
    result: _fit.FitResult
    body: Body
    shoe: Shoe
    area: float
    stances_used: list[int]
    ts: list[np.ndarray]
    grf: list[np.ndarray]
    model: list[np.ndarray]
    r2: float
    r2_per_stance: np.ndarray
    rmse_N: float
    rmse_BW: float
    impact: dict
    screened: int
    screen_r2: np.ndarray
    screen_r2_worst: np.ndarray
    screen_impact_error: np.ndarray
    screen_values: dict[str, np.ndarray]
    screen_dt: np.ndarray
    notes: list[str]
    poorly_determined: list[str]
    model_spec: Model = DEFAULT
    at_bound: dict[str, str] = dataclasses.field(default_factory=dict)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.values)

    @property
    def ci95(self) -> dict[str, tuple[float, float]]:
        return {n: self.result.ci95[n] for n in self.values}

    def touchdown_state(self, k: int) -> np.ndarray:
        """Stance k's fitted touchdown state (the model's): for Liu & Nigg (8,), x = 0, every mass at
        ``v0[k]`` (m/s), or m1 and m2 at ``v_lower_ratio * v0[k]`` where that option was fitted.
        ``simulate(body, shoe, y0=fit.touchdown_state(k), area=fit.area, model=fit.model_spec)`` runs the
        fitted model of stance k."""
        return np.asarray(_touchdown(self.values, self.v0[k], self.model_spec))

    def to_dict(self) -> dict:
        r = self.result
        return {
            **self.values,
            "ci95": {n: list(r.ci95[n]) for n in self.values},
            "units": {n: self.model_spec.units().get(n, "") for n in self.values},
            "r2": self.r2,
            "r2_per_stance": self.r2_per_stance.tolist(),
            "rmse_N": self.rmse_N,
            "rmse_BW": self.rmse_BW,
            "impact": self.impact,
            "stances_used": [k + 1 for k in self.stances_used],
            "nuisance": {"v0_m_s": self.v0.tolist(), "touchdown_offset_s": self.dt.tolist()},
            "poorly_determined": list(self.poorly_determined),
            "converged": r.converged,
            "reason": r.reason,
            "at_bound": dict(self.at_bound),
            "iterations": r.iterations,
            "n_obs": r.n_obs,
            "screened": self.screened,
            "screen_best_r2": float(self.screen_r2[0]) if self.screen_r2.size else None,
            "wall_time_s": r.wall_time_s,
            "fixed": {k: v for k, v in r.fixed.items()},
            "notes": list(self.notes),
        }


def _draw(base, free, n, seed, spread, v0_guess):
    """n candidates, log-uniform within a factor exp(+-spread) of ``base`` (exponents clipped to [0.2, 3.5]),
    and a touchdown velocity each (m/s, within a factor 2 of ``v0_guess``)."""
    rng = np.random.default_rng(seed)
    cand = {name: base[name] * np.exp(rng.uniform(-spread, spread, n)) for name in free}
    for name in ("b", "d", "e"):
        if name in cand:
            cand[name] = np.clip(cand[name], 0.2, 3.5)
    return cand, v0_guess * np.exp(rng.uniform(-0.7, 0.7, n))


def _grid_impact(ts, grf):
    """The impact peak of a GRF on a grid (N, s): its first local maximum within ``IMPACT_WINDOW``
    of contact (the definition of :func:`wobblejax.metrics`, not refined between samples); NaN if none."""
    inner = (grf[1:-1] > grf[:-2]) & (grf[1:-1] >= grf[2:]) & (ts[1:-1] <= IMPACT_WINDOW)
    first = jnp.argmax(inner) + 1
    has = inner.any()
    return jnp.where(has, grf[first], jnp.nan), jnp.where(has, ts[first], jnp.nan)


@functools.partial(jax.jit, static_argnames=("t1", "model"))
def _screen_chunk(values, data, offsets, *, t1, model: Model = DEFAULT):
    """Each candidate's GRF on the fit's save grid (one vmapped :func:`wobblejax.simulate`, failures NaN),
    scored against every stance: the squared residual (N^2) over the window at each touchdown offset
    of ``offsets`` (s). Returns the best offset's sum per stance (n, K), that offset (n, K) and the
    candidate's impact peak and time (:func:`_grid_impact`, (n,) each)."""

    def one(v):
        body = model.make_body(v)
        shoe = model.make_shoe(v)
        run = simulate(body, shoe, y0=_touchdown(v, v["v0"], model), area=v["area"], t1=t1, save_dt=SAVE_DT,
                       rtol=1e-6, max_steps=SCREEN_MAX_STEPS, throw=False, model=model)  # fmt: skip

        def at(dt):
            model = jnp.interp(data["ts"] + dt, run.ts, run.grf)
            return jnp.sum(data["weight"] * (model - data["grf"]) ** 2, axis=1)  # (K,)

        sse = jax.vmap(at)(offsets)  # (n_offsets, K)
        sse = jnp.where(jnp.isfinite(sse), sse, jnp.inf)
        best = jnp.argmin(sse, axis=0)
        return (jnp.min(sse, axis=0), offsets[best], *_grid_impact(run.ts, run.grf))

    return jax.vmap(one)(values)


def _screen(base, free, data, n, seed, spread, v0_guess, chunk=256):
    """Draw n candidates (:func:`_draw`), simulate them in batches of ``chunk`` and rank them by the
    whole fitted curve: the pooled sum of squared residuals over every stance's window, each stance at
    its best touchdown offset (1 ms grid over ``DT_RANGE``). Returns ``(values, v0, dt_per_stance, sse)``
    tuples, best first, and in the same order each candidate's sums per stance (n, K), impact peak (N),
    impact time (s since first contact), best offset per stance (n, K) and values ({name: (n,)}, v0 too)."""
    cand, v0 = _draw(base, free, n, seed, spread, v0_guess)
    values = {k: np.full(n, v) for k, v in base.items()}
    values.update(cand)
    values["v0"] = v0
    offsets = jnp.arange(DT_RANGE[0], DT_RANGE[1] + 1e-9, 1e-3)
    arrays = {k: data[k] for k in ("ts", "grf", "weight")}
    size = min(chunk, n)
    parts = []
    for start in range(0, n, size):
        idx = np.minimum(np.arange(start, start + size), n - 1)  # the last chunk padded: one compile
        part = {k: jnp.asarray(v[idx]) for k, v in values.items()}
        take = min(size, n - start)
        chunk = _screen_chunk(part, arrays, offsets, t1=_screen_t1(data), model=data["grid"].model)
        parts.append([np.asarray(out)[:take] for out in chunk])
    sse, dts, peak, peak_t = (np.concatenate(column) for column in zip(*parts))
    total = sse.sum(axis=1)
    order = np.argsort(total)
    ranked = [({name: float(cand[name][i]) for name in free}, float(v0[i]), dts[i], float(total[i])) for i in order]
    candidates = {name: cand[name][order] for name in free}
    candidates["v0"] = v0[order]
    return ranked, sse[order], peak[order], peak_t[order], dts[order], candidates


def fit_stances(
    stances,
    *,
    body: Body | None = None,
    shoe: Shoe | None = None,
    mass: float | None = None,
    free: Sequence[str] | None = None,
    which="all",
    window="active",
    area: float | None = None,
    v0: float = 1.0,
    screen: int = 2048,
    starts: int = 3,
    spread: float = 2.3,
    seed: int = 0,
    max_iter: int = 60,
    max_factor: float = 2.0,
    samples: str = "raw",
    progress=None,
    model: Model | str | None = None,
) -> StanceFit:
    """Fit shared Body/Shoe fields to several stances (see the module docstring).

    Args:
        stances: a :class:`wobblejax.Stances` (from :func:`wobblejax.stances`).
        body: the fixed values of the Body (default: Table 1 scaled to ``mass``, else to the stances'
            mass, else Table 1; for another model its body record, default ``model.body_for_mass``);
            ``shoe``: the model's ``default_shoe`` (Liu & Nigg: Table 2's hard shoe); ``area``: its
            ``default_area`` (2).
        model: the model fitted (``wobblejax.models``); default Liu & Nigg (2000).
        mass: body mass (kg) for the scaling and the BW units (default: the stances' mass, else
            body weight from whole strides).
        free: shared names to fit (the model's body fields, its contact-law fields, area, or its touchdown
            options: Liu & Nigg's ``"v_lower_ratio"``, see the module docstring); default the model's
            (``Model.free_default``; Liu & Nigg: ``DEFAULT_FREE``).
        which: ``"all"``, a count (spread evenly over the trial) or a list of 0-based indices.
        window: ``"active"`` (each stance's touchdown to its active peak) or an end time (s).
        v0: the touchdown velocity the screen is centred on (m/s).
        screen: candidates simulated (in vmapped chunks) and ranked by the whole curve over the window
            (0: no screen, start from ``body``/``shoe``).
        starts: how many of the best candidates the fit loop polishes.
        spread: the screen's range, a factor ``exp(+-spread)`` about the start of each free name
            (default 2.3: a factor 10 either side).
        max_iter, max_factor: the fit loop's iteration limit; the interval factor above which a
            parameter is reported as poorly determined.
        samples: ``"raw"`` (default: the measured samples; the least squares averages their noise) or
            ``"filtered"`` (the force after the stances' low-pass). The measured impact peak the result
            compares with is the filtered stances' either way (``Stances.metric``).
        progress: ``progress(k, n)`` before the fit loop's start k of n (:func:`wobblejax._fit.fit`).
    """
    model = DEFAULT if model is None else get_model(model)
    free = tuple(dict.fromkeys(model.free_default() if free is None else free))
    area = model.default_area if area is None else area
    fittable = _fittable(model)
    unknown = [n for n in free if n not in fittable]
    if unknown:
        options = [n for n in fittable if n in model.touchdown_options]
        plain = [n for n in fittable if n not in model.touchdown_options]
        raise ValueError(f"unknown free parameter {unknown[0]!r} (fittable: {', '.join(plain)}"
                         + (f"; the touchdown option {', '.join(options)})" if options else ")"))  # fmt: skip
    notes = [OUTSIDE_NOTE] + (check_structure(free) if model == DEFAULT else [])
    if mass is None:
        mass = stances.mass if stances.mass is not None else stances.body_weight_N / GRAVITY
        if not math.isfinite(mass) and body is not None:
            mass = float(body.total_mass)
    if not (mass and math.isfinite(mass) and mass > 0):
        raise ValueError("give the body mass (kg)")
    body = model.body_for_mass(mass) if body is None else body
    shoe = model.default_shoe() if shoe is None else shoe
    picks = stances.select(which)
    ts, fs = stances.windows(picks, window, samples=samples)
    n_k = len(picks)
    data, F, W = _stance_data(ts, fs, model)
    base = model.columns(body, shoe, v0=v0, area=area)
    for name, option in model.touchdown_options.items():
        if name in free:
            base[name] = option.default  # its start: the plain touchdown (Liu & Nigg: every mass at v0)
    start_sets = [({n: base[n] for n in free}, v0, np.full(n_k, 0.002), math.nan)]
    screen_r2 = screen_r2_worst = np.array([])
    screen_impact_error, screen_dt, screen_values = np.zeros((0, 2)), np.zeros((0, n_k)), {}
    if screen:
        ranked, sse_k, peak, peak_t, screen_dt, screen_values = _screen(base, free, data, int(screen), seed, spread, v0)
        pooled = F[W > 0]
        screen_r2 = 1 - np.array([r[3] for r in ranked]) / float(np.sum((pooled - pooled.mean()) ** 2))
        screen_r2_worst = np.min(1 - sse_k / np.array([np.sum((f - f.mean()) ** 2) for f in fs]), axis=1)
        screen_impact_error = _screen_impact_errors(stances, picks, peak, peak_t, screen_dt)
        start_sets = ranked[: max(int(starts), 1)]
    transforms = {n: {"b": "interval:0:4", "d": "interval:0:4", "e": "interval:0:4"}.get(n, "log") for n in free}
    for k in range(n_k):
        transforms[f"v0_{k + 1}"] = f"interval:{V0_RANGE[0]}:{V0_RANGE[1]}"
        transforms[f"dt_{k + 1}"] = f"interval:{DT_RANGE[0]}:{DT_RANGE[1]}"
    inits = []
    lo, hi = DT_RANGE[0] + 1e-4, DT_RANGE[1] - 1e-4  # strictly inside the interval transform
    for values, v0k, dtk, _ in start_sets:
        init = dict(values)
        init.update({f"v0_{k + 1}": v0k for k in range(n_k)})
        init.update({f"dt_{k + 1}": float(np.clip(dtk[k], lo, hi)) for k in range(n_k)})
        inits.append(init)
    fixed = {n: v for n, v in base.items() if n not in free and n != "v0"}
    result = _fit.fit(_residuals, inits[0], data, transforms=transforms, fixed=fixed, starts=inits, seed=seed,
                      max_iter=max_iter, n_obs=int(W.sum()), progress=progress, jacobian=_jacobian,
                      stol=STOL)  # fmt: skip
    values = dict(base)
    values.update({n: result.values[n] for n in free})
    fitted_body = model.make_body(values)
    fitted_shoe = model.make_shoe(values)
    v0s = np.array([result.values[f"v0_{k + 1}"] for k in range(n_k)])
    dts = np.array([result.values[f"dt_{k + 1}"] for k in range(n_k)])
    model_all = np.asarray(result.residuals).reshape(F.shape) + F  # residual = model - measured where W = 1
    curves = [model_all[k, : len(t)] for k, t in enumerate(ts)]
    pooled_f, pooled_m = np.concatenate(fs), np.concatenate(curves)
    ss_res = float(np.sum((pooled_m - pooled_f) ** 2))
    r2 = 1 - ss_res / float(np.sum((pooled_f - pooled_f.mean()) ** 2))
    r2_k = np.array([1 - np.sum((m - f) ** 2) / np.sum((f - f.mean()) ** 2) for m, f in zip(curves, fs)])
    rmse = math.sqrt(ss_res / pooled_f.size)
    impact = _impact_errors(stances, picks, fitted_body, fitted_shoe, area, [_touchdown(values, v, model) for v in v0s],
                            dts, model)  # fmt: skip
    at_bound = {n: side for n, side in result.at_bound.items() if n in free}
    nuisances = [n for n in result.at_bound if n not in free]
    if nuisances:
        notes = notes + [f"per-stance nuisances held at a bound of their range (v0 {V0_RANGE} m/s, touchdown offset "
                         f"{DT_RANGE} s): {', '.join(f'{n} ({result.at_bound[n]})' for n in nuisances)}"]  # fmt: skip
    poorly = []
    for n in free:
        lo, hi = result.ci95[n]
        if not result.identifiable[n] or not (lo > 0 and hi / lo <= max_factor):
            poorly.append(n)
    return StanceFit(
        values={n: result.values[n] for n in free}, v0=v0s, dt=dts, result=result, body=fitted_body,
        shoe=fitted_shoe, area=area, stances_used=picks, ts=ts, grf=fs, model=curves, r2=r2, r2_per_stance=r2_k,
        rmse_N=rmse, rmse_BW=rmse / (mass * GRAVITY), impact=impact, screened=int(screen), screen_r2=screen_r2,
        screen_r2_worst=screen_r2_worst, screen_impact_error=screen_impact_error, screen_values=screen_values,
        screen_dt=screen_dt, notes=notes, poorly_determined=poorly, model_spec=model, at_bound=at_bound,
    )  # fmt: skip


def _screen_impact_errors(stances, picks, peak, peak_t, dts) -> np.ndarray:
    """(n, 2): each screened candidate's impact peak (N) and time (s since first contact) against
    the mean of the measured stances' (each at the candidate's best offset ``dts`` (n, K)): relative
    peak error and time error (s); NaN where either has no impact peak."""
    measured_f = stances.metric("impact_peak_N")[picks]
    seen = np.isfinite(measured_f)
    if not seen.any():
        return np.full((len(peak), 2), np.nan)
    measured_t = np.mean(stances.metric("impact_time_s")[picks][seen] + dts[:, seen], axis=1)
    return np.stack([peak / np.mean(measured_f[seen]) - 1, peak_t - measured_t], axis=1)


def _impact_errors(stances, picks, body, shoe, area, states, dts, model: Model = DEFAULT) -> dict:
    """Measured vs model impact peak (N) and time (s since first contact), means over the stances;
    ``states`` are the stances' touchdown states (:func:`_touchdown`)."""

    measured_f = stances.metric("impact_peak_N")[picks]
    measured_t = stances.metric("impact_time_s")[picks] + dts
    model_f, model_t = [], []
    for y0 in states:
        # throw=False: a fit that ran a damper to a bound can be too stiff to integrate to 0.25 s; such a
        # stance's model peak is then NaN (counted as not having one), not an exception after the fit
        m = metrics(simulate(body, shoe, y0=y0, area=area, t1=0.25, model=model, throw=False))
        model_f.append(float(m.impact_peak))
        model_t.append(float(m.impact_time))
    # A runner without an impact peak (a forefoot strike, a filtered trace) has None measured.
    seen = np.isfinite(measured_f)
    mf = float(np.mean(measured_f[seen])) if seen.any() else None
    mt = float(np.mean(measured_t[seen])) if seen.any() else None
    ff, ft = np.asarray(model_f), np.asarray(model_t)
    has = np.isfinite(ff)
    both = has.any() and mf is not None
    return {
        "measured_peak_N": mf, "measured_time_s": mt,
        "model_peak_N": float(np.mean(ff[has])) if has.any() else None,
        "model_time_s": float(np.mean(ft[has])) if has.any() else None,
        "model_has_impact_peak": int(has.sum()),
        "peak_error_rel": float(np.mean(ff[has]) / mf - 1) if both else None,
        "time_error_s": float(np.mean(ft[has]) - mt) if both else None,
    }  # fmt: skip


@dataclasses.dataclass(frozen=True)
class HeldOut:
    """A stance fit scored on stances it did not see (:func:`score_heldout`).

    Attributes:
        stances_used: the held-out stances (0-based indices).
        ts, grf, model: per stance, its samples in the window (s since the threshold crossing), the
            measured force and the model's (N).
        r2, r2_per_stance: pooled and per-stance R^2 over the window.
        v0, dt: each held-out stance's fitted touchdown velocity (m/s) and touchdown offset (s).
        converged, reason: the fit loop's stop on the held-out stances' own nuisances.
    """

    stances_used: list[int]
    ts: list[np.ndarray]
    grf: list[np.ndarray]
    model: list[np.ndarray]
    r2: float
    r2_per_stance: np.ndarray
    v0: np.ndarray
    dt: np.ndarray
    converged: bool
    reason: str


def score_heldout(fit: StanceFit, stances, which, *, window="active", samples: str = "raw",
                  max_iter: int = 100) -> HeldOut:
    """Score ``fit`` on the stances ``which`` of ``stances`` that it did not see: its shared parameters
    (body, shoe, area and any touchdown option it fitted) held at the fitted values, each held-out
    stance's own touchdown velocity ``v0_k`` and offset ``dt_k`` fitted (within ``V0_RANGE`` and
    ``DT_RANGE``, from the fitted stances' medians), by the residuals of :func:`fit_stances` over the
    same ``window`` and ``samples`` (give the fit's own). The held-out problem is small (2 nuisances a
    stance, each touching only its own rows), so ``max_iter`` is generous: the score means something
    only where that refit converged (``HeldOut.converged``)."""
    model = fit.model_spec
    picks = stances.select(which)
    ts, fs = stances.windows(picks, window, samples=samples)
    n_k = len(picks)
    data, F, W = _stance_data(ts, fs, model)
    fixed = model.columns(fit.body, fit.shoe, area=fit.area)
    fixed.update(fit.values)  # the shared parameters fitted, touchdown options included
    lo, hi = DT_RANGE[0] + 1e-4, DT_RANGE[1] - 1e-4
    v0, dt = float(np.median(fit.v0)), float(np.clip(np.median(fit.dt), lo, hi))
    init = {**{f"v0_{k + 1}": v0 for k in range(n_k)}, **{f"dt_{k + 1}": dt for k in range(n_k)}}
    transforms = {**{f"v0_{k + 1}": f"interval:{V0_RANGE[0]}:{V0_RANGE[1]}" for k in range(n_k)},
                  **{f"dt_{k + 1}": f"interval:{DT_RANGE[0]}:{DT_RANGE[1]}" for k in range(n_k)}}  # fmt: skip
    result = _fit.fit(_residuals, init, data, transforms=transforms, fixed=fixed, starts=[init], max_iter=max_iter,
                      n_obs=int(W.sum()), jacobian=_jacobian)  # fmt: skip
    model_all = np.asarray(result.residuals).reshape(F.shape) + F
    curves = [model_all[k, : len(t)] for k, t in enumerate(ts)]
    pooled_f, pooled_m = np.concatenate(fs), np.concatenate(curves)
    r2 = 1 - float(np.sum((pooled_m - pooled_f) ** 2)) / float(np.sum((pooled_f - pooled_f.mean()) ** 2))
    r2_k = np.array([1 - np.sum((m - f) ** 2) / np.sum((f - f.mean()) ** 2) for m, f in zip(curves, fs)])
    return HeldOut(stances_used=picks, ts=ts, grf=fs, model=curves, r2=r2, r2_per_stance=r2_k,
                   v0=np.array([result.values[f"v0_{k + 1}"] for k in range(n_k)]),
                   dt=np.array([result.values[f"dt_{k + 1}"] for k in range(n_k)]),
                   converged=bool(result.converged), reason=str(result.reason))  # fmt: skip
