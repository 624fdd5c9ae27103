"""The batch at several git revisions in one process (issue 11: what each step bought).

    python benchmarks/ab_revisions.py REV [REV ...] [--members N] [--rounds R]

Each revision's package is read with ``git archive`` into a temporary folder, under another name
(``wobblejax_0``, ``wobblejax_1``, ...), and imported beside the others; then ``simulate_batch`` of
the benchmark's work (hard-shoe touchdowns at v0 0.2-1.2 m/s, Table 1 body, every core) runs warm
for each revision in turn and the numba kernel after them, ROUNDS times interleaved, best of the
rounds. The machine is shared: only the ratios taken in one run compare.
"""

from __future__ import annotations

import os

os.environ.setdefault("XLA_FLAGS", f"--xla_force_host_platform_device_count={os.cpu_count()}")
os.environ["WOBBLEJAX_PROGRAM_CACHE"] = "0"  # every revision traces and compiles its own programs

import argparse  # noqa: E402
import importlib  # noqa: E402
import io  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tarfile  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from bench_sweep import GRID_SAVE_DT, run_numba  # noqa: E402
from wobblejax import _sweep  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def load_revision(rev: str, name: str, folder: Path):
    """The package as it is at git revision ``rev``, imported as module ``name``."""
    archive = subprocess.run(["git", "archive", rev, "wobblejax"], cwd=ROOT, capture_output=True, check=True).stdout
    target = folder / name
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(folder / "extract", filter="data")
    (folder / "extract" / "wobblejax").rename(target)
    init = target / "__init__.py"
    init.write_text(init.read_text().replace('f"wobblejax.{module}"', f'f"{name}.{{module}}"'))
    sys.path.insert(0, str(folder))
    return importlib.import_module(name)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("revisions", nargs="+")
    parser.add_argument("--members", type=int, default=10_000)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args(argv)
    v0s = np.linspace(0.2, 1.2, args.members)
    ts = _sweep.save_times(0.25, GRID_SAVE_DT)
    with tempfile.TemporaryDirectory() as tmp:
        runs = {}
        for i, rev in enumerate(args.revisions):
            mod = load_revision(rev, f"wobblejax_{i}", Path(tmp))
            runs[rev] = lambda mod=mod: mod.simulate_batch(mod.Body(), mod.Shoe.hard(), v0s, progress=False)
            runs[rev]()  # compile
        best = {rev: np.inf for rev in runs} | {"numba": np.inf}
        steps = {}
        print(f"{args.members} members, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}", flush=True)
        for _ in range(args.rounds):
            for rev, run in runs.items():
                clock = time.perf_counter()
                res = run()
                best[rev] = min(best[rev], time.perf_counter() - clock)
                steps[rev] = float(np.mean(res.num_steps))
            best["numba"] = min(best["numba"], run_numba(v0s, ts, at_steps=True)[0])
    first = args.revisions[0]
    print("| revision | seconds | simulations/s | x numba | x " + first + " | mean steps |")
    print("|---|---:|---:|---:|---:|---:|")
    for rev in list(runs) + ["numba"]:
        t = best[rev]
        print(f"| {rev} | {t:.3f} | {args.members / t:,.0f} | {best['numba'] / t:.2f} | {best[first] / t:.2f} | "
              f"{steps.get(rev, float('nan')):.1f} |")  # fmt: skip
    print(f"load {os.getloadavg()[0]:.1f} at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
