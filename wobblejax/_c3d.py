"""The vertical ground reaction force of one force plate, read from a C3D file (what gait labs record).

ezc3d is an optional dependency (``pip install "wobblejax[c3d]"``) and is imported only when a C3D
file is read. The reader is strict: each problem is a one-line ``ValueError`` naming the file.

Which channel is Fz: the C3D ``FORCE_PLATFORM`` group lists the platforms (``USED``), their type
(``TYPE``) and, per platform, the 1-based analog channels (``CHANNEL``, one column per platform).
Types 1, 2, 4 (and 5, 6, 7 with the same first six channels) have Fz as their third channel; type 3
(Kistler, 8 channels) has the four vertical load cells Fz1..Fz4 as channels 5-8, summed here.
ezc3d returns analog samples already scaled to physical units (``ANALOG:SCALE``, ``GEN_SCALE``,
``OFFSET``); ``ANALOG:UNITS`` of the channel must say N or kN (empty is read as N).

Sign: plates measure the force the foot exerts on the plate, whose z axis often points down, so Fz
is negative during stance in many files. The vertical GRF on the body is returned positive: the
channel is negated if its largest-magnitude sample is negative.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ._names import (
    GRAVITY,
    MIN_SAMPLES,  # a curve needs at least this many samples
)

#: Position of Fz (1-based) among a platform's channels, by platform TYPE; type 3 sums four.
_FZ_CHANNELS = {1: (3,), 2: (3,), 3: (5, 6, 7, 8), 4: (3,), 5: (3,), 6: (3,), 7: (3,)}

_UNIT_SCALE = {"": 1.0, "n": 1.0, "newton": 1.0, "newtons": 1.0, "kn": 1e3}


def _ezc3d():
    try:
        import ezc3d
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError('reading C3D files needs ezc3d: pip install "wobblejax[c3d]"') from None
    return ezc3d


def _param(params: dict, group: str, name: str):
    try:
        return params[group][name]["value"]
    except (KeyError, TypeError):
        return None


def _ints(value) -> list[int]:
    arr = np.asarray(value, dtype=float).ravel()
    return [int(round(x)) for x in arr]


def read_grf_c3d(path: str | os.PathLike, *, plate: int = 1, body_mass: float | None = None):
    """The vertical GRF of force plate ``plate`` (1-based) of a C3D file.

    Args:
        path: the C3D file.
        plate: which force platform (1 = the first in ``FORCE_PLATFORM:USED``).
        body_mass: if given (kg), also return the force in body weights (``force / (m g)``).

    Returns:
        ``(time_s, force_N)`` as float64 arrays (time from the file's first analog frame, s), or
        ``(time_s, force_N, force_BW)`` when ``body_mass`` is given.

    Raises:
        FileNotFoundError: no such file.
        ValueError: one line naming the file: not a C3D, no force platform, no Fz channel, NaN or
            infinite samples, fewer than ``MIN_SAMPLES`` samples, unknown force unit.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    if not isinstance(plate, (int, np.integer)) or isinstance(plate, bool) or plate < 1:
        raise ValueError(f"{path}: plate must be a positive integer (1-based), got {plate!r}")
    if body_mass is not None and not (np.isfinite(body_mass) and body_mass > 0):
        raise ValueError(f"{path}: body mass must be finite and > 0 kg, got {body_mass!r}")
    ezc3d = _ezc3d()
    try:
        c3d = ezc3d.c3d(str(path))
    except Exception as err:  # ezc3d raises RuntimeError/ValueError/IOError on bad files
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ValueError(f"{path}: cannot read as C3D ({first})") from None
    params = c3d["parameters"]

    used = _param(params, "FORCE_PLATFORM", "USED")
    n_used = _ints(used)[0] if used is not None and np.size(used) else 0
    if n_used < 1:
        raise ValueError(f"{path}: no force platform (FORCE_PLATFORM:USED is 0 or missing)")
    if plate > n_used:
        raise ValueError(f"{path}: plate {plate} requested but the file has {n_used} force platform(s)")
    types = _param(params, "FORCE_PLATFORM", "TYPE")
    types = _ints(types) if types is not None else []
    if len(types) < plate:
        raise ValueError(f"{path}: FORCE_PLATFORM:TYPE does not list plate {plate}")
    kind = types[plate - 1]
    if kind not in _FZ_CHANNELS:
        raise ValueError(f"{path}: plate {plate} has unsupported FORCE_PLATFORM:TYPE {kind} (supported: 1-7)")
    channel = _param(params, "FORCE_PLATFORM", "CHANNEL")
    channel = np.asarray(channel if channel is not None else [], dtype=float)
    if channel.ndim == 1:  # one platform may come back as a flat list
        channel = channel.reshape(-1, 1) if n_used == 1 else channel.reshape(-1, n_used)
    rows = _FZ_CHANNELS[kind]
    if channel.ndim != 2 or channel.shape[1] < plate or channel.shape[0] < max(rows):
        raise ValueError(f"{path}: no Fz channel for plate {plate} (FORCE_PLATFORM:CHANNEL is missing or too short)")
    indices = [int(round(channel[row - 1, plate - 1])) for row in rows]

    analogs = np.asarray(c3d["data"]["analogs"], dtype=float)
    n_channels = analogs.shape[1] if analogs.ndim == 3 else 0
    labels = _param(params, "ANALOG", "LABELS")
    labels = list(labels) if labels is not None else []
    for idx in indices:
        if not 1 <= idx <= n_channels:
            raise ValueError(
                f"{path}: no Fz channel for plate {plate} (FORCE_PLATFORM:CHANNEL names analog {idx}, "
                f"the file has {n_channels})"
            )
    units = _param(params, "ANALOG", "UNITS")
    units = list(units) if units is not None else []
    scale = 1.0
    for idx in indices:
        unit = str(units[idx - 1]).strip() if idx - 1 < len(units) else ""
        if unit.lower() not in _UNIT_SCALE:
            label = labels[idx - 1] if idx - 1 < len(labels) else f"analog {idx}"
            raise ValueError(f"{path}: Fz channel {label!r} has unit {unit!r}; expected N or kN")
        scale = _UNIT_SCALE[unit.lower()]
    force = scale * analogs[0, [i - 1 for i in indices], :].sum(axis=0)
    if force.size < MIN_SAMPLES:
        raise ValueError(f"{path}: plate {plate} has {force.size} force samples; at least {MIN_SAMPLES} are needed")
    bad = ~np.isfinite(force)
    if bad.any():
        sample, value = int(np.argmax(bad)), float(force[bad][0])
        raise ValueError(f"{path}: plate {plate} Fz sample {sample} is not finite ({value})")
    rate = _param(params, "ANALOG", "RATE")
    rate = float(np.asarray(rate, dtype=float).ravel()[0]) if rate is not None and np.size(rate) else 0.0
    if not (np.isfinite(rate) and rate > 0):
        raise ValueError(f"{path}: ANALOG:RATE must be > 0 Hz, got {rate!r}")
    if force[np.argmax(np.abs(force))] < 0:
        force = -force
    time = np.arange(force.size, dtype=float) / rate
    if body_mass is None:
        return time, force

    return time, force, force / (float(body_mass) * GRAVITY)


def trim_to_contact(time, force, *, threshold: float = 20.0):
    """The first stance phase of a force-plate trace, re-timed from touchdown.

    Touchdown is the last sample at or below ``threshold`` (N) before the force first exceeds it; the
    stance phase runs until the force next falls to or below it (or to the end of the trace). Time is
    shifted so that touchdown is t = 0, as the model's time is (section 2).

    Returns:
        ``(time_s, force_N)`` of the stance phase, t starting at 0.
    """
    time, force = np.asarray(time, float), np.asarray(force, float)
    above = force > threshold
    if not above.any():
        raise ValueError(f"the force never exceeds the contact threshold of {threshold:g} N")
    first = int(np.argmax(above))
    start = max(first - 1, 0)
    after = np.flatnonzero(~above[first:])
    stop = first + int(after[0]) + 1 if after.size else force.size
    t, f = time[start:stop], force[start:stop]
    if t.size < MIN_SAMPLES:
        raise ValueError(f"the stance phase has {t.size} samples; at least {MIN_SAMPLES} are needed")
    return t - t[0], f
