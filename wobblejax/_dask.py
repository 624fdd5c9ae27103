"""The Dask engine of independent tasks (studies): a client, the workers' settings, the task loop.

Workers are processes (a LocalCluster's are started by spawn, distributed's default), each with one
task thread and XLA's CPU thread pool cut to one thread (``WORKER_XLA_FLAGS``): without that, every
worker's XLA takes every core and N workers fight over them. Each worker compiles what it runs; the
persistent compilation cache is shared by the workers of one kind of CPU and kept apart for another
(``cpu_key``), since a program compiled for one CPU's instruction set may not run on another.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import platform
import sys
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

from ._config import cache_dir, cache_enabled, enable_jax_cache

#: XLA's CPU settings in every worker: its multi-threaded Eigen kernels off, so that one worker's
#: programs run on one core (``intra_op_parallelism_threads`` is TensorFlow's, not an XLA flag: XLA
#: reads only ``--xla_*`` options).
WORKER_XLA_FLAGS = "--xla_cpu_multi_thread_eigen=false"
_INSTALL = "a study runs on Dask: pip install 'wobblejax[study]' (dask[distributed])"


def cpu_key() -> str:
    """12 hex digits naming this machine's kind of CPU (architecture, model and feature flags)."""
    text = platform.machine()
    with contextlib.suppress(OSError):
        with open("/proc/cpuinfo") as fh:
            lines = [ln for ln in fh.read().splitlines() if ln.startswith(("model name", "flags", "Features"))]
        text += "\n".join(sorted(set(lines)))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def worker_env() -> dict[str, str]:
    """The environment a worker process starts with: one XLA CPU thread, one BLAS thread, float64,
    equinox's checks as NaN (as ``import wobblejax`` sets), the compilation cache of this CPU kind."""
    env = {"XLA_FLAGS": WORKER_XLA_FLAGS, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "JAX_ENABLE_X64": "1", "EQX_ON_ERROR": "nan", "MPLBACKEND": "Agg"}  # fmt: skip
    where = worker_cache_dir()
    if where is not None:
        env["WOBBLEJAX_CACHE_DIR"] = str(where)
    return env


def worker_cache_dir() -> Path | None:
    """The compilation cache of this CPU kind: ``cpu-<cpu_key()>`` in the cache folder (``cache_dir``),
    or that folder itself where it is already one (a LocalCluster's workers are given it)."""
    where = cache_dir()
    if where is None:
        return None
    key = f"cpu-{cpu_key()}"
    return where if where.name == key else where / key


def configure_worker() -> None:
    """In a worker, before its first task imports jax: ``worker_env()`` for each variable the worker's
    own environment leaves unset (a ``dask worker`` started by hand), and JAX's persistent compilation
    cache on (of this CPU kind). Not the program store: the tasks run the numerics, which stay below
    the store; a worker traces each program once and finds its compile in JAX's cache."""
    if "jax" not in sys.modules:
        for name, value in worker_env().items():
            os.environ.setdefault(name, value)
    where = worker_cache_dir()  # keyed by CPU kind also where a worker started by hand has the variable set
    if not cache_enabled() and where is not None:
        enable_jax_cache(where)


def require() -> None:
    """ImportError (one line, naming the extra) where dask's distributed scheduler is not installed."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ImportError(_INSTALL) from None


@contextlib.contextmanager
def client(*, workers: int | None = None, scheduler: str | None = None):
    """A ``distributed.Client``: of the running scheduler at ``scheduler`` (``tcp://host:8786``), else of a
    LocalCluster of ``workers`` processes (default: the cores), one thread each, closed at the end.
    ImportError (one line, naming the extra) without dask; ValueError for a bad worker count."""
    require()
    from distributed import Client, LocalCluster

    if scheduler is not None and workers is not None:
        raise ValueError("give workers (a cluster on this machine) or scheduler (a running one), not both")
    if scheduler is not None:
        with Client(scheduler, timeout="30s") as c:
            yield c
        return
    n = (os.cpu_count() or 1) if workers is None else int(workers)
    if n < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, env=worker_env(), dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as c:  # fmt: skip
        pin_workers(c)
        yield c


def worker_cores(n_workers: int) -> list[list[int]] | None:
    """Each of ``n_workers`` local workers' share of this process's cores (equal, disjoint), or None where
    they are not pinned: one worker (it has them all), more workers than cores, a platform without
    ``sched_setaffinity``, or ``WOBBLEJAX_PIN_WORKERS=0``."""
    if not hasattr(os, "sched_setaffinity") or os.environ.get("WOBBLEJAX_PIN_WORKERS", "1") in ("0", "no", "false"):
        return None
    cores = sorted(os.sched_getaffinity(0))
    share = len(cores) // n_workers
    if n_workers < 2 or share < 1:
        return None
    return [cores[k * share:(k + 1) * share] for k in range(n_workers)]


def pin_workers(c) -> None:
    """Pin each worker process of a LocalCluster to its share of the cores (``worker_cores``), before its
    first task. XLA's CPU runtime spreads one program over every core it may use, so unpinned workers
    fight over all of them (measured: benchmarks/RESULTS.md, "Two processes against one")."""
    addresses = sorted(c.scheduler_info()["workers"])
    shares = worker_cores(len(addresses))
    if shares is None:
        return
    for address, cores in zip(addresses, shares, strict=True):
        c.run(pin_process, cores, workers=[address])


def pin_process(cores) -> None:
    """Confine every thread of this process (and so the threads it starts later) to ``cores``."""
    for tid in os.listdir("/proc/self/task"):
        with contextlib.suppress(OSError):
            os.sched_setaffinity(int(tid), cores)


def map_tasks(client, fn: Callable, specs: Mapping[str, dict], *, progress: bool = True,
              label: str = "tasks") -> Iterator[tuple[str, dict]]:  # fmt: skip
    """Submit ``fn(spec)`` for every named spec and yield ``(name, result)`` as each finishes. A task whose
    worker was lost more often than the scheduler allows (``KilledWorker``), or that raised, yields
    ``{**spec, "status": "failed", "error": one line}``. With ``progress``, one bar on stderr over the
    tasks, with the ones running."""
    from distributed import wait

    keys = {name: f"{label}-{name}-{spec.get('fingerprint', '') or _digest(spec)}" for name, spec in specs.items()}
    futures = {client.submit(fn, spec, key=keys[name]): name for name, spec in specs.items()}
    names_of = {key: name for name, key in keys.items()}
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(futures), desc=label, unit="task", file=sys.stderr, leave=False)
    pending = set(futures)
    try:
        while pending:
            try:
                done, pending = wait(pending, timeout=2.0, return_when="FIRST_COMPLETED")
            except TimeoutError:
                done = set()
            for future in done:
                name = futures[future]
                try:
                    result = future.result()
                except Exception as err:  # the worker was lost too often, or fn raised
                    text = " ".join(str(err).split()) or type(err).__name__
                    result = {**specs[name], "status": "failed", "error": f"{type(err).__name__}: {text}"[:500]}
                if bar is not None:
                    bar.update(1)
                yield name, result
            if bar is not None and pending:
                running = sorted(names_of.get(k, str(k)) for ks in client.processing().values() for k in ks)
                bar.set_postfix_str(f"running: {', '.join(running)}" if running else "waiting for workers")
    finally:
        if bar is not None:
            bar.close()
        for future in pending:
            future.cancel()


def _digest(spec: Mapping) -> str:
    import json

    return hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()[:16]
