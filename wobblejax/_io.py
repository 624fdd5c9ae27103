"""Strict CSV readers for measured curves: pendulum force-deformation tests and vertical GRFs.

The format is plain CSV with one header line naming each column and its unit, e.g.::

    time_s,deformation_m,force_N,velocity_m_s
    0.0000,0.000000,0.0,1.000
    0.0001,0.000100,27.4,0.999

Lines starting with ``#`` (before or after the header) and blank lines are skipped. Everything
else is checked, and every problem is one line, ``PATH:LINE: what is wrong``, raised as
ValueError (the CLI prints it and exits with status 2): an empty file, an unknown column or unit,
a duplicated or missing column, a row with the wrong number of cells, a cell that is not a
number, NaN or infinity, a time that does not increase, and fewer than :data:`MIN_SAMPLES` rows.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
from pathlib import Path

import numpy as np

from ._names import GRAVITY, MIN_SAMPLES

#: Accepted columns: quantity -> {unit suffix: factor to SI}.
PENDULUM_COLUMNS = {
    "time": {"s": 1.0, "ms": 1e-3},
    "deformation": {"m": 1.0, "mm": 1e-3},
    "force": {"N": 1.0, "kN": 1e3},
    "velocity": {"m_s": 1.0},
}
GRF_COLUMNS = {
    "time": {"s": 1.0, "ms": 1e-3},
    "force": {"N": 1.0, "kN": 1e3, "BW": None},  # BW: body weights, needs the body mass
}


def fail_at(path, line: int, message: str):
    """Raise the readers' one-line error: ``path:line: message`` (a ValueError)."""
    raise ValueError(f"{path}:{line}: {message}")


def _expected(columns: dict) -> str:
    return ", ".join(f"{q}_{'|'.join(units)}" for q, units in columns.items())


