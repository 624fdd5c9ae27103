"""The family of published models (issue 31) on the seam: each model's simulate against an independent
scipy solve (or its closed form) written here, the fused batch against simulate's metrics, jax.grad of
the peak force against a central difference, fit_stances on a synthetic stance of the model, the
``models`` command and ``--model``."""

import json
import math
import subprocess
import sys

import jax
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import wobblejax as wj
from wobblejax.models import MODELS

G = 9.80665 if abs(wj.GRAVITY - 9.80665) < 1e-12 else wj.GRAVITY
NEW = ("liu_nigg_2000_lower_velocity", "ly_2010", "two_mass", "clark_2017")
V0 = 0.9
T1 = 0.12


def _law(x, v, s, area):
    """The contact law of section 2 in numpy: A_c [a x^b + c x^d sign(v)|v|^e]+ for x > 0."""
    if x <= 0:
        return 0.0
    return max(area * (s["a"] * x ** s["b"] + s["c"] * x ** s["d"] * np.sign(v) * abs(v) ** s["e"]), 0.0)


def _values(model):
    body, shoe = model.default_body(), model.default_shoe()
    p = {n: float(getattr(body, n)) for n in model.body_fields}
    p.update({n: float(getattr(shoe, n)) for n in wj.Shoe.FIELDS})
    return p


def _reference(name, p, ts, v0=V0, area=None):
    """GRF (N) at ts from a scipy DOP853 solve of the model's equations written here (rtol 1e-11)."""
    model = MODELS[name]
    area = model.default_area if area is None else area
    if name == "clark_2017":
        m1 = p["m1_fraction"] * p["mb"]
        j1 = m1 * (v0 + G * p["dt1"])
        j2 = p["mb"] * G * (p["tc"] + p["ta"]) - j1
        f1 = np.where(ts <= 2 * p["dt1"], j1 / p["dt1"] * 0.5 * (1 - np.cos(np.pi * ts / p["dt1"])), 0.0)
        f2 = np.where(ts <= p["tc"], j2 / p["tc"] * (1 - np.cos(2 * np.pi * ts / p["tc"])), 0.0)
        return np.maximum(f1 + f2, 0.0)

    def four(x1, x2, x3, x4, v1, v2, v3, v4):
        leg = p["k1"] * (x1 - x3) + p["c1"] * (v1 - v3)
        low = p["k2"] * (x1 - x2) + p["c2"] * (v1 - v2)
        up = p["k3"] * (x2 - x3)
        wob = (p["k4"] + p["k5"]) * (x3 - x4) + p["c4"] * (v3 - v4)
        return leg + low, [(low - up) / p["m2"], (leg + up - wob) / p["m3"], wob / p["m4"]]

    if name == "liu_nigg_2000_lower_velocity":

        def rhs(t, y):
            out, rest = four(*y)
            f = _law(y[0], y[4], p, area)
            return [*y[4:], G - (f + out) / p["m1"], *(G + r for r in rest)]

        y0, ground = [0, 0, 0, 0, 0.3 * v0, 0.3 * v0, v0, v0], lambda y: _law(y[0], y[4], p, area)
    elif name == "ly_2010":

        def gnd(xs, vs):
            return max(p["kg"] * xs + p["cg"] * vs, 0.0) if xs > 0 else 0.0

        def rhs(t, y):
            xs, x1, x2, x3, x4, vs, v1, v2, v3, v4 = y
            mid = _law(x1 - xs, v1 - vs, p, area)
            out, rest = four(x1, x2, x3, x4, v1, v2, v3, v4)
            return [vs, v1, v2, v3, v4, G + (mid - gnd(xs, vs)) / p["ms"], G - (mid + out) / p["m1"],
                    *(G + r for r in rest)]  # fmt: skip

        y0, ground = [0.0] * 5 + [v0] * 5, lambda y: gnd(y[0], y[5])
    else:  # two_mass

        def rhs(t, y):
            x1, x2, v1, v2 = y
            spring = p["k2"] * (x2 - x1) + p["c2"] * (v2 - v1)
            return [v1, v2, G + (spring - _law(x1, v1, p, area)) / p["m1"], G - spring / p["m2"]]

        y0, ground = [0, 0, 0.3 * v0, v0], lambda y: _law(y[0], y[2], p, area)
    sol = solve_ivp(rhs, (0, ts[-1]), y0, method="DOP853", rtol=1e-11, atol=1e-14, t_eval=ts)
    assert sol.success
    return np.array([ground(y) for y in sol.y.T])


