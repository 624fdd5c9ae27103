"""A/B of the batch paths in one run (issue 11): the fused batch integrator (``_batch``, the default of
``simulate_batch``), the vmapped diffrax solve with a step buffer it replaced (``_sweep._grid_chunk()`` at the
solver's steps, still the grid mode's code), and the numba kernel at its own steps; warm, best of 3,
all cores, interleaved ROUNDS times (the machine is shared: only ratios taken in one run compare).

    python benchmarks/ab_batch.py [N] [ROUNDS]
"""

from __future__ import annotations

import os
import sys

import numpy as np

from bench_sweep import GRID_SAVE_DT, run_numba, run_replaced, run_wobblejax
from wobblejax import _sweep


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 8192
    rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 2
    v0s = np.linspace(0.2, 1.2, n)
    ts = _sweep.save_times(0.25, GRID_SAVE_DT)
    print(f"{n} members, load {os.getloadavg()[0]:.1f}", flush=True)
    best = {"fused": np.inf, "replaced": np.inf, "numba": np.inf}
    for _ in range(rounds):
        t, res = run_wobblejax(v0s)
        best["fused"] = min(best["fused"], t)
        t, old_peaks = run_replaced(v0s)
        best["replaced"] = min(best["replaced"], t)
        t, _ = run_numba(v0s, ts, at_steps=True)
        best["numba"] = min(best["numba"], t)
        print({k: f"{n / v:,.0f} sims/s" for k, v in best.items()}, flush=True)
    d = np.nanmax(np.abs(old_peaks / res.metrics.impact_peak - 1))
    print(f"impact peaks: fused vs replaced {d:.1e}; mean steps {res.num_steps.mean():.1f}")
    print(f"ratios: fused/numba {best['numba'] / best['fused']:.2f}x, fused/replaced "
          f"{best['replaced'] / best['fused']:.2f}x; load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