def _read_table(path, columns: dict, required: tuple[str, ...]):
    """Parse a CSV into (path, {quantity: (values, unit)}, line number of the header)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise IsADirectoryError(f"{path}: is a directory, not a CSV file") from None
    except UnicodeDecodeError:
        fail_at(path, 1, "not a text (UTF-8) CSV file")
    lines = [
        (i + 1, line) for i, line in enumerate(text.splitlines()) if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        fail_at(path, 1, f"empty file: expected a header line naming the columns ({_expected(columns)})")
    header_line, header_text = lines[0]
    header = [cell.strip() for cell in next(csv.reader([header_text]))]
    _check_separator(path, header_line, header, lines[1:9])
    slots: dict[str, tuple[int, str]] = {}
    for index, name in enumerate(header):
        quantity, sep, unit = name.partition("_")
        if not name:
            fail_at(path, header_line, f"column {index + 1} has no name")
        if quantity not in columns:
            if _looks_numeric(name):
                fail_at(path, header_line,
                        f"no header line: expected column names ({_expected(columns)}), got {name!r}")  # fmt: skip
            fail_at(path, header_line, f"unknown column {name!r} (expected {_expected(columns)})")
        if not sep or unit not in columns[quantity]:
            known = " or ".join(f"{quantity}_{u}" for u in columns[quantity])
            fail_at(path, header_line, f"unknown unit {unit or '(none)'!r} in column {name!r} (use {known})")
        if quantity in slots:
            fail_at(path, header_line, f"{quantity} given twice ({header[slots[quantity][0]]!r} and {name!r})")
        slots[quantity] = (index, unit)
    for quantity in required:
        if quantity not in slots:
            options = " or ".join(f"{quantity}_{u}" for u in columns[quantity])
            fail_at(path, header_line, f"missing column {options}")
    rows = lines[1:]
    values = {q: np.empty(len(rows)) for q in slots}
    line_numbers = np.empty(len(rows), int)
    for r, (line_no, text_line) in enumerate(rows):
        cells = next(csv.reader([text_line]))
        if len(cells) != len(header):
            fail_at(path, line_no, f"expected {len(header)} cells, got {len(cells)}")
        for quantity, (index, _) in slots.items():
            cell = cells[index].strip()
            try:
                value = float(cell)
            except ValueError:
                fail_at(path, line_no, f"{header[index]}: {cell!r} is not a number")
            if not math.isfinite(value):
                fail_at(path, line_no, f"{header[index]}: {cell!r} is not a finite number")
            values[quantity][r] = value
        line_numbers[r] = line_no
    if len(rows) < MIN_SAMPLES:
        last = rows[-1][0] if rows else header_line
        fail_at(path, last, f"only {len(rows)} data rows; a curve needs at least {MIN_SAMPLES}")
    t = values["time"]
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0]) + 1
        fail_at(path, int(line_numbers[k]), f"time does not increase ({float(t[k])!r} after {float(t[k - 1])!r})")
    return path, {q: (values[q], unit) for q, (_, unit) in slots.items()}, header_line


_SEPARATORS = {";": "semicolons", "\t": "tabs", "|": "bars"}


def _check_separator(path, header_line: int, header: list[str], rows) -> None:
    """A header read as one column that holds another separator: name it (the reader needs commas)."""
    if len(header) != 1:
        return
    found = [sep for sep in _SEPARATORS if sep in header[0]]
    if not found:
        return
    sep = found[0]
    decimal = ""
    if any("," in cell for _, row in rows for cell in row.split(sep)):
        decimal = " and decimal commas (use a point: 0.001)"
    fail_at(path, header_line, f"columns are separated by {_SEPARATORS[sep]}{decimal}; this reader needs a "
                             "comma-separated file with decimal points (e.g. time_s,force_N)")  # fmt: skip


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


@dataclasses.dataclass(frozen=True)
class PendulumCurve:
    """A pendulum force-deformation curve in SI units.

    Attributes:
        time: sample times (s), strictly increasing (any origin).
        deformation: deformation of the shoe (m).
        force: impact force (N).
        velocity: velocity of the striker (m/s), or None if the file has none.
        source: where it came from (the file path, or a label).
    """

    time: np.ndarray
    deformation: np.ndarray
    force: np.ndarray
    velocity: np.ndarray | None = None
    source: str = "<memory>"

    def __post_init__(self):
        n = len(self.time)
        for name in ("deformation", "force") + (("velocity",) if self.velocity is not None else ()):
            arr = getattr(self, name)
            if np.shape(arr) != (n,):
                raise ValueError(f"{self.source}: {name} has shape {np.shape(arr)}, time has ({n},)")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{self.source}: {name} has non-finite values")
        if n < MIN_SAMPLES:
            raise ValueError(f"{self.source}: only {n} samples; a curve needs at least {MIN_SAMPLES}")
        if not np.all(np.isfinite(self.time)) or np.any(np.diff(self.time) <= 0):
            raise ValueError(f"{self.source}: time must be finite and strictly increasing")

    def impact(self, mass: float) -> tuple[float, float]:
        """``(v0, t_contact)``: impact velocity (m/s) and time of first contact (s).

        From the velocity column if there is one, else estimated from deformation and force by
        momentum (see :func:`wobblejax._pendulum.impact_from_data`).
        """
        from ._pendulum import impact_from_data  # jax and diffrax: the readers import neither

        try:
            return impact_from_data(self.time, self.deformation, self.force, mass, self.velocity)
        except ValueError as err:
            raise ValueError(f"{self.source}: {err}") from None

    @classmethod
    def from_run(
        cls, run, *, noise: float = 0.0, noise_sd: float | None = None, seed: int = 0, source: str = "<simulated>"
    ) -> PendulumCurve:
        """The in-contact samples of a :class:`~wobblejax.PendulumRun`, optionally with Gaussian
        force noise: standard deviation ``noise`` times this run's peak force, or ``noise_sd`` (N)."""
        keep = np.asarray(run.in_contact)
        force = np.asarray(run.force)[keep]
        sd = float(noise_sd) if noise_sd is not None else noise * float(force.max())
        if sd:
            force = force + sd * np.random.default_rng(seed).standard_normal(force.shape)
        return cls(
            time=np.asarray(run.ts)[keep],
            deformation=np.asarray(run.deformation)[keep],
            force=force,
            velocity=np.asarray(run.velocity)[keep],
            source=source,
        )


