"""Model parameters: the body (Table 1) and the shoe-ground contact (Table 2) of Liu & Nigg (2000)."""

from __future__ import annotations

from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from ._names import BODY_UNITS, DAMPERS, MASSES, RATIOS, SHOE_FIELDS, SHOE_UNITS, SPRINGS, check_field, check_range
from ._names import EXPONENT_RANGE as EXPONENT_RANGE
from ._names import GRAVITY as GRAVITY


def _as_float(name: str, value) -> jax.Array:
    try:
        return jnp.asarray(value, dtype=jnp.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None


def _concrete(value) -> np.ndarray | None:
    """The value as numpy if it is known now (not a tracer under jit/vmap/grad), else None."""
    if isinstance(value, jax.core.Tracer):
        return None
    return np.asarray(value)


def _repr(params) -> str:
    parts = []
    for name in type(params).FIELDS:
        value = getattr(params, name)
        arr = _concrete(value)
        shown = f"{arr.item():.6g}" if arr is not None and arr.ndim == 0 else f"f64{list(np.shape(value))}"
        parts.append(f"{name}={shown}")
    return f"{type(params).__name__}({', '.join(parts)})"


def _check(name: str, value) -> None:
    """Raise a one-line ValueError if a concrete value is outside the field's range (``_names``)."""
    arr = _concrete(value)
    if arr is not None:
        check_field(name, arr)


class _Params:
    """Base of Body and Shoe: an immutable record of float64 fields (``FIELDS``) and a JAX pytree whose
    leaves are the fields in that order. Construction converts and range-checks the fields
    (``__check_init__``); rebuilding from leaves, as jit, vmap and grad do, skips both, so a tree of
    tracers, batched columns or derivatives is a Body or Shoe too. (Plain Python, not an equinox
    Module: the command line's warm path then imports no equinox.)"""

    FIELDS: ClassVar[tuple[str, ...]] = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        keys = tuple(jax.tree_util.GetAttrKey(n) for n in cls.FIELDS)
        jax.tree_util.register_pytree_with_keys(
            cls,
            lambda p: (tuple(zip(keys, (p.__dict__[n] for n in cls.FIELDS), strict=True)), None),
            lambda _, leaves: cls._from_leaves(leaves),
            lambda p: (tuple(p.__dict__[n] for n in cls.FIELDS), None),
        )

    def _set_fields(self, values: dict) -> None:
        for name in self.FIELDS:
            object.__setattr__(self, name, _as_float(name, values[name]))
        self.__check_init__()

    @classmethod
    def _from_leaves(cls, leaves):
        params = object.__new__(cls)
        for name, leaf in zip(cls.FIELDS, leaves, strict=True):
            object.__setattr__(params, name, leaf)
        return params

    def __check_init__(self):
        for name in self.FIELDS:
            _check(name, getattr(self, name))

    def __setattr__(self, name, value):
        kind = type(self).__name__
        raise AttributeError(f"{kind} is immutable: wobblejax.replace(it, {name}=...) makes a changed copy")

    def __eq__(self, other):
        return type(other) is type(self) and all(
            np.array_equal(getattr(self, n), getattr(other, n)) for n in self.FIELDS
        )

    __hash__ = None  # fields are arrays
    __repr__ = _repr


class Body(_Params):
    """The four-mass body of Fig. 1, Table 1 by default.

    Masses in kg, springs in N/m, dampers in N s/m. Table 1 prints K5's unit as kg/s; it is a spring
    (18 kN/m), read as such here. ``Body(m1=8.15)`` changes one value. Fields are float64 scalars (or
    arrays with a leading batch axis, for batches).
    """

    m1: jax.Array  # lower-body rigid mass (kg)
    m2: jax.Array  # lower-body wobbling mass (kg)
    m3: jax.Array  # upper-body rigid mass (kg)
    m4: jax.Array  # upper-body wobbling mass (kg)
    k1: jax.Array  # leg spring m1-m3, compressive (N/m)
    k2: jax.Array  # m1-m2 spring (N/m)
    k3: jax.Array  # m2-m3 spring (N/m)
    k4: jax.Array  # m3-m4 spring, lower end (N/m)
    k5: jax.Array  # m3-m4 spring, upper end (N/m)
    c1: jax.Array  # leg damper m1-m3 (N s/m)
    c2: jax.Array  # m1-m2 damper (N s/m)
    c4: jax.Array  # m3-m4 damper (N s/m)

    MASSES: ClassVar[tuple[str, ...]] = MASSES
    SPRINGS: ClassVar[tuple[str, ...]] = SPRINGS
    DAMPERS: ClassVar[tuple[str, ...]] = DAMPERS
    FIELDS: ClassVar[tuple[str, ...]] = MASSES + SPRINGS + DAMPERS
    UNITS: ClassVar[dict[str, str]] = BODY_UNITS

    def __init__(
        self,
        m1=6.15, m2=6.0, m3=12.58, m4=50.34,
        k1=6e3, k2=6e3, k3=10e3, k4=10e3, k5=18e3,
        c1=300.0, c2=650.0, c4=1900.0,
    ):  # fmt: skip
        self._set_fields(dict(m1=m1, m2=m2, m3=m3, m4=m4, k1=k1, k2=k2, k3=k3, k4=k4, k5=k5, c1=c1, c2=c2, c4=c4))

    @property
    def total_mass(self) -> jax.Array:
        """m1 + m2 + m3 + m4 (kg); 75.07 kg for Table 1."""
        return self.m1 + self.m2 + self.m3 + self.m4

    @property
    def r_lm(self) -> jax.Array:
        """Lower-body mass ratio m1/m2 (rigid/wobbling, section 2); 1.03 for Table 1."""
        return self.m1 / self.m2

    @property
    def r_um(self) -> jax.Array:
        """Upper-body mass ratio m3/m4 (rigid/wobbling, section 2); 0.25 for Table 1."""
        return self.m3 / self.m4

    @classmethod
    def for_mass(cls, mass, **changes) -> Body:
        """Table 1 scaled to a runner of ``mass`` kg: each of m1..m4 times ``mass / 75.07`` (Table 1's
        proportions: 8.2%, 8.0%, 16.8%, 67.1% of the body), the springs and dampers as in Table 1
        (Liu & Nigg 2000 give no rule to scale them). ``changes`` set fields directly, e.g. measured
        segment masses ``Body.for_mass(69, m1=5.9)``; ``Body(m1=..., m2=..., m3=..., m4=...)`` gives all
        four without scaling."""
        check_range("mass", float(_as_float("mass", mass)), "kg", low=0.0, low_open=True)
        table = cls()
        scale = float(mass) / float(table.total_mass)
        values = {n: float(getattr(table, n)) * (scale if n in cls.MASSES else 1.0) for n in cls.FIELDS}
        unknown = set(changes) - set(cls.FIELDS)
        if unknown:
            raise ValueError(f"unknown Body field {sorted(unknown)[0]!r}")
        values.update(changes)
        return cls(**values)

    def with_ratios(self, *, r_lm=None, r_um=None) -> Body:
        """A copy with the lower (m1/m2) and/or upper (m3/m4) mass ratio set, each segment's total
        mass kept (section 2: "varied while the total mass ... remained the same")."""
        changes = {}
        for name, ratio in (("r_lm", r_lm), ("r_um", r_um)):
            if ratio is not None:
                top, bottom = RATIOS[name]
                changes.update(zip((top, bottom), split_mass(getattr(self, top) + getattr(self, bottom), ratio)))
        return replace(self, **changes)

    def invalid(self) -> jax.Array:
        """True where any field is outside its physical range (for use inside jit/vmap)."""
        masses = jnp.stack([getattr(self, n) for n in self.MASSES])
        others = jnp.stack([getattr(self, n) for n in self.SPRINGS + self.DAMPERS])
        return jnp.any(~jnp.isfinite(masses) | (masses <= 0), axis=0) | jnp.any(
            ~jnp.isfinite(others) | (others < 0), axis=0
        )


class Shoe(_Params):
    """Shoe-ground contact parameters of section 2: ``F = A_c [a x^b + c x^d v^e]``.

    ``a`` in N/m^b, ``c`` in N s^e/m^(d+e); ``b, d, e`` are dimensionless exponents in
    (0, 4] (``d`` may be 0). ``Shoe.soft()`` and ``Shoe.hard()`` are Table 2.
    """

    a: jax.Array
    b: jax.Array
    c: jax.Array
    d: jax.Array
    e: jax.Array

    FIELDS: ClassVar[tuple[str, ...]] = SHOE_FIELDS
    UNITS: ClassVar[dict[str, str]] = SHOE_UNITS

    def __init__(self, a, b, c, d, e):
        self._set_fields(dict(a=a, b=b, c=c, d=d, e=e))

    def __check_init__(self):
        for name in ("a", "c", "b", "d", "e"):  # the order of the checks before
            _check(name, getattr(self, name))

    @classmethod
    def soft(cls) -> Shoe:
        """Table 2, soft shoe."""
        return cls(a=1.0e6, b=1.56, c=2.0e4, d=0.73, e=1.0)

    @classmethod
    def hard(cls) -> Shoe:
        """Table 2, hard shoe."""
        return cls(a=1.0e6, b=1.38, c=2.0e4, d=0.75, e=1.0)

    def invalid(self) -> jax.Array:
        """True where any field is outside its range (for use inside jit/vmap)."""
        lo, hi = EXPONENT_RANGE
        coef = jnp.stack([self.a, self.c])
        bad = jnp.any(~jnp.isfinite(coef) | (coef < 0), axis=0)
        for x, closed in ((self.b, False), (self.d, True), (self.e, False)):
            below = (x < lo) if closed else (x <= lo)
            bad = bad | ~jnp.isfinite(x) | below | (x > hi)
        return bad


def replace(params, **changes):
    """A copy of a Body or Shoe with some fields changed (validated as a new instance)."""
    values = {n: getattr(params, n) for n in type(params).FIELDS}
    unknown = set(changes) - set(values)
    if unknown:
        raise ValueError(f"unknown {type(params).__name__} field {sorted(unknown)[0]!r}")
    values.update(changes)
    return type(params)(**values)


def split_mass(total, ratio):
    """``(top, bottom)`` masses (kg) with ``top / bottom = ratio`` and ``top + bottom = total``: a mass
    ratio of section 2 (``RATIOS``: r_lm = m1/m2, r_um = m3/m4) set at constant segment mass. Numbers,
    numpy or jax arrays."""
    return total * ratio / (1 + ratio), total / (1 + ratio)


def to_columns(body: Body, shoe: Shoe, **extra) -> dict[str, float]:
    """The model as one row of numbers: every Body field, every Shoe field (SI units, Tables 1-2 order),
    then ``extra`` (e.g. ``v0=0.6, area=2.0``), as floats."""
    row = {n: float(getattr(body, n)) for n in Body.FIELDS}
    row.update({n: float(getattr(shoe, n)) for n in Shoe.FIELDS})
    row.update({n: float(v) for n, v in extra.items()})
    return row


def unchecked(values) -> tuple[Body, Shoe]:
    """Body and Shoe from ``values[field]`` (numbers or arrays, e.g. a batch's (B,) columns) without the
    range checks: ``tree_unflatten`` skips ``__check_init__``, so under jit/vmap an out-of-range member
    becomes status 1 (NaN metrics) instead of an error. Also for trees of derivatives, which are not
    parameters."""
    body = jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(Body()), [values[n] for n in Body.FIELDS])
    shoe = jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(Shoe.hard()), [values[n] for n in Shoe.FIELDS])
    return body, shoe


def member_model(body, shoe: Shoe, v0, point: dict, model):
    """Body, Shoe, v0 (m/s) of one grid point of a sweep of ``model`` (validated: for plotting)."""
    values = model.columns(body, shoe, v0=v0)
    apply_grid(values, {k: np.asarray(v) for k, v in point.items()})
    return model.make_body(values), Shoe(**{n: values[n] for n in Shoe.FIELDS}), values["v0"]


def apply_grid(values: dict, grid_values: dict) -> None:
    """Set a sweep grid's values into the member columns ({name: array}); mass ratios at constant
    segment totals (section 2)."""
    for name, val in grid_values.items():
        if name not in RATIOS:
            values[name] = val
    for ratio, (top, bottom) in RATIOS.items():
        if ratio in grid_values:
            r = np.asarray(grid_values[ratio], dtype=float)
            with np.errstate(invalid="ignore", divide="ignore"):
                masses = split_mass(values[top] + values[bottom], r)
            for name, mass in zip((top, bottom), masses, strict=True):
                values[name] = np.where(r > 0, mass, np.nan)  # r <= 0: an invalid member
