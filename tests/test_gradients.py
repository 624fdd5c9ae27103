"""Gradients through metrics(simulate(...)) against central finite differences of the scipy reference.

Finite differences: relative step 1e-4 of each parameter, on the DOP853 reference (rtol 1e-10); the
JAX side is solved at rtol 1e-10 too, so both sides approximate the same exact derivative. At this
step the truncation error (~h^2) and the reference's solver noise (~1e-10 F / h) both stay below
~1e-6 in elasticity units; the tolerances below are ~3-10x the largest disagreement seen.
"""

import functools
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from scipy.optimize import brentq

import wobblejax as wj
from wobblejax._sensitivity import PARAMETERS, gradient, sensitivity

METRICS = ("impact_peak", "impact_time", "loading_rate", "active_peak")
TIGHT = dict(rtol=1e-10, atol=1e-13)  # JAX solver tolerances for the comparisons with the reference
FD_STEP = 1e-4  # relative central-difference step
REL_TOL = 1e-5  # relative tolerance on a derivative ...
ELASTICITY_TOL = 3e-6  # ... or absolute tolerance on the elasticity (for derivatives near 0)


def _case(name):
    """(body dict, shoe dict, v0) for a named case; random cases like test_simulate's draws."""
    if name in ("hard", "soft"):
        return dict(ref.TABLE1), dict(ref.HARD if name == "hard" else ref.SOFT), 0.6
    seed = int(name.split("-")[1])
    rng = np.random.default_rng(100 + seed)
    body = {k: v * rng.uniform(0.75, 1.25) for k, v in ref.TABLE1.items()}
    shoe = dict(ref.HARD if seed % 2 else ref.SOFT)
    shoe.update(a=shoe["a"] * rng.uniform(0.7, 1.3), b=rng.uniform(1.3, 1.6), c=shoe["c"] * rng.uniform(0.7, 1.3),
                d=rng.uniform(0.65, 0.85), e=rng.uniform(0.9, 1.1))  # fmt: skip
    return body, shoe, float(rng.uniform(0.5, 0.9))


def _ref_metrics(p):
    """Reference metrics; the impact peak located as the root of dF/dt (brentq, xtol 1e-16 s), since
    a bounded scalar search locates a maximum only to ~sqrt(eps) and its time would swamp the FD."""
    body, shoe = {k: p[k] for k in ref.TABLE1}, {k: p[k] for k in ref.HARD}
    out = ref.metrics(body=body, shoe=shoe, v0=p["v0"])
    *_, dense, body, shoe, area = ref.solve(body, shoe, p["v0"])
    t0 = out["impact_time"]
    t = brentq(lambda t: ref.dfdt(dense(t), body, shoe, area), t0 - 2e-4, t0 + 2e-4, xtol=1e-16, rtol=1e-15)
    y = dense(t)
    out["impact_time"], out["impact_peak"] = t, float(ref.grf(y[0], y[4], shoe, area))
    out["loading_rate"] = out["impact_peak"] / t
    return out


@functools.cache
def _finite_differences(name):
    body, shoe, v0 = _case(name)
    base = {**body, **shoe, "v0": v0}
    fd = {m: {} for m in METRICS}
    for p in PARAMETERS:
        h = FD_STEP * abs(base[p])
        up, down = _ref_metrics({**base, p: base[p] + h}), _ref_metrics({**base, p: base[p] - h})
        for m in METRICS:
            fd[m][p] = (up[m] - down[m]) / (2 * h)
    return base, _ref_metrics(base), fd


def _model(name):
    body, shoe, v0 = _case(name)
    return wj.Body(**body), wj.Shoe(**shoe), v0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["hard", "soft", "random-1", "random-2"])
def test_every_derivative_matches_central_differences(name):
    base, values, fd = _finite_differences(name)
    table = sensitivity(*_model(name), metrics=METRICS, **TIGHT)  # forward mode, all 18 inputs
    for m in METRICS:
        assert table.values[m] == pytest.approx(values[m], rel=1e-7), m
        for p in PARAMETERS:
            got, want = table.derivatives[m][p], fd[m][p]
            allowed = REL_TOL * abs(want) + ELASTICITY_TOL * abs(values[m] / base[p])
            assert abs(got - want) <= allowed, f"d {m} / d {p}: {got!r} vs finite differences {want!r}"
            assert table.elasticities[m][p] == pytest.approx(got * base[p] / table.values[m], rel=1e-12)


