"""Nonlinear least squares with honest intervals: one generic loop for every fit in wobblejax.

:func:`fit` is deliberately not tied to the shoe. It minimises ``0.5 * sum(r**2)`` for any
residual function ``r = residuals(params, data)``: the shoe fit (:func:`wobblejax.fit_shoe`,
pendulum curves) and the body fit (a GRF curve) are thin wrappers that only supply a residual
function, a start, and a parametrisation.

How a fit runs
--------------
1. **Parametrisation.** Each free parameter ``theta`` is optimised as an unconstrained ``u``
   through a smooth monotone map (``transforms``): ``"log"`` (``theta = exp(u)``, positive scales:
   a step in u is a relative change, so a spring of 10 kN/m and an exponent of 1.4 are on the same
   footing), ``"identity"``, ``"interval:lo:hi"`` (``theta = lo + (hi - lo) * sigmoid(u)``, e.g. the
   contact-law exponents in (0, 4]) or ``"lower:lo"`` (``theta = lo + exp(u)``). Parameters stay
   physical at every step, and the problem is far better conditioned than in raw units.
2. **Optimiser.** Levenberg-Marquardt by default (``method="lm"``): the Jacobian of the residuals
   comes from ``jax.jacfwd`` (forward mode: P tangents for P parameters, cheap for the handful of
   parameters here), the step solves ``(J^T J + lambda D) s = -J^T r`` with Marquardt's scaling D,
   and the damping lambda follows Nielsen's gain-ratio rule. The step is an optax
   :class:`~optax.GradientTransformationExtraArgs` (:func:`levenberg_marquardt`), so any other optax
   optimiser drops in: ``method="lbfgs"`` is ``optax.lbfgs()`` with its zoom linesearch, and
   ``method=<an optax transformation>`` runs that one (e.g. ``optax.adam(1e-2)`` with a large
   ``max_iter``). LM converges in tens of iterations (quadratically near the optimum); L-BFGS
   needs more, and more function evaluations per iteration.
   **Bounds.** A parameter whose best value lies at a bound of its transform (a damping whose
   optimum is 0, a log parameter with u -> -inf) has a Jacobian column in u that fades as it runs
   there; Marquardt's scaling would make its step ever longer and the step cap would shrink every
   other component to its share, so the fit crawls. LM instead caps such a fading parameter on its
   own, and holds it (``FitResult.at_bound``) once its column has fallen below ``FADED`` of its
   largest and moving on to the bound could not lower the cost by ``BOUND_GAIN`` residual variances;
   the convergence tests then judge the other parameters.
3. **Multi-start.** ``starts=S`` runs the loop from the given start and S-1 random perturbations of
   it (in u, scale ``spread``), one after another through the same compiled loop (which does not
   depend on S); the best (lowest cost) wins. Starts race: one still ``abandon`` times worse than
   the best converged start after ``screen`` steps is dropped, so a poor start costs a few
   iterations, not a hundred; one that comes within ``merge`` standard deviations of the best
   optimum so far is stopped there, since it is heading for the same minimum. ``starts`` can also
   be an explicit list of start dicts.
4. **Uncertainty.** At the optimum, the Gauss-Newton (Laplace) covariance in u is
   ``s^2 (J^T J)^-1`` with ``s^2 = sum(r^2) / (n_obs - P)``, the residual variance. The 95%
   interval is ``u +- 1.96 sd`` mapped through the transform (so it is asymmetric for log
   parameters and never leaves the allowed range); the covariance of ``theta`` is its first-order
   (delta-method) image. The correlation matrix is the same in u and theta. The Fisher information
   ``J^T J / s^2`` (in u) is eigen-decomposed: tiny eigenvalues are directions the data cannot pin
   down, and their eigenvectors name the parameter combination. Directions with eigenvalue below
   ``rcond * max`` count as unidentifiable: the variances they touch are infinite.

Writing a residual function
---------------------------
``residuals(params, data) -> (N,) array``, where ``params`` maps every name (free and fixed) to a
scalar array and ``data`` is a pytree of arrays passed through, never closed over: the compiled
fit is cached on the function object (define it at module level), so a second fit with new data
of the same shapes does not recompile. It must be forward-mode differentiable: for diffrax pass
``adjoint=diffrax.ForwardMode()``, and use ``throw=False`` so that a failed solve gives NaN
(a rejected step) rather than an exception. Return weighted residuals ``w * (model - data)``;
padded entries (for ragged data) return 0 and are excluded with ``n_obs``.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._program_hook import store_for

Z95 = 1.959963984540054  # two-sided 95% normal quantile


class Stop(enum.IntEnum):
    """Why a start stopped (as diffrax's ``RESULTS``): the code its loop carries; ``REASONS`` the words."""

    RUNNING = 0
    GTOL = 1
    FTOL = 2
    XTOL = 3
    NO_DECREASE = 4
    MAX_ITER = 5
    NOT_FINITE = 6
    ABANDONED = 7
    MERGED = 8
    FLAT = 9
    STOL = 10


#: The words of each stop (``FitResult.reason``, and per start in ``FitResult.starts``).
REASONS = {
    Stop.RUNNING: "running",
    Stop.GTOL: "gradient orthogonal to the residuals (gtol)",
    Stop.FTOL: "relative cost reduction below ftol",
    Stop.XTOL: "step below xtol",
    Stop.NO_DECREASE: "no further decrease possible (converged to numerical precision)",
    Stop.MAX_ITER: "maximum number of iterations reached",
    Stop.NOT_FINITE: "residuals not finite at the start",
    Stop.ABANDONED: "abandoned: still far worse than an earlier start",
    Stop.MERGED: "merged: reached the basin of an earlier start's optimum",
    Stop.FLAT: "the residuals do not depend on the free parameters here (zero Jacobian): a degenerate start or data",
    Stop.STOL: "Gauss-Newton step below stol standard deviations (Fisher metric)",
}
_CONVERGED_CODES = (Stop.GTOL, Stop.FTOL, Stop.XTOL, Stop.NO_DECREASE, Stop.STOL)
#: A free parameter is held at a bound of its transform (``FitResult.at_bound``) when its column of the
#: Jacobian in u has fallen below ``FADED`` times its largest along the path (the transform has saturated:
#: for a log parameter running to 0 the column is theta dr/dtheta, the whole effect left between theta
#: and 0) and the most that moving it on to the bound could still lower the cost, ``|g_i| + |J_i|^2 / 2``
#: (g = J^T r), is below ``BOUND_GAIN`` residual variances s^2: a change no interval or test could see.
FADED = 1e-3
BOUND_GAIN = 0.01
#: A column below ``FADING`` times its largest is heading for a bound: its step is capped on its own
#: (``levenberg_marquardt``'s ``max_step`` times ``FADING_STEP``), so it does not shrink every other step.
FADING = 0.1
FADING_STEP = 10.0
#: A start merged into an earlier converged start's basin has found that optimum: converged too.
_FOUND_CODES = _CONVERGED_CODES + (Stop.MERGED,)


def _first_stop(tests) -> jax.Array:
    """The code of the first test that holds (``[(condition, Stop), ...]``, in priority order), else RUNNING."""
    code = jnp.asarray(Stop.RUNNING.value)
    for condition, stop in reversed(tests):
        code = jnp.where(condition, stop.value, code)
    return code


# --------------------------------------------------------------------------- transforms


class Transform(NamedTuple):
    """A smooth monotone map from an unconstrained u to a parameter theta (hashable, static)."""

    kind: str  # "identity" | "log" | "interval" | "lower"
    lo: float = -math.inf
    hi: float = math.inf

    def forward(self, u):
        """theta from u (works on numpy and jax arrays)."""
        xp = jnp if isinstance(u, jax.Array) else np
        if self.kind == "identity":
            return u
        if self.kind == "log":
            return xp.exp(u)
        if self.kind == "lower":
            return self.lo + xp.exp(u)
        return self.lo + (self.hi - self.lo) / (1.0 + xp.exp(-u))

    def inverse(self, theta: float) -> float:
        """u from theta; raises ValueError outside the allowed range."""
        theta = float(theta)
        if not math.isfinite(theta):
            raise ValueError(f"start value must be finite, got {theta!r}")
        if self.kind == "identity":
            return theta
        if self.kind == "log":
            if theta <= 0:
                raise ValueError(f"start value must be > 0 for a log parameter, got {theta!r}")
            return math.log(theta)
        if self.kind == "lower":
            if theta <= self.lo:
                raise ValueError(f"start value must be > {self.lo:g}, got {theta!r}")
            return math.log(theta - self.lo)
        if not self.lo < theta < self.hi:
            raise ValueError(f"start value must be inside ({self.lo:g}, {self.hi:g}), got {theta!r}")
        p = (theta - self.lo) / (self.hi - self.lo)
        return math.log(p) - math.log1p(-p)

    def derivative(self, u):
        """d theta / d u."""
        if self.kind == "identity":
            return np.ones_like(u)
        if self.kind in ("log", "lower"):
            return np.exp(u)
        s = 1.0 / (1.0 + np.exp(-u))
        return (self.hi - self.lo) * s * (1.0 - s)

    def default_spread(self, theta: float) -> float:
        """Scale (in u) of the random multi-start perturbations."""
        if self.kind == "identity":
            return 0.2 * max(abs(theta), 1e-3)
        return 0.5

    def __str__(self) -> str:
        if self.kind == "interval":
            return f"interval:{self.lo:g}:{self.hi:g}"
        if self.kind == "lower":
            return f"lower:{self.lo:g}"
        return self.kind


def parse_transform(spec) -> Transform:
    """``"identity"``, ``"log"``, ``"interval:lo:hi"``, ``"lower:lo"``, a tuple such as
    ``("interval", 0, 4)``, or a :class:`Transform`."""
    if isinstance(spec, Transform):
        return spec
    if isinstance(spec, str):
        parts = spec.split(":")
    elif isinstance(spec, (tuple, list)) and spec:
        parts = [str(p) for p in spec]
    else:
        raise ValueError(f"unknown transform {spec!r}")
    kind, rest = parts[0].strip().lower(), parts[1:]
    try:
        bounds = [float(p) for p in rest]
    except ValueError:
        raise ValueError(f"transform {spec!r}: bounds must be numbers") from None
    if kind in ("identity", "log") and not bounds:
        return Transform(kind)
    if kind == "lower" and len(bounds) == 1 and math.isfinite(bounds[0]):
        return Transform("lower", bounds[0])
    if kind == "interval" and len(bounds) == 2 and all(map(math.isfinite, bounds)) and bounds[0] < bounds[1]:
        return Transform("interval", bounds[0], bounds[1])
    raise ValueError(
        f"unknown transform {spec!r} (use 'identity', 'log', 'interval:lo:hi' with lo < hi, or 'lower:lo')"
    )


# --------------------------------------------------------------------------- the LM step, as optax


class LevenbergMarquardtState(NamedTuple):
    damping: jax.Array  # lambda, relative to the scaled J^T J (dimensionless)
    nu: jax.Array  # growth factor of lambda after a rejected trial
    accepted: jax.Array  # whether the last update found a decrease
    value: jax.Array  # cost at the updated parameters (the old cost if not accepted)
    trials: jax.Array  # value_fn calls in the last update


def levenberg_marquardt(
    initial_damping: float = 1e-3,
    *,
    max_step: float = 1.0,
    max_trials: int = 20,
    min_damping: float = 1e-15,
    max_damping: float = 1e15,
) -> optax.GradientTransformationExtraArgs:
    """A Levenberg-Marquardt step as an optax transformation (flat parameter vector).

    ``update(grad, state, params, *, residuals, jacobian, value_fn)`` takes the residuals r and
    their Jacobian J at ``params``, tries damped Gauss-Newton steps ``(J^T J + lambda D) s = -J^T r``
    (D = diag(J^T J), Marquardt's scale invariance) with growing lambda until ``value_fn`` (the
    cost ``0.5 |r|^2``) decreases by a useful fraction of the predicted decrease, and returns that
    step (zeros if none is found within ``max_trials``; ``state.accepted`` says so). Lambda then
    shrinks by Nielsen's rule ``max(1/3, 1 - (2 rho - 1)^3)``, rho the gain ratio.

    ``max_step`` caps every component of a step (in the unconstrained coordinates: 1.0 is a factor
    e for a log parameter). Gauss-Newton steps along an ill-determined direction can otherwise be
    huge, and a pendulum with a 1e40 N/m^b spring has a spike of force between the samples, a
    spurious "fit" with a zero Jacobian.

    ``frozen`` (bool, (P,)): parameters held where they are (a bound of their transform reached, see
    ``FADED``): no step, no coupling to the others. ``fading`` (bool, (P,)): parameters heading for
    such a bound; each is capped on its own at ``FADING_STEP * max_step`` instead of shrinking the
    whole step (a log parameter running to 0 would otherwise crawl a factor e per iteration and hold
    every other parameter to steps of that length's share).
    """

    def init_fn(params):
        del params
        return LevenbergMarquardtState(
            damping=jnp.asarray(initial_damping, jnp.float64),
            nu=jnp.asarray(2.0, jnp.float64),
            accepted=jnp.asarray(True),
            value=jnp.asarray(jnp.inf, jnp.float64),
            trials=jnp.asarray(0),
        )

    def update_fn(updates, state, params, *, residuals, jacobian, value_fn, frozen=None, fading=None, **extra_args):
        del updates, extra_args  # the gradient J^T r is formed from J and r
        r, jac = residuals, jacobian
        cost = 0.5 * jnp.sum(r**2)
        grad = jac.T @ r
        hess = jac.T @ jac
        diag = jnp.diag(hess)
        scale = jnp.sqrt(jnp.maximum(diag, 1e-12 * jnp.max(diag) + 1e-300))
        hs = hess / jnp.outer(scale, scale)
        gs = grad / scale
        free = jnp.ones_like(gs) if frozen is None else 1.0 - frozen.astype(gs.dtype)
        fading = jnp.zeros_like(gs, bool) if fading is None else fading
        hs = hs * jnp.outer(free, free) + jnp.diag(1.0 - free)  # a frozen parameter: no step, no coupling
        gs = gs * free
        w, vecs = jnp.linalg.eigh(hs)
        w = jnp.maximum(w, 0.0)
        proj = vecs.T @ gs

        def trial(carry):
            lam, nu, k, _, _, _ = carry
            step = -(vecs @ (proj / (w + lam))) / scale * free
            # The cap scales the whole step by its largest component, except for a parameter whose column
            # is fading (heading for a bound of its transform): capped on its own, it does not stall the rest.
            largest = jnp.max(jnp.abs(jnp.where(fading, 0.0, step)))
            step = jnp.where(fading, jnp.clip(step, -FADING_STEP * max_step, FADING_STEP * max_step),
                             step * jnp.minimum(1.0, max_step / jnp.maximum(largest, 1e-300)))  # fmt: skip
            new = value_fn(params + step)
            predicted = -(grad @ step + 0.5 * step @ hess @ step)
            rho = (cost - new) / predicted
            ok = jnp.isfinite(new) & (predicted > 0) & (rho > 1e-4)
            shrink = jnp.maximum(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            lam_next = jnp.where(
                ok, jnp.clip(lam * shrink, min_damping, max_damping), jnp.minimum(lam * nu, max_damping)
            )
            nu_next = jnp.where(ok, 2.0, 2.0 * nu)
            return lam_next, nu_next, k + 1, ok, step, jnp.where(ok, new, cost)

        def keep_trying(carry):
            lam, _, k, ok, _, _ = carry
            return ~ok & (k < max_trials) & (lam < max_damping)

        init = (state.damping, jnp.asarray(2.0), jnp.asarray(0), jnp.asarray(False), jnp.zeros_like(params), cost)
        lam, nu, k, ok, step, new = jax.lax.while_loop(keep_trying, trial, init)
        step = jnp.where(ok, step, 0.0)
        return step, LevenbergMarquardtState(damping=lam, nu=nu, accepted=ok, value=new, trials=k)

    return optax.GradientTransformationExtraArgs(init_fn, update_fn)


# --------------------------------------------------------------------------- the compiled loop


class _Config(NamedTuple):
    """Static settings of the compiled loop (hashable)."""

    names: tuple[str, ...]
    fixed_names: tuple[str, ...]
    transforms: tuple[Transform, ...]
    method: Any  # "lm", "lbfgs", or an optax GradientTransformation
    max_iter: int
    jacobian: Any = None  # (params, data, names) -> (r, J in physical units), or None: jax.jacfwd


def _params(u, fixed, cfg: _Config) -> dict[str, jax.Array]:
    out = {n: t.forward(u[i]) for i, (n, t) in enumerate(zip(cfg.names, cfg.transforms, strict=True))}
    out.update({n: fixed[i] for i, n in enumerate(cfg.fixed_names)})
    return out


def _fixed_values(fixed: Mapping[str, float], cfg: _Config) -> jax.Array:
    """The fixed parameters as one array, in ``cfg.fixed_names`` order (what ``_params`` reads)."""
    return jnp.asarray([float(fixed[n]) for n in cfg.fixed_names], jnp.float64).reshape(len(cfg.fixed_names))


def _residual_fn(residuals, cfg, fixed, data):
    def resid(u):
        r = jnp.ravel(residuals(_params(u, fixed, cfg), data))
        return r

    return resid


def _value_and_jacobian(resid, cfg: _Config, fixed, data):
    """u -> (r, dr/du): forward mode over every free parameter, or the residual function's own
    structured Jacobian (``fit(jacobian=...)``, in physical units) times each transform's d theta/d u."""
    if cfg.jacobian is None:

        def fn(u):
            jac, r = jax.jacfwd(lambda v: (lambda out: (out, out))(resid(v)), has_aux=True)(u)
            return r, jac

        return fn

    def structured(u):
        r, jac = cfg.jacobian(_params(u, fixed, cfg), data, cfg.names)
        scale = jnp.stack([jax.jvp(t.forward, (u[i],), (jnp.ones_like(u[i]),))[1]
                           for i, t in enumerate(cfg.transforms)])  # fmt: skip
        return jnp.ravel(r), jac * scale

    return structured


def _safe_cost(r):
    c = 0.5 * jnp.sum(r**2)
    return jnp.where(jnp.isfinite(c), c, jnp.inf)


def _cos_angle(r, jac):
    """MINPACK's gtol measure: max_i |J_i . r| / (|J_i| |r|), in [0, 1]."""
    num = jnp.abs(jac.T @ r)
    den = jnp.linalg.norm(jac, axis=0) * jnp.linalg.norm(r)
    return jnp.max(jnp.where(den > 0, num / jnp.where(den > 0, den, 1.0), 0.0))


def _gauss_newton_length2(grad, jac, live):
    """|J d|^2 for the Gauss-Newton step d = -(J^T J)^-1 g over the ``live`` parameters (the others held),
    through Marquardt's scaling, directions below 1e-12 of the largest eigenvalue left out."""
    hess = jac.T @ jac
    diag = jnp.diag(hess)
    scale = jnp.sqrt(jnp.maximum(diag, 1e-12 * jnp.max(diag) + 1e-300))
    m = live.astype(grad.dtype)
    hs = hess / jnp.outer(scale, scale) * jnp.outer(m, m) + jnp.diag(1.0 - m)
    w, vecs = jnp.linalg.eigh(hs)
    proj = vecs.T @ (grad / scale * m)
    keep = w > 1e-12 * jnp.max(w)
    return jnp.sum(jnp.where(keep, proj**2 / jnp.where(keep, w, 1.0), 0.0))


def _make_optimizer(method):
    if isinstance(method, str):
        if method == "lm":
            return levenberg_marquardt()
        if method == "lbfgs":
            return optax.lbfgs()
        raise ValueError(f"unknown method {method!r} (use 'lm', 'lbfgs' or an optax transformation)")
    return method


class StartOutcome(NamedTuple):
    """Where one start of the fit loop ended (``_solve_one``), in the fit's unconstrained coordinates."""

    u: jax.Array  #: the parameters (transformed: log, logit, ...)
    residuals: jax.Array  #: r at u
    jacobian: jax.Array  #: dr/du at u
    cost: jax.Array  #: 0.5 r.r (NaN or inf where the residuals are not finite)
    steps: jax.Array  #: accepted steps
    nfev: jax.Array  #: residual (and Jacobian) evaluations
    reason: jax.Array  #: why it stopped, a code of ``Stop`` (``REASONS`` in words)
    held: jax.Array  #: which parameters it held at a bound of their transform


def _solve_one(u0, fixed, data, tols, ref_u, ref_info, *, residuals, cfg: _Config) -> StartOutcome:
    """One start, under lax.while_loop: a :class:`StartOutcome`.

    Each pass evaluates the residuals and Jacobian at the candidate point (the start on the first
    pass), accepts it if the cost did not rise, runs the convergence tests, and asks the optimiser
    for the next candidate. One Jacobian evaluation per pass, and the final r and J come out of the
    loop, so the compiled program holds a single copy of the (expensive) Jacobian code.
    """
    ftol, xtol, gtol, abandon_cost, screen, merge, n_obs, stol = (tols[i] for i in range(8))
    resid = _residual_fn(residuals, cfg, fixed, data)
    value_and_jac = _value_and_jacobian(resid, cfg, fixed, data)
    optimizer = _make_optimizer(cfg.method)
    is_lm = isinstance(cfg.method, str) and cfg.method == "lm"

    def cost_fn(u):
        return _safe_cost(resid(u))

    if not is_lm:
        # optax's linesearch differentiates value_fn in reverse mode; give it the forward-mode
        # gradient J^T r (P tangents), so residuals only ever need forward-mode autodiff.
        @jax.custom_vjp
        def cost_fn(u):  # noqa: F811
            return _safe_cost(resid(u))

        def fwd(u):
            r, jac = value_and_jac(u)
            return _safe_cost(r), jac.T @ r

        def bwd(g, ct):
            return (ct * g,)

        cost_fn.defvjp(fwd, bwd)

    n_res = jax.eval_shape(resid, u0).shape[0]
    p = u0.shape[0]
    dof = jnp.maximum(jnp.where(n_obs > 0, n_obs, n_res) - p, 1.0)  # for s^2, as the intervals' (_laplace)
    state0 = dict(
        u=u0,
        r=jnp.zeros(n_res),
        jac=jnp.zeros((n_res, p)),
        cost=jnp.asarray(jnp.inf),
        colmax=jnp.zeros(p),
        frozen=jnp.zeros(p, bool),
        cand=u0,
        opt_state=optimizer.init(u0),
        passes=jnp.asarray(0),
        steps=jnp.asarray(0),
        nfev=jnp.asarray(0),
        found=jnp.asarray(True),  # the optimiser proposed a decreasing candidate
        reason=jnp.asarray(Stop.RUNNING.value),
    )

    def cond(s):
        return s["reason"] == Stop.RUNNING

    def body(s):
        first = s["passes"] == 0
        r_c, j_c = value_and_jac(s["cand"])
        c_c = _safe_cost(r_c)
        accept = jnp.isfinite(c_c) & (first | (s["found"] & (c_c <= s["cost"])))
        u = jnp.where(accept, s["cand"], s["u"])
        r = jnp.where(accept, r_c, s["r"])
        jac = jnp.where(accept, j_c, s["jac"])
        cost = jnp.where(accept, c_c, s["cost"])
        moved = accept & ~first
        grad = jac.T @ r
        # Bounds (see FADED): a parameter whose transform has saturated and whose way on to the bound
        # cannot lower the cost by a visible amount is held there; the tests below see only the others.
        col = jnp.linalg.norm(jac, axis=0)
        colmax = jnp.maximum(s["colmax"], col)
        s2 = 2.0 * cost / dof
        bounded = jnp.asarray([t.kind != "identity" for t in cfg.transforms], bool).reshape(p)
        frozen = bounded & (colmax > 0) & (col <= FADED * colmax) & (jnp.abs(grad) + 0.5 * col**2 <= BOUND_GAIN * s2)
        fading = bounded & ~frozen & (col <= FADING * colmax)
        frozen = frozen if is_lm else jnp.zeros_like(frozen)
        live = ~frozen
        last = jnp.where(live, s["cand"] - s["u"], 0.0)  # the step just taken, the held parameters left out
        small_gain = moved & (s["cost"] - c_c <= ftol * s["cost"])
        small_step = moved & (jnp.linalg.norm(last) <= xtol * (xtol + jnp.linalg.norm(jnp.where(live, s["u"], 0.0))))
        # stol: the Gauss-Newton step (the free parameters') in standard deviations of the fit, its length
        # in the Fisher metric J^T J / s^2: g^T (J^T J)^-1 g / s^2, a test on the scale of the intervals
        # rather than of the cost's digits, and blind to the damping (a damped step is short far away too).
        tiny_step = accept & (stol > 0) & (_gauss_newton_length2(grad, jac, live) <= stol**2 * s2)
        orthogonal = accept & (_cos_angle(r, jnp.where(live, jac, 0.0)) <= gtol)
        flat = accept & (cost > 0) & (jnp.max(jnp.linalg.norm(jac, axis=0)) == 0)  # no direction to move in
        passes = s["passes"] + 1
        steps = s["steps"] + moved.astype(passes.dtype)
        reason = _first_stop([(first & ~accept, Stop.NOT_FINITE), (flat, Stop.FLAT), (orthogonal, Stop.GTOL),
                              (small_gain, Stop.FTOL), (small_step, Stop.XTOL), (tiny_step, Stop.STOL),
                              (~accept, Stop.NO_DECREASE), (steps >= cfg.max_iter, Stop.MAX_ITER)])  # fmt: skip
        if is_lm:
            step, opt_state = optimizer.update(grad, s["opt_state"], u, residuals=r, jacobian=jac, value_fn=cost_fn,
                                               frozen=frozen, fading=fading)  # fmt: skip
            found = opt_state.accepted
            nfev = s["nfev"] + 1 + opt_state.trials
        else:
            step, opt_state = optimizer.update(grad, s["opt_state"], u, value=cost, grad=grad, value_fn=cost_fn)
            found = jnp.asarray(True)
            nfev = s["nfev"] + 1
        running = reason == Stop.RUNNING
        # An LM update that found no decrease means no further progress is possible.
        reason = jnp.where(running & ~found, Stop.NO_DECREASE.value, reason)
        # Racing: a start still far worse than the best finished one after `screen` steps is dropped.
        reason = jnp.where(running & found & (steps >= screen) & (cost > abandon_cost), Stop.ABANDONED.value, reason)
        # Merging: a start that has come within `merge` standard deviations (in the Fisher metric)
        # of an earlier start's optimum is heading for the same minimum; no need to finish it.
        du = u - ref_u
        reason = jnp.where((reason == Stop.RUNNING) & (steps >= 1) & (du @ ref_info @ du < merge**2),
                           Stop.MERGED.value, reason)  # fmt: skip
        return dict(
            u=u,
            r=r,
            jac=jac,
            cost=cost,
            colmax=colmax,
            frozen=frozen,
            cand=optax.apply_updates(u, step),
            opt_state=opt_state,
            passes=passes,
            steps=steps,
            nfev=nfev,
            found=found,
            reason=reason,
        )

    out = jax.lax.while_loop(cond, body, state0)
    return StartOutcome(out["u"], out["r"], out["jac"], out["cost"], out["steps"], out["nfev"], out["reason"],
                        out["frozen"])  # fmt: skip


@eqx.filter_jit
def _run_start(u0, fixed, data, tols, ref_u, ref_info, residuals, cfg: _Config):
    return _solve_one(u0, fixed, data, tols, ref_u, ref_info, residuals=residuals, cfg=cfg)


# --------------------------------------------------------------------------- results


@dataclasses.dataclass(frozen=True)
class FitResult:
    """The outcome of :func:`fit`; all numbers are plain floats / numpy arrays.

    Attributes:
        names: the free parameters, in order (rows/columns of the matrices).
        values: best-fit value of each free parameter.
        ci95: 95% Laplace interval ``(low, high)`` of each free parameter (through its transform).
        stderr: first-order standard error of each free parameter (delta method).
        covariance: covariance of the free parameters (theta units), shape (P, P).
        covariance_u: covariance in the unconstrained (optimised) coordinates.
        correlation: correlation matrix (P, P) (the same in u and theta).
        fixed: the fixed parameters and their values.
        transforms: the parametrisation of each free parameter.
        rmse: root mean square residual, ``sqrt(sum(r^2) / n_obs)`` (residual units).
        residual_sd: ``s = sqrt(sum(r^2) / (n_obs - P))``, the noise estimate behind the intervals.
        cost: ``0.5 * sum(r^2)`` at the optimum.
        residuals: the residual vector at the optimum.
        n_obs, dof: observations and degrees of freedom (``n_obs - P``).
        iterations, function_evaluations: of the best start.
        converged: whether the best start stopped on a convergence test, or merged into the basin of
            an earlier converged start (it found that optimum); ``reason`` says which.
        wall_time_s: wall time of the whole fit, all starts, compilation included if any.
        method: the optimiser.
        starts: per start ``{"start", "values", "cost", "iterations", "converged", "reason", "at_bound"}``.
        best_start: index of the winning start.
        fisher_eigenvalues: eigenvalues of the Fisher information ``J^T J / s^2`` in u, ascending.
        fisher_eigenvectors: the matching unit eigenvectors, as columns (P, P).
        identifiable: per parameter, False if it lies in an unidentifiable direction.
        at_bound: ``{name: "lower" | "upper"}``, the free parameters the best start held at a bound of
            their transform (a log parameter at 0 or infinity, an interval one at lo or hi): the
            transform had saturated and moving on to the bound could not lower the cost by more than
            ``BOUND_GAIN`` residual variances (see ``FADED``). Its value is then only "at the bound" and
            its interval is open on that side. Per start in ``starts`` as well.
        warnings: human-readable notes (unidentifiable or poorly determined parameters, ...).
        u: the optimum in the fit's coordinates (P,): each free parameter through its transform
            (``to_values(u)`` and ``to_u(values)`` convert).
        residual_function: ``u (P,) -> residuals (N,)``, the fit's own residuals with its data and
            fixed values bound; traceable by jax (``jit``, ``jacfwd``): for samplers of the posterior
            and profiles, which need the model without rebuilding the fit's data.
    """

    names: tuple[str, ...]
    values: dict[str, float]
    ci95: dict[str, tuple[float, float]]
    stderr: dict[str, float]
    covariance: np.ndarray
    covariance_u: np.ndarray
    correlation: np.ndarray
    fixed: dict[str, float]
    transforms: dict[str, str]
    rmse: float
    residual_sd: float
    cost: float
    residuals: np.ndarray
    n_obs: int
    dof: int
    iterations: int
    function_evaluations: int
    converged: bool
    reason: str
    wall_time_s: float
    method: str
    starts: list[dict]
    best_start: int
    fisher_eigenvalues: np.ndarray
    fisher_eigenvectors: np.ndarray
    identifiable: dict[str, bool]
    at_bound: dict[str, str]
    warnings: list[str]
    u: np.ndarray
    residual_function: Callable[[Any], jax.Array] = dataclasses.field(repr=False, compare=False)

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def to_values(self, u) -> dict[str, Any]:
        """Free parameters (physical units) from fit coordinates ``u`` (..., P): numpy or jax arrays,
        e.g. a chain of posterior samples (S, P)."""
        tfs = [parse_transform(self.transforms[n]) for n in self.names]
        return {n: t.forward(u[..., i]) for i, (n, t) in enumerate(zip(self.names, tfs, strict=True))}

    def to_u(self, values: Mapping[str, float]) -> np.ndarray:
        """Fit coordinates (P,) of ``values`` (one number per free name, physical units)."""
        return np.array([parse_transform(self.transforms[n]).inverse(values[n]) for n in self.names])

    @property
    def condition_number(self) -> float:
        """Largest over smallest Fisher eigenvalue (inf if singular)."""
        lo, hi = float(self.fisher_eigenvalues[0]), float(self.fisher_eigenvalues[-1])
        return hi / lo if lo > 0 else math.inf

    def weakest_direction(self) -> dict[str, float]:
        """The parameter combination (in u: log-scale for log parameters) the data pin down least:
        the eigenvector of the smallest Fisher eigenvalue, sign fixed so its largest entry is > 0."""
        v = np.asarray(self.fisher_eigenvectors[:, 0], float)
        v = v * np.sign(v[np.argmax(np.abs(v))])
        return {n: float(x) for n, x in zip(self.names, v, strict=True)}

    def correlation_dict(self) -> dict[str, dict[str, float]]:
        return {
            a: {b: float(self.correlation[i, j]) for j, b in enumerate(self.names)} for i, a in enumerate(self.names)
        }

    def to_dict(self) -> dict:
        """A JSON-ready summary: every free name at top level, then ci95, correlation, ..."""
        out: dict[str, Any] = {n: self.values[n] for n in self.names}
        out.update(
            ci95={n: list(self.ci95[n]) for n in self.names},
            stderr=dict(self.stderr),
            correlation=self.correlation_dict(),
            rmse=self.rmse,
            residual_sd=self.residual_sd,
            n_obs=self.n_obs,
            dof=self.dof,
            iterations=self.iterations,
            function_evaluations=self.function_evaluations,
            wall_time_s=self.wall_time_s,
            converged=self.converged,
            reason=self.reason,
            method=self.method,
            fixed=dict(self.fixed),
            transforms=dict(self.transforms),
            starts=[{k: s[k] for k in ("cost", "iterations", "converged", "reason", "at_bound")} for s in self.starts],
            fisher={
                "eigenvalues": [float(x) for x in self.fisher_eigenvalues],
                "weakest_direction": self.weakest_direction(),
                "condition_number": self.condition_number,
            },
            identifiable=dict(self.identifiable),
            at_bound=dict(self.at_bound),
            warnings=list(self.warnings),
        )
        return out


def _laplace(u: np.ndarray, r: np.ndarray, jac: np.ndarray, transforms, n_obs: int, rcond: float):
    p = len(u)
    dof = max(n_obs - p, 1)
    s2 = float(np.sum(r**2)) / dof
    info = jac.T @ jac / max(s2, 1e-300)
    info = 0.5 * (info + info.T)
    lam, vecs = np.linalg.eigh(info)
    lam_max = max(float(lam[-1]), 0.0)
    singular = lam <= rcond * lam_max if lam_max > 0 else np.ones_like(lam, bool)
    good = ~singular
    cov_u = (vecs[:, good] / lam[good]) @ vecs[:, good].T
    touched = np.zeros((p, p), bool)
    for k in np.flatnonzero(singular):
        outer = np.outer(vecs[:, k], vecs[:, k])
        touched |= np.abs(outer) > 1e-10
    cov_u = np.where(touched, np.inf, cov_u)
    sd_u = np.sqrt(np.diag(cov_u))
    deriv = np.array([t.derivative(ui) for t, ui in zip(transforms, u, strict=True)])
    with np.errstate(invalid="ignore"):
        cov_theta = cov_u * np.outer(deriv, deriv)
        corr = cov_u / np.outer(sd_u, sd_u)
    corr = np.where(np.isfinite(corr), corr, np.nan)
    np.fill_diagonal(corr, 1.0)
    return dof, math.sqrt(s2), np.maximum(lam, 0.0), vecs, cov_u, cov_theta, corr, sd_u, ~np.diag(touched)


def fit(
    residuals: Callable[[dict[str, jax.Array], Any], jax.Array],
    init: Mapping[str, float],
    data: Any = None,
    *,
    transforms: Mapping[str, Any] | None = None,
    fixed: Mapping[str, float] | None = None,
    starts: int | Sequence[Mapping[str, float]] = 4,
    spread: Mapping[str, float] | None = None,
    seed: int = 0,
    method: str | optax.GradientTransformation = "lm",
    max_iter: int = 100,
    ftol: float = 1e-10,
    xtol: float = 1e-10,
    gtol: float = 1e-10,
    stol: float = 0.0,
    n_obs: int | None = None,
    rcond: float = 1e-12,
    abandon: float = 10.0,
    screen: int = 5,
    merge: float = 1.0,
    progress: Callable[[int, int], None] | None = None,
    jacobian: Callable | None = None,
) -> FitResult:
    """Least-squares fit of ``residuals(params, data)`` over the parameters named in ``init``.

    Args:
        residuals: ``(params: dict[str, jax.Array], data) -> (N,) array``; see the module docstring.
            Define it at module level: the compiled fit is cached on the function.
        init: start value of every free parameter (physical units).
        data: a pytree of arrays handed to ``residuals`` unchanged (numbers become arrays).
        transforms: per free name, ``"log"``, ``"identity"``, ``"interval:lo:hi"`` or ``"lower:lo"``;
            names left out are ``"log"`` if their start is > 0, else ``"identity"``.
        fixed: parameters passed to ``residuals`` but not fitted (e.g. for profile likelihoods).
        starts: number of starts (the given one plus random perturbations of it), or a list of
            start dicts (missing names take ``init``).
        spread: per name, the standard deviation (in u) of the random perturbations; 0.5 for
            log/interval parameters (a factor ~1.6), 20% of the start for identity ones.
        seed: for the perturbations.
        method: ``"lm"`` (Levenberg-Marquardt, default), ``"lbfgs"`` (``optax.lbfgs``), or an optax
            transformation.
        max_iter: iteration limit per start.
        ftol, xtol, gtol: convergence tests: relative cost reduction, relative step in u, and the
            cosine between the residuals and any Jacobian column (MINPACK's gtol); a parameter held at a
            bound (``FitResult.at_bound``) is left out of the step and gradient tests.
        stol: a convergence test on the scale of the intervals: stop when the Gauss-Newton step, in the
            Fisher metric, is below ``stol`` standard deviations (``|J d| <= stol * s``, d = -(J^T J)^-1 J^T r,
            s the residual sd: the optimum is that close);
            0 (default) turns it off. A large-residual fit (real data) converges only linearly near
            its optimum, and ``ftol`` asks for digits of the cost that move no interval.
        n_obs: number of real observations, if ``residuals`` pads (defaults to its length).
        rcond: Fisher eigenvalues below ``rcond * max`` are treated as unidentifiable directions.
        abandon, screen: racing of the starts: a start whose cost is still above ``abandon`` times
            the best converged cost so far after ``screen`` steps is dropped (``abandon=inf``
            runs every start to convergence).
        merge: a start that comes within ``merge`` standard deviations of the best optimum so far
            (``du^T F du < merge^2``, F the Fisher information there) is stopped: it is heading for
            the same minimum (``merge=0`` runs every start to convergence).
        progress: called as ``progress(k, n)`` before start k of n (1-based), e.g. for a progress line.
        jacobian: ``(params, data, names) -> (r, J)``: the residuals and their (N, len(names))
            Jacobian with respect to the free parameters ``names`` (physical units), where a structure
            makes it cheaper than forward mode over every parameter (the stance fit: a stance's own v0
            and dt touch only its rows). Define it at module level, as ``residuals``. Default:
            ``jax.jacfwd`` of ``residuals``.

    Returns:
        A :class:`FitResult`.
    """
    t_start = time.perf_counter()
    names, tfs, u0s, fixed, data, cfg = _prepare(init, data, transforms, fixed, starts, spread, seed, method, max_iter,
                                                 jacobian)  # fmt: skip
    rows = _run_starts(residuals, u0s, fixed, data, cfg, (ftol, xtol, gtol, abandon, screen, merge, stol), n_obs,
                       progress)  # fmt: skip
    bound = _residual_fn(residuals, cfg, _fixed_values(fixed, cfg), data)  # the loop's own residuals of u
    return _summarise(rows, u0s, names, tfs, fixed, method, n_obs, rcond, time.perf_counter() - t_start, bound)


def _prepare(init, data, transforms, fixed, starts, spread, seed, method, max_iter, jacobian):
    """Check the arguments; the names, transforms, starts in u (S, P), fixed values, data as arrays
    and the loop's static configuration."""
    names = tuple(init)
    if not names:
        raise ValueError("init must name at least one parameter")
    fixed = dict(fixed or {})
    overlap = set(names) & set(fixed)
    if overlap:
        raise ValueError(f"parameter {sorted(overlap)[0]!r} is both free and fixed")
    transforms = dict(transforms or {})
    unknown = set(transforms) - set(names) - set(fixed)
    if unknown:
        raise ValueError(f"transform given for unknown parameter {sorted(unknown)[0]!r}")
    tfs = []
    for n in names:
        spec = transforms.get(n, "log" if float(init[n]) > 0 else "identity")
        try:
            tfs.append(parse_transform(spec))
        except ValueError as err:
            raise ValueError(f"{n}: {err}") from None
    u_init = []
    for n, t in zip(names, tfs, strict=True):
        try:
            u_init.append(t.inverse(init[n]))
        except ValueError as err:
            raise ValueError(f"{n}: {err}") from None
    u_init = np.asarray(u_init, float)

    if isinstance(starts, (int, np.integer)):
        if starts < 1:
            raise ValueError(f"starts must be >= 1, got {starts!r}")
        spread = dict(spread or {})
        scale = np.array(
            [float(spread.get(n, t.default_spread(float(init[n])))) for n, t in zip(names, tfs, strict=True)]
        )
        rng = np.random.default_rng(seed)
        u0s = [u_init] + [u_init + scale * rng.standard_normal(len(names)) for _ in range(int(starts) - 1)]
    else:
        u0s = []
        for k, start in enumerate(starts):
            row = []
            for n, t in zip(names, tfs, strict=True):
                try:
                    row.append(t.inverse(start.get(n, init[n])))
                except ValueError as err:
                    raise ValueError(f"start {k}, {n}: {err}") from None
            u0s.append(row)
        if not u0s:
            raise ValueError("starts must not be empty")
    u0s = jnp.asarray(np.asarray(u0s, float))
    if not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise ValueError(f"max_iter must be a positive integer, got {max_iter!r}")

    fixed_names = tuple(fixed)
    data = jax.tree_util.tree_map(
        lambda leaf: jnp.asarray(leaf) if isinstance(leaf, (int, float, np.ndarray, np.number)) else leaf, data
    )
    _make_optimizer(method)  # validates it
    cfg = _Config(names, fixed_names, tuple(tfs), method, int(max_iter), jacobian)
    return names, tfs, u0s, fixed, data, cfg


#: The package's residual (and Jacobian) functions whose fit loops a program store keeps: their source
#: is in the store's key, so they are named by their qualified names there.
STORED_FUNCTIONS = ("wobblejax._fit_shoe.shoe_residuals", "wobblejax._fit_stances._residuals",
                    "wobblejax._fit_stances._jacobian")  # fmt: skip


def _qualified(fn) -> str:
    return f"{getattr(fn, '__module__', '')}.{getattr(fn, '__qualname__', '')}"


def _start(u0, fixed, data, tols, ref_u, ref_info, residuals, cfg):
    """``_run_start``, or for the package's residuals (``STORED_FUNCTIONS``: the shoe fit, the stance
    fit) with a named method the same loop through the installed program store (``_program_hook``):
    one stored program per residual function, settings and data shapes. A user's function or an optax
    object is not in the store's key: it runs ``_run_start`` itself."""
    ours = (_qualified(residuals) in STORED_FUNCTIONS and isinstance(cfg.method, str)
            and (cfg.jacobian is None or _qualified(cfg.jacobian) in STORED_FUNCTIONS))  # fmt: skip
    store = store_for(data) if ours else None
    if store is None:
        return _run_start(u0, fixed, data, tols, ref_u, ref_info, residuals, cfg)
    leaves, tree = jax.tree_util.tree_flatten(data)
    # Array leaves are the program's inputs; any other leaf (e.g. a static save grid) is part of the
    # program, closed over and in the key.
    arrays = [isinstance(leaf, (jax.Array, np.ndarray, np.generic, float, int)) for leaf in leaves]
    statics = [leaf for leaf, a in zip(leaves, arrays, strict=True) if not a]

    def build():
        def program(u0, fixed, array_leaves, tols, ref_u, ref_info):
            it, st = iter(array_leaves), iter(statics)
            data = jax.tree_util.tree_unflatten(tree, [next(it) if a else next(st) for a in arrays])
            return tuple(_run_start(u0, fixed, data, tols, ref_u, ref_info, residuals, cfg))

        return program

    args = (u0, fixed, tuple(leaf for leaf, a in zip(leaves, arrays, strict=True) if a), tols, ref_u, ref_info)
    named = cfg._replace(jacobian=None if cfg.jacobian is None else _qualified(cfg.jacobian))  # not its address
    return store("fit_start", build, args, residuals=_qualified(residuals), cfg=named, data=str(tree),
                 statics=repr(statics))  # fmt: skip


def _run_starts(residuals, u0s, fixed, data, cfg, tols, n_obs, progress):
    """Run the starts one after another through the compiled loop; a :class:`StartOutcome` a start."""
    # Starts run one after another (the compiled loop does not depend on their number, and each
    # costs only its own iterations). A start that is still `abandon` times worse than the best so
    # far after `screen` steps is dropped, and one that comes within `merge` standard deviations
    # (Fisher metric) of the best optimum so far is stopped there: it is heading for the same minimum.
    ftol, xtol, gtol, abandon, screen, merge, stol = tols
    fixed_values = _fixed_values(fixed, cfg)
    rows = []
    best_cost = math.inf
    p = len(cfg.names)
    ref_u, ref_info = jnp.zeros(p), jnp.zeros((p, p))
    for k, u0 in enumerate(u0s):
        if progress is not None:
            progress(k + 1, len(u0s))
        radius = merge if math.isfinite(best_cost) else 0.0
        n = -1 if n_obs is None else n_obs  # -1: every residual is an observation
        tols = jnp.asarray([ftol, xtol, gtol, abandon * best_cost, screen, radius, n, stol], jnp.float64)
        out = StartOutcome(*(np.asarray(x) for x in _start(u0, fixed_values, data, tols, ref_u, ref_info,
                                                            residuals, cfg)))  # fmt: skip
        rows.append(out)
        if np.isfinite(out.cost) and int(out.reason) in _CONVERGED_CODES and float(out.cost) < best_cost:
            best_cost = float(out.cost)
            s2 = 2.0 * best_cost / max(int(out.residuals.size if n_obs is None else n_obs) - p, 1)
            ref_u, ref_info = jnp.asarray(out.u), jnp.asarray(out.jacobian.T @ out.jacobian / max(s2, 1e-300))
    return rows


def _sides(held, u, u0, names) -> dict[str, str]:
    """{name: "lower" | "upper"} of the parameters a start held at a bound: the side it ran to from its
    start ``u0`` (the gradient where it is held is too small to say: that is why it is held)."""
    return {names[i]: "lower" if u[i] < u0[i] else "upper" for i in np.flatnonzero(held)}


def bound_words(t: Transform, side: str) -> str:
    """The bound itself, in words: 0, infinity, or the transform's lo/hi."""
    if side == "lower":
        return "0" if t.kind == "log" else f"{t.lo:g}"
    return "infinity" if t.kind in ("log", "lower") else f"{t.hi:g}"


def _summarise(rows, u0s, names, tfs, fixed, method, n_obs, rcond, wall_time_s, residual_function) -> FitResult:
    """The best start, its Laplace intervals and warnings, and every start's row: a FitResult."""
    u_all, r_all, j_all, cost_all, it_all, nfev_all, reason_all, held_all = (
        np.stack(col) for col in zip(*rows, strict=True)
    )
    finite = np.isfinite(cost_all)
    if not finite.any():
        raise ValueError("the fit failed from every start: the residuals are not finite there")
    best = int(np.argmin(np.where(finite, cost_all, np.inf)))
    r, jac = r_all[best], j_all[best]
    n_obs = int(r.size if n_obs is None else n_obs)
    u = u_all[best]
    dof, s, lam, vecs, cov_u, cov_theta, corr, sd_u, ident = _laplace(u, r, jac, tfs, n_obs, rcond)
    values = {n: float(t.forward(ui)) for n, t, ui in zip(names, tfs, u, strict=True)}
    with np.errstate(over="ignore", invalid="ignore"):
        ci95 = {
            n: (float(t.forward(ui - Z95 * sd)), float(t.forward(ui + Z95 * sd)))
            for n, t, ui, sd in zip(names, tfs, u, sd_u, strict=True)
        }
    stderr = {n: float(math.sqrt(cov_theta[i, i])) for i, n in enumerate(names)}
    warnings = []
    for i, n in enumerate(names):
        if not ident[i]:
            warnings.append(
                f"{n}: not identifiable from these data (it lies in a null direction of the Fisher information)"
            )
        elif sd_u[i] > 1.0 and tfs[i].kind != "identity":
            span = 2 * Z95 * sd_u[i]  # log of the interval's ratio: may overflow a float when exponentiated
            factor = f"{math.exp(span):.3g}" if span < 700 else "more than 1e300"
            warnings.append(f"{n}: poorly determined (95% interval spans a factor of {factor})")
    if lam[-1] > 0 and lam[0] < 1e-8 * lam[-1] and all(ident):
        warnings.append(f"Fisher information nearly singular (condition number {lam[-1] / max(lam[0], 1e-300):.3g})")
    at_bound_all = [_sides(held_all[k], u_all[k], np.asarray(u0s)[k], names) for k in range(len(u_all))]
    for n, side in at_bound_all[best].items():
        warnings.append(f"{n} ran to its {side} bound ({bound_words(tfs[names.index(n)], side)}): the data "
                        "cannot tell it from the bound")  # fmt: skip
    start_rows = []
    for k in range(len(u_all)):
        start_rows.append(
            {
                "start": {n: float(t.forward(x)) for n, t, x in zip(names, tfs, np.asarray(u0s)[k], strict=True)},
                "values": {n: float(t.forward(x)) for n, t, x in zip(names, tfs, u_all[k], strict=True)},
                "cost": float(cost_all[k]),
                "iterations": int(it_all[k]),
                "converged": bool(reason_all[k] in _FOUND_CODES),
                "reason": REASONS[int(reason_all[k])],
                "at_bound": at_bound_all[k],
            }
        )
    if not start_rows[best]["converged"]:
        warnings.append(f"best start did not converge: {start_rows[best]['reason']}")
    return FitResult(
        names=names,
        values=values,
        ci95=ci95,
        stderr=stderr,
        covariance=cov_theta,
        covariance_u=cov_u,
        correlation=corr,
        fixed={n: float(v) for n, v in fixed.items()},
        transforms={n: str(t) for n, t in zip(names, tfs, strict=True)},
        rmse=float(math.sqrt(np.sum(r**2) / max(n_obs, 1))),
        residual_sd=s,
        cost=float(0.5 * np.sum(r**2)),
        residuals=r,
        n_obs=n_obs,
        dof=dof,
        iterations=int(it_all[best]),
        function_evaluations=int(nfev_all[best]),
        converged=start_rows[best]["converged"],
        reason=start_rows[best]["reason"],
        wall_time_s=wall_time_s,
        method=method if isinstance(method, str) else type(method).__name__,
        starts=start_rows,
        best_start=best,
        fisher_eigenvalues=lam,
        fisher_eigenvectors=vecs,
        identifiable={n: bool(ident[i]) for i, n in enumerate(names)},
        at_bound=dict(at_bound_all[best]),
        warnings=warnings,
        u=np.asarray(u, float),
        residual_function=residual_function,
    )
