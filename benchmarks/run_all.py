"""Run every benchmark and collect their sections into benchmarks/RESULTS.md.

    python benchmarks/run_all.py            # sweeps, gradients, shoe fit, commands, compiles (about 30 min on 2 cores)
    python benchmarks/run_all.py --collect  # only rebuild RESULTS.md from the section files

Each benchmark also runs alone and rewrites its own section file (results_*.md).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent
SECTIONS = [("bench_sweep.py", "results_sweep.md"), ("bench_gradients.py", "results_gradients.md"),
            ("bench_fit.py", "results_fit.md"), ("bench_commands.py", "results_commands.md"),
            ("bench_compile.py", "results_compile.md")]  # fmt: skip


def main() -> int:
    for script, _ in SECTIONS:
        print(f"running {script}", flush=True)
        subprocess.run([sys.executable, str(HERE / script)], check=True)
    collect()
    return 0


def collect() -> None:
    parts = ["# wobblejax benchmarks", "",
             "Collected by `python benchmarks/run_all.py` from the section files each benchmark writes; every",
             "section names its machine, jax version and date.", ""]  # fmt: skip
    for _, section in SECTIONS:
        parts += [(HERE / section).read_text().strip(), ""]
    tmp = HERE / ".RESULTS.md.tmp"
    tmp.write_text("\n".join(parts))
    os.replace(tmp, HERE / "RESULTS.md")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--collect", action="store_true", help="only collect the section files into RESULTS.md")
    if parser.parse_args().collect:
        collect()
        sys.exit(0)
    sys.exit(main())
