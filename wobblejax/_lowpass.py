"""The zero-lag low-pass filter applied to a measured vertical GRF before its peaks and loading rates are read.

A force plate's samples carry sample-to-sample jitter (on the RBDS treadmill tens of newtons, see
``fits/lowpass_cutoff.md``); a peak read off them is a wiggle and the difference of two of them is not a
loading rate. The field's convention is a Butterworth low-pass run forward and backward (zero phase lag,
so peak times do not move; Winter 2009, *Biomechanics and Motor Control of Human Movement*, 4th ed.,
chapter 3). The default cutoff is not taken from a paper: it is the one the measurement of
``fits/lowpass_cutoff.py`` supports on the shared treadmill trials (residual analysis as Winter's, the
metrics as the cutoff moves, and the recovery of a model's own metrics from noisy 300 Hz samples).

``order`` is the overall order of the zero-lag filter as biomechanics papers report it: a 2nd-order
Butterworth run forward and back is "4th-order zero-lag" (``order=4``), the squared magnitude response
of the single pass. ``cutoff_hz`` is the single pass's design cutoff (scipy's ``Wn``, as papers quote it;
no Winter correction): the forward-backward filter passes 50% of the amplitude there (-6 dB), 71% at
about 0.80 ``cutoff_hz`` for order 4.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

#: The default cutoff (Hz) of ``wj.stances`` and the force-plate commands, chosen by the measurement
#: of ``fits/lowpass_cutoff.py`` on the shared RBDS trials (residual analysis and synthetic recovery).
DEFAULT_LOWPASS_HZ = 50.0
#: The default overall order of the zero-lag filter (a 2nd-order Butterworth, forward and back).
DEFAULT_LOWPASS_ORDER = 4


def _sos(cutoff_hz: float, rate: float, order: int):
    from scipy.signal import butter

    return butter(order // 2, cutoff_hz, fs=rate, output="sos")


def check_lowpass(cutoff_hz, rate: float, order: int = DEFAULT_LOWPASS_ORDER) -> None:
    """ValueError (one line) unless ``0 < cutoff_hz < rate / 2`` and ``order`` is a positive even integer."""
    if not isinstance(order, int | np.integer) or isinstance(order, bool) or order < 2 or order % 2:
        raise ValueError(f"low-pass order must be an even integer >= 2 (the zero-lag filter's overall order: "
                         f"2 passes of order/2), got {order!r}")  # fmt: skip
    try:
        cutoff = float(cutoff_hz)
    except (TypeError, ValueError):
        raise ValueError(f"low-pass cutoff must be a number of Hz, got {cutoff_hz!r}") from None
    nyquist = rate / 2
    if not (math.isfinite(cutoff) and 0 < cutoff < nyquist):
        raise ValueError(f"low-pass cutoff must be > 0 and below the Nyquist frequency ({nyquist:g} Hz at "
                         f"{rate:g} Hz), got {cutoff_hz!r} Hz")  # fmt: skip


def padding(order: int = DEFAULT_LOWPASS_ORDER) -> int:
    """Samples the forward-backward filter pads each end with (scipy's ``sosfiltfilt`` default); a trace
    must be longer than this."""
    return 3 * (2 * (order // 2) + 1)


def lowpass_samples(force, rate: float, cutoff_hz: float, order: int = DEFAULT_LOWPASS_ORDER) -> np.ndarray:
    """``force`` (N, uniform samples at ``rate`` Hz) through the zero-lag Butterworth low-pass (N)."""
    from scipy.signal import sosfiltfilt

    check_lowpass(cutoff_hz, rate, order)
    force = np.asarray(force, float)
    if force.size <= padding(order):
        raise ValueError(f"{force.size} samples are too few for the low-pass filter: it pads each end with "
                         f"{padding(order)}; give more samples or no filter (lowpass=None)")  # fmt: skip
    return sosfiltfilt(_sos(float(cutoff_hz), rate, order), force)


def lowpass(trace, cutoff_hz: float = DEFAULT_LOWPASS_HZ, order: int = DEFAULT_LOWPASS_ORDER):
    """A :class:`~wobblejax.ForcePlate` whose force is ``trace``'s through the zero-lag Butterworth low-pass.

    Args:
        trace: a :class:`~wobblejax.ForcePlate` (from :func:`wobblejax.read_force_plate`), unfiltered.
        cutoff_hz: the cutoff (Hz, below the Nyquist frequency ``trace.rate / 2``).
        order: the overall order of the zero-lag filter (even; 4 = a 2nd-order Butterworth forward and back).

    Returns:
        The trace with ``force`` filtered (N), ``raw_force`` the samples it came from (N), and
        ``lowpass_hz``/``lowpass_order`` set. Touchdown and toe-off are still found on ``raw_force``
        by :func:`wobblejax.stances`.

    Raises:
        ValueError: one line: a cutoff at or above Nyquist or not positive, an odd order, a trace
            already filtered, a trace too short for the filter's padding.
    """
    if getattr(trace, "lowpass_hz", None) is not None:
        raise ValueError(f"{trace.source}: already low-passed at {trace.lowpass_hz:g} Hz; filter the raw trace")
    try:
        filtered = lowpass_samples(trace.force, trace.rate, cutoff_hz, order)
    except ValueError as err:
        raise ValueError(f"{trace.source}: {err}") from None
    return dataclasses.replace(trace, force=filtered, raw_force=trace.force, lowpass_hz=float(cutoff_hz),
                               lowpass_order=int(order))  # fmt: skip


def describe(lowpass_hz: float | None, order: int | None) -> str:
    """How the force was filtered, for reports and figures: 'low-pass 50 Hz (4th-order zero-lag Butterworth)'."""
    if lowpass_hz is None:
        return "raw samples (no low-pass)"
    return f"low-pass {lowpass_hz:g} Hz ({_ordinal(order)}-order zero-lag Butterworth)"


def _ordinal(n: int) -> str:
    return f"{n}{'th' if 10 <= n % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(n % 10, 'th')}"
