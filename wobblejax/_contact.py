"""The shoe-ground contact law of section 2, shared by the running model and the pendulum."""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from ._params import Shoe

Log = Callable[[jax.Array], jax.Array]


def _safe_log(x: jax.Array, log: Log = jnp.log) -> tuple[jax.Array, jax.Array]:
    """(x > 0, log x where x > 0 else 0): the logarithm behind every power of the contact law.

    Powers are written ``exp(p log x)`` so that ``x^b``, ``x^d`` and ``|v|^e`` share two logarithms,
    and so that their derivatives (``p x^p / x``) reuse the same exponentials: the contact law is
    most of the arithmetic of a solve step, and three ``pow`` calls cost several times one log and two
    exps (benchmarks/RESULTS.md). ``log`` is XLA's (``jnp.log``) unless the caller passes another: the
    batch loop passes ``_fast_log.log_positive`` (within 2 ulp of it, and faster on the CPU).
    """
    positive = x > 0
    return positive, log(jnp.where(positive, x, 1.0))


def contact_force(x: jax.Array, v: jax.Array, shoe: Shoe, area: jax.Array, *, log: Log = jnp.log) -> jax.Array:
    """Vertical ground force on the foot (N), section 2:

    ``F = A_c [a x^b + c x^d sign(v)|v|^e]`` for ``x > 0``, ``F = 0`` for ``x <= 0``,
    clipped at 0 (the ground cannot pull: no adhesion during rebound, ``v < 0``).

    Args:
        x: deformation of the contact element (m), positive into the ground.
        v: deformation velocity (m/s), positive while compressing.
        shoe: contact parameters a-e (Table 2).
        area: contact-area factor A_c (2 for running, 1 for the pendulum).
        log: the natural logarithm the powers are computed with (see ``_safe_log``).
    """
    return jnp.maximum(unclipped_contact_force(x, v, shoe, area, log=log), 0.0)


def unclipped_contact_force(
    x: jax.Array, v: jax.Array, shoe: Shoe, area: jax.Array, *, log: Log = jnp.log
) -> jax.Array:
    """The contact law before the clip at 0 (N): negative where a rebound would pull on the foot.

    Its zero crossing is where the foot (or pendulum) leaves the ground.
    """
    pressed, log_x = _safe_log(x, log)
    moving, log_speed = _safe_log(jnp.abs(v), log)
    elastic = shoe.a * jnp.exp(shoe.b * log_x)  # a x^b
    viscous = shoe.c * jnp.sign(v) * jnp.exp(shoe.d * log_x + shoe.e * log_speed)  # c x^d sign(v)|v|^e
    return jnp.where(pressed, area * (elastic + jnp.where(moving, viscous, 0.0)), 0.0)


def contact_energy(x: jax.Array, shoe: Shoe, area: jax.Array) -> jax.Array:
    """Elastic energy stored in the contact (J): ``A_c a x^(b+1) / (b+1)`` for x > 0."""
    pressed, log_x = _safe_log(x)
    return jnp.where(pressed, area * shoe.a * jnp.exp((shoe.b + 1.0) * log_x) / (shoe.b + 1.0), 0.0)
