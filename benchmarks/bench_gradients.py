"""Cost of gradients of the impact peak (issue 4), written to benchmarks/results_gradients.md.

1. One full gradient (12 body + 5 shoe + v0 = 18 inputs) against one forward simulation + metrics
   (goal: <= 4x): ``wj.gradient`` in its default forward mode (jax.jacfwd, ForwardMode, 18 tangents)
   and in reverse mode (jax.grad, RecursiveCheckpointAdjoint).
2. A batch of gradients (jax.vmap of jax.grad) against central finite differences with scipy
   (36 DOP853 solves per gradient; goal: >= 50x faster per gradient).

Run: ``python benchmarks/bench_gradients.py [--batch 64] [--fd-members 4]``. Warm timings (compile
excluded), median of repeats, block_until_ready.
"""

from __future__ import annotations

import argparse
import datetime
import os
import statistics
import sys
import time
from pathlib import Path

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
from scipy.optimize import minimize_scalar

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the independent scipy reference
sys.path.insert(0, str(ROOT / "benchmarks"))

import reference as ref  # noqa: E402
from _machine import cpu_name  # noqa: E402

import wobblejax as wj  # noqa: E402
from wobblejax._sensitivity import PARAMETERS, gradient  # noqa: E402


def timeit(fn, *args, repeat=20):
    jax.block_until_ready(fn(*args))  # compile
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def single(save_dt):
    body, shoe, v0 = wj.Body(), wj.Shoe.hard(), jnp.asarray(0.6)

    @jax.jit
    def forward(body, shoe, v0):
        return wj.metrics(wj.simulate(body, shoe, v0=v0, save_dt=save_dt)).impact_peak

    t_fwd = timeit(forward, body, shoe, v0)
    t_grad = timeit(lambda b, s, v: gradient(b, s, v, save_dt=save_dt), body, shoe, v0)
    t_rev = timeit(lambda b, s, v: gradient(b, s, v, save_dt=save_dt, mode="reverse"), body, shoe, v0)
    return t_fwd, t_grad, t_rev


def _batch(n, seed=0):
    rng = np.random.default_rng(seed)
    body = {k: v * rng.uniform(0.8, 1.2, n) for k, v in ref.TABLE1.items()}
    shoe = {k: v * rng.uniform(0.95, 1.05, n) for k, v in ref.HARD.items()}
    v0 = rng.uniform(0.5, 0.9, n)
    return body, shoe, v0


def scipy_impact_peak(p, rtol, atol):
    """Impact peak from a scipy DOP853 solve: first local maximum in 50 ms, refined on the dense output."""
    body, shoe = {k: p[k] for k in ref.TABLE1}, {k: p[k] for k in ref.HARD}
    ts, force, _, dense, body, shoe, area = ref.solve(body, shoe, p["v0"], rtol=rtol, atol=atol)
    inner = np.arange(1, np.searchsorted(ts, 0.05))
    i = inner[(force[inner] > force[inner - 1]) & (force[inner] >= force[inner + 1])][0]
    r = minimize_scalar(lambda t: -float(ref.grf(dense(t)[0], dense(t)[4], shoe, area)),
                        bounds=(ts[i - 1], ts[i + 1]), method="bounded", options={"xatol": 1e-12})  # fmt: skip
    return -r.fun


def scipy_fd_gradient(p, rtol, atol, step=1e-4):
    out = {}
    for name in PARAMETERS:
        h = step * abs(p[name])
        up = scipy_impact_peak({**p, name: p[name] + h}, rtol, atol)
        down = scipy_impact_peak({**p, name: p[name] - h}, rtol, atol)
        out[name] = (up - down) / (2 * h)
    return out


