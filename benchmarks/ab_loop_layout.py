"""Issue 11's layout question: the batch loop as a struct of arrays (``_batch._loop`` on ``(B,)``
leaves, the package's) against a per-member loop over scalars, vmapped (the same ``_loop`` on one
member, ``jax.vmap`` over B: XLA then batches the while-loop itself). The loop only (no refinement),
hard-shoe members at v0 0.2-1.2 m/s, one XLA device, warm, the two interleaved, best of 5 each;
throughput by wall time and per CPU-second of the process (the steadier figure on a shared machine).

    python benchmarks/ab_loop_layout.py [N ...]      (default 2048 8192 16384)
"""

from __future__ import annotations

import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import wobblejax  # noqa: F401  (float64)
from wobblejax import _batch
from wobblejax._params import Body, Shoe

AREA, RTOL, ATOL, MAX_STEPS = jnp.float64(2.0), jnp.float64(1e-6), jnp.float64(1e-9), jnp.int32(256)


def _outputs(c, status):
    return c["t"], c["accepted"], c["f"], status, c["act"]


def struct_of_arrays(values):
    c, _, _, status = _batch._loop(values, AREA, RTOL, ATOL, MAX_STEPS, t1=0.25, rows=64)
    return _outputs(c, status)


def vmap_over_scalars(values):
    def one(member):  # (1,) leaves: a loop over one member's scalars
        leaves = jax.tree_util.tree_map(lambda x: x[None], member)
        c, _, _, status = _batch._loop(leaves, AREA, RTOL, ATOL, MAX_STEPS, t1=0.25, rows=64)
        return tuple(x[0] for x in _outputs(c, status))

    return jax.vmap(one)(values)


def members(n: int) -> dict:
    body, shoe = Body(), Shoe.hard()
    values = {f: np.full(n, float(getattr(body, f))) for f in Body.FIELDS}
    values.update({f: np.full(n, float(getattr(shoe, f))) for f in Shoe.FIELDS})
    values["v0"] = np.linspace(0.2, 1.2, n)
    return values


def main() -> int:
    sizes = [int(a) for a in sys.argv[1:]] or [2048, 8192, 16384]
    print(f"jax {jax.__version__}, {len(jax.devices())} device(s), load {os.getloadavg()[0]:.1f}")
    print("| members | struct of arrays (sims/s wall; per CPU-s) | vmap over scalars (wall; per CPU-s) | "
          "scalars / struct, per CPU-s | same results |")  # fmt: skip
    print("|---:|---:|---:|---:|---|")
    for n in sizes:
        values = members(n)
        fns = {name: jax.jit(fn).lower(values).compile() for name, fn in
               (("soa", struct_of_arrays), ("scalar", vmap_over_scalars))}  # fmt: skip
        walls = {k: [] for k in fns}
        cpus = {k: [] for k in fns}
        outs = {k: jax.block_until_ready(f(values)) for k, f in fns.items()}
        for _ in range(5):
            for k, f in fns.items():
                c0, w0 = time.process_time(), time.perf_counter()
                jax.block_until_ready(f(values))
                walls[k].append(time.perf_counter() - w0)
                cpus[k].append(time.process_time() - c0)
        same = all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(outs["soa"], outs["scalar"]))
        rate = {k: (n / min(walls[k]), n / min(cpus[k])) for k in fns}
        print(f"| {n} | {rate['soa'][0]:,.0f}; {rate['soa'][1]:,.0f} | {rate['scalar'][0]:,.0f}; "
              f"{rate['scalar'][1]:,.0f} | {rate['scalar'][1] / rate['soa'][1]:.2f}x | {same} |", flush=True)
    print(f"load {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
