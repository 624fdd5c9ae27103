"""The fit loop ends on a convergence test, or says which parameter ran to which bound (issue 31, point 2).

The multi-stance problem here is the real stance fits' defect in small: shared parameters, per-"stance"
nuisances (an amplitude and a shift each) and a log-parametrised term whose best value is 0. Before the
bound test, the term's Jacobian column faded as it ran to 0, Marquardt's scaling blew its step up, the
step cap then scaled every other component down to its share, and the fit crawled to the iteration
limit (60) with the term at 1e-22 and the shared parameters still off their optimum.
"""

import math

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import least_squares

from wobblejax import _fit
from wobblejax._identify import bound_sentence

K = 4
T = np.linspace(0.0, 1.0, 200)
AMP = (1.0, 1.3, 0.8, 1.1)
SHIFT = (0.01, -0.02, 0.03, 0.0)


def _stances(p, data):
    """K decaying oscillations with a shared rate k and frequency w, each its own amplitude a_k and
    shift d_k, plus a shared transient c exp(-t / 0.05) that the data want negative (c >= 0: log)."""
    t = data["t"]
    rows = [p[f"a_{k + 1}"] * jnp.exp(-p["k"] * t) * jnp.sin(p["w"] * (t + p[f"d_{k + 1}"])) for k in range(K)]
    return jnp.concatenate([row + p["c"] * jnp.exp(-t / 0.05) - y for row, y in zip(rows, data["y"], strict=True)])


def _data():
    rng = np.random.default_rng(1)
    y = np.stack([a * np.exp(-2.0 * T) * np.sin(9.0 * (T + d)) for a, d in zip(AMP, SHIFT, strict=True)])
    return {"t": T, "y": y - 0.3 * np.exp(-T / 0.05) + 0.02 * rng.standard_normal((K, T.size))}


def _start(c=5.0):
    init = {"k": 1.0, "w": 8.0, "c": c}
    init.update({f"a_{k + 1}": 1.0 for k in range(K)})
    init.update({f"d_{k + 1}": 0.0 for k in range(K)})
    transforms = {f"d_{k + 1}": "interval:-0.1:0.1" for k in range(K)}
    return init, transforms


def _scipy_at_zero(data):
    """The same least squares with c fixed at its bound 0, solved by scipy (an independent reference)."""

    def fun(x):
        k, w, a, d = x[0], x[1], x[2 : 2 + K], x[2 + K :]
        rows = [a[j] * np.exp(-k * T) * np.sin(w * (T + d[j])) - data["y"][j] for j in range(K)]
        return np.concatenate(rows)

    x0 = np.array([2.0, 9.0, *AMP, *SHIFT])
    return least_squares(fun, x0, xtol=1e-14, ftol=1e-14, gtol=1e-14, method="lm")


@pytest.mark.parametrize("c0", [0.5, 5.0])
def test_a_term_running_to_zero_ends_on_a_convergence_test_and_is_named(c0):
    data = _data()
    init, transforms = _start(c0)
    res = _fit.fit(_stances, init, data, transforms=transforms, starts=1, max_iter=60)
    assert res.converged and res.reason != _fit.REASONS[_fit.Stop.MAX_ITER], res.reason
    assert res.iterations < 60
    assert res.at_bound == {"c": "lower"} and res.starts[0]["at_bound"] == {"c": "lower"}
    assert res.values["c"] < 1e-4  # held where its effect has faded: at most 1e-4 of the 0.3 the data want
    ref = _scipy_at_zero(data)
    got = np.array([res.values["k"], res.values["w"]] + [res.values[f"a_{k + 1}"] for k in range(K)]
                   + [res.values[f"d_{k + 1}"] for k in range(K)])  # fmt: skip
    np.testing.assert_allclose(got, ref.x, rtol=2e-5, atol=1e-6)
    # the cost left by holding c where it stopped: below BOUND_GAIN residual variances
    assert ref.cost <= res.cost + 1e-12 and res.cost - ref.cost <= _fit.BOUND_GAIN * res.residual_sd**2
    assert any(w.startswith("c ran to its lower bound (0)") for w in res.warnings)
    assert res.to_dict()["at_bound"] == {"c": "lower"}


def test_the_statistical_step_test_stops_close_to_the_optimum_on_the_scale_of_its_intervals():
    data = _data()
    init, transforms = _start()
    tight = _fit.fit(_stances, init, data, transforms=transforms, starts=1, max_iter=60)
    loose = _fit.fit(_stances, init, data, transforms=transforms, starts=1, max_iter=60, stol=1e-2)
    assert loose.converged and loose.iterations <= tight.iterations
    # stol = 0.01 sd in the Fisher metric: within 0.05 marginal sd of the tight optimum (parameters not at a bound)
    sd = np.sqrt(np.diag(tight.covariance_u))
    for i, n in enumerate(tight.names):
        if n not in tight.at_bound:
            assert abs(loose.u[i] - tight.u[i]) <= 0.05 * sd[i], n