@pytest.mark.slow
def test_m4_barely_matters_but_its_derivative_is_right():
    # d(impact peak)/dm4 ~ 1e-3 N/kg (elasticity ~5e-5): held to 1e-5 relative, not to the
    # elasticity floor of the test above.
    base, values, fd = _finite_differences("hard")
    table = sensitivity(*_model("hard"), metrics=METRICS, **TIGHT)
    assert abs(table.elasticities["impact_peak"]["m4"]) < 1e-3
    assert table.derivatives["impact_peak"]["m4"] == pytest.approx(fd["impact_peak"]["m4"], rel=1e-5)
    assert table.derivatives["active_peak"]["m4"] == pytest.approx(fd["active_peak"]["m4"], rel=1e-5)


def _metric_vector(body, shoe, v0):
    m = wj.metrics(wj.simulate(body, shoe, v0=v0))  # default adjoint: RecursiveCheckpointAdjoint
    return jnp.stack([getattr(m, n) for n in METRICS])


def _weighted(body, shoe, v0, w):
    return w @ _metric_vector(body, shoe, v0)


# One scalar reverse pass (jax.grad) of w . metrics checks every row of the jacobian at once for a
# random w, at a quarter of the cost of jax.jacrev; module level, so it compiles once.
_grad_weighted = jax.jit(jax.grad(_weighted, argnums=(0, 1, 2)))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["hard", "random-2"])
def test_reverse_mode_agrees_with_forward_mode(name):
    body, shoe, v0 = _model(name)
    table = sensitivity(body, shoe, v0, metrics=METRICS)  # jax.jacfwd with diffrax.ForwardMode
    values = np.array([table.values[m] for m in METRICS])
    w = np.random.default_rng(7).uniform(0.5, 1.5, len(METRICS)) / np.abs(values)  # each metric weighs ~1
    # Plain jax.grad through the public API returns Body/Shoe pytrees of derivatives ...
    d_body, d_shoe, d_v0 = _grad_weighted(body, shoe, jnp.asarray(v0, jnp.float64), jnp.asarray(w))
    assert isinstance(d_body, wj.Body) and isinstance(d_shoe, wj.Shoe)
    # ... equal to the forward-mode jacobian contracted with the same weights (same discrete solve).
    # The two modes accumulate the derivative in different orders: over the ~100 steps to the active
    # peak their rounding differs by up to ~1e-8 relative (measured 7e-9, for k3 and c4, whose
    # derivatives are 1e-6 of the largest); an adjoint error would be orders of magnitude larger.
    for p in PARAMETERS:
        got = float(d_v0 if p == "v0" else getattr(d_body if p in wj.Body.FIELDS else d_shoe, p))
        terms = [w[i] * table.derivatives[m][p] for i, m in enumerate(METRICS)]
        assert got == pytest.approx(sum(terms), rel=1e-7, abs=1e-12 * sum(abs(t) for t in terms)), p


@pytest.mark.slow
def test_vmap_of_grad_equals_a_loop_of_grad_in_both_modes():
    m1, v0 = jnp.array([4.15, 6.15, 8.15]), jnp.array([0.5, 0.6, 0.8])
    bodies = wj.Body(m1=m1, **{f: jnp.full(3, getattr(wj.Body(), f)) for f in wj.Body.FIELDS if f != "m1"})
    shoe = wj.Shoe.soft()
    # gradient() (forward mode by default), batched by jax.vmap: a batch of gradients ...
    value, d_body, d_shoe, d_v0 = jax.vmap(gradient, in_axes=(0, None, 0))(bodies, shoe, v0)
    assert isinstance(d_body, wj.Body) and d_body.m1.shape == (3,)
    for i in range(3):
        # ... equals one gradient() call per member (the same computation, to rounding) ...
        single = gradient(wj.Body(m1=m1[i]), shoe, v0[i])
        np.testing.assert_allclose(value[i], single[0], rtol=1e-12)
        for f in wj.Body.FIELDS:
            np.testing.assert_allclose(getattr(d_body, f)[i], getattr(single[1], f), rtol=1e-10, atol=0)
        for f in wj.Shoe.FIELDS:
            np.testing.assert_allclose(getattr(d_shoe, f)[i], getattr(single[2], f), rtol=1e-10, atol=0)
        np.testing.assert_allclose(d_v0[i], single[3], rtol=1e-10)
        # ... and to gradient(mode="reverse") (one backward sweep; rounding differs, see the test above).
        rev_value, rev_body, rev_shoe, rev_v0 = gradient(wj.Body(m1=m1[i]), shoe, v0[i], mode="reverse")
        np.testing.assert_allclose(rev_value, single[0], rtol=1e-12)
        for f in wj.Body.FIELDS:
            np.testing.assert_allclose(getattr(d_body, f)[i], getattr(rev_body, f), rtol=1e-7, atol=0)
        for f in wj.Shoe.FIELDS:
            np.testing.assert_allclose(getattr(d_shoe, f)[i], getattr(rev_shoe, f), rtol=1e-7, atol=0)
        np.testing.assert_allclose(d_v0[i], rev_v0, rtol=1e-7)
    assert np.all(np.diff(np.asarray(d_body.m1)) != 0), "the members should differ"


