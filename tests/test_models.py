"""The seam of issue 30: a model is a value. The default (Liu & Nigg 2000) keeps today's numbers; a test
model (``tests/_one_mass.py``: one module, one registration) runs through simulate, the fused batch,
``jax.grad`` and ``fit_stances``, each against an independent scipy solve of its ODE."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from _one_mass import Mass, OneMass
from scipy.integrate import solve_ivp

import wobblejax as wj
from wobblejax.models import DEFAULT, MODELS, LiuNigg2000, get_model

ONE = wj.register_model(OneMass())  # the one registration line
SHOE = ref.HARD
M, V0 = 10.0, 1.0


def _reference(m=M, v0=V0, shoe=SHOE, area=2.0, t1=0.05, y0=None, t_eval=None):
    """scipy's DOP853 of m dv/dt = m g - F(x, v), rtol 1e-10: (ts, GRF (N), solution)."""

    def rhs(t, y):
        return [y[1], ref.G - float(ref.grf(y[0], y[1], shoe, area)) / m]

    y0 = [0.0, v0] if y0 is None else y0
    ts = np.linspace(0.0, t1, 50001) if t_eval is None else t_eval
    sol = solve_ivp(rhs, (0.0, t1), y0, method="DOP853", rtol=1e-10, atol=1e-13, t_eval=ts, dense_output=True)
    assert sol.success
    return sol.t, ref.grf(sol.y[0], sol.y[1], shoe, area), sol


def _peak(m=M, v0=V0, shoe=SHOE):
    """The reference's impact peak (N, s): the first maximum of F, refined on the dense solution."""
    ts, f, sol = _reference(m, v0, shoe)
    i = int(np.argmax((f[1:-1] > f[:-2]) & (f[1:-1] >= f[2:]))) + 1
    fine = np.linspace(ts[i - 1], ts[i + 1], 4001)
    y = sol.sol(fine)
    force = ref.grf(y[0], y[1], shoe, 2.0)
    return float(force.max()), float(fine[np.argmax(force)])


def test_the_registry_and_the_default_models_parameter_space():
    assert MODELS["liu_nigg_2000"] is DEFAULT and get_model("liu_nigg_2000") is DEFAULT and get_model(ONE) is ONE
    assert wj.get_model("one_mass") is ONE and wj.models.MODELS["one_mass"] is ONE
    with pytest.raises(ValueError, match="unknown model 'nope'"):
        get_model("nope")
    with pytest.raises(TypeError):
        wj.register_model("liu_nigg_2000")
    params = {p.name: p for p in DEFAULT.parameters()}
    assert tuple(params) == wj.Body.FIELDS + wj.Shoe.FIELDS + ("area", "v_lower_ratio")
    assert params["k1"].unit == "N/m" and params["k1"].default == 6e3 and "Table 1" in params["k1"].source
    assert params["b"].default == 1.38 and params["b"].high == 4.0 and params["m1"].low_open
    assert DEFAULT.units()["v0"] == "m/s" and DEFAULT.state_names == wj.STATE_NAMES
    assert LiuNigg2000() == DEFAULT and hash(LiuNigg2000()) == hash(DEFAULT)  # a value: a static argument
    # the touchdown option is the model's: m1 and m2 at the ratio times v0
    np.testing.assert_array_equal(DEFAULT.touchdown_state(0.7, v_lower_ratio=2.0), [0, 0, 0, 0, 1.4, 1.4, 0.7, 0.7])
    np.testing.assert_array_equal(DEFAULT.touchdown_state(0.7), wj.touchdown_state(0.7))
    with pytest.raises(NotImplementedError):
        ONE.energy(jnp.zeros(2), Mass(), wj.Shoe.hard(), 2.0)


def test_the_default_model_keeps_its_numbers():
    """Outputs of main before the seam (same inputs), to 1e-12; ``model=`` given or not, bit for bit."""
    run = wj.simulate(wj.Body(), wj.Shoe.hard(), v0=0.6)
    again = wj.simulate(wj.Body(), wj.Shoe.hard(), v0=0.6, model="liu_nigg_2000")
    np.testing.assert_array_equal(run.grf, again.grf)
    assert run.model is DEFAULT and int(run.num_steps) == 116
    np.testing.assert_allclose(np.asarray(run.grf)[[100, 500, 2000]], [895.2391344580667, 678.7721471063039, 1125.8489147295934],
                               rtol=1e-12)  # fmt: skip
    m = wj.metrics(run)
    expected = (910.4220257047987, 0.008682646378877902, 166862.77333475306, 1154.0740191895827)
    got = (m.impact_peak, m.impact_time, m.max_loading_rate, m.active_peak)
    np.testing.assert_allclose(np.array(got, float), expected, rtol=1e-12)
    soft = wj.metrics(wj.simulate(wj.Body(), wj.Shoe.soft(), v0=1.0))
    np.testing.assert_allclose([soft.impact_peak, soft.loading_rate], [1095.2253899033726, 123558.4818133262],
                               rtol=1e-12)  # fmt: skip
    rng = np.random.default_rng(1)
    n = 16
    bodies = wj.Body(k1=6e3 * np.exp(rng.uniform(-0.5, 0.5, n)), c1=300 * np.exp(rng.uniform(-0.5, 0.5, n)))
    shoes = wj.Shoe(a=1e6, b=rng.uniform(0.6, 1.6, n), c=2e4, d=rng.uniform(0.4, 1.0, n), e=1.0)
    batch = wj.simulate_batch(bodies, shoes, rng.uniform(0.4, 1.4, n)).metrics
    np.testing.assert_allclose(batch.impact_peak[:3], [2422.5480468655396, 1110.9686716204199, 1332.6799801852385],
                               rtol=1e-12)  # fmt: skip
    np.testing.assert_allclose(batch.max_loading_rate[:3], [4220307.546267423, 182815.6233725606, 348862.0141474182],
                               rtol=1e-12)  # fmt: skip


