"""One reader for measured vertical ground reaction forces: delimited exports, OpenSim .mot/.sto,
the package's own CSV and C3D, all returned as a :class:`ForcePlate` (time in s, force in N).

- Delimited force-plate exports (tab, comma or whitespace, detected from the header line): a time
  column in s or ms (``time``, ``Time``, ``time_s``, ``time_ms``, ``Time (ms)`` ...), or a
  sample-index column (1, 2, 3 ... as the Running Biomechanics Data Set's ``Time``) with the
  sampling rate given (``rate=300``); the vertical force column chosen by name (``vertical="Fy"``),
  in N, kN or body weights (``unit``).
- OpenSim ``.mot``/``.sto`` files: a header block ended by a line ``endheader``, then a
  whitespace-separated table whose first column is ``time`` (s); the vertical column chosen the same
  way (e.g. ``ground_force_vy``; if not given, the one column whose name ends in ``_vy``).
- The package's CSV (``time_s,force_N`` ...; :func:`wobblejax.read_grf_csv`) and C3D
  (:func:`wobblejax.read_grf_c3d`).

Strict: every problem is one ``ValueError`` line ``PATH:LINE: what is wrong`` (a missing or
duplicated column, a cell that is not a number, NaN, a time that does not increase, a rate that does
not match the time column, a force that is mostly negative: the wrong sign).
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from importlib import resources
from pathlib import Path

import numpy as np

from ._io import fail_at, read_grf_csv
from ._names import MIN_SAMPLES
from ._params import GRAVITY

#: Relative disagreement allowed between ``rate`` and the rate of a time column.
RATE_TOLERANCE = 0.01
#: Slowest plausible rate (Hz) of a force plate: a time column in s slower than this is refused.
MIN_RATE = 20.0
_TIME_NAMES = {"time", "t", "times", "frame", "sample", "samples"}
_UNITS = {"N": 1.0, "kN": 1e3}


#: The shipped trials of the Running Biomechanics Data Set (Fukuchi, Fukuchi & Duarte 2017, PeerJ 5:e3298,
#: doi:10.7717/peerj.3298; treadmill, one plate under both feet, 300 Hz, ``Time`` = sample index, vertical
#: force ``Fy`` in N): name -> (runner, speed (m/s), body mass (kg), the data set's strike label).
EXAMPLE_TRIALS = {
    "RBDS008runT35": (8, 3.5, 69.0, "rearfoot"),
    "RBDS002runT25": (2, 2.5, 80.0, "midfoot"),
    "RBDS002runT45": (2, 4.5, 80.0, "forefoot"),
}


def example_trial(name: str = "RBDS008runT35") -> Path:
    """Path of a shipped trial (``EXAMPLE_TRIALS``); by default runner 8 at 3.5 m/s, 69 kg, heel-toe
    strike. Runner 2 at 2.5 and 4.5 m/s (80 kg) is one body at two speeds. Read with
    ``read_force_plate(example_trial(name), **EXAMPLE_TRIAL)``."""
    if name not in EXAMPLE_TRIALS:
        raise ValueError(f"unknown example trial {name!r} (shipped: {', '.join(EXAMPLE_TRIALS)})")
    return Path(str(resources.files("wobblejax") / "data" / f"{name}forces.txt"))


#: How the example trials are read: ``read_force_plate(example_trial(), **EXAMPLE_TRIAL)``.
EXAMPLE_TRIAL = {"rate": 300.0, "vertical": "Fy"}
EXAMPLE_MASS = 69.0  # kg, runner 8


@dataclasses.dataclass(frozen=True)
class ForcePlate:
    """A vertical GRF trace: ``time`` (s, strictly increasing), ``force`` (N, positive on the body),
    ``rate`` (Hz), ``source`` (the file), ``column`` (the force column's name), ``lines`` (the file's
    line number of each sample, for messages; None for C3D). A trace from :func:`wobblejax.lowpass`
    also has ``raw_force`` (N, the samples before the filter), ``lowpass_hz`` (its cutoff) and
    ``lowpass_order`` (the zero-lag filter's overall order); a raw trace has None there."""

    time: np.ndarray
    force: np.ndarray
    rate: float
    source: str = "<memory>"
    column: str = "force"
    lines: np.ndarray | None = None
    raw_force: np.ndarray | None = None
    lowpass_hz: float | None = None
    lowpass_order: int | None = None

    @property
    def measured_force(self) -> np.ndarray:
        """The samples as measured (N): ``raw_force`` where the trace is filtered, else ``force``."""
        return self.force if self.raw_force is None else self.raw_force

    def line_of(self, index: int) -> int:
        """The file's line number of sample ``index`` (0 if unknown)."""
        return int(self.lines[index]) if self.lines is not None else 0


def _cells(line: str, sep: str, decimal_comma: bool = False) -> list[str]:
    """The cells of one line: split at ``sep`` after trailing separators are dropped, quotes around a
    cell removed, a decimal comma read as a point."""
    cells = [c.strip().strip('"').strip("'").strip() for c in line.rstrip("\r\n").rstrip(sep + " ").split(sep)]
    return [c.replace(",", ".") for c in cells] if decimal_comma else cells


def _split_rule(header: str):
    """The cell splitter of a delimited table, from its header line: tab, semicolon (cells may use a
    decimal comma), comma, else whitespace."""
    if "\t" in header:
        return lambda s: _cells(s, "\t", decimal_comma=True), "tab"
    if ";" in header:
        return lambda s: _cells(s, ";", decimal_comma=True), "semicolon"
    if "," in header:
        return lambda s: _cells(s, ","), "comma"
    return lambda s: [c.strip('"').strip("'") for c in s.split()], "whitespace"


def _time_unit(name: str) -> str | None:
    """'s', 'ms', 'index' or None (not a time column), from a column name."""
    low = name.strip().lower()
    m = re.fullmatch(r"([a-z]+)\s*(?:[_ ]?\(?\s*(ms|s|sec|samples?)\s*\)?)?", low)
    if not m or m.group(1) not in _TIME_NAMES:
        return None
    if m.group(1) in ("frame", "sample", "samples"):
        return "index"
    unit = m.group(2)
    return {"ms": "ms", "s": "s", "sec": "s", "sample": "index", "samples": "index"}.get(unit or "", "auto")


def _read_lines(path: Path) -> list[tuple[int, str]]:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise IsADirectoryError(f"{path}: is a directory, not a force-plate file") from None
    except UnicodeDecodeError:
        fail_at(path, 1, "not a text (UTF-8) file")
    if "\x00" in text:
        fail_at(path, text[: text.index("\x00")].count("\n") + 1, "holds NUL bytes: a binary file, not a text table")
    return [(i + 1, line) for i, line in enumerate(text.splitlines())]


def _table(path: Path, lines, opensim: bool):
    """Header cells, header line number, rows [(line, cells)] of a delimited or OpenSim table."""
    if opensim:
        ends = [k for k, (_, s) in enumerate(lines) if s.strip().lower() == "endheader"]
        if not ends:
            fail_at(path, 1, "no 'endheader' line: an OpenSim .mot/.sto file starts with a header block ended by it")
        lines = lines[ends[0] + 1 :]
    body = [(n, s) for n, s in lines if s.strip() and not s.lstrip().startswith("#")]
    if not body:
        fail_at(path, lines[-1][0] if lines else 1, "empty file: expected a header line naming the columns")
    header_line, header_text = body[0]
    split, _ = _split_rule(header_text) if not opensim else ((lambda s: s.split()), "whitespace")
    header = split(header_text)
    if all(_numeric(c) for c in header if c):
        fail_at(path, header_line, f"no header line naming the columns (got {header_text.strip()[:40]!r})")
    for k, name in enumerate(header):
        if not name:
            fail_at(path, header_line, f"column {k + 1} has no name")
        if name in header[:k]:
            fail_at(path, header_line, f"column {name!r} given twice")
    return header, header_line, [(n, split(s)) for n, s in body[1:]]


def _numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _column(path, header, header_line, rows, index: int) -> tuple[np.ndarray, np.ndarray]:
    values, line_numbers = np.empty(len(rows)), np.empty(len(rows), int)
    for r, (n, cells) in enumerate(rows):
        if len(cells) != len(header):
            fail_at(path, n, f"expected {len(header)} cells, got {len(cells)}")
        cell = cells[index]
        try:
            value = float(cell)
        except ValueError:
            fail_at(path, n, f"{header[index]}: {cell!r} is not a number")
        if not math.isfinite(value):
            fail_at(path, n, f"{header[index]}: {cell!r} is not a finite number (NaN samples cannot be used)")
        values[r], line_numbers[r] = value, n
    return values, line_numbers


def read_force_plate(
    path: str | os.PathLike,
    *,
    rate: float | None = None,
    vertical: str | None = None,
    time: str | None = None,
    unit: str = "N",
    body_mass: float | None = None,
    plate: int = 1,
) -> ForcePlate:
    """Read a vertical GRF trace from any supported file (see the module docstring).

    Args:
        path: the file; ``.c3d`` and ``.mot``/``.sto`` by extension, the package's CSV by its header
            (``time_s``/``time_ms`` and ``force_N``/``force_kN``/``force_BW``), else delimited.
        rate: sampling rate (Hz). Needed with a sample-index column; checked (to 1%) against a time
            column in s or ms.
        vertical: name of the vertical force column (required when the table has several).
        time: name of the time column (default: the first column named like time, frame or sample).
        unit: ``"N"``, ``"kN"`` or ``"BW"`` (body weights: needs ``body_mass``).
        body_mass: kg, to convert body weights.
        plate: the C3D force platform (1-based).

    Returns:
        A :class:`ForcePlate`; time is the file's own (s), not shifted.
    """
    path = Path(path)
    if rate is not None and not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"rate must be finite and > 0 Hz, got {rate!r}")
    if body_mass is not None and not (math.isfinite(body_mass) and body_mass > 0):
        raise ValueError(f"body mass must be finite and > 0 kg, got {body_mass!r}")
    if unit not in ("N", "kN", "BW"):
        raise ValueError(f"unit must be N, kN or BW, got {unit!r}")
    suffix = path.suffix.lower()
    if suffix == ".c3d":
        from ._c3d import read_grf_c3d  # ezc3d, an extra: only for a .c3d file

        t, f = read_grf_c3d(path, plate=plate)[:2]
        c3d_rate = 1.0 / float(t[1] - t[0])
        _check_rate(path, 0, rate, c3d_rate)
        return _finish(path, t, f, c3d_rate, "Fz", None)  # the C3D carries its own unit
    lines = _read_lines(path)
    first = next((s for _, s in lines if s.strip() and not s.lstrip().startswith("#")), "")
    own_csv = {"time_s", "time_ms", "force_N", "force_kN", "force_BW"}
    if suffix not in (".mot", ".sto") and "," in first and {c.strip() for c in first.split(",")} <= own_csv:

        curve = read_grf_csv(path, body_mass=body_mass)
        steps = np.diff(curve.time)
        own = 1.0 / float(np.median(steps))
        _check_rate(path, 0, rate, own)
        return _finish(path, curve.time, curve.force, own, "force", None)
    header, header_line, rows = _table(path, lines, suffix in (".mot", ".sto"))
    if time is None:
        i_time = next((k for k, n in enumerate(header) if _time_unit(n)), None)
        if i_time is None:
            fail_at(path, header_line, f"no time column (columns: {', '.join(header)}); name it with time=")
    elif time not in header:
        fail_at(path, header_line, f"no column {time!r} (columns: {', '.join(header)})")
    else:
        i_time = header.index(time)
    if vertical is None:
        candidates = [n for k, n in enumerate(header) if k != i_time]
        if suffix in (".mot", ".sto"):
            candidates = [n for n in candidates if n.lower().endswith("_vy")] or candidates
        if len(candidates) != 1:
            fail_at(path, header_line, f"which column is the vertical force? give vertical= / --vertical "
                                     f"(columns: {', '.join(header)})")  # fmt: skip
        vertical = candidates[0]
    if vertical not in header:
        fail_at(path, header_line, f"no column {vertical!r} (columns: {', '.join(header)})")
    i_force = header.index(vertical)
    if i_force == i_time:
        fail_at(path, header_line, f"{vertical!r} is the time column")
    if len(rows) < MIN_SAMPLES:
        fail_at(path, rows[-1][0] if rows else header_line, f"only {len(rows)} data rows; at least {MIN_SAMPLES}")
    t, line_numbers = _column(path, header, header_line, rows, i_time)
    f, _ = _column(path, header, header_line, rows, i_force)
    steps = np.diff(t)
    name = header[i_time]
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0]) + 1
        fail_at(path, int(line_numbers[k]), f"{name} does not increase ({t[k]:.10g} after {t[k - 1]:.10g})")
    kind = _time_unit(name) or "auto"
    # a column of whole numbers stepping mostly by 1 counts samples, whether or not one is missing
    counts = np.allclose(t, np.round(t)) and float(np.median(steps)) == 1.0
    if kind == "auto" and counts and (rate is not None or suffix not in (".mot", ".sto")):
        kind = "index"
    if kind == "index":
        if rate is None:
            fail_at(path, header_line, f"{name!r} counts samples (1, 2, 3 ...): give the sampling rate "
                                     "(rate= / --rate HZ)")  # fmt: skip
        if not np.allclose(steps, steps[0], rtol=1e-9):
            k = int(np.flatnonzero(~np.isclose(steps, steps[0]))[0]) + 1
            fail_at(path, int(line_numbers[k]), f"{name} skips samples ({t[k]:.10g} after {t[k - 1]:.10g}): a row is "
                                              "missing; the trace must be complete")  # fmt: skip
        seconds, own = (t - t[0]) / (steps[0] * rate), rate
    else:
        span_rate = (len(t) - 1) / float(t[-1] - t[0])  # over the whole column: rounded times still give the rate
        if kind == "auto" and rate is not None and abs(span_rate * 1e3 - rate) <= RATE_TOLERANCE * rate \
                and abs(span_rate - rate) > RATE_TOLERANCE * rate:  # fmt: skip
            kind = "ms"  # with the rate given, a column in ms says so by its steps
        seconds = t * (1e-3 if kind == "ms" else 1.0)
        own = span_rate * (1e3 if kind == "ms" else 1.0)
        _check_rate(path, header_line, rate, own, name)
        if rate is None and own < MIN_RATE:
            fail_at(path, header_line, f"{name} steps by {1 / own:.4g} s ({own:.3g} Hz if in s), below any force "
                                     "plate's rate: if it is in ms, name it 'time_ms' or give the rate (--rate HZ)")
        irregular = np.abs(np.diff(seconds) * own - 1) > 0.5
        if irregular.any():
            k = int(np.flatnonzero(irregular)[0]) + 1
            fail_at(path, int(line_numbers[k]), f"{name} jumps from {t[k - 1]:.10g} to {t[k]:.10g} (the sampling "
                                              f"step is {1e3 / own:.4g} ms): a row is missing")  # fmt: skip
    if unit == "BW":
        if body_mass is None:
            fail_at(path, header_line, "forces in body weights: give the body mass (body_mass= / --mass KG)")
        f = f * body_mass * GRAVITY
    else:
        f = f * _UNITS[unit]
    return _finish(path, seconds, f, own, vertical, line_numbers, header_line)


def _check_rate(path, line, rate, own, column="time"):
    if rate is not None and abs(own - rate) > RATE_TOLERANCE * rate:
        fail_at(path, line, f"rate {rate:g} Hz does not match the {column} column ({own:.6g} Hz over the whole file)")


def _finish(path, t, f, rate, column, line_numbers, header_line=0) -> ForcePlate:
    t, f = np.asarray(t, float), np.asarray(f, float)
    big = float(f[np.argmax(np.abs(f))])
    if big < 0:
        fail_at(path, header_line, f"{column} is mostly negative (largest magnitude {big:.4g} N): the vertical "
                                 "ground reaction force on the body must be positive; negate the column")  # fmt: skip
    if big <= 0:
        fail_at(path, header_line, f"{column} is never positive: no stance")
    return ForcePlate(time=t, force=f, rate=float(rate), source=str(path), column=column, lines=line_numbers)
