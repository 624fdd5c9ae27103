"""Helper of notebooks/published_figures.ipynb: the paper's reported figures as fit targets.

Which change to Table 1 (and to the touchdown velocity v0) makes the model reproduce what section 3
reports? Every reported number becomes a weighted residual ``(model - paper) / sigma``; a penalty
``log(theta / theta_table1) / tau`` per free parameter keeps the change small; the generic fit loop
(:func:`wobblejax.fit`, Levenberg-Marquardt in log coordinates) minimises the sum of squares.
k4 and k5 enter only as k4 + k5 (section 2), so k5 stays at 18 kN/m and k4 carries the sum.
"""

from __future__ import annotations

import dataclasses

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

import wobblejax as wj

FREE = ("m1", "m2", "m3", "m4", "k1", "k2", "k3", "k4", "c1", "c2", "c4", "v0")
TABLE1 = {**{n: float(getattr(wj.Body(), n)) for n in wj.Body.FIELDS}, "v0": 0.6}

SHORT_T1, SHORT_DT = 0.06, 2e-4  # s: the impact peak lies in the first 50 ms (section 1)
LONG_T1, LONG_DT = 0.6, 1e-3  # s: long enough for a 380 ms contact, if the model takes off

#: Sweeps of section 2 (hard shoe) whose impact-peak increments section 3 reports.
FAMILIES = {
    "v0": [0.2, 0.4, 0.6, 0.8, 1.0],
    "m1": [2.15, 4.15, 6.15, 8.15, 10.15],
    "m2": [2.0, 4.0, 6.0, 8.0, 10.0],
    "r_lm": [0.22, 0.52, 1.03, 2.04, 5.08],
    "m3": [6.58, 9.58, 12.58, 15.58, 18.58],
    "m4": [38.34, 44.34, 50.34, 56.34, 62.34],
    "r_um": [0.12, 0.25, 0.42, 0.64],
}


@dataclasses.dataclass(frozen=True)
class Target:
    key: str
    what: str
    paper: str
    value: float  # the paper's number (or the bound, for inequalities)
    sigma: float  # the tolerance its wording allows; |model - paper| <= 2 sigma counts as met
    kind: str = "equal"  # "equal", "at_least" (model >= value), "at_most"
    group: str = "fig2a"


TARGETS = (
    Target("peak", "impact peak, hard shoe (N)", "1353 N", 1353.0, 15.0),
    Target("time", "time to the impact peak (ms)", "about 23 ms", 23.0, 1.0),
    Target("hard_minus_soft", "hard minus soft impact peak (N)", "hard > soft", 10.0, 5.0, "at_least"),
    Target("mass", "total body mass (kg)", "75 kg", 75.0, 0.5, group="mass"),
    Target("v0_inc", "v0 sweep: largest increment (N)", "up to 222 N", 222.0, 10.0, group="sweeps"),
    Target("m1_min", "m1 sweep: smallest increment (N)", "161 N", 161.0, 5.0, group="sweeps"),
    Target("m1_max", "m1 sweep: largest increment (N)", "172 N", 172.0, 5.0, group="sweeps"),
    Target("m2_inc", "m2 sweep: largest increment (N)", "up to 86 N", 86.0, 5.0, group="sweeps"),
    Target("rlm_inc", "r_lm sweep: largest increment (N)", "up to 126 N", 126.0, 5.0, group="sweeps"),
    Target("m3_inc", "m3 sweep: largest increment (N)", "up to 5 N", 5.0, 2.0, group="sweeps"),
    Target("m4_inc", "m4 sweep: largest |increment| (N)", "no effect", 0.0, 1.0, group="sweeps"),
    Target("rum_inc", "r_um sweep: largest |increment| (N)", "up to 8 N", 8.0, 2.0, group="sweeps"),
    Target("f_350", "GRF at 350 ms, still in contact (N)", "contact ~380 ms", 100.0, 50.0, "at_least", "contact"),
    Target("f_380", "GRF at 380 ms, off the ground (N)", "contact ~380 ms", 0.0, 10.0, "at_most", "contact"),
)
KEYS = tuple(t.key for t in TARGETS)


@dataclasses.dataclass(frozen=True)
class Config:
    """Static (hashable) choice of which simulations the features need."""

    families: bool = True
    long: bool = True


def _body(p, n=None, **changes):
    values = {n_: p.get(n_, TABLE1[n_]) for n_ in wj.Body.FIELDS}
    values.update(changes)
    if n is not None:
        values = {k: jnp.broadcast_to(jnp.asarray(v, jnp.float64), (n,)) for k, v in values.items()}
    return wj.Body(**values)


def _simulate(body, shoe, v0, t1, dt):
    return wj.simulate(body, shoe, v0=v0, t1=t1, save_dt=dt, throw=False, adjoint=diffrax.ForwardMode())


def _family_peaks(p, name, shoe):
    values = jnp.asarray(FAMILIES[name])
    n = values.shape[0]
    v0 = jnp.broadcast_to(p["v0"], (n,))
    if name == "v0":
        body, v0 = _body(p, n), values
    elif name == "r_lm":
        lower = p["m1"] + p["m2"]
        body = _body(p, n, m1=lower * values / (1 + values), m2=lower / (1 + values))
    elif name == "r_um":
        upper = p["m3"] + p["m4"]
        body = _body(p, n, m3=upper * values / (1 + values), m4=upper / (1 + values))
    else:
        body = _body(p, n, **{name: values})
    runs = jax.vmap(lambda b, v: _simulate(b, shoe, v, SHORT_T1, SHORT_DT))(body, v0)
    return wj.metrics(runs).impact_peak