def test_a_one_mass_model_through_simulate_and_metrics_matches_scipy():
    run = wj.simulate(Mass(M), wj.Shoe(**SHOE), v0=V0, t1=0.05, model=ONE)
    assert run.states.shape == (501, 2) and run.model is ONE
    ts, f, _ = _reference(t_eval=np.asarray(run.ts))
    np.testing.assert_allclose(run.grf, f, rtol=0, atol=1e-6 * f.max())
    peak, t_peak = _peak()
    m = wj.metrics(run)
    assert bool(m.has_impact_peak)
    assert float(m.impact_peak) == pytest.approx(peak, rel=1e-7)
    assert float(m.impact_time) == pytest.approx(t_peak, abs=2e-6)
    with pytest.raises(ValueError, match=r"y0 must have shape \(2,\)"):
        wj.simulate(Mass(M), wj.Shoe(**SHOE), y0=np.zeros(8), model=ONE)


def test_a_one_mass_model_through_the_fused_batch():
    masses, v0s = np.array([6.0, 10.0, 20.0, -1.0]), np.array([0.8, 1.0, 1.3, 1.0])
    bodies = jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(Mass()), [masses])  # m < 0: status 1
    out = wj.simulate_batch(bodies, wj.Shoe(**SHOE), v0s, t1=0.05, model=ONE)
    assert out.status.tolist() == [0, 0, 0, 1]
    for k in range(3):
        peak, t_peak = _peak(masses[k], v0s[k])
        assert out.metrics.impact_peak[k] == pytest.approx(peak, rel=1e-6)
        assert out.metrics.impact_time[k] == pytest.approx(t_peak, abs=5e-6)
        single = wj.metrics(wj.simulate(Mass(masses[k]), wj.Shoe(**SHOE), v0=v0s[k], t1=0.05, model=ONE))
        assert out.metrics.max_loading_rate[k] == pytest.approx(float(single.max_loading_rate), rel=1e-4)
    assert np.isnan(out.metrics.impact_peak[3])


def test_the_gradient_of_the_one_mass_impact_peak_matches_scipy_finite_differences():
    def peak(m, v0):
        return wj.metrics(wj.simulate(Mass(m), wj.Shoe(**SHOE), v0=v0, t1=0.05, model=ONE)).impact_peak

    d_m, d_v0 = jax.jit(jax.grad(peak, argnums=(0, 1)))(M, V0)  # jitted: one program (eager: many)
    h = 1e-4
    fd_m = (_peak(M * (1 + h))[0] - _peak(M * (1 - h))[0]) / (2 * h * M)
    fd_v0 = (_peak(v0=V0 * (1 + h))[0] - _peak(v0=V0 * (1 - h))[0]) / (2 * h * V0)
    assert float(d_m) == pytest.approx(fd_m, rel=1e-4)
    assert float(d_v0) == pytest.approx(fd_v0, rel=1e-4)


@pytest.mark.slow
def test_a_one_mass_model_through_fit_stances_on_the_shipped_trial():
    found = wj.stances(wj.read_force_plate(wj.example_trial(), rate=300, vertical="Fy"))
    fit = wj.fit_stances(found, model="one_mass", body=Mass(8.0), free=("m", "a", "c"), which=[0, 1], screen=8,
                         starts=1, max_iter=15)  # fmt: skip
    assert fit.model_spec is ONE and set(fit.values) == {"m", "a", "c"} and isinstance(fit.body, Mass)
    # one mass on the contact law cannot follow a runner's two-peaked force (R^2 < 0 here): what this checks
    # is that the seam carries the model through the fit, not how well it fits
    assert math.isfinite(fit.r2) and fit.r2 < 1 and fit.to_dict()["units"]["m"] == "kg"
    assert fit.touchdown_state(0).shape == (2,) and fit.touchdown_state(0)[1] == pytest.approx(fit.v0[0])
    # each fitted stance curve is the scipy solve of the fitted one-mass model at its offset
    shoe = {**SHOE, "a": fit.values["a"], "c": fit.values["c"]}
    for k in range(2):
        t = np.maximum(fit.ts[k] + fit.dt[k], 0.0)
        _, f, _ = _reference(fit.values["m"], fit.v0[k], shoe, t1=float(t.max()) + 1e-3, t_eval=np.unique(t))
        expected = np.interp(t, np.unique(t), f)
        np.testing.assert_allclose(fit.model[k], expected, rtol=0, atol=1e-5 * np.max(np.abs(expected)))
    with pytest.raises(ValueError, match="unknown free parameter 'k1'"):
        wj.fit_stances(found, model=ONE, body=Mass(8.0), free=("k1",), screen=0)


def test_the_first_use_of_the_package_may_be_inside_a_traced_function():
    """``wj.metrics`` looked up for the first time inside ``jax.jit`` imports the models while tracing: no
    module-level constant may become a tracer (a fresh interpreter: the import happens in the trace)."""
    import subprocess
    import sys

    code = ("import jax, wobblejax as wj\n"
            "run = lambda m1: wj.simulate(wj.Body(m1=m1), wj.Shoe.hard(), v0=1.0, t1=0.06)\n"
            "print(float(jax.jit(lambda m1: wj.metrics(run(m1)).impact_peak)(6.15)))\n")  # fmt: skip
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-1500:]
    assert 1000 < float(run.stdout.split()[-1]) < 3000  # N: Table 1's hard-shoe impact peak at 1 m/s
