"""The shoe-ground contact law of section 2, shared by the running model and the pendulum."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._params import Shoe


def _safe_pow(x: jax.Array, p: jax.Array) -> jax.Array:
    """x**p for x > 0, 0 for x <= 0, with a finite (zero) gradient at and below x = 0."""
    positive = x > 0
    x_safe = jnp.where(positive, x, 1.0)
    return jnp.where(positive, x_safe**p, 0.0)


def _signed_pow(v: jax.Array, p: jax.Array) -> jax.Array:
    """sign(v) |v|**p, finite in value and gradient at v = 0 for any p > 0."""
    nonzero = v != 0
    mag = jnp.where(nonzero, jnp.abs(v), 1.0)
    return jnp.where(nonzero, jnp.sign(v) * mag**p, 0.0)


def contact_force(x: jax.Array, v: jax.Array, shoe: Shoe, area: jax.Array) -> jax.Array:
    """Vertical ground force on the foot (N), section 2:

    ``F = A_c [a x^b + c x^d sign(v)|v|^e]`` for ``x > 0``, ``F = 0`` for ``x <= 0``,
    clipped at 0 (the ground cannot pull: no adhesion during rebound, ``v < 0``).

    Args:
        x: deformation of the contact element (m), positive into the ground.
        v: deformation velocity (m/s), positive while compressing.
        shoe: contact parameters a-e (Table 2).
        area: contact-area factor A_c (2 for running, 1 for the pendulum).
    """
    return jnp.maximum(unclipped_contact_force(x, v, shoe, area), 0.0)


def unclipped_contact_force(x: jax.Array, v: jax.Array, shoe: Shoe, area: jax.Array) -> jax.Array:
    """The contact law before the clip at 0 (N): negative where a rebound would pull on the foot.

    Its zero crossing is where the foot (or pendulum) leaves the ground.
    """
    elastic = shoe.a * _safe_pow(x, shoe.b)
    viscous = shoe.c * _safe_pow(x, shoe.d) * _signed_pow(v, shoe.e)
    return area * (elastic + viscous)


def contact_energy(x: jax.Array, shoe: Shoe, area: jax.Array) -> jax.Array:
    """Elastic energy stored in the contact (J): ``A_c a x^(b+1) / (b+1)`` for x > 0."""
    return area * shoe.a * _safe_pow(x, shoe.b + 1.0) / (shoe.b + 1.0)
