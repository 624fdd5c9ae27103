"""Wall time of each CLI command as a user meets it: twice from a fresh process, cold then warm cache.

Each command runs as its own ``wobblejax ...`` process; the first run finds an empty persistent
compilation cache (a fresh ``WOBBLEJAX_CACHE_DIR``), the second the cache the first one wrote. The
times include Python start-up and imports. Writes ``benchmarks/results_commands.md`` (collected into
RESULTS.md by ``run_all.py``).

    python benchmarks/bench_commands.py [--out benchmarks/results_commands.md] [--cache DIR]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))
from _machine import cpu_name  # noqa: E402

#: (label, arguments, goal for the second run in s or None). Files are relative to the work folder.
COMMANDS = [
    ("`wobblejax --help`", ["--help"], 0.5),
    ("bad input (`simulate --set m1=0`)", ["simulate", "--set", "m1=0"], 0.5),
    ("`simulate --shoe soft --json`", ["simulate", "--shoe", "soft", "--json"], 2.0),
    ("`sweep v0=0.2:1.0:5 --csv --plot`", ["sweep", "v0=0.2:1.0:5", "--csv", "s.csv", "--plot", "s.png"], 3.0),
    ("`sensitivity --json --plot`", ["sensitivity", "--json", "--plot", "t.png"], 4.0),
    ("`pendulum --noise 0.01 --csv`", ["pendulum", "--noise", "0.01", "--csv", "p.csv"], None),
    ("`fit-shoe p.csv --mass 8.5 --json`", ["fit-shoe", "p.csv", "--mass", "8.5", "--json"], 4.0),
    ("`reproduce`", ["reproduce", "--out", "report"], 8.0),
]
EXPECTED_RC = {"bad input (`simulate --set m1=0`)": 2}


def _wobblejax() -> list[str]:
    script = Path(sys.executable).with_name("wobblejax")
    return [str(script)] if script.exists() else [sys.executable, "-c", "import sys; from wobblejax.cli import main; sys.exit(main())"]  # fmt: skip


def _cpu_children() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def time_command(args: list[str], cwd: Path, env: dict, expect_rc: int) -> tuple[float, float]:
    """Wall time and CPU time (user + system, all threads) of one fresh ``wobblejax`` process (s).
    On a shared machine the CPU time is the steadier figure: the wall time also counts the waits
    for a core that other work holds."""
    cpu, start = _cpu_children(), time.perf_counter()
    done = subprocess.run(_wobblejax() + args, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != expect_rc:
        raise SystemExit(f"wobblejax {' '.join(args)} exited {done.returncode}:\n{done.stderr[-2000:]}")
    return wall, _cpu_children() - cpu


# One stored program (simulate + metrics) in a fresh process: what each step took (_programs.TIMINGS).
_PROBE = r"""
import json, sys
from wobblejax.cli import main
assert main(["simulate", "--json", "--no-progress"]) == 0
from wobblejax import _programs
print(json.dumps({"timings": _programs.TIMINGS["simulate"], "events": _programs.EVENTS}))
"""


def probe_program(cwd: Path, env: dict) -> dict:
    done = subprocess.run([sys.executable, "-c", _PROBE], cwd=cwd, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"the program probe failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _git() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, capture_output=True,
                              text=True, check=True).stdout.strip()  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(HERE / "results_commands.md"))
    parser.add_argument("--cache", help="compilation cache folder (default: a fresh temporary one, deleted after)")
    opts = parser.parse_args(argv)
    import jax  # versions only; the commands run in their own processes

    work = Path(tempfile.mkdtemp(prefix="wobblejax-bench-"))
    cache = Path(opts.cache) if opts.cache else work / "cache"
    if cache.exists() and any(cache.iterdir()):
        raise SystemExit(f"{cache} is not empty: the first runs need an empty cache")
    env = {**os.environ, "WOBBLEJAX_CACHE_DIR": str(cache)}
    load_start = os.getloadavg()
    rows = []
    try:
        for label, args, goal in COMMANDS:
            times = [time_command(args, work, env, EXPECTED_RC.get(label, 0)) for _ in range(2)]
            rows.append((label, times, goal))
            print(f"{label:40s} " + "  ".join(f"{w:6.2f} s ({c:5.2f} s CPU)" for w, c in times), flush=True)
        cache_mb = sum(f.stat().st_size for f in cache.rglob("*") if f.is_file()) / 1e6
        entries = sum(1 for f in cache.rglob("*") if f.is_file())
        programs = sum(1 for _ in cache.glob("programs/*.jaxexe"))
        probe_env = {**env, "WOBBLEJAX_CACHE_DIR": str(work / "probe-cache")}
        probes = [probe_program(work, probe_env) for _ in range(2)]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    load_end = os.getloadavg()
    met = [t[1][0] < g for _, t, g in rows if g is not None]
    lines = [
        "# Command wall times, cold and warm compilation cache (issue 14)",
        "",
        f"Written by `python benchmarks/bench_commands.py` on {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC.",
        "",
        f"- machine: {cpu_name()}, {os.cpu_count()} cores "
        f"({platform.system()} {platform.release()}), shared; load average (1, 5, 15 min) "
        f"{', '.join(f'{x:.1f}' for x in load_start)} at the start, {', '.join(f'{x:.1f}' for x in load_end)} at the end",
        f"- jax {jax.__version__}, Python {platform.python_version()}; git {_git()}",
        "- each command is a fresh `wobblejax` process (start-up and imports included); the first run finds an "
        f"empty cache, the second the one the first wrote ({entries} files, {programs} of them stored programs, "
        f"{cache_mb:.0f} MB after all)",
        "- wall time, and in brackets the process's CPU time (user + system, all threads): on a shared machine "
        "the steadier figure, as the wall time also counts waits for a core; the goals are wall times",
        "",
        "| command | first run (cold cache) | second run (warm cache) | goal, second run | |",
        "|---|---:|---:|---:|---|",
    ]
    for label, ((first, first_cpu), (second, second_cpu)), goal in rows:
        verdict = "" if goal is None else ("met" if second < goal else "**not met**")
        lines.append(f"| {label} | {first:.2f} s ({first_cpu:.2f}) | {second:.2f} s ({second_cpu:.2f}) | "
                     f"{'' if goal is None else f'< {goal:g} s'} | {verdict} |")  # fmt: skip
    lines += ["", f"{sum(met)} of {len(met)} goals met on the second run."]
    cold, warm = (p["timings"] for p in probes)
    warm_compile = f"{warm['compile']:.2f} s" if "compile" in warm else "not done"
    lines += [
        "",
        "The stored program of `simulate` (simulate + metrics in one program, `wobblejax/_programs.py`), "
        "in a fresh process with an empty cache, then with the cache that process wrote:",
        "",
        "| step | first process | second process |",
        "|---|---:|---:|",
        "| read the stored executable and load it (XLA's deserialisation) | "
        f"{cold['read']:.3f} s | {warm['read']:.3f} s |",
        f"| trace, lower and compile the Python program | {cold.get('compile', 0):.2f} s | {warm_compile} |",
        f"| run it once | {cold['first_call']:.3f} s | {warm['first_call']:.3f} s |",
        "",
        f"Events: first process {probes[0]['events']}, second {probes[1]['events']}.",
    ]
    text = "\n".join(lines) + "\n"
    out = Path(opts.out)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, out)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
