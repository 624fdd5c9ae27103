"""A small body record for the family's models: named float64 leaves, range-checked where concrete.

A subclass sets ``PARAMETERS`` (the model's ``Parameter`` s, in pytree order); its instances are
pytrees whose leaves are those fields, rebuilt from leaves without checks (so that a batch's
out-of-range members become status 1 under jit, as with :class:`wobblejax.Body`).
"""

from __future__ import annotations

from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from ._base import Model, Parameter


def _outside(p: Parameter, x, xp=jnp) -> jax.Array:
    """True where ``x`` is outside ``p``'s range; ``xp`` the array module (numpy for a concrete value, so
    that a record built inside ``jax.jit`` from concrete defaults checks them without tracing)."""
    below = (x <= p.low) if p.low_open else (x < p.low)
    return ~xp.isfinite(x) | below | (x > p.high)


class Record:
    """Named parameters of a model's body (SI units); ``Record(**values)``, the defaults elsewhere."""

    PARAMETERS: ClassVar[tuple[Parameter, ...]] = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        jax.tree_util.register_pytree_node(cls, cls._flatten, cls._unflatten)

    def __init__(self, **values):
        names = self.fields()
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise ValueError(f"unknown field {unknown[0]!r} of {type(self).__name__} (fields: {', '.join(names)})")
        for p in self.PARAMETERS:
            x = jnp.asarray(values.get(p.name, p.default), jnp.float64)
            if not isinstance(x, jax.core.Tracer) and np.any(_outside(p, np.asarray(x), np)):
                side = "> " if p.low_open else ">= "
                raise ValueError(
                    f"{p.name} must be finite, {side}{p.low:g} and <= {p.high:g} {p.unit}, got {np.asarray(x)}"
                )
            object.__setattr__(self, p.name, x)

    @classmethod
    def fields(cls) -> tuple[str, ...]:
        return tuple(p.name for p in cls.PARAMETERS)

    def invalid(self) -> jax.Array:
        """True where a field is outside its range (inside jit/vmap)."""
        bad = jnp.zeros(jnp.shape(getattr(self, self.PARAMETERS[0].name)), bool)
        for p in self.PARAMETERS:
            bad = bad | _outside(p, getattr(self, p.name))
        return bad

    def _flatten(self):
        return tuple(getattr(self, n) for n in self.fields()), None

    @classmethod
    def _unflatten(cls, _, leaves):
        record = object.__new__(cls)
        for n, x in zip(cls.fields(), leaves):
            object.__setattr__(record, n, x)
        return record

    def __repr__(self):
        return f"{type(self).__name__}({', '.join(f'{n}={np.asarray(getattr(self, n))!r}' for n in self.fields())})"


class RecordModel(Model):
    """A model whose body is a :class:`Record` subclass (``record``); ``body_fields`` are its fields."""

    record: ClassVar[type[Record]]

    def body_parameters(self) -> tuple[Parameter, ...]:
        return self.record.PARAMETERS

    def make_body(self, values):
        return self.record(**{n: values[n] for n in self.body_fields})

    def default_body(self):
        return self.record()

    def body_invalid(self, body) -> jax.Array:
        return body.invalid()
