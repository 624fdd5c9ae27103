"""Does the multi-stance fit want the raw samples or the low-passed ones? The same fit both ways.

``python benchmarks/fit_raw_vs_filtered.py``: the shipped trial (runner 8), 10 stances spread over the trial,
the default free parameters, a screen of 2048 candidates and 3 starts, once on the raw samples and once on the
samples after the stances' 50 Hz low-pass. Prints each fit's R^2 against the raw and the filtered samples,
the impact peak against the measured (filtered) one, the convergence and the fitted values.
"""

from __future__ import annotations

import time

import numpy as np

import wobblejax as wj


def r2(fit, found, samples):
    ts, fs = found.windows(fit.stances_used, "active", samples=samples)
    f, m = np.concatenate(fs), np.concatenate(fit.model)
    return 1 - np.sum((m - f) ** 2) / np.sum((f - f.mean()) ** 2)


def main() -> None:
    found = wj.stances(wj.read_force_plate(wj.example_trial(), rate=300, vertical="Fy"), mass=69.0)
    print(f"jax {__import__('jax').__version__}; {found.filter['kind']}")
    for samples in ("raw", "filtered"):
        start = time.perf_counter()
        fit = wj.fit_stances(found, mass=69.0, which=10, screen=2048, starts=3, samples=samples)
        wall = time.perf_counter() - start
        imp = fit.impact
        print(f"fitted to the {samples} samples ({wall:.0f} s): R^2 {r2(fit, found, 'raw'):.4f} on raw, "
              f"{r2(fit, found, 'filtered'):.4f} on filtered; RMSE {fit.rmse_N:.1f} N; converged {fit.result.converged} "
              f"({fit.result.reason}); model impact peak {imp['model_peak_N']} against {imp['measured_peak_N']} N; "
              f"not pinned down: {', '.join(fit.poorly_determined) or 'none'}")
        print("   ", ", ".join(f"{n} {v:.4g}" for n, v in fit.values.items()))


if __name__ == "__main__":
    main()
