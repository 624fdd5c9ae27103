"""The seam every solve, batch, metric and fit takes: a model of running impact as a value.

A model says what it is (``name``, ``citation``), its state (``state_names``, and ``contact``: which
two components are the contact point's displacement (m, positive into the ground) and velocity (m/s)),
its parameter space (its body record's fields, the fields of the shoe-ground contact law of section 2
of Liu & Nigg 2000 that it exposes (``shoe_fields``, the rest fixed at ``default_shoe``), the
contact-area factor A_c and its touchdown options), the shared parameters a stance fit frees by
default (``default_free``), its touchdown state, its vector field and its ground force with its rate
along the flow (``force_and_rate``, the batch's) and the function whose simple root is take-off
(``unclipped_ground_force``, ``contact_gap``: the metrics'). By default the ground is the contact law at
the contact point; a model whose ground is another law overrides those methods. The solvers,
features and fits read the model only through these, so that a further model is one new module and
one registration (``wobblejax.models.register``).

A model is a frozen dataclass without arrays: hashable, so it is a static argument of every compiled
program (a new model compiles new programs; the parameters stay in the pytrees of its body record,
the :class:`wobblejax.Shoe` and A_c, never in a closure).
"""

from __future__ import annotations

import abc
import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import jax
import jax.numpy as jnp

from .._contact import contact_force, unclipped_contact_force
from .._names import FIELD_RANGES, SHOE_FIELDS, SHOE_UNITS
from .._params import Shoe

