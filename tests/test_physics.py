"""Physics checks that need no reference: energy conservation without damping, static equilibrium."""

import numpy as np
import pytest

import wobblejax as wj


def test_energy_is_conserved_without_damping():
    body = wj.Body(c1=0.0, c2=0.0, c4=0.0)
    shoe = wj.Shoe(a=1e6, b=1.38, c=0.0, d=0.75, e=1.0)
    run = wj.simulate(body, shoe, t1=0.25, rtol=1e-11, atol=1e-14, save_dt=1e-3)
    energy = np.asarray(wj.total_energy(run.states, body, shoe, run.area))
    kinetic0 = 0.5 * float(body.total_mass) * 0.6**2
    drift = np.max(np.abs(energy - energy[0])) / kinetic0
    assert drift < 1e-6
    assert np.max(run.grf) > 500  # the contact was really loaded


def test_energy_is_dissipated_with_damping():
    run = wj.simulate(wj.Body(), wj.Shoe.hard(), t1=0.25, save_dt=1e-3)
    energy = np.asarray(wj.total_energy(run.states, run.body, run.shoe, run.area))
    assert energy[-1] < energy[0] - 10.0  # J
    assert np.all(np.diff(energy) < 1e-6)  # dampers only remove energy


def test_static_equilibrium_grf_tends_to_body_weight():
    body = wj.Body()
    run = wj.simulate(body, wj.Shoe.hard(), t1=6.0, save_dt=1e-2)
    weight = float(body.total_mass) * wj.GRAVITY
    assert float(run.grf[-1]) == pytest.approx(weight, rel=1e-4)
    # and the masses have come to rest
    assert np.max(np.abs(np.asarray(run.states[-1, 4:]))) < 1e-4


def test_no_contact_is_free_fall():
    # Moving up at touchdown with the masses above ground: no force, gravity decelerates all alike.
    y0 = np.array([-0.05, -0.05, -0.05, -0.05, -0.5, -0.5, -0.5, -0.5])
    run = wj.simulate(wj.Body(), wj.Shoe.hard(), y0=y0, t1=0.02, save_dt=1e-3)
    assert np.all(np.asarray(run.grf) == 0.0)
    t = np.asarray(run.ts)
    np.testing.assert_allclose(run.states[:, 4], -0.5 + wj.GRAVITY * t, rtol=0, atol=1e-10)
