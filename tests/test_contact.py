"""The contact law: finite values and gradients at x = 0, rebound, clipping, non-integer exponents."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wobblejax as wj

HARD = wj.Shoe.hard()


def test_formula_in_compression():
    x, v = 0.004, 0.3
    expected = 2.0 * (1e6 * x**1.38 + 2e4 * x**0.75 * v**1.0)
    assert float(wj.contact_force(x, v, HARD, 2.0)) == pytest.approx(expected, rel=1e-14)


def test_zero_out_of_contact_and_at_contact():
    for x in (-0.01, 0.0):
        assert float(wj.contact_force(x, 0.5, HARD, 2.0)) == 0.0


@pytest.mark.parametrize("v", [0.6, 0.0, -0.3])
def test_gradient_finite_and_zero_at_x0(v):
    gx, gv = jax.grad(wj.contact_force, argnums=(0, 1))(0.0, v, HARD, 2.0)
    assert float(gx) == 0.0 and float(gv) == 0.0
    g_shoe = jax.grad(lambda s: wj.contact_force(0.0, v, s, 2.0))(HARD)
    assert all(float(leaf) == 0.0 for leaf in jax.tree_util.tree_leaves(g_shoe))


def test_gradient_finite_just_inside_contact():
    gx = jax.grad(wj.contact_force)(1e-12, 0.6, HARD, 2.0)
    assert np.isfinite(float(gx)) and float(gx) > 0


def test_rebound_uses_signed_power_and_clips_at_zero():
    shoe = wj.Shoe(a=1e6, b=1.5, c=2e4, d=0.75, e=1.3)  # non-integer e: |v|^e with the sign of v
    x, v = 0.003, -0.2
    raw = 1e6 * x**1.5 - 2e4 * x**0.75 * abs(v) ** 1.3
    assert float(wj.contact_force(x, v, shoe, 1.0)) == pytest.approx(max(raw, 0.0), rel=1e-13)
    # a fast rebound would pull: the ground cannot, F is clipped at 0 with a zero gradient
    assert float(wj.contact_force(x, -5.0, shoe, 1.0)) == 0.0
    gv = jax.grad(wj.contact_force, argnums=1)(x, -5.0, shoe, 1.0)
    assert float(gv) == 0.0


def test_gradient_at_zero_velocity_non_integer_exponent():
    shoe = wj.Shoe(a=1e6, b=1.5, c=2e4, d=0.75, e=0.8)
    g = jax.grad(wj.contact_force, argnums=1)(0.003, 0.0, shoe, 1.0)
    assert np.isfinite(float(g))


def test_vectorised():
    x = jnp.linspace(-0.001, 0.005, 7)
    f = wj.contact_force(x, jnp.full_like(x, 0.5), HARD, 2.0)
    assert f.shape == (7,) and np.all(np.asarray(f)[:2] == 0) and np.all(np.diff(np.asarray(f)[1:]) > 0)


def test_log_positive_is_within_two_ulp_of_numpy():
    """The batch loop's logarithm (``_fast_log.log_positive``, bit arithmetic and a series) against numpy's
    over the whole range of normal float64 numbers (XLA's CPU code flushes subnormals to 0), near 1,
    and at the deformations and speeds of a run."""
    from wobblejax._fast_log import log_positive

    rng = np.random.default_rng(3)
    x = np.concatenate([
        10.0 ** rng.uniform(-307, 308, 100_000), rng.uniform(0.5, 2.0, 100_000), 1 + rng.uniform(-1e-6, 1e-6, 20_000),
        10.0 ** rng.uniform(-9, 1, 100_000), np.array([2.0**-1022, 1.0, 2.0, np.sqrt(2.0), 1.7976931348623157e308]),
    ])  # fmt: skip
    got, want = np.asarray(jax.jit(log_positive)(x)), np.log(x)
    ulp = np.abs(got - want) / np.spacing(np.maximum(np.abs(want), np.finfo(float).tiny))
    assert ulp.max() <= 2.0, x[np.argmax(ulp)]
    assert got[x == 1.0][0] == 0.0


def test_log_positive_derivatives_are_those_of_log():
    from wobblejax._fast_log import log_positive

    for x in (1e-7, 0.37, 1.0, 3.5e4):
        assert float(jax.grad(log_positive)(x)) == pytest.approx(1 / x, rel=1e-15)
        assert float(jax.grad(jax.grad(log_positive))(x)) == pytest.approx(-1 / x**2, rel=1e-15)


def test_the_contact_law_with_the_loops_log_is_the_law():
    """The batch loop's contact law (``log=log_positive``) against the default one (XLA's log), in
    compression, rebound and out of contact, and its derivatives along (x, v)."""
    from wobblejax._fast_log import log_positive

    rng = np.random.default_rng(5)
    x = np.concatenate([10.0 ** rng.uniform(-9, -1.5, 2000), [-1e-3, 0.0]])
    v = np.concatenate([rng.uniform(-2.0, 2.0, 2000), [0.5, 0.0]])
    for shoe in (HARD, wj.Shoe.soft()):
        def law(x, v, log, shoe=shoe):
            return wj.contact_force(x, v, shoe, 2.0, log=log)

        want, got = law(x, v, jnp.log), law(x, v, log_positive)
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=0)
        d_want = jax.vmap(jax.grad(law, argnums=(0, 1)), (0, 0, None))(x, v, jnp.log)
        d_got = jax.vmap(jax.grad(law, argnums=(0, 1)), (0, 0, None))(x, v, log_positive)
        for a, b in zip(d_got, d_want, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-13, atol=0)
