"""optimistix's Levenberg-Marquardt against wobblejax's own fit loop (issue 13 item 10), on the fits of
``bench_fit.py`` (Table 2 shoes, three pendulum curves, the far start, noise-free and 1%): the same
residuals (``FitResult.residual_function``), the same start, the same coordinates. Prints warm times
(best of 3), steps, cost and the distance between the two optima. Needs the ``bench`` extra.

    python benchmarks/optimistix_lm.py
"""

# ruff: noqa: E402, I001  (wobblejax is imported before optimistix loads equinox: EQX_ON_ERROR=nan)
import sys
import time
from pathlib import Path

import wobblejax as wj

sys.path.insert(0, str(Path(__file__).parent))
import bench_fit as bf
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

TOL = bf.TOL
for shoe_name, noise in (("hard", 0.0), ("hard", 0.01), ("soft", 0.0), ("soft", 0.01)):
    shoe = getattr(wj.Shoe, shoe_name)()
    curves = bf.curves_for(shoe, noise)
    start = bf.far_start(shoe)
    fit = wj.fit_shoe(curves, bf.MASS, start, starts=1, ftol=TOL, xtol=TOL, gtol=TOL)
    best = []
    for _ in range(3):
        t0 = time.perf_counter()
        fit = wj.fit_shoe(curves, bf.MASS, start, starts=1, ftol=TOL, xtol=TOL, gtol=TOL)
        best.append(time.perf_counter() - t0)
    res = fit.result
    fn = res.residual_function
    u0 = jnp.asarray(res.to_u(start))
    out = {}
    for label, solver in (
        ("LM rtol=atol=1e-10", optx.LevenbergMarquardt(rtol=1e-10, atol=1e-10)),
        ("LM rtol=atol=1e-8", optx.LevenbergMarquardt(rtol=1e-8, atol=1e-8)),
    ):

        def solve(u, solver=solver, fn=fn):
            sol = optx.least_squares(lambda u, args: fn(u), solver, u, max_steps=200, throw=False)
            return sol.value, sol.stats["num_steps"], sol.result._value

        run = jax.jit(solve)
        t0 = time.perf_counter()
        sol = run(u0)
        jax.block_until_ready(sol)
        cold = time.perf_counter() - t0
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            sol = run(u0)
            jax.block_until_ready(sol)
            times.append(time.perf_counter() - t0)
        value, steps, code = sol
        r = np.asarray(fn(value))
        cost = 0.5 * float(r @ r)
        vals = res.to_values(np.asarray(value))
        out[label] = dict(
            time=min(times),
            cold=cold,
            steps=int(steps),
            cost=cost,
            result=int(code),
            rel=bf.rel_err({k: float(v) for k, v in vals.items()}, shoe),
            du=float(np.max(np.abs(np.asarray(value) - res.u))),
        )
    err = bf.rel_err({n: float(getattr(fit.shoe, n)) for n in bf.NAMES}, shoe)
    print(
        f"{shoe_name} noise {noise}: wobblejax loop {min(best) * 1e3:.0f} ms, {res.iterations} iterations "
        f"({res.function_evaluations} evaluations), "
        f"cost {res.cost:.6g}, rel err {err:.2e}, {res.reason}"
    )
    for label, o in out.items():
        print(
            f"   optimistix {label}: {o['time'] * 1e3:.0f} ms (first call {o['cold']:.1f} s), {o['steps']} steps, "
            f"cost {o['cost']:.6g}, rel err {o['rel']:.2e}, max |du| vs loop {o['du']:.1e}, "
            f"result {'successful' if o['result'] == 0 else o['result']}"
        )
