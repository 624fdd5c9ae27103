"""A/B of the batch paths in one run (issue 11): the fused batch integrator (``_batch``, the default of
``simulate_batch``), the vmapped diffrax solve with a step buffer it replaced (``_sweep._chunk`` at the
solver's steps, still the grid mode's code), and the numba kernel; warm, best of REPEAT, both cores.

    python benchmarks/ab_batch.py [N]
"""

from __future__ import annotations

import os

os.environ.setdefault("XLA_FLAGS", f"--xla_force_host_platform_device_count={os.cpu_count()}")

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

jax.config.update("jax_enable_x64", True)
import wobblejax as wj  # noqa: E402
from wobblejax import _batch, _sweep  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))
import _numba_kernel as nk  # noqa: E402
import reference as ref  # noqa: E402

REPEAT = 3


def best(fn):
    out, t_best = None, np.inf
    for _ in range(REPEAT):
        t = time.perf_counter()
        out = jax.block_until_ready(fn())
        t_best = min(t_best, time.perf_counter() - t)
    return t_best, out


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 8192
    v0s = np.linspace(0.2, 1.2, n)
    print(f"{len(jax.devices())} devices, {n} members, load {os.getloadavg()[0]:.1f}", flush=True)
    body, shoe = wj.Body(), wj.Shoe.hard()
    t = time.perf_counter()
    wj.simulate_batch(body, shoe, v0s[:2], progress=False)  # compile the smallest chunk shape
    per = _sweep.MEMBERS_PER_DEVICE * len(jax.devices())
    wj.simulate_batch(body, shoe, v0s[: min(n, per)], progress=False)
    t_compile = time.perf_counter() - t
    t_new, res = best(lambda: wj.simulate_batch(body, shoe, v0s, progress=False).status)
    res = wj.simulate_batch(body, shoe, v0s, progress=False)
    print(f"fused batch: {n / t_new:,.0f} sims/s (compile of two chunk shapes {t_compile:.1f} s)", flush=True)
    # The path it replaced: simulate vmapped, saving at the solver's steps into a step buffer, then the metrics.
    mesh = _sweep._mesh()
    sh = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("batch"))
    members = {f: np.full(n, float(getattr(body, f))) for f in wj.Body.FIELDS}
    members.update({f: np.full(n, float(getattr(shoe, f))) for f in wj.Shoe.FIELDS})
    members["v0"] = v0s
    old_chunk = 1024 * len(jax.devices())

    def old():
        outs = []
        for s in range(0, n, old_chunk):
            part = {k: jax.device_put(v[s : s + old_chunk], sh) for k, v in members.items()}
            m, status, _ = _sweep._chunk(part, jnp.float64(2.0), jnp.float64(1e-6), jnp.float64(1e-10), t1=0.25,
                                         save_dt=None, max_steps=256)  # fmt: skip
            outs.append(m.impact_peak)
        return outs

    t = time.perf_counter()
    jax.block_until_ready(old())
    t_old_compile = time.perf_counter() - t
    t_old, old_peaks = best(old)
    d = np.nanmax(np.abs(np.concatenate([np.asarray(p) for p in old_peaks]) / res.metrics.impact_peak - 1))
    print(f"replaced path: {n / t_old:,.0f} sims/s (first call {t_old_compile:.1f} s); impact peaks differ by {d:.1e}")
    p = nk.param_vector(ref.TABLE1, ref.HARD)
    params = np.tile(p, (n, 1))
    ts = _sweep.save_times(0.25, 2.5e-4)
    nk.simulate_batch(params[:4], v0s[:4], ts, 1e-6, 1e-10, True)
    t_nb, nb = best(lambda: nk.simulate_batch(params, v0s, ts, 1e-6, 1e-10, True))
    print(f"numba kernel: {n / t_nb:,.0f} sims/s; steps: fused {res.num_steps.mean():.1f}, numba {nb[:, 4].mean():.1f}")
    print(f"ratios: fused/numba {t_nb / t_new:.2f}x, fused/replaced {t_old / t_new:.2f}x; load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