def _ramp(p, data):
    return p["a"] * jnp.exp(-p["k"] * data["t"]) + p["s"] * data["t"] - data["y"]


def test_an_interval_parameter_driven_past_its_upper_end_is_at_its_upper_bound():
    t = np.linspace(0.0, 2.0, 120)
    y = np.exp(-1.5 * t) + 1.2 * t + 0.01 * np.random.default_rng(3).standard_normal(t.size)
    res = _fit.fit(_ramp, {"a": 1.0, "k": 1.0, "s": 0.5}, {"t": t, "y": y}, transforms={"s": "interval:0:1"},
                   starts=1)  # fmt: skip
    assert res.converged and res.at_bound == {"s": "upper"}
    assert res.values["s"] == pytest.approx(1.0, abs=1e-3)
    ref = least_squares(lambda x: x[0] * np.exp(-x[1] * t) + t - y, [1.0, 1.0], xtol=1e-14, ftol=1e-14, gtol=1e-14)
    np.testing.assert_allclose([res.values["a"], res.values["k"]], ref.x, rtol=1e-4)
    assert any(w.startswith("s ran to its upper bound (1)") for w in res.warnings)


def test_a_well_determined_fit_holds_nothing_at_a_bound():
    t = np.linspace(0.0, 2.0, 120)
    y = np.exp(-1.5 * t) + 0.4 * t + 0.01 * np.random.default_rng(3).standard_normal(t.size)
    res = _fit.fit(_ramp, {"a": 1.0, "k": 1.0, "s": 0.5}, {"t": t, "y": y}, transforms={"s": "interval:0:1"},
                   starts=2)  # fmt: skip
    assert res.converged and res.at_bound == {} and all(s["at_bound"] == {} for s in res.starts)
    ref = least_squares(lambda x: x[0] * np.exp(-x[1] * t) + x[2] * t - y, [1.0, 1.0, 0.5], xtol=1e-14, ftol=1e-14,
                        gtol=1e-14)  # fmt: skip
    np.testing.assert_allclose([res.values["a"], res.values["k"], res.values["s"]], ref.x, rtol=1e-6)


def test_stop_reason_strings_and_the_bound_sentence():
    assert set(_fit.REASONS) == set(_fit.Stop)
    assert _fit.REASONS[_fit.Stop.STOL] == "Gauss-Newton step below stol standard deviations (Fisher metric)"
    assert _fit.REASONS[_fit.Stop.MAX_ITER] == "maximum number of iterations reached"
    assert _fit.Stop.STOL in _fit._CONVERGED_CODES and _fit.Stop.MAX_ITER not in _fit._FOUND_CODES
    assert len({v for v in _fit.REASONS.values()}) == len(_fit.REASONS)
    text = bound_sentence("c", "lower", 2.8e-17, "log")
    assert text.startswith("c ran to its lower bound (0; fitted 2.8e-17)")
    assert bound_sentence("dt_2", "upper", 0.012, "interval:-0.004:0.012").startswith(
        "dt_2 ran to its upper bound (0.012;"
    )
    assert bound_sentence("k1", "upper", 1e12, "log").startswith("k1 ran to its upper bound (infinity;")
    assert not math.isnan(_fit.FADED) and 0 < _fit.FADED < _fit.FADING < 1


@pytest.mark.slow
def test_a_stance_fit_names_the_damping_that_ran_to_zero():
    """Two synthetic stances (the scipy reference, tests/reference.py) of a runner with no damping c1
    between m1 and m3: fitted from c1 = 260 N s/m, c1 runs to 0 and the fit says so; k1 is recovered."""
    import reference as ref

    import wobblejax as wj
    from wobblejax._fit_stances import fit_stances

    rate, runner, onsets = 1000.0, dict(ref.TABLE1, k1=7.5e3, c1=0.0), (0.0503, 0.4507)
    found = wj.stances(wj.ForcePlate(*ref.stance_trace(runner, (0.9, 1.1), onsets, rate=rate, duration=0.8), rate))
    fit = fit_stances(found, body=wj.Body(c1=260.0), free=("k1", "c1"), window=0.06, screen=0, v0=1.0)
    assert fit.result.converged, fit.result.reason
    assert fit.at_bound == {"c1": "lower"} and fit.to_dict()["at_bound"] == {"c1": "lower"}
    assert fit.values["c1"] < 1.0  # N s/m, from 260
    assert fit.values["k1"] == pytest.approx(7.5e3, rel=1e-2)
    assert fit.r2 > 0.999
