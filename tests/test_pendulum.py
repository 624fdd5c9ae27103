"""The pendulum impact test against an independent scipy solve_ivp written here."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import wobblejax as wj
from wobblejax._pendulum import (
    DEFAULT_MASS,
    DEFAULT_V0,
    default_window,
    elastic_contact_time,
    impact_from_data,
    solve_pendulum,
)

TABLE2 = {"hard": dict(a=1.0e6, b=1.38, c=2.0e4, d=0.75, e=1.0), "soft": dict(a=1.0e6, b=1.56, c=2.0e4, d=0.73, e=1.0)}
DT = 1.5e-4
T1 = 511 * DT  # one window (512 samples) for every case here and in test_fit/test_cli_shoe: one compilation


def scipy_pendulum(shoe, mass, v0, ts, area=1.0):
    """M x'' = -F(x, x'), F = A [a x^b + c x^d sign(v)|v|^e] clipped at 0, until F returns to 0."""
    a, b, c, d, e = (shoe[k] for k in "abcde")

    def raw(x, v):
        xp = max(x, 0.0)
        return area * (a * xp**b + c * xp**d * np.sign(v) * abs(v) ** e)

    def rhs(t, y):
        return [y[1], -max(raw(y[0], y[1]), 0.0) / mass if y[0] > 0 else 0.0]

    def leaves(t, y):
        return raw(y[0], y[1]) if y[1] < 0 else 1.0

    leaves.terminal, leaves.direction = True, -1
    sol = solve_ivp(rhs, (0.0, ts[-1]), [0.0, v0], method="DOP853", rtol=1e-12, atol=1e-15, events=leaves,
                    dense_output=True)  # fmt: skip
    t_leave = sol.t_events[0][0]
    inside = ts < t_leave
    y = sol.sol(ts[inside])
    force = np.array([max(raw(x, v), 0.0) for x, v in y.T])
    return inside, y[0], y[1], force, t_leave, sol.sol(t_leave)[1]


# (rtol, force tolerance relative to the peak, deformation (m), velocity (m/s), contact time (s)):
# the errors scale with the solver tolerance (about 30 rtol), so they are the solver's, not the physics'.
TOLERANCES = {1e-8: (1e-6, 5e-9, 1e-6, 1e-8), 1e-10: (1e-8, 5e-11, 1e-8, 1e-10)}


@pytest.mark.parametrize("name", ["hard", "soft"])
@pytest.mark.parametrize("v0", [0.6, 1.0, 1.5])
@pytest.mark.parametrize("rtol", sorted(TOLERANCES))
def test_matches_scipy(name, v0, rtol):
    tol_f, tol_x, tol_v, tol_t = TOLERANCES[rtol]
    run = wj.pendulum(wj.Shoe(**TABLE2[name]), DEFAULT_MASS, v0, t1=T1, save_dt=DT, rtol=rtol, atol=1e-3 * rtol)
    ts = np.asarray(run.ts)
    inside, x, v, force, t_leave, v_leave = scipy_pendulum(TABLE2[name], DEFAULT_MASS, v0, ts)
    assert bool(run.separated) and int(run.status) == 0
    np.testing.assert_array_equal(np.asarray(run.in_contact), inside)
    np.testing.assert_allclose(np.asarray(run.force)[inside], force, rtol=0, atol=tol_f * force.max())
    np.testing.assert_allclose(np.asarray(run.deformation)[inside], x, rtol=0, atol=tol_x)
    np.testing.assert_allclose(np.asarray(run.velocity)[inside], v, rtol=0, atol=tol_v)
    assert float(run.contact_time) == pytest.approx(t_leave, abs=tol_t)
    assert float(run.separation_velocity) == pytest.approx(v_leave, abs=tol_v)
    # after leaving: no force, free flight at the separation velocity
    assert np.all(np.asarray(run.force)[~inside] == 0)
    np.testing.assert_allclose(np.asarray(run.velocity)[~inside], float(run.separation_velocity), atol=1e-12)


def test_defaults_look_like_a_heel_impact_test():
    """The documented defaults: deformation a few mm to ~1 cm, force of the order of 1 kN."""
    assert (DEFAULT_MASS, DEFAULT_V0) == (8.5, 1.0)
    for name, (x_mm, f_kn, t_ms) in {"hard": (6.9, 1.10, 23.1), "soft": (8.8, 0.75, 30.3)}.items():
        shoe = wj.Shoe(**TABLE2[name])
        run = wj.pendulum(shoe, t1=T1, save_dt=DT)  # default mass and v0
        assert float(run.max_deformation) * 1e3 == pytest.approx(x_mm, abs=0.05)
        assert float(run.peak_force) / 1e3 == pytest.approx(f_kn, abs=0.01)
        assert float(run.contact_time) * 1e3 == pytest.approx(t_ms, abs=0.1)
        assert bool(run.separated) and not bool(run.in_contact[-1])
        assert 0 < float(run.restitution) < 1
        energy = 0.5 * DEFAULT_MASS * (1.0 - float(run.separation_velocity) ** 2)
        assert float(run.energy_absorbed) == pytest.approx(energy)
        # the default window (no t1) holds the whole contact, with room to spare
        assert default_window(shoe, DEFAULT_MASS, DEFAULT_V0) > 1.5 * float(run.contact_time)


def test_undamped_contact_time_closed_form():
    shoe = wj.Shoe(a=1e6, b=1.38, c=0.0, d=0.75, e=1.0)
    t_el = elastic_contact_time(shoe, 8.5, 1.0)
    run = wj.pendulum(shoe, 8.5, 1.0, t1=T1, save_dt=DT)
    assert float(run.contact_time) == pytest.approx(t_el, rel=1e-6)
    assert float(run.restitution) == pytest.approx(1.0, abs=1e-6)  # no damping: elastic rebound


def test_jit_vmap_and_forward_mode_gradients():
    shoe = wj.Shoe.hard()
    ts = jnp.linspace(0.0, T1, int(round(T1 / DT)) + 1)

    def forces(a, v0):
        s = wj.Shoe(a, shoe.b, shoe.c, shoe.d, shoe.e)
        return solve_pendulum(s, 8.5, v0, 1.0, ts, adjoint=diffrax.ForwardMode(), event=False).force

    batch = jax.jit(jax.vmap(forces))  # one compilation for every evaluation below
    a0, h_a, h_v = 1e6, 10.0, 1e-6
    a = jnp.array([a0, a0, a0 + h_a, a0 - h_a, a0, a0])
    v = jnp.array([0.6, 1.0, 1.0, 1.0, 1.0 + h_v, 1.0 - h_v])
    out = batch(a, v)
    for k, v0 in enumerate((0.6, 1.0)):
        single = wj.pendulum(shoe, 8.5, v0, t1=T1, save_dt=DT)
        # the fit's event-free solve and the event solve agree sample by sample
        np.testing.assert_allclose(out[k], single.force, rtol=0, atol=1e-5 * float(single.peak_force))
    jac_a, jac_v = jax.jit(jax.jacfwd(forces, argnums=(0, 1)))(a0, 1.0)
    fd_a = (out[2] - out[3]) / (2 * h_a)
    fd_v = (out[4] - out[5]) / (2 * h_v)
    np.testing.assert_allclose(jac_a, fd_a, rtol=0, atol=1e-4 * float(jnp.max(jnp.abs(fd_a))))
    np.testing.assert_allclose(jac_v, fd_v, rtol=0, atol=1e-4 * float(jnp.max(jnp.abs(fd_v))))


def test_invalid_input():
    with pytest.raises(ValueError, match="mass"):
        wj.pendulum(wj.Shoe.hard(), -1.0, 1.0)
    with pytest.raises(ValueError, match="v0"):
        wj.pendulum(wj.Shoe.hard(), 8.5, 0.0)
    with pytest.raises(ValueError, match="t1"):
        jax.jit(lambda m: wj.pendulum(wj.Shoe.hard(), m, 1.0).force)(8.5)


def test_impact_velocity_from_data_without_velocity_column():
    run = wj.pendulum(wj.Shoe.soft(), 8.5, 0.8, t1=T1, save_dt=DT)
    keep = np.asarray(run.in_contact)
    t, x, f = (np.asarray(a)[keep] for a in (run.ts, run.deformation, run.force))
    v0, t_c = impact_from_data(t + 0.5, x, f, 8.5)  # any clock origin
    assert v0 == pytest.approx(0.8, rel=2e-4)
    assert t_c == pytest.approx(0.5, abs=1e-9)
    # a curve that starts already compressed: the contact time is extrapolated back
    v0, t_c = impact_from_data(t[3:], x[3:], f[3:], 8.5)
    assert v0 == pytest.approx(0.8, rel=2e-3)
    assert t_c == pytest.approx(0.0, abs=2e-6)
    v0, _ = impact_from_data(t, x, f, 8.5, velocity=np.asarray(run.velocity)[keep])
    assert v0 == pytest.approx(0.8, rel=1e-12)