def batch(n, fd_members):
    body, shoe, v0 = _batch(n)
    bodies = wj.Body(**{k: jnp.asarray(v) for k, v in body.items()})
    shoes = wj.Shoe(**{k: jnp.asarray(v) for k, v in shoe.items()})
    batched = jax.jit(jax.vmap(gradient))
    t_batch = timeit(batched, bodies, shoes, jnp.asarray(v0), repeat=5)
    result = batched(bodies, shoes, jnp.asarray(v0))
    fd = {}
    check = []
    for rtol, atol in ((1e-7, 1e-10), (1e-10, 1e-13)):
        t = time.perf_counter()
        for i in range(fd_members):
            p = {**{k: v[i] for k, v in body.items()}, **{k: v[i] for k, v in shoe.items()}, "v0": v0[i]}
            g = scipy_fd_gradient(p, rtol, atol)
            if rtol == 1e-10:
                check.append(abs(g["m1"] - float(result[1].m1[i])) / abs(g["m1"]))
        fd[rtol] = (time.perf_counter() - t) / fd_members
    return t_batch / n, fd, max(check)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--fd-members", type=int, default=4)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results_gradients.md"))
    args = parser.parse_args()

    rows = []
    for save_dt in (1e-4, 5e-4):
        t_fwd, t_grad, t_rev = single(save_dt)
        rows.append((save_dt, t_fwd, t_grad, t_rev))
        print(f"save_dt {save_dt:g}: forward {t_fwd * 1e3:.2f} ms, gradient {t_grad * 1e3:.2f} ms "
              f"({t_grad / t_fwd:.1f}x), reverse {t_rev * 1e3:.2f} ms ({t_rev / t_fwd:.1f}x)")  # fmt: skip
    per_grad, fd, err = batch(args.batch, args.fd_members)
    print(f"batch of {args.batch}: {per_grad * 1e3:.2f} ms per gradient; scipy FD {fd[1e-7] * 1e3:.0f} ms "
          f"(rtol 1e-7), {fd[1e-10] * 1e3:.0f} ms (rtol 1e-10) per gradient")  # fmt: skip

    cpu = cpu_name()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        "## Gradients (issue 4): `benchmarks/bench_gradients.py`",
        "",
        f"- Date: {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC; machine: {cpu}, "
        f"{os.cpu_count()} cores, load average {load:.1f} at the start (shared machine: absolute times are noisy)",
        f"- jax {jax.__version__}, diffrax {diffrax.__version__}, backend {jax.default_backend()}, float64",
        "- Warm timings (compile excluded), median of repeats. Impact peak of the hard shoe, Table 1, v0 = 0.6 m/s,",
        "  t1 = 0.25 s, rtol 1e-7, atol 1e-10.",
        "",
        "### One gradient w.r.t. all 18 inputs vs one forward simulation + metrics (goal <= 4x)",
        "",
        "| save_dt | forward | `wj.gradient` (forward mode, 18 tangents; the default) | ratio "
        "| `wj.gradient(mode=\"reverse\")` (RecursiveCheckpointAdjoint) | ratio |",
        "|---|---|---|---|---|---|",
    ]
    for save_dt, t_fwd, t_grad, t_rev in rows:
        lines.append(f"| {save_dt * 1e3:g} ms | {t_fwd * 1e3:.2f} ms | {t_grad * 1e3:.2f} ms "
                     f"| **{t_grad / t_fwd:.1f}x** | {t_rev * 1e3:.2f} ms | {t_rev / t_fwd:.1f}x |")  # fmt: skip
    default = rows[0]  # simulate's default 0.1 ms grid
    lines += [
        "",
        f"At simulate's defaults one full gradient costs {default[2] / default[1]:.1f}x one forward run "
        f"({'meets' if default[2] / default[1] <= 4 else 'misses'} the <= 4x goal). Forward mode wins here: 18 "
        "tangents of an 8-component state ride along the one solve, while the reverse sweep re-runs and "
        "transposes every step through checkpoints (see `wobblejax/_sensitivity.py`).",
        "",
        "### A batch of gradients vs central finite differences with scipy (goal >= 50x)",
        "",
        f"- `jax.jit(jax.vmap(gradient))` (forward mode) over {args.batch} random parameter sets: "
        f"{per_grad * 1e3:.2f} ms per gradient.",
        f"- Central differences (36 DOP853 solves, relative step 1e-4), {args.fd_members} members timed:",
        f"  {fd[1e-7] * 1e3:.0f} ms per gradient at the simulator's tolerance (rtol 1e-7) -> "
        f"**{fd[1e-7] / per_grad:.0f}x**; {fd[1e-10] * 1e3:.0f} ms at the test reference's (rtol 1e-10) -> "
        f"**{fd[1e-10] / per_grad:.0f}x**.",
        f"- Agreement (dF/dm1, batch vs FD at rtol 1e-10): max relative difference {err:.1e}.",
        "",
    ]
    Path(args.out).write_text("\n".join(lines))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
