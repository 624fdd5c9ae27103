"""Compile times of the programs that first runs and the test suite pay for, written to
benchmarks/results_compile.md.

Each program is traced, lowered and compiled in a fresh process with every cache off
(``WOBBLEJAX_PROGRAM_CACHE=0``, no persistent compilation cache), one program a process, one after
the other: the times are what a first run of a command, a fresh notebook kernel or a test worker
pays. Also the size of the optimized program (XLA instructions): a stored compile loads in a time
that grows with it (``wobblejax/_programs.py``: the simulate command's program, metrics included,
took 2.0-2.4 s to deserialize at 419a1b9, most of it rebuilding the HLO module from its proto).

Run: ``python benchmarks/bench_compile.py [--only NAME ...]``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent
ROOT = HERE.parent

#: name -> (what it is, the function of (body, shoe) that is jitted)
PROGRAMS = {
    "metrics": "`wj.metrics(wj.simulate(...))` in one jit (hard shoe, v0 0.6 m/s, 0.25 s, 0.1 ms grid)",
    "simulate": "`wj.simulate(...)` alone, same settings (the solve without the metrics)",
    "grad impact peak": "`jax.grad` of the impact peak with respect to the Body (reverse mode, through the metrics)",
    "grad max loading rate": "`jax.grad` of the maximum loading rate with respect to the Body",
    "gradient (forward)": "`wj.gradient(...)`: the impact peak's 18 derivatives, forward mode (the default)",
    "batch": "`wj.simulate_batch` of 8 members (the loop and its refinement): first call minus a second",
}

#: What changed the figures, measured by this script (an A/B: the commit before and after, same machine).
NOTES = """\
- 2026-12-17, session 8, 419a1b9 -> 022e2d7 (2-core box, quiet: load 0.1-1.6): the metrics' time derivatives of F
  at one state became one nested jvp returning every order (`_metrics._flow_series`; before, each order was
  traced apart, so a site needing orders 0-3 traced 1 + 2 + 3 + 4 levels of jvp), the metrics' Newton searches a
  `fori_loop` (unrolled Python loops of 3-8 steps before), and the loading band's two edges one vmapped call.
  Before -> after, compile (trace and lower) and optimized instructions: metrics 24.0 -> 22.2 s (11.0 -> 8.5 s),
  44,288 -> 35,769; grad of the impact peak 49.0 -> 47.8 s (31.4 -> 25.5 s), 74,597 -> 69,304; grad of the maximum
  loading rate 145.5 -> 98.4 s (32.6 -> 30.1 s), 157,167 -> 121,183; forward-mode gradient 33.9 -> 25.8 s
  (26.0 -> 23.2 s), 54,348 -> 48,074; the batch's first call 26.5 -> 23.7 s; simulate alone unchanged (2.3-2.6 s).
  The suite on a fresh clone (`.ci/run`, empty HOME, quiet): 35.8 -> 29.6 min of tests. Values unchanged to
  rounding (the suite's references, tight tolerances; Table 1 / soft shoe impact peak 668.2309788005241 N both).
- 2026-12-17, session 8, 022e2d7 -> 210b704: the grid's impact and active peaks and the fine window's impact polished
  in one vmapped search, the grid's and the fine window's take-offs in one (the searches take an interval's start,
  length and state: `polish_maxima_in`, `take_off_in`). Compile (trace and lower), instructions: metrics
  22.2 -> 19.4 s (8.5 -> 7.6 s), 35,769 -> 24,823; grad of the impact peak 47.8 -> 40.9 s, 69,304 -> 48,287; grad
  of the maximum loading rate 98.4 -> 82.3 s (30.1 -> 22.3 s), 121,183 -> 100,227; forward-mode gradient
  25.8 -> 21.8 s, 48,074 -> 26,268. The batch got slower to compile: 23.7 -> 33.3 s in this script (34.3 s on a
  rerun); a direct A/B of the two commits in one sitting gave 29.6 -> 32.8 s for its first call (XLA's compile of
  the refinement 17.5 -> 20.2 s), so the script's batch row moves by +-3 s between runs and the change costs the
  batch ~3 s; not investigated. The suite (fresh clone, quiet): 29.6 -> 27.8 min of tests. Values: 96 wide random
  draws (body 0.3-3x Table 1, wide shoes, v0 0.2-2 m/s) and 8 reverse-mode gradients, 7da50ca against this
  change: NaN patterns identical, largest relative difference 3.7e-14, the gradients bitwise equal.
- 2026-12-17, session 9, 0a46c3f -> 5dd20f3 (the batch's maxima found by Newton, its bisections gathered; metrics,
  simulate and gradients untouched: their rows moved by run-to-run noise only, their instructions are identical):
  the batch row 33.3 -> 33.5 s; a direct A/B of its first call in one sitting, two rounds: 35.2 and 37.4 s before,
  39.4 and 37.4 s after.
"""

CHILD = r"""
import json, sys, time
import jax, numpy as np
import wobblejax as wj
from wobblejax._sensitivity import gradient

name = sys.argv[1]
body, shoe = wj.Body(), wj.Shoe.hard()
run = lambda b, s: wj.simulate(b, s, v0=0.6, t1=0.25)
programs = {
    "metrics": lambda b, s: wj.metrics(run(b, s)),
    "simulate": lambda b, s: run(b, s).grf,
    "grad impact peak": jax.grad(lambda b, s: wj.metrics(run(b, s)).impact_peak),
    "grad max loading rate": jax.grad(lambda b, s: wj.metrics(run(b, s)).max_loading_rate),
    "gradient (forward)": lambda b, s: gradient(b, s, 0.6),
}
out = {}
if name == "batch":
    v0s = np.linspace(0.3, 1.0, 8)
    clock = time.perf_counter()
    wj.simulate_batch(body, shoe, v0s=v0s, progress=False)
    first = time.perf_counter() - clock
    clock = time.perf_counter()
    wj.simulate_batch(body, shoe, v0s=v0s, progress=False)
    out = dict(total=first - (time.perf_counter() - clock))
else:
    clock = time.perf_counter()
    lowered = jax.jit(programs[name]).lower(body, shoe)
    out["lower"] = time.perf_counter() - clock
    clock = time.perf_counter()
    compiled = lowered.compile()
    out["compile"] = time.perf_counter() - clock
    text = compiled.as_text()
    out["instructions"] = sum(1 for line in text.splitlines() if " = " in line and not line.lstrip().startswith("//"))
    jax.block_until_ready(compiled(body, shoe))
print("RESULT " + json.dumps(out))
"""


def measure(name: str) -> dict:
    env = dict(os.environ, WOBBLEJAX_PROGRAM_CACHE="0", JAX_ENABLE_COMPILATION_CACHE="false", JAX_PLATFORMS="cpu")
    env.pop("XLA_FLAGS", None)  # one device, as an API user gets
    done = subprocess.run([sys.executable, "-c", CHILD, name], env=env, cwd=ROOT, capture_output=True, text=True)
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    if done.returncode != 0 or not lines:
        raise RuntimeError(f"{name}: the child failed (rc {done.returncode}): {done.stderr.strip()[-400:]}")
    return json.loads(lines[-1][len("RESULT "):])


def _git() -> str:
    done = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    return done.stdout.strip() or "unknown"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=sorted(PROGRAMS), help="measure these programs only")
    args = parser.parse_args(argv)
    names = args.only or list(PROGRAMS)
    import jax

    load_before = os.getloadavg()
    started = datetime.datetime.now(datetime.UTC)
    rows = []
    for name in names:
        print(f"compiling {name} ...", file=sys.stderr, flush=True)
        clock = time.perf_counter()
        found = measure(name)
        print(f"  {time.perf_counter() - clock:.0f} s", file=sys.stderr, flush=True)
        rows.append((name, found))
    load_after = os.getloadavg()

    lines = [
        "# Compile times (first runs, fresh kernels, test workers)",
        "",
        f"Written by `python benchmarks/bench_compile.py` on {started:%Y-%m-%d %H:%M} UTC.",
        "",
        f"- machine: {platform.machine()}, {os.cpu_count()} cores ({platform.system()} {platform.release()}); load "
        f"average (1, 5, 15 min) {', '.join(f'{x:.1f}' for x in load_before)} at the start, "
        f"{', '.join(f'{x:.1f}' for x in load_after)} at the end",
        f"- jax {jax.__version__}, Python {platform.python_version()}; git {_git()}",
        "- each program in a fresh process, one device, every cache off; one process at a time",
        "",
        "| program | what | trace and lower | compile | optimized instructions |",
        "|---|---|---:|---:|---:|",
    ]
    for name, found in rows:
        if "total" in found:
            lines.append(f"| {name} | {PROGRAMS[name]} | {found['total']:.1f} s (trace, lower and compile) | | |")
        else:
            lines.append(f"| {name} | {PROGRAMS[name]} | {found['lower']:.1f} s | {found['compile']:.1f} s | "
                         f"{found['instructions']:,} |")  # fmt: skip
    lines += ["", "History:", "", NOTES.rstrip(), ""]
    target = HERE / "results_compile.md"
    tmp = target.with_suffix(".md.tmp")
    tmp.write_text("\n".join(lines))
    os.replace(tmp, target)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