Log = Callable[[jax.Array], jax.Array]


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One parameter of a model: its name, SI unit, valid range ``low < x`` (``low <= x`` unless
    ``low_open``) and ``x <= high``, its default and where the default comes from."""

    name: str
    unit: str
    low: float
    low_open: bool
    high: float
    default: float
    source: str


#: A_c, the contact-area factor of the contact law (section 2: 2 for running, 1 for the pendulum).
AREA = Parameter("area", "", 0.0, True, math.inf, 2.0, "Liu & Nigg (2000), section 2")


class Model(abc.ABC):
    """A running-impact model (abstract). Subclasses are frozen dataclasses that set the class
    attributes below and implement the abstract methods; ``args = (body, shoe, area)`` everywhere.

    Class attributes:
        name, citation: the registry's name and the model's reference.
        state_names: the state components, displacements (m, positive downward) then velocities (m/s).
        contact: indices of the contact point's displacement and velocity in the state.
        body_fields: the body record's fields, in its pytree order.
        touchdown_options: the touchdown state's optional parameters (by name), fittable by
            ``fit_stances``; without them the touchdown is the model's plain one.
        shoe_fields: the contact law's fields (a-e) that are parameters of the model (listed by
            ``parameters``, fittable); the others stay at ``default_shoe``'s values.
        area_parameter: A_c as a parameter (its default is ``default_area``), or None where the
            model's ground force does not use it.
        default_free: the shared parameters ``fit_stances`` frees by default (None: the body's fields
            and the exposed a and c).
    """

    name: ClassVar[str]
    citation: ClassVar[str]
    state_names: ClassVar[tuple[str, ...]]
    contact: ClassVar[tuple[int, int]]
    body_fields: ClassVar[tuple[str, ...]]
    touchdown_options: ClassVar[Mapping[str, Parameter]] = {}
    shoe_fields: ClassVar[tuple[str, ...]] = SHOE_FIELDS
    area_parameter: ClassVar[Parameter | None] = AREA
    default_free: ClassVar[tuple[str, ...] | None] = None

    # ---- the parameter space

    @abc.abstractmethod
    def body_parameters(self) -> tuple[Parameter, ...]:
        """Names, units, ranges and defaults of the body record's fields (``body_fields`` order)."""

    @abc.abstractmethod
    def make_body(self, values: Mapping[str, Any]):
        """The body record of ``values[field]`` (range-checked where the values are concrete)."""

    def default_body(self):
        """The body record at the defaults of ``body_parameters``."""
        return self.make_body({p.name: p.default for p in self.body_parameters()})

    @abc.abstractmethod
    def body_invalid(self, body) -> jax.Array:
        """True where a body field is outside its range (inside jit/vmap)."""

    def body_for_mass(self, mass: float):
        """A body of ``mass`` kg (the stance fit's default body); the defaults unless a model scales."""
        del mass
        return self.default_body()

    def default_shoe(self) -> Shoe:
        """The contact law's parameters by default (Table 2's hard shoe); also what the solvers put in
        place of an invalid member's."""
        return Shoe.hard()

    @property
    def default_area(self) -> float:
        """A_c by default (``area_parameter``'s default; 1 where the model has none)."""
        return 1.0 if self.area_parameter is None else float(self.area_parameter.default)

    def free_default(self) -> tuple[str, ...]:
        """The shared parameters a stance fit frees by default: ``default_free``, else the body's fields
        and the exposed a and c."""
        if self.default_free is not None:
            return tuple(self.default_free)
        return tuple(self.body_fields) + tuple(n for n in ("a", "c") if n in self.shoe_fields)

    def shoe_parameters(self) -> tuple[Parameter, ...]:
        """The exposed contact-law fields (``shoe_fields``) with their units, ranges and defaults
        (``default_shoe``'s; Table 2's hard shoe unless a model says otherwise)."""
        shoe = self.default_shoe()
        return tuple(Parameter(n, SHOE_UNITS[n], FIELD_RANGES[n][0], FIELD_RANGES[n][1], FIELD_RANGES[n][2],
                               float(getattr(shoe, n)), "Liu & Nigg (2000), Table 2, hard shoe")
                     for n in self.shoe_fields)  # fmt: skip

    def parameters(self) -> tuple[Parameter, ...]:
        """The whole parameter space: the body's fields, the exposed contact-law fields, A_c (where the
        model has it) and the touchdown options."""
        area = () if self.area_parameter is None else (self.area_parameter,)
        return self.body_parameters() + self.shoe_parameters() + area + tuple(self.touchdown_options.values())

    def units(self) -> dict[str, str]:
        """{parameter name: SI unit}, with the touchdown velocity ``v0`` (m/s)."""
        return {**{p.name: p.unit for p in self.parameters()}, "v0": "m/s"}

    def columns(self, body, shoe: Shoe, **extra) -> dict[str, float]:
        """One row of numbers: every body field, every shoe field (SI), then ``extra``, as floats."""
        row = {n: float(getattr(body, n)) for n in self.body_fields}
        row.update({n: float(getattr(shoe, n)) for n in SHOE_FIELDS})
        row.update({n: float(v) for n, v in extra.items()})
        return row

    def unchecked(self, values: Mapping[str, Any]):
        """(body, shoe) of ``values[field]`` without range checks (a batch's (B,) columns, derivatives):
        ``tree_unflatten`` skips the checks, so out-of-range members become status 1 under jit."""
        body = jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(self.default_body()),
                                            [values[n] for n in self.body_fields])  # fmt: skip
        shoe = jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(Shoe.hard()), [values[n] for n in SHOE_FIELDS])
        return body, shoe

    def make_shoe(self, values: Mapping[str, Any]) -> Shoe:
        """The contact law's record of ``values``: the exposed fields from ``values``, the others at
        ``default_shoe``'s."""
        shoe = self.default_shoe()
        exposed = [n for n in self.shoe_fields if n in values]
        return Shoe(**{n: values[n] if n in exposed else getattr(shoe, n) for n in SHOE_FIELDS})

    # ---- the dynamics

    @abc.abstractmethod
    def touchdown_state(self, v0, **options) -> jax.Array:
        """The state (..., n) at touchdown for a touchdown velocity v0 (m/s, downward; any shape)."""

    @abc.abstractmethod
    def vector_field(self, t, state: jax.Array, args, *, log: Log = jnp.log) -> jax.Array:
        """d(state)/dt at a state (n, ...) with ``args = (body, shoe, area)``; ``log``: the contact law's
        logarithm (the batch passes its fast one, ``_fast_log.log_positive``)."""

    def contact_point(self, state: jax.Array) -> tuple[jax.Array, jax.Array]:
        """(displacement (m), velocity (m/s)) of the contact point, from a state (n, ...)."""
        return state[self.contact[0]], state[self.contact[1]]

    def contact_gap(self, state: jax.Array, body) -> tuple[jax.Array, jax.Array]:
        """(x, dx/dt) of a state (n, ...): a quantity that returns to 0 through positive values where the
        foot leaves the ground through the ground's surface (the take-off search's Newton step runs on
        it there); by default the contact point's displacement (m) and velocity (m/s)."""
        del body
        return self.contact_point(state)

    def ground_force(self, state: jax.Array, body, shoe: Shoe, area) -> jax.Array:
        """The vertical ground reaction force (N) of a state (..., n): the contact law (section 2) at
        the contact point."""
        del body
        return contact_force(state[..., self.contact[0]], state[..., self.contact[1]], shoe, area)

    def unclipped_ground_force(self, state: jax.Array, body, shoe: Shoe, area) -> jax.Array:
        """The ground force before its clip at 0 (N) of a state (n, ...): negative where the ground would
        pull; its simple root is a take-off above the surface (the metrics' Newton step)."""
        del body
        return unclipped_contact_force(*self.contact_point(state), shoe, area)

    def force_and_rate(self, y: jax.Array, k: jax.Array, body, shoe: Shoe, area, *, log: Log = jnp.log):
        """F (N) and dF/dt (N/s) along the flow at states y (n, B) with derivatives k = f(y) (n, B), with
        ``log`` the contact law's logarithm (the batch's loop).

        The contact point is read as the vector field reads it (``contact_point``), so that XLA merges
        this F with the one the step's last stage computed at the same state (one set of logs and exps)."""
        del body
        x1, v1 = self.contact_point(y)
        dx1, dv1 = self.contact_point(k)
        return jax.jvp(lambda x, v: contact_force(x, v, shoe, area, log=log), (x1, v1), (dx1, dv1))

    def energy(self, state: jax.Array, body, shoe: Shoe, area) -> jax.Array:
        """Total mechanical energy (J) of a state (..., n), where the model defines one."""
        raise NotImplementedError(f"model {self.name!r} defines no energy")
