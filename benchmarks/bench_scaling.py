"""How much work two processes get done on this machine against one: the ceiling of any 2-worker speed-up.

``python benchmarks/bench_scaling.py [--seconds S]``: three workloads, each first in one process, then in two
processes at once (each on one XLA CPU thread and one BLAS thread, as a study's Dask workers run), every process
running its workload for ``S`` seconds after an untimed warm-up and counting the runs: a pure-Python integer
loop, numpy (a 300x300 matrix product and tanh, repeatedly) and the fused batch (``wj.simulate_batch`` of 4096
members of the v0 sweep). The ratio is the two processes' runs per second together over the one process's: 2.0
where the two cores are independent, less where they share what the workload needs (a floating-point unit, a
cache, memory bandwidth, or SMT siblings of one physical core behind a VM's vCPUs). A study on 2 workers cannot
beat the ratio of its own kind of work (issue 32's goal is 1.7x). Prints a Markdown section.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from _machine import cpu_name  # noqa: E402

_CHILD = r"""
import json, sys, time
kind, seconds = sys.argv[1], float(sys.argv[2])
if kind == "python":
    def work():
        s = 0
        for i in range(3_000_000):
            s += i * i % 7
        return s
elif kind == "numpy":
    import numpy as np
    a = np.random.default_rng(0).random((300, 300))
    def work():
        b = a
        for _ in range(100):
            b = np.tanh(b @ a * 1e-3)
        return float(b.sum())
else:
    import numpy as np
    import wobblejax as wj
    v0 = np.linspace(0.2, 1.2, 4096)
    def work():
        return wj.simulate_batch(wj.Body(), wj.Shoe.hard(), v0, chunk_size=4096, progress=False)
work()
start, runs = time.perf_counter(), 0
while time.perf_counter() - start < seconds:
    work()
    runs += 1
print(json.dumps({"rate": runs / (time.perf_counter() - start)}))
"""

#: The environment of each process: one XLA CPU thread, one BLAS thread (as ``_dask.worker_env``).
ENV = {"XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
       "MKL_NUM_THREADS": "1"}  # fmt: skip
WORKLOADS = ("python", "numpy", "batch")


def runs_per_second(kind: str, copies: int, seconds: float) -> float:
    """Runs per second of ``copies`` processes of workload ``kind`` started together, summed."""
    env = {**os.environ, **ENV}
    procs = [subprocess.Popen([sys.executable, "-c", _CHILD, kind, str(seconds)], stdout=subprocess.PIPE, text=True,
                              env=env) for _ in range(copies)]  # fmt: skip
    total = 0.0
    for proc in procs:
        out, _ = proc.communicate(timeout=600)
        if proc.returncode != 0:
            raise SystemExit(f"the {kind} workload failed (exit {proc.returncode})")
        total += json.loads(out.strip().splitlines()[-1])["rate"]
    return total


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=15.0, help="timed seconds per process (15)")
    opts = parser.parse_args(argv)
    import jax

    load = os.getloadavg()
    rows = []
    for kind in WORKLOADS:
        one = runs_per_second(kind, 1, opts.seconds)
        two = runs_per_second(kind, 2, opts.seconds)
        rows.append((kind, one, two))
        print(f"{kind}: {one:.3f}/s alone, {two:.3f}/s two together ({two / one:.2f}x)", file=sys.stderr, flush=True)
    print(f"\n### Two processes against one ({datetime.date.today()})\n")
    print(f"`python benchmarks/bench_scaling.py --seconds {opts.seconds:g}` on {cpu_name()} ({os.cpu_count()} cores, "
          f"{platform.system()}), jax {jax.__version__}, Python {platform.python_version()}, load average "
          f"{load[0]:.1f} at the start. Each process on one XLA thread and one BLAS thread.\n")  # fmt: skip
    print("| workload | one process (runs/s) | two processes (runs/s, together) | two / one |\n|---|---:|---:|---:|")
    labels = {"python": "pure-Python integer loop", "numpy": "numpy 300x300 products + tanh",
              "batch": "fused batch, 4096 members of the v0 sweep"}  # fmt: skip
    for kind, one, two in rows:
        print(f"| {labels[kind]} | {one:.3f} | {two:.3f} | {two / one:.2f}x |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
