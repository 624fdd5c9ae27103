"""The record of a run's metrics: ``Metrics``, a JAX pytree (what ``wobblejax.metrics`` returns; a batch's
and a sweep's hold one of numpy arrays). Without diffrax or equinox: the warm command line imports it."""

from __future__ import annotations

import dataclasses

import jax

from ._names import METRIC_KEYS

#: The metrics' boolean flags, stored beside the metrics in every chunk and CSV.
FLAG_NAMES = ("has_impact_peak", "has_active_peak", "took_off")


@jax.tree_util.register_dataclass  # every field a leaf, in this order
@dataclasses.dataclass(frozen=True, eq=False)
class Metrics:
    """GRF features of a Run; NaN where a feature does not exist, with the flag saying so.

    Attributes:
        impact_peak, impact_time: first local maximum of the GRF within 50 ms (N, s).
        active_peak, active_time: largest GRF after the first local minimum that follows the
            impact peak (N, s); the largest GRF of the window if there is no impact peak.
        loading_rate: average loading rate, impact_peak / impact_time (N/s).
        max_loading_rate: largest dF/dt while the GRF rises from 20% to 80% of the impact peak
            (N/s), the band edges located on the interpolant (so independent of the save step). The
            contact law's ``x^d`` with d < 1 makes dF/dt infinite at touchdown, so the maximum over
            the whole rise would be unbounded; the 20-80% band is the usual remedy.
        contact_time: first return of the GRF to zero after the impact (s); NaN if none in the
            window ("no take-off": passive model, section 2).
        has_impact_peak, has_active_peak, took_off: whether each feature exists.
    """

    impact_peak: jax.Array
    impact_time: jax.Array
    active_peak: jax.Array
    active_time: jax.Array
    loading_rate: jax.Array
    max_loading_rate: jax.Array
    contact_time: jax.Array
    has_impact_peak: jax.Array
    has_active_peak: jax.Array
    took_off: jax.Array

    def to_dict(self) -> dict:
        """The metrics as plain Python numbers keyed by their SI names (``impact_peak_N`` ...)."""
        out = {key: float(getattr(self, name)) for name, key in METRIC_KEYS.items()}
        out.update(
            has_impact_peak=bool(self.has_impact_peak),
            has_active_peak=bool(self.has_active_peak),
            took_off=bool(self.took_off),
        )
        return out