def features(p, config: Config = Config()) -> dict[str, jax.Array]:
    """The model's value of each target (same units as the paper's) for parameters ``p``."""
    hard, soft = wj.Shoe.hard(), wj.Shoe.soft()
    body = _body(p)
    m_hard = wj.metrics(_simulate(body, hard, p["v0"], SHORT_T1, SHORT_DT))
    m_soft = wj.metrics(_simulate(body, soft, p["v0"], SHORT_T1, SHORT_DT))
    out = {
        "peak": m_hard.impact_peak,
        "time": 1e3 * m_hard.impact_time,
        "hard_minus_soft": m_hard.impact_peak - m_soft.impact_peak,
        "mass": body.total_mass,
    }
    nan = jnp.asarray(jnp.nan)
    if config.families:
        inc = {k: jnp.diff(_family_peaks(p, k, hard)) for k in FAMILIES}
        out.update(
            v0_inc=jnp.max(inc["v0"]), m1_min=jnp.min(inc["m1"]), m1_max=jnp.max(inc["m1"]),
            m2_inc=jnp.max(inc["m2"]), rlm_inc=jnp.max(inc["r_lm"]), m3_inc=jnp.max(inc["m3"]),
            m4_inc=jnp.max(jnp.abs(inc["m4"])), rum_inc=jnp.max(jnp.abs(inc["r_um"])),
        )  # fmt: skip
    else:
        out.update({k: nan for k in KEYS[4:12]})
    if config.long:
        run = _simulate(body, hard, p["v0"], LONG_T1, LONG_DT)
        out.update(f_350=run.grf[int(round(0.35 / LONG_DT))], f_380=run.grf[int(round(0.38 / LONG_DT))])
    else:
        out.update(f_350=nan, f_380=nan)
    return out


def target_residuals(feats, weights):
    """(model - paper) / sigma per target; inequalities only when violated; 0 where weight is 0."""
    rows = []
    for i, t in enumerate(TARGETS):
        r = (feats[t.key] - t.value) / t.sigma
        if t.kind == "at_least":
            r = jnp.minimum(r, 0.0)
        elif t.kind == "at_most":
            r = jnp.maximum(r, 0.0)
        rows.append(jnp.where(weights[i] > 0, weights[i] * r, 0.0))
    return jnp.stack(rows)


def residuals(params, data):
    """Targets, then the penalty log(theta / Table 1) / tau for each free parameter."""
    feats = features(params, data["config"])
    targets = target_residuals(feats, data["weights"])
    logs = jnp.stack([jnp.log(params[n] / TABLE1[n]) for n in FREE])
    return jnp.concatenate([targets, logs / data["tau"]])


_features_jit = jax.jit(features, static_argnums=1)


def evaluate(p, config: Config = Config()) -> dict[str, float]:
    p = {n: jnp.asarray(float(p.get(n, TABLE1[n]))) for n in FREE}
    return {k: float(v) for k, v in _features_jit(p, config).items()}


def met(key: str, value: float) -> bool:
    t = TARGETS[KEYS.index(key)]
    if not np.isfinite(value):
        return False
    if t.kind == "at_least":  # one-sided bounds: at most one sigma short
        return value >= t.value - t.sigma
    if t.kind == "at_most":
        return value <= t.value + t.sigma
    return abs(value - t.value) <= 2 * t.sigma


def contact_time_ms(p) -> float:
    """Contact time (ms) of the hard-shoe run over LONG_T1 (metrics' first return of the GRF to 0); NaN if the
    model has not left the ground by then."""
    body = _body({k: float(v) for k, v in p.items() if k != "v0"})
    run = wj.simulate(body, wj.Shoe.hard(), v0=float(p.get("v0", TABLE1["v0"])), t1=LONG_T1, save_dt=LONG_DT)
    return 1e3 * float(wj.metrics(run).contact_time)


def fit_targets(groups, *, tau=0.5, config: Config = Config(), max_iter=40, start=None):
    """Penalised fit of the targets in ``groups``: returns (FitResult, features at the optimum)."""
    weights = jnp.asarray([1.0 if t.group in groups else 0.0 for t in TARGETS])
    data = {"weights": weights, "tau": jnp.asarray(tau), "config": config}
    init = {n: TABLE1[n] for n in FREE} if start is None else dict(start)
    result = wj.fit(residuals, init, data, transforms={n: "log" for n in FREE}, fixed={}, starts=1,
                      max_iter=max_iter)  # fmt: skip
    return result, evaluate(result.values, config)


def scan_single(names=FREE, factors=(0.25, 0.5, 1.0, 2.0, 4.0)):
    """Hard-shoe impact peak (N) and time (ms) with one parameter at a time scaled by each factor:
    the 'typo' hypothesis (a single misprinted value). Returns {name: (factors, peaks, times)}."""
    factors = np.asarray(factors, float)
    out = {}
    hard = wj.Shoe.hard()

    @jax.jit
    def peaks(bodies, v0s):
        runs = jax.vmap(lambda b, v: wj.simulate(b, hard, v0=v, t1=SHORT_T1, save_dt=SHORT_DT, throw=False))(
            bodies, v0s
        )
        m = wj.metrics(runs)
        return m.impact_peak, 1e3 * m.impact_time

    n = len(factors)
    for name in names:
        p = {k: jnp.full((n,), TABLE1[k]) for k in FREE}
        p[name] = TABLE1[name] * jnp.asarray(factors)
        bodies = _body({k: v for k, v in p.items() if k != "v0"}, n)
        pk, tm = peaks(bodies, p["v0"])
        out[name] = (factors, np.asarray(pk), np.asarray(tm))
    return out
