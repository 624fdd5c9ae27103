"""A sweep on one process and on 2 Dask workers, in one sitting (issue 32).

``python benchmarks/bench_sweep_dask.py [--members N] [--chunk C]``: the v0 sweep (Table 1, hard shoe, v0 from
0.2 to 1.2 m/s) of N members in chunks of C, timed warm (each configuration runs once untimed first, so that
every process has compiled or loaded its programs): (1) this process on one device; (2) a LocalCluster of 2
worker processes (``scheduler=``; its start-up timed apart). Prints a Markdown section with the date,
machine, jax version and load average; checks that the two give the same metrics. (Until 2026-12-22 it
also ran 2 ``jax.distributed`` processes on loopback: 0.63x one process, RESULTS.md; that path is gone.)
"""

from __future__ import annotations

import argparse
import datetime
import logging
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import numpy as np  # noqa: E402
from _machine import cpu_name  # noqa: E402

import wobblejax as wj  # noqa: E402
from wobblejax import _dask  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=8192)
    parser.add_argument("--chunk", type=int, default=1024)
    args = parser.parse_args()
    from distributed import LocalCluster

    v0 = np.linspace(0.2, 1.2, args.members)
    kw = dict(v0=v0, chunk_size=args.chunk, progress=False)
    wj.sweep(wj.Body(), wj.Shoe.hard(), devices=wj_devices()[:1], **kw)
    t = time.perf_counter()
    local = wj.sweep(wj.Body(), wj.Shoe.hard(), devices=wj_devices()[:1], **kw)
    local_s = time.perf_counter() - t
    t = time.perf_counter()
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, env=_dask.worker_env(),
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster:  # fmt: skip
        start_s = time.perf_counter() - t
        from distributed import Client

        with Client(cluster) as c:
            _dask.pin_workers(c)  # as wj.sweep's own LocalCluster (WOBBLEJAX_PIN_WORKERS=0: not pinned)
        wj.sweep(wj.Body(), wj.Shoe.hard(), scheduler=cluster.scheduler_address, **kw)
        t = time.perf_counter()
        remote = wj.sweep(wj.Body(), wj.Shoe.hard(), scheduler=cluster.scheduler_address, **kw)
        dask_s = time.perf_counter() - t
    same = np.array_equal(remote.metrics.impact_peak, local.metrics.impact_peak, equal_nan=True)
    load = os.getloadavg()
    n = args.members
    print(f"\n### A sweep on one process and on 2 Dask workers "
          f"({datetime.date.today()})\n")
    print(f"`python benchmarks/bench_sweep_dask.py --members {n} --chunk {args.chunk}` on {cpu_name()} "
          f"({os.cpu_count()} cores), jax {__import__('jax').__version__}, load average {load[0]:.1f}. The v0 sweep, "
          f"warm (each configuration once untimed first).\n")
    print("| run | wall (s) | simulations/s | vs one process |\n|---|---:|---:|---:|")
    for label, wall in (("this process, one device", local_s), ("Dask, 2 local workers", dask_s)):
        print(f"| {label} | {wall:.2f} | {n / wall:,.0f} | {local_s / wall:.2f}x |")
    print(f"\nThe LocalCluster's start: {start_s:.1f} s. Dask's impact peaks bit for bit the local run's: {same}.")


def wj_devices():
    import jax

    return jax.devices()


if __name__ == "__main__":
    main()
