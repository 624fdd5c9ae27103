"""A test model on the seam of ``wobblejax.models``: one mass m (kg) on the contact law of section 2.

    m dv/dt = m g - F(x, v),   dx/dt = v,   F = A_c [a x^b + c x^d sign(v)|v|^e]+   (x, v down)

One module and one registration (``wj.register_model(OneMass())``), no edit to the solvers, the
batch, the metrics or the fits: the goal of issue 30's seam.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from wobblejax import GRAVITY, contact_force
from wobblejax.models import Model, Parameter


class Mass:
    """The body record: one mass ``m`` (kg), a pytree with one leaf (rebuilt from leaves unchecked)."""

    def __init__(self, m=10.0):
        m = jnp.asarray(m, jnp.float64)
        if not isinstance(m, jax.core.Tracer) and not np.all(np.isfinite(m) & (np.asarray(m) > 0)):
            raise ValueError(f"m must be finite and > 0 kg, got {m}")
        self.m = m

    def invalid(self) -> jax.Array:
        return ~jnp.isfinite(self.m) | ~(self.m > 0)


def _unflatten(_, leaves):
    body = object.__new__(Mass)
    body.m = leaves[0]
    return body


jax.tree_util.register_pytree_node(Mass, lambda b: ((b.m,), None), _unflatten)


@dataclasses.dataclass(frozen=True)
class OneMass(Model):
    """One mass on the contact law; state (x, v), the contact point is the mass."""

    name = "one_mass"
    citation = "a test model (tests/_one_mass.py)"
    state_names = ("x", "v")
    contact = (0, 1)
    body_fields = ("m",)

    def body_parameters(self):
        return (Parameter("m", "kg", 0.0, True, math.inf, 10.0, "a test value"),)

    def make_body(self, values):
        return Mass(values["m"])

    def body_invalid(self, body):
        return body.invalid()

    def touchdown_state(self, v0):
        v0 = jnp.asarray(v0, jnp.float64)
        return jnp.stack([jnp.zeros_like(v0), v0], axis=-1)

    def vector_field(self, t, state, args, *, log=jnp.log):
        body, shoe, area = args
        x, v = state
        return jnp.stack([v, GRAVITY - contact_force(x, v, shoe, area, log=log) / body.m])