def _y0(name, v0=V0):
    model = MODELS[name]
    if name in ("liu_nigg_2000_lower_velocity", "two_mass"):
        return model.touchdown_state(v0, v_lower_ratio=0.3)
    return model.touchdown_state(v0)


@pytest.mark.parametrize("name", NEW)
def test_each_model_matches_an_independent_scipy_solve(name):
    model = MODELS[name]
    run = wj.simulate(model.default_body(), model.default_shoe(), y0=_y0(name), t1=T1, model=name)
    assert int(run.status) == 0 and run.model is model
    ts = np.asarray(run.ts)
    expected = _reference(name, _values(model), ts)
    np.testing.assert_allclose(np.asarray(run.grf), expected, rtol=0, atol=1e-6 * expected.max())
    assert model.name in wj.models.MODELS and model.citation and all(p.unit is not None for p in model.parameters())


@pytest.mark.slow  # compiles each model's fused loop: 50-120 s a model on 2 loaded cores
@pytest.mark.parametrize("name", NEW)
def test_the_fused_batch_equals_simulates_metrics(name):
    model = MODELS[name]
    body = model.default_body()
    v0s = np.array([0.7, 1.1])
    out = wj.simulate_batch(body, model.default_shoe(), v0s, t1=0.25, model=name)
    assert out.status.tolist() == [0, 0]
    for k, v0 in enumerate(v0s):
        single = wj.metrics(wj.simulate(body, model.default_shoe(), v0=v0, t1=0.25, model=name))
        for key in ("impact_peak", "active_peak", "active_time", "contact_time"):
            a, b = float(getattr(out.metrics, key)[k]), float(getattr(single, key))
            assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-5, abs=1e-7), (key, a, b)
    # the same members as a sweep of the model over v0: the same compiled batch, the same numbers
    swept = wj.sweep(model=name, v0=v0s, t1=0.25)
    assert swept.model == model and swept.grid["v0"].tolist() == v0s.tolist()
    np.testing.assert_array_equal(swept.metrics.impact_peak, out.metrics.impact_peak)
    np.testing.assert_array_equal(swept.metrics.active_peak, out.metrics.active_peak)
    with pytest.raises(ValueError, match="unknown sweep parameter 'm9'"):
        wj.sweep(model=name, m9=[1.0, 2.0])


@pytest.mark.slow  # compiles each model's derivative programs: 40-90 s a model on 2 loaded cores
@pytest.mark.parametrize("name", NEW)
def test_the_gradient_of_the_peak_force_matches_a_central_difference(name):
    model = MODELS[name]
    field = {"ly_2010": "kg", "two_mass": "k2", "clark_2017": "tc"}.get(name, "k1")
    values = {n: getattr(model.default_body(), n) for n in model.body_fields}

    def peak(x):
        body = model.make_body({**values, field: x})
        return wj.metrics(wj.simulate(body, model.default_shoe(), v0=V0, t1=0.3, model=name)).active_peak

    x0 = float(values[field])
    grad = float(jax.jit(jax.grad(peak))(x0))  # jitted: one program (eager jax.grad compiles many)
    h = 1e-4 * x0
    peak = jax.jit(peak)  # the model's record checks its concrete defaults inside jit too
    fd = (float(peak(x0 + h)) - float(peak(x0 - h))) / (2 * h)
    assert math.isfinite(grad) and grad == pytest.approx(fd, rel=1e-4, abs=1e-9 * abs(float(peak(x0))) / x0)


def _synthetic_trial(name, truth, v0s, rate=1000.0):
    """A force-plate trace of the model at ``truth``: each stance its GRF from touchdown to the active
    peak plus 30 ms, then a linear fall to 0 over 40 ms, then 120 ms of flight."""
    model = MODELS[name]
    body, shoe = model.make_body(truth), model.make_shoe(truth)
    parts, t0 = [np.zeros(int(0.05 * rate))], 0
    for v0 in v0s:
        options = {n: truth[n] for n in ("v_lower_ratio",) if n in truth}  # the touchdown option, if fitted
        y0 = model.touchdown_state(v0, **options)
        run = wj.simulate(body, shoe, y0=y0, t1=0.3, save_dt=1 / rate, model=name)
        m = wj.metrics(run)
        end = float(m.active_time) + 0.03 if not bool(m.took_off) else float(m.contact_time)
        f = np.asarray(run.grf)[: int(end * rate)]
        fall = np.linspace(f[-1], 0.0, int(0.04 * rate)) if not bool(m.took_off) else np.zeros(0)
        parts += [f, fall, np.zeros(int(0.12 * rate))]
    force = np.concatenate(parts)
    t = np.arange(force.size) / rate + t0
    return wj.stances(wj.ForcePlate(t, force, rate))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["two_mass", "clark_2017", "liu_nigg_2000_lower_velocity", "ly_2010"])