def test_bad_gradient_mode_is_refused():
    # The two modes agree member by member in test_vmap_of_grad_equals_a_loop_of_grad_in_both_modes.
    with pytest.raises(ValueError, match="mode must be"):
        gradient(wj.Body(), wj.Shoe.hard(), 0.6, mode="sideways")


@pytest.mark.slow
@pytest.mark.parametrize("v0", [0.6, 1e-3, 0.0])
def test_gradient_is_finite_and_right_at_contact_onset(v0):
    # The GRF 0.1 ms after touchdown, where x1 ~ 1e-5 m and d(x^d)/dx = d x^(d-1) is huge: the
    # derivative w.r.t. every input is finite and matches the reference's finite differences.
    t1, save_dt = 1e-3, 1e-4

    def early_grf(body, shoe, v0):
        return wj.simulate(body, shoe, v0=v0, t1=t1, save_dt=save_dt, **TIGHT).grf[:2]

    body, shoe = wj.Body(), wj.Shoe.hard()
    jac = jax.jit(jax.jacrev(early_grf, argnums=(0, 1, 2)))(body, shoe, jnp.asarray(v0))  # one program
    leaves = jax.tree_util.tree_leaves(jac)
    assert all(np.all(np.isfinite(x)) for x in leaves)
    assert all(float(x[0]) == 0.0 for x in leaves), "at touchdown the force, and its derivative, is 0"
    base = {**ref.TABLE1, **ref.HARD, "v0": v0}
    for p in ("m1", "c1", "a", "b", "d", "e", "v0"):
        h = 1e-4 * abs(base[p]) if base[p] else 1e-6
        f = [ref.solve({k: q[k] for k in ref.TABLE1}, {k: q[k] for k in ref.HARD}, q["v0"], t1=t1, dt=save_dt)[1][1]
             for q in ({**base, p: base[p] + h}, {**base, p: base[p] - h})]  # fmt: skip
        fd = (f[0] - f[1]) / (2 * h)
        got = float((jac[2] if p == "v0" else getattr(jac[0] if p in ref.TABLE1 else jac[1], p))[1])
        force = float(early_grf(body, shoe, v0)[1])
        allowed = REL_TOL * abs(fd) + ELASTICITY_TOL * force / (abs(base[p]) or 1.0)
        assert abs(got - fd) <= allowed, f"d F(0.1 ms) / d {p}: {got!r} vs finite differences {fd!r}"


def test_sensitivity_rejects_unknown_metric():
    with pytest.raises(ValueError, match="unknown metric 'peak'"):
        sensitivity(wj.Body(), wj.Shoe.hard(), metrics=("peak",))


