"""The shoe fit: Table 2's contact law (a-e) from pendulum force-deformation curves (section 3).

A thin wrapper over the generic least squares of ``_fit``: the residuals (the pendulum model of
``_pendulum`` against each measured curve, padded to a common length), a start from the curves
themselves, and the parametrisation (log scales, exponents inside (0, 4)).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._fit import FitResult, fit
from ._io import PendulumCurve, read_pendulum_csv
from ._params import Shoe
from ._pendulum import PendulumRun, pendulum, solve_pendulum

#: Curves are padded to a common length, a power of two of at least PAD_TO samples (one compile a size class).
PAD_TO = 64

#: Parametrisation of the shoe fit: log for the scales, the exponents kept inside (0, 4).
SHOE_TRANSFORMS = {"a": "log", "b": "interval:0:4", "c": "log", "d": "interval:0:4", "e": "interval:0:4"}


class ShoeFitData(eqx.Module):
    """The pendulum curves of a shoe fit, padded to a common length (a pytree of arrays).

    ``ts`` are times since first contact (s), ``force`` the measured force (N), ``weight`` 1 for a
    real sample and 0 for padding, ``v0`` the impact velocity of each curve (m/s).
    """

    ts: jax.Array  # (K, N)
    force: jax.Array  # (K, N)
    weight: jax.Array  # (K, N)
    v0: jax.Array  # (K,)
    mass: jax.Array
    area: jax.Array
    rtol: jax.Array
    atol: jax.Array


def shoe_residuals(params: dict[str, jax.Array], data: ShoeFitData) -> jax.Array:
    """Force residuals (N), model minus measured, of every curve, flattened (K * N,).

    ``params`` holds a-e, and ``v0_1 .. v0_K`` if the impact velocities are fitted too.
    """
    shoe = Shoe(**{n: params[n] for n in Shoe.FIELDS})
    n_curves = data.v0.shape[0]
    if "v0_1" in params:
        v0 = jnp.stack([params[f"v0_{k + 1}"] for k in range(n_curves)])
    else:
        v0 = data.v0

    def one(ts, v0k):
        return solve_pendulum(
            shoe, data.mass, v0k, data.area, ts, data.rtol, data.atol, adjoint=diffrax.ForwardMode(), event=False
        ).force

    model = jax.vmap(one)(data.ts, v0)
    return jnp.ravel(data.weight * (model - data.force))


@dataclasses.dataclass(frozen=True)
class ShoeFit:
    """The outcome of :func:`fit_shoe`.

    Attributes:
        shoe: the fitted :class:`~wobblejax.Shoe`.
        result: the generic :class:`FitResult` (intervals, correlation, Fisher information, ...).
        mass, area: the pendulum's mass (kg) and contact-area factor.
        v0: impact velocity of each curve (m/s): fitted (``v0_source == "fitted"``), from the
            velocity column, or estimated from deformation and force by momentum.
        t_contact: time of first contact of each curve, on the curve's own clock (s).
        curves: the curves fitted.
    """

    shoe: Any
    result: FitResult
    mass: float
    area: float
    v0: tuple[float, ...]
    v0_source: tuple[str, ...]
    t_contact: tuple[float, ...]
    curves: tuple

    def predict(self, k: int):
        """The fitted pendulum at the sample times of curve ``k`` (a :class:`~wobblejax.PendulumRun`)."""

        curve = self.curves[k]
        return pendulum(self.shoe, self.mass, self.v0[k], area=self.area, ts=np.asarray(curve.time) - self.t_contact[k])

    def to_dict(self) -> dict:
        """JSON-ready: a b c d e, ci95, correlation, rmse_N at top level, then the rest."""
        res = self.result.to_dict()
        out: dict[str, Any] = {n: float(getattr(self.shoe, n)) for n in Shoe.FIELDS}
        out["ci95"] = res.pop("ci95")
        out["correlation"] = res.pop("correlation")
        out["rmse_N"] = res.pop("rmse")
        res["residual_sd_N"] = res.pop("residual_sd")
        for n in Shoe.FIELDS:
            res.pop(n, None)
        out.update(res)
        out["mass_kg"] = self.mass
        out["area"] = self.area
        out["curves"] = [
            {"source": c.source, "v0_m_s": v, "v0_source": s, "samples": int(len(c.time))}
            for c, v, s in zip(self.curves, self.v0, self.v0_source, strict=True)
        ]
        return out


def _as_curve(item, k):
    if isinstance(item, PendulumCurve):
        return item
    if isinstance(item, PendulumRun):
        return PendulumCurve.from_run(item, source=f"<run {k + 1}>")
    if isinstance(item, (str, bytes)) or hasattr(item, "__fspath__"):
        return read_pendulum_csv(item)
    raise ValueError(f"curve {k + 1}: expected a PendulumCurve, a PendulumRun or a CSV path, got {type(item).__name__}")


def initial_shoe_guess(curves, mass: float, v0s=None) -> dict[str, float]:
    """A data-driven start for a-e.

    At maximum deformation the velocity is 0, so the force there is purely elastic,
    ``F_m = a x_m^b``: with two or more curves a straight line through ``log F_m`` against
    ``log x_m`` gives a and b; with one, b = 1.5 is assumed. The viscous part starts as 20% of the
    elastic force at ``x_m`` and ``v0``, with d = 0.75 and e = 1.
    """
    xm, fm, vs = [], [], []
    for k, c in enumerate(curves):
        i = int(np.argmax(c.deformation))
        xm.append(max(float(c.deformation[i]), 1e-6))
        fm.append(max(float(np.interp(c.time[i], c.time, c.force)), 1e-3))
        vs.append(float(v0s[k]) if v0s is not None else 1.0)
    xm, fm = np.asarray(xm), np.asarray(fm)
    b = 1.5
    if len(curves) >= 2 and np.ptp(np.log(xm)) > 0.05:
        b = float(np.clip(np.polyfit(np.log(xm), np.log(fm), 1)[0], 0.5, 3.0))
    a = float(np.exp(np.mean(np.log(fm) - b * np.log(xm))))
    d, e = 0.75, 1.0
    c = float(np.exp(np.mean(np.log(0.2 * a * xm**b) - d * np.log(xm) - e * np.log(np.asarray(vs)))))
    return {"a": a, "b": b, "c": c, "d": d, "e": e}


def fit_shoe(
    curves,
    mass: float,
    init=None,
    *,
    free: Sequence[str] = ("a", "b", "c", "d", "e"),
    fit_v0: bool = False,
    area: float = 1.0,
    starts: int | Sequence[Mapping[str, float]] = 4,
    seed: int = 0,
    method: str | optax.GradientTransformation = "lm",
    max_iter: int = 100,
    rtol: float = 1e-8,
    atol: float = 1e-11,
    **fit_kwargs,
) -> ShoeFit:
    """Fit the contact law a-e to one or more pendulum curves (several impact velocities together).

    Each curve is simulated with :func:`wobblejax.pendulum` at its own impact velocity and sample
    times, and a-e minimise the squared force residuals (N) over all curves, with the generic
    :func:`fit` (Levenberg-Marquardt through diffrax in forward mode, log a and log c, the exponents
    inside (0, 4), multi-start, Laplace intervals).

    Args:
        curves: :class:`~wobblejax.PendulumCurve` objects, :class:`~wobblejax.PendulumRun` objects
            (their in-contact samples), or CSV paths (read with :func:`read_pendulum_csv`).
        mass: the striking mass (kg).
        init: start: a :class:`~wobblejax.Shoe` or a dict of a-e; default :func:`initial_shoe_guess`.
        free: the parameters to fit; the others stay at ``init``.
        fit_v0: also fit each curve's impact velocity (``v0_1``, ``v0_2``, ...), starting from the
            estimate. Otherwise the estimate (or the velocity column) is used as is.
        area: contact-area factor A_c (1 for the pendulum).
        starts, seed, method, max_iter, **fit_kwargs: passed to :func:`fit`.
        rtol, atol: solver tolerances of the simulated pendulum.
    """

    if not (isinstance(mass, (int, float, np.number)) and math.isfinite(mass) and mass > 0):
        raise ValueError(f"mass must be finite and > 0 kg, got {mass!r}")
    if not (isinstance(area, (int, float, np.number)) and math.isfinite(area) and area > 0):
        raise ValueError(f"area must be finite and > 0, got {area!r}")
    if isinstance(curves, (str, bytes)) or hasattr(curves, "__fspath__") or not isinstance(curves, Sequence):
        curves = [curves]
    curves = tuple(_as_curve(c, k) for k, c in enumerate(curves))
    if not curves:
        raise ValueError("fit_shoe needs at least one curve")
    unknown = [n for n in free if n not in Shoe.FIELDS]
    if unknown or not free:
        raise ValueError(f"free must name shoe parameters among a, b, c, d, e (got {list(free)!r})")
    impacts = [c.impact(float(mass)) for c in curves]
    v0s = [v for v, _ in impacts]
    t_contact = [t for _, t in impacts]
    sources = ["velocity column" if c.velocity is not None else "estimated" for c in curves]
    if init is None:
        start = initial_shoe_guess(curves, float(mass), v0s)
    elif isinstance(init, Shoe):
        start = {n: float(getattr(init, n)) for n in Shoe.FIELDS}
    else:
        missing = [n for n in Shoe.FIELDS if n not in init]
        if missing:
            raise ValueError(f"init is missing {missing[0]!r} (give all of a, b, c, d, e)")
        start = {n: float(init[n]) for n in Shoe.FIELDS}
    Shoe(**start)  # validates the start
    # Pad every curve to a common length, rounded up to a power of two (at least PAD_TO) so that curves of
    # slightly different lengths share one compiled fit.
    n_max = max(PAD_TO, 1 << (max(len(c.time) for c in curves) - 1).bit_length())
    ts = np.empty((len(curves), n_max))
    force = np.zeros((len(curves), n_max))
    weight = np.zeros((len(curves), n_max))
    for k, c in enumerate(curves):
        tau = np.asarray(c.time, float) - t_contact[k]
        n = len(tau)
        ts[k, :n], ts[k, n:] = tau, tau[-1]
        force[k, :n], force[k, n:] = c.force, c.force[-1]
        weight[k, :n] = 1.0
    if np.any(ts < -1e-12):
        raise ValueError("curve times must not precede the first contact")
    data = ShoeFitData(
        ts=jnp.asarray(np.maximum(ts, 0.0)),
        force=jnp.asarray(force),
        weight=jnp.asarray(weight),
        v0=jnp.asarray(v0s, jnp.float64),
        mass=jnp.asarray(float(mass)),
        area=jnp.asarray(float(area)),
        rtol=jnp.asarray(float(rtol)),
        atol=jnp.asarray(float(atol)),
    )
    init_free = {n: start[n] for n in free}
    transforms = {n: SHOE_TRANSFORMS[n] for n in free}
    fixed = {n: start[n] for n in Shoe.FIELDS if n not in free}
    if fit_v0:
        for k, v in enumerate(v0s):
            init_free[f"v0_{k + 1}"] = v
            transforms[f"v0_{k + 1}"] = "log"
    result = fit(
        shoe_residuals,
        init_free,
        data,
        transforms=transforms,
        fixed=fixed,
        starts=starts,
        seed=seed,
        method=method,
        max_iter=max_iter,
        n_obs=int(weight.sum()),
        **fit_kwargs,
    )
    values = {**fixed, **result.values}
    shoe = Shoe(**{n: values[n] for n in Shoe.FIELDS})
    if fit_v0:
        v0s = [values[f"v0_{k + 1}"] for k in range(len(curves))]
        sources = ["fitted"] * len(curves)
    return ShoeFit(
        shoe=shoe,
        result=result,
        mass=float(mass),
        area=float(area),
        v0=tuple(float(v) for v in v0s),
        v0_source=tuple(sources),
        t_contact=tuple(float(t) for t in t_contact),
        curves=curves,
    )