def test_fit_stances_recovers_the_parameters_of_a_synthetic_stance(name):
    model = MODELS[name]
    free = {"two_mass": ("k2", "a"), "clark_2017": ("tc", "dt1"), "ly_2010": ("k1", "kg"),
            "liu_nigg_2000_lower_velocity": ("k1", "v_lower_ratio")}[name]  # fmt: skip
    base = model.columns(model.default_body(), model.default_shoe())
    truth = {**base, **{n: base.get(n, 1.0) * 1.3 if n != "v_lower_ratio" else 0.6 for n in free}}
    mass = sum(truth[n] for n in model.body_fields if n.startswith("m") and n != "m1_fraction") or truth["mb"]
    found = _synthetic_trial(name, truth, [0.8, 1.0])
    start = model.make_body(base) if name != "clark_2017" else model.body_for_mass(truth["mb"])
    fit = wj.fit_stances(found, model=name, body=start, mass=mass, free=free, screen=0, max_iter=40)  # from 30% off
    assert fit.model_spec is model and fit.r2 > 0.999
    for n in free:
        assert fit.values[n] == pytest.approx(truth[n], rel=2e-2), (n, fit.values[n], truth[n])


def test_the_default_free_sets_and_shoes():
    assert MODELS["liu_nigg_2000"].free_default() == wj.StanceFit.DEFAULT_FREE
    assert MODELS["liu_nigg_2000_lower_velocity"].free_default() == wj.StanceFit.DEFAULT_FREE + ("v_lower_ratio",)
    two = MODELS["two_mass"]
    assert two.default_area == 1.0 and (two.default_shoe().b, two.default_shoe().d, two.default_shoe().e) == (1, 0, 1)
    assert [p.name for p in two.parameters()] == ["m1", "m2", "k2", "c2", "a", "c", "area", "v_lower_ratio", "x_upper"]
    assert "area" not in [p.name for p in MODELS["clark_2017"].parameters()]
    with pytest.raises(ValueError, match="unknown free parameter 'k1'"):
        wj.fit_stances(_fake_stances(), model="clark_2017", free=("k1",), mass=70.0, screen=0)


def _fake_stances():
    rate, t = 1000.0, np.arange(0.0, 1.5, 1e-3)
    phase = (t - 0.05) % 0.37
    return wj.stances(wj.ForcePlate(t, np.where((t > 0.05) & (phase < 0.25), 1800 * np.sin(np.pi * phase / 0.25), 0.0),
                                    rate))  # fmt: skip


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "wobblejax.cli", *args], capture_output=True, text=True)


def test_the_models_command_lists_every_model_with_its_parameters():
    text = _cli("models")
    assert text.returncode == 0, text.stderr
    for name, model in MODELS.items():
        if name in ("liu_nigg_2000",) + NEW:
            assert name in text.stdout and model.citation in text.stdout
    out = _cli("models", "--json")
    data = json.loads(out.stdout)
    assert data["default"] == "liu_nigg_2000"
    by = {m["name"]: m for m in data["models"]}
    assert set(NEW) <= set(by)
    k2 = next(p for p in by["two_mass"]["parameters"] if p["name"] == "k2")
    assert k2["unit"] == "N/m" and k2["default"] == 1.5e4 and k2["high"] is None and k2["source"]
    assert by["liu_nigg_2000"]["default_free"] == list(wj.StanceFit.DEFAULT_FREE)


@pytest.mark.parametrize("command", [["simulate"], ["fit-body", "trial.csv", "--rate", "300"], ["identify", "t.csv"]])
def test_an_unknown_model_is_one_line_and_exit_2(command):
    out = _cli(*command, "--model", "nope")
    assert out.returncode == 2 and out.stderr.count("\n") == 1
    assert "unknown model 'nope'" in out.stderr and "two_mass" in out.stderr and "clark_2017" in out.stderr


def test_a_sweep_of_each_model_varies_its_own_parameters():
    from wobblejax._names import GRID_NAMES
    from wobblejax._sweep import grid_names

    assert grid_names(MODELS["liu_nigg_2000"]) == GRID_NAMES
    for name, model in MODELS.items():
        names = grid_names(model)
        assert set(model.body_fields) <= set(names) and "v0" in names
        assert set(model.shoe_fields) <= set(names)
        assert ("r_lm" in names) == ({"m1", "m2"} <= set(model.body_fields)), name