@pytest.mark.slow
def test_cli_json_and_tornado(tmp_path, capsys):
    from wobblejax.cli import main

    png = tmp_path / "tornado.png"
    assert main(["sensitivity", "--shoe", "soft", "--set", "m1=7", "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    metrics = {"impact_peak_N", "impact_time_s", "loading_rate_N_per_s", "active_peak_N"}
    assert set(out) == metrics | {"elasticities", "values", "units", "inputs"}
    assert list(out["impact_peak_N"]) == list(PARAMETERS)
    assert set(out["elasticities"]) == set(out["values"]) == metrics
    # every number has its unit; the inputs are the ones given
    assert out["units"]["impact_peak_N"]["m1"] == "N/kg" and out["units"]["impact_time_s"]["k1"] == "s/(N/m)"
    assert out["units"]["loading_rate_N_per_s"]["b"] == "N/s" and out["units"]["values"]["impact_peak_N"] == "N"
    assert out["inputs"]["body"]["m1"] == 7.0 and out["inputs"]["shoe"]["b"] == wj.Shoe.soft().b
    assert out["inputs"]["v0"] == 0.6 and out["inputs"]["units"]["v0"] == "m/s" and out["inputs"]["version"]
    table = sensitivity(wj.Body(m1=7.0), wj.Shoe.soft())
    assert out["impact_peak_N"]["m1"] == pytest.approx(table.derivatives["impact_peak"]["m1"], rel=1e-12)
    assert out["elasticities"]["active_peak_N"]["m4"] == pytest.approx(
        table.elasticities["active_peak"]["m4"], rel=1e-12
    )
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--set", "m1=-2"], "m1 must be finite and > 0 kg"),
        (["--set", "b=9"], "b must be finite and > 0 and <= 4"),
        (["--metrics", "impact_peak,foo"], "unknown metric 'foo'"),
        (["--plot", "/nonexistent-dir/t.png"], "does not exist"),
    ],
)
def test_cli_bad_input_is_one_line_and_writes_nothing(argv, message, tmp_path, capsys):
    from wobblejax.cli import main

    png = tmp_path / "t.png"
    plot = [] if "--plot" in argv else ["--plot", str(png)]
    assert main(["sensitivity", *argv, *plot]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == [], "nothing may be written on bad input"


def _ref_contact_time(p, t1):
    """The first return of the reference's GRF to zero after its impact peak (brentq on the dense
    DOP853 solution, xtol 1e-15 s)."""
    body, shoe = {k: p[k] for k in ref.TABLE1}, {k: p[k] for k in ref.HARD}
    ts, force, _, dense, body, shoe, area = ref.solve(body, shoe, p["v0"], t1=t1, dt=t1 / 20000)
    peak = int(np.argmax(force > 0.5 * force.max()))
    k = peak + int(np.argmax((force[peak:-1] > 0) & (force[peak + 1 :] <= 0)))
    assert force[k] > 0 >= force[k + 1], "the reference case must take off"
    f_at = ref._force_at(dense, shoe, area)
    return brentq(lambda t: f_at(t) - 1e-9, ts[k], ts[k + 1], xtol=1e-15)


# A member of the wide random draws whose foot leaves the ground at 216 ms as x1 returns to 0 (b > 1:
# F ~ x1^b there, a root of order b, whose Newton step on F gave 1/b of the derivative, 0.76 of it).
LATE_TAKE_OFF = (dict(m1=8.2157, m2=14.8116, m3=16.1791, m4=40.7923, k1=14369.7, k2=13369.5, k3=13601.5,
                      k4=19187.9, k5=47162.4, c1=92.8035, c2=379.994, c4=2058.6),
                 dict(a=832112.0, b=1.31439, c=16112.3, d=2.04319, e=2.04647), 2.21346)  # fmt: skip


@pytest.mark.slow
def test_contact_time_and_its_derivatives_where_x1_returns_to_zero():
    """The take-off's time (bisection on the solution) and its derivatives (the implicit derivative of
    the simple root, here x1's) against the reference's root and its central differences."""
    body, shoe, v0 = LATE_TAKE_OFF
    base, t1 = {**body, **shoe, "v0": v0}, 0.25
    value, d_body, d_shoe, d_v0 = gradient(wj.Body(**body), wj.Shoe(**shoe), v0, "contact_time", **TIGHT)
    expected = _ref_contact_time(base, t1)
    assert abs(float(value) - expected) < 10e-9, (float(value), expected)
    for p in ("m1", "k1", "c1", "a", "b", "c", "d", "e", "v0"):
        h = FD_STEP * abs(base[p])
        up, down = _ref_contact_time({**base, p: base[p] + h}, t1), _ref_contact_time({**base, p: base[p] - h}, t1)
        fd = (up - down) / (2 * h)
        got = float(d_v0 if p == "v0" else getattr(d_body if p in ref.TABLE1 else d_shoe, p))
        allowed = REL_TOL * abs(fd) + ELASTICITY_TOL * expected / abs(base[p])
        assert abs(got - fd) <= allowed, f"d contact_time / d {p}: {got!r} vs finite differences {fd!r}"