def _require_positive(path, header_line: int, cols: dict, quantity: str) -> None:
    """Contact pushes the force (and the deformation) positive: never positive, or mostly negative
    (a sign convention the other way round), is refused; a partly negative deformation is warned about."""
    values, unit = cols[quantity]
    name = f"{quantity}_{unit}"
    if not np.any(values > 0):
        fail_at(path, header_line, f"{name} is never positive (into the ground): no contact to fit")
    negative, positive = int(np.sum(values < 0)), int(np.sum(values > 0))
    if negative > positive:
        fail_at(path, header_line, f"{name} is mostly negative ({negative} of {values.size} samples): force and "
                                 "deformation into the ground are positive here; flip the column's sign")  # fmt: skip
    if quantity == "deformation" and np.min(values) < -0.01 * np.max(values):
        import warnings

        warnings.warn(f"{path}: {name} is negative in {negative} of {values.size} samples (down to "
                      f"{float(np.min(values)):g}); the model reads x <= 0 as no contact: check its sign and zero",
                      UserWarning, stacklevel=3)  # fmt: skip


#: Longest stance (s) a time column may span: a running stance or a pendulum impact lasts well under 1 s.
MAX_STANCE = 5.0


def check_stance_times(time, source: str, *, since_touchdown: bool = True) -> None:
    """Refuse time columns that cannot be one stance (s): a span over ``MAX_STANCE`` (milliseconds
    labelled as seconds?) or, for ``since_touchdown``, a first sample far from t = 0 (an uncut trace)."""
    time = np.asarray(time, float)
    span = float(time[-1] - time[0])
    if span > MAX_STANCE:
        raise ValueError(f"{source}: time spans {span:g} s, which cannot be one stance (under a second); "
                         "if it is in milliseconds, name the column time_ms")  # fmt: skip
    step = float(np.median(np.diff(time)))
    if since_touchdown and time[0] > max(2.0 * step, 1e-3):
        raise ValueError(f"{source}: time starts at {time[0]:g} s, far from touchdown (t = 0): give the contact "
                         "threshold (--threshold N) to cut the stance and re-time it from touchdown")  # fmt: skip


def read_pendulum_csv(path: str | os.PathLike) -> PendulumCurve:
    """Read a pendulum curve: ``time_s`` (or ``time_ms``), ``deformation_m`` (or ``_mm``),
    ``force_N`` (or ``_kN``), optionally ``velocity_m_s``; strictly (see the module docstring)."""
    path, cols, header_line = _read_table(path, PENDULUM_COLUMNS, ("time", "deformation", "force"))

    def si(quantity):
        values, unit = cols[quantity]
        return values * PENDULUM_COLUMNS[quantity][unit]

    for quantity in ("deformation", "force"):
        _require_positive(path, header_line, cols, quantity)
    check_stance_times(si("time"), str(path), since_touchdown=False)
    return PendulumCurve(
        time=si("time"),
        deformation=si("deformation"),
        force=si("force"),
        velocity=si("velocity") if "velocity" in cols else None,
        source=str(path),
    )


@dataclasses.dataclass(frozen=True)
class GrfCurve:
    """A vertical ground reaction force curve: ``time`` (s, strictly increasing), ``force`` (N)."""

    time: np.ndarray
    force: np.ndarray
    source: str = "<memory>"


def read_grf_csv(path: str | os.PathLike, body_mass: float | None = None) -> GrfCurve:
    """Read a vertical GRF: ``time_s`` (or ``time_ms``) and ``force_N``, ``force_kN`` or ``force_BW``
    (body weights, converted with ``body_mass`` kg and g = 9.81 m/s^2); strictly."""
    if body_mass is not None and not (math.isfinite(body_mass) and body_mass > 0):
        raise ValueError(f"body mass must be finite and > 0 kg, got {body_mass!r}")
    path, cols, header_line = _read_table(path, GRF_COLUMNS, ("time", "force"))
    _require_positive(path, header_line, cols, "force")
    t_values, t_unit = cols["time"]
    f_values, f_unit = cols["force"]
    if f_unit == "BW":
        if body_mass is None:
            fail_at(path, header_line, "force_BW is in body weights: give the body mass to convert it")
        factor = body_mass * GRAVITY
    else:
        factor = GRF_COLUMNS["force"][f_unit]
    return GrfCurve(time=t_values * GRF_COLUMNS["time"][t_unit], force=f_values * factor, source=str(path))
