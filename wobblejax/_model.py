"""The four-mass equations of motion of Liu & Nigg (2000), section 2."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._contact import contact_energy, contact_force
from ._params import GRAVITY, Body, Shoe

#: Names of the 8 state components: displacements (m, positive downward) then velocities (m/s).
STATE_NAMES = ("x1", "x2", "x3", "x4", "v1", "v2", "v3", "v4")


def touchdown_state(v0) -> jax.Array:
    """State at touchdown (section 2): all masses at x = 0 (springs at rest), all moving down at v0 (m/s)."""
    v0 = jnp.asarray(v0, dtype=jnp.float64)
    zero = jnp.zeros_like(v0)
    return jnp.stack([zero] * 4 + [v0] * 4, axis=-1)


def ground_force(state: jax.Array, body: Body, shoe: Shoe, area) -> jax.Array:
    """Ground reaction force (N) for a state (..., 8): the contact law at (x1, v1)."""
    del body
    return contact_force(state[..., 0], state[..., 4], shoe, area)


def vector_field(t, state: jax.Array, args, *, log=jnp.log) -> jax.Array:
    """d(state)/dt for the equations of motion of section 2; ``args = (body, shoe, area)``.

    ``state = (x1, x2, x3, x4, v1, v2, v3, v4)``, x in m positive downward, v in m/s; ``log``: the
    contact law's logarithm (``_contact._safe_log``).
    """
    del t
    body, shoe, area = args
    x1, x2, x3, x4, v1, v2, v3, v4 = state
    b = body
    f_ground = contact_force(x1, v1, shoe, area, log=log)
    leg = b.k1 * (x1 - x3) + b.c1 * (v1 - v3)  # m1 - m3
    lower_wobble = b.k2 * (x1 - x2) + b.c2 * (v1 - v2)  # m1 - m2
    upper_leg = b.k3 * (x2 - x3)  # m2 - m3
    upper_wobble = (b.k4 + b.k5) * (x3 - x4) + b.c4 * (v3 - v4)  # m3 - m4, k4 and k5 in parallel
    a1 = GRAVITY - (f_ground + leg + lower_wobble) / b.m1
    a2 = GRAVITY + (lower_wobble - upper_leg) / b.m2
    a3 = GRAVITY + (leg + upper_leg - upper_wobble) / b.m3
    a4 = GRAVITY + upper_wobble / b.m4
    return jnp.stack([v1, v2, v3, v4, a1, a2, a3, a4])


def total_energy(state: jax.Array, body: Body, shoe: Shoe, area) -> jax.Array:
    """Kinetic + spring + contact-elastic + gravitational energy (J) of a state (..., 8).

    Conserved when every damper (c1, c2, c4) and the contact damping c are 0.
    """
    b = body
    x1, x2, x3, x4, v1, v2, v3, v4 = jnp.moveaxis(state, -1, 0)
    masses = (b.m1, b.m2, b.m3, b.m4)
    kinetic = 0.5 * sum(m * v**2 for m, v in zip(masses, (v1, v2, v3, v4)))
    springs = 0.5 * (
        b.k1 * (x1 - x3) ** 2 + b.k2 * (x1 - x2) ** 2 + b.k3 * (x2 - x3) ** 2 + (b.k4 + b.k5) * (x3 - x4) ** 2
    )
    gravity = -GRAVITY * sum(m * x for m, x in zip(masses, (x1, x2, x3, x4)))
    return kinetic + springs + gravity + contact_energy(x1, shoe, area)
