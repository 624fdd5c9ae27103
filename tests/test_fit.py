"""The generic fit loop (toy problems) and the shoe fit: Table 2 recovered from pendulum curves."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import curve_fit

import wobblejax as wj
from wobblejax._fit import fit, parse_transform

TABLE2 = {"hard": dict(a=1.0e6, b=1.38, c=2.0e4, d=0.75, e=1.0), "soft": dict(a=1.0e6, b=1.56, c=2.0e4, d=0.73, e=1.0)}
V0S = (0.7, 1.3)  # two impact velocities; every shoe fit here has the same shapes: one compilation
DT = 1.5e-4  # hard and soft curves both pad to 256 samples


def curves(name, noise=0.0, seed=0):
    shoe = wj.Shoe(**TABLE2[name])
    runs = [wj.pendulum(shoe, 8.5, v, t1=511 * DT, save_dt=DT, rtol=1e-10, atol=1e-13) for v in V0S]
    return [wj.PendulumCurve.from_run(r, noise=noise, seed=1000 * seed + k) for k, r in enumerate(runs)]


def far_start(name, up=True):
    """a and c off by a factor of 3, the exponents off by 20%."""
    t = TABLE2[name]
    f, g = (3.0, 1.2) if up else (1 / 3, 0.8)
    return dict(a=t["a"] * f, b=t["b"] * g, c=t["c"] * f, d=t["d"] * g, e=t["e"] * g)


@pytest.mark.parametrize("name", ["hard", "soft"])
@pytest.mark.parametrize("up", [True, False], ids=["x3+20%", "/3-20%"])
def test_noise_free_recovery_from_far_start(name, up):
    result = wj.fit_shoe(curves(name), 8.5, far_start(name, up))
    for p, true in TABLE2[name].items():
        assert float(getattr(result.shoe, p)) == pytest.approx(true, rel=1e-3), p
    assert result.result.converged
    assert result.result.iterations < 40  # tens of iterations, not thousands
    assert result.result.rmse < 1e-2  # N, against forces of ~1 kN
    assert set(result.to_dict()) >= {"a", "b", "c", "d", "e", "ci95", "correlation", "rmse_N", "iterations",
                                      "wall_time_s"}  # fmt: skip


def test_one_percent_noise_intervals_cover_the_truth():
    seeds = range(6)
    covered = {p: 0 for p in "abcde"}
    for seed in seeds:
        data = curves("hard", noise=0.01, seed=seed)
        result = wj.fit_shoe(data, 8.5, far_start("hard"))
        assert result.result.converged
        for p, true in TABLE2["hard"].items():
            lo, hi = result.result.ci95[p]
            assert lo < float(getattr(result.shoe, p)) < hi
            covered[p] += lo <= true <= hi
        # the residual s.d. estimates the noise: 1% of each curve's peak force
        peaks = [float(np.max(c.force)) for c in data]
        assert result.result.residual_sd == pytest.approx(0.01 * np.sqrt(np.mean(np.square(peaks))), rel=0.15)
    total = sum(covered.values()) / (5 * len(seeds))
    assert total >= 0.8, covered
    assert min(covered.values()) >= 4, covered


def test_fitted_correlation_and_fisher_information():
    result = wj.fit_shoe(curves("soft", noise=0.01, seed=3), 8.5, far_start("soft")).result
    corr = result.correlation
    np.testing.assert_allclose(np.diag(corr), 1.0)
    np.testing.assert_allclose(corr, corr.T, atol=1e-12)
    assert corr[0, 1] > 0.9  # a and b trade off: F = a x^b over a narrow range of x
    lam, vecs = result.fisher_eigenvalues, result.fisher_eigenvectors
    assert np.all(np.diff(lam) >= 0) and lam[0] > 0
    np.testing.assert_allclose(vecs.T @ vecs, np.eye(5), atol=1e-10)
    weakest = result.weakest_direction()
    assert max(weakest, key=lambda n: abs(weakest[n])) in ("a", "b", "c", "d")
    # the covariance is the inverse Fisher information (in the fit's coordinates)
    info = vecs @ np.diag(lam) @ vecs.T
    np.testing.assert_allclose(result.covariance_u @ info, np.eye(5), atol=1e-6)


@pytest.mark.slow
def test_fit_impact_velocities_of_curves_without_velocity_column():
    data = [wj.PendulumCurve(c.time, c.deformation, c.force, None, "no-velocity") for c in curves("hard")]
    result = wj.fit_shoe(data, 8.5, far_start("hard"), fit_v0=True)
    assert result.v0_source == ("fitted", "fitted")
    np.testing.assert_allclose(result.v0, V0S, rtol=1e-4)
    for p, true in TABLE2["hard"].items():
        assert float(getattr(result.shoe, p)) == pytest.approx(true, rel=2e-3), p
    assert set(result.result.names) == {"a", "b", "c", "d", "e", "v0_1", "v0_2"}


# --------------------------------------------------------------------------- the generic loop


def decay(params, data):
    return params["A"] * jnp.exp(-params["k"] * data["t"]) + params["C"] - data["y"]


def toy_data(seed=0, sigma=0.05):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 4.0, 60)
    y = 2.0 * np.exp(-1.3 * t) + 0.5 + sigma * rng.standard_normal(t.size)
    return {"t": t, "y": y}


def test_generic_fit_matches_scipy_curve_fit():
    data = toy_data()
    result = fit(decay, {"A": 1.0, "k": 0.5, "C": 0.1}, data, transforms={"C": "identity"})
    popt, pcov = curve_fit(lambda t, A, k, C: A * np.exp(-k * t) + C, data["t"], data["y"], p0=[1.0, 0.5, 0.1])
    assert result.converged and result.iterations < 30
    np.testing.assert_allclose([result.values[n] for n in "AkC"], popt, rtol=1e-6)
    np.testing.assert_allclose(result.covariance, pcov, rtol=1e-4)  # delta method = curve_fit's covariance
    sd = np.sqrt(np.diag(pcov))
    lo, hi = result.ci95["C"]  # identity: symmetric
    assert (lo, hi) == pytest.approx((popt[2] - 1.959964 * sd[2], popt[2] + 1.959964 * sd[2]), rel=1e-4)
    lo, hi = result.ci95["A"]  # log: symmetric in log A, so lo * hi = A^2
    assert lo * hi == pytest.approx(result.values["A"] ** 2, rel=1e-12) and lo < popt[0] < hi
    assert result.dof == 57 and result.n_obs == 60
    assert result.rmse == pytest.approx(np.sqrt(np.mean(result.residuals**2)))


def test_the_result_carries_its_residuals_as_a_function_of_the_fit_coordinates():
    """``residual_function(u)`` is the fit's own model (data and fixed values bound): at the optimum
    it gives the stored residuals, elsewhere the residuals of ``to_values(u)`` computed by hand."""
    data = toy_data(seed=3)
    result = fit(decay, {"A": 1.0, "k": 0.5}, data, fixed={"C": 0.1})
    assert result.to_values(result.u) == pytest.approx(result.values, rel=1e-12)
    np.testing.assert_allclose(result.to_u(result.values), result.u, rtol=1e-12)
    at_optimum = result.residual_function(jnp.asarray(result.u))
    np.testing.assert_allclose(at_optimum, result.residuals, rtol=1e-10, atol=1e-14)
    u = jnp.asarray(result.u) + jnp.asarray([0.3, -0.2])
    by_hand = np.exp(float(u[0])) * np.exp(-np.exp(float(u[1])) * data["t"]) + 0.1 - data["y"]
    np.testing.assert_allclose(jax.jit(result.residual_function)(u), by_hand, rtol=1e-12)
    chain = np.stack([result.u, result.u + 1.0])  # (S, P): samples map to values column by column
    assert result.to_values(chain)["A"] == pytest.approx(np.exp(chain[:, 0]), rel=1e-12)


def test_generic_fit_lbfgs_fixed_and_explicit_starts():
    data = toy_data(seed=1)
    lm = fit(decay, {"A": 1.0, "k": 0.5}, data, fixed={"C": 0.5})
    lbfgs = fit(decay, {"A": 1.0, "k": 0.5}, data, fixed={"C": 0.5}, method="lbfgs", max_iter=200)
    assert lm.converged and lbfgs.converged
    assert lbfgs.values == pytest.approx(lm.values, rel=1e-5)
    assert lm.fixed == {"C": 0.5} and lm.names == ("A", "k")
    starts = [{"A": 1.0, "k": 0.5}, {"A": 50.0, "k": 20.0}, {"k": 3.0}]
    multi = fit(decay, {"A": 1.0, "k": 0.5}, data, fixed={"C": 0.5}, starts=starts)
    assert len(multi.starts) == 3 and multi.values == pytest.approx(lm.values, rel=1e-6)
    assert multi.starts[2]["start"] == pytest.approx({"A": 1.0, "k": 3.0})


def product(params, data):
    return params["A"] * params["B"] * jnp.exp(-params["k"] * data["t"]) - data["y"]


def test_unidentifiable_combination_is_reported():
    data = toy_data(seed=2)
    data["y"] = data["y"] - 0.5
    result = fit(product, {"A": 1.0, "B": 1.0, "k": 1.0}, data)
    assert not result.identifiable["A"] and not result.identifiable["B"] and result.identifiable["k"]
    assert result.ci95["A"] == (0.0, np.inf)
    assert any(w.startswith("A:") and "not identifiable" in w for w in result.warnings)
    weakest = result.weakest_direction()  # d(log A) = -d(log B): only A*B matters
    assert weakest["A"] == pytest.approx(-weakest["B"], abs=1e-6)
    assert abs(weakest["A"]) == pytest.approx(2**-0.5, abs=1e-6) and abs(weakest["k"]) < 1e-6
    assert result.values["A"] * result.values["B"] == pytest.approx(2.0, rel=0.05)


def test_transform_and_argument_errors():
    assert parse_transform("interval:0:4").forward(np.array(0.0)) == pytest.approx(2.0)
    with pytest.raises(ValueError, match="unknown transform"):
        parse_transform("sqrt")
    with pytest.raises(ValueError, match="lo < hi"):
        parse_transform("interval:4:0")
    data = toy_data()
    with pytest.raises(ValueError, match="k: start value must be inside"):
        fit(decay, {"A": 1.0, "k": 5.0, "C": 0.0}, data, transforms={"k": "interval:0:4", "C": "identity"})
    with pytest.raises(ValueError, match="both free and fixed"):
        fit(decay, {"A": 1.0, "k": 1.0, "C": 0.0}, data, fixed={"C": 0.0})
    with pytest.raises(ValueError, match="log parameter"):
        fit(decay, {"A": -1.0, "k": 1.0}, data, transforms={"A": "log"}, fixed={"C": 0.0})


def test_residuals_that_ignore_the_parameters_stop_as_not_converged():
    # A zero Jacobian (e.g. a model saturated far from the data) has no direction to move in: the
    # start must not be reported as converged at iteration 0.
    data = toy_data(seed=3)
    result = fit(lambda params, d: 0.0 * params["A"] + d["y"], {"A": 1.0}, data, starts=1)
    assert not result.converged
    assert "zero Jacobian" in result.reason
