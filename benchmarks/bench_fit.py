"""The shoe fit against scipy: same pendulum curves, same start, same parametrisation.

wobblejax: ``fit_shoe`` (Levenberg-Marquardt, forward-mode Jacobian through diffrax Tsit5, jit).
scipy: ``scipy.optimize.least_squares`` (trust-region reflective, 2-point finite-difference
Jacobian) on a scipy pendulum (``solve_ivp``, DOP853 at the same tolerances), over the same
unconstrained coordinates (log a, logit(b/4), log c, logit(d/4), logit(e/4)) and from the same start.

Warm timings: wobblejax is called once to compile, then both are timed alternately (so that a busy
machine slows both alike); the minimum and the median of the repeats are reported. Writes
``benchmarks/results_fit.md``.

    python benchmarks/bench_fit.py [--repeats 7] [--out benchmarks/results_fit.md]
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

import wobblejax as wj
from wobblejax._programs import enable_compilation_cache

NAMES = ("a", "b", "c", "d", "e")
MASS = 8.5
V0S = (0.6, 1.0, 1.4)
SAVE_DT = 1e-4
RTOL, ATOL = 1e-8, 1e-11  # both solvers
TOL = 1e-10  # ftol = xtol = gtol, both optimisers


# --------------------------------------------------------------------------- the scipy pendulum


def scipy_force(x, v, p):
    a, b, c, d, e = p
    if x <= 0:
        return 0.0
    return max(a * x**b + c * x**d * math.copysign(abs(v) ** e, v), 0.0)


def scipy_pendulum(p, ts, v0):
    def rhs(t, y):
        return (y[1], -scipy_force(y[0], y[1], p) / MASS)

    sol = solve_ivp(rhs, (0.0, ts[-1]), (0.0, v0), method="DOP853", t_eval=ts, rtol=RTOL, atol=ATOL)
    if not sol.success:
        return np.full(ts.shape, np.nan)
    return np.array([scipy_force(x, v, p) for x, v in sol.y.T])


def to_theta(u):
    s = 4.0 / (1.0 + np.exp(-np.asarray(u)[[1, 3, 4]]))
    return np.array([math.exp(u[0]), s[0], math.exp(u[2]), s[1], s[2]])


def to_u(p):
    logit = lambda z: math.log(z / 4.0) - math.log1p(-z / 4.0)  # noqa: E731
    return np.array([math.log(p["a"]), logit(p["b"]), math.log(p["c"]), logit(p["d"]), logit(p["e"])])


def scipy_fit(curves, start):
    def residuals(u):
        p = to_theta(u)
        r = np.concatenate([scipy_pendulum(p, c.time, float(c.velocity[0])) - c.force for c in curves])
        return np.where(np.isfinite(r), r, 1e6)

    t0 = time.perf_counter()
    res = least_squares(residuals, to_u(start), ftol=TOL, xtol=TOL, gtol=TOL)
    wall = time.perf_counter() - t0
    return dict(zip(NAMES, to_theta(res.x), strict=True)), wall, res


# --------------------------------------------------------------------------- the benchmark


def curves_for(shoe, noise, seed=0):
    runs = [wj.pendulum(shoe, MASS, v0, save_dt=SAVE_DT, rtol=1e-11, atol=1e-14) for v0 in V0S]
    sd = noise * max(float(r.peak_force) for r in runs)  # one sensor noise level for all curves
    return [wj.PendulumCurve.from_run(r, noise_sd=sd, seed=100 * seed + k) for k, r in enumerate(runs)]


def far_start(shoe):
    t = {n: float(getattr(shoe, n)) for n in NAMES}
    return {"a": 3 * t["a"], "b": 1.2 * t["b"], "c": 3 * t["c"], "d": 1.2 * t["d"], "e": 1.2 * t["e"]}


def rel_err(values, shoe):
    return max(abs(values[n] - float(getattr(shoe, n))) / float(getattr(shoe, n)) for n in NAMES)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--out", default=str(Path(__file__).with_name("results_fit.md")))
    args = parser.parse_args(argv)
    enable_compilation_cache()
    load_start = os.getloadavg()[0]
    rows = []
    for shoe_name, noise in (("hard", 0.0), ("hard", 0.01), ("soft", 0.0), ("soft", 0.01)):
        shoe = getattr(wj.Shoe, shoe_name)()
        curves = curves_for(shoe, noise)
        start = far_start(shoe)
        t0 = time.perf_counter()
        jax1 = wj.fit_shoe(curves, MASS, start, starts=1, ftol=TOL, xtol=TOL, gtol=TOL)
        cold = time.perf_counter() - t0
        wj.fit_shoe(curves, MASS, start, starts=4, ftol=TOL, xtol=TOL, gtol=TOL)  # compile is shared
        times = {"jax1": [], "jax4": [], "jax1t": [], "scipy": []}
        sp_values = sp_res = jax4 = jax1t = None
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            jax1 = wj.fit_shoe(curves, MASS, start, starts=1, ftol=TOL, xtol=TOL, gtol=TOL)
            times["jax1"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            jax4 = wj.fit_shoe(curves, MASS, start, starts=4, ftol=TOL, xtol=TOL, gtol=TOL)
            times["jax4"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()  # tighter solver: the same compiled fit (tolerances are data)
            jax1t = wj.fit_shoe(curves, MASS, start, starts=1, ftol=TOL, xtol=TOL, gtol=TOL, rtol=1e-10, atol=1e-13)
            times["jax1t"].append(time.perf_counter() - t0)
            sp_values, wall, sp_res = scipy_fit(curves, start)
            times["scipy"].append(wall)
        j1 = {n: float(getattr(jax1.shoe, n)) for n in NAMES}
        j4 = {n: float(getattr(jax4.shoe, n)) for n in NAMES}
        j1t = {n: float(getattr(jax1t.shoe, n)) for n in NAMES}
        sp_cost = 0.5 * float(np.sum(sp_res.fun**2))
        rows.append(
            dict(
                case=f"{shoe_name}, {'noise-free' if not noise else f'{noise:.0%} noise'}",
                cold=cold,
                times={k: (min(v), float(np.median(v))) for k, v in times.items()},
                err={
                    "jax1": rel_err(j1, shoe),
                    "jax4": rel_err(j4, shoe),
                    "jax1t": rel_err(j1t, shoe),
                    "scipy": rel_err(sp_values, shoe),
                },
                agree=max(abs(j1[n] - sp_values[n]) / abs(sp_values[n]) for n in NAMES),
                cost={"jax1": jax1.result.cost, "jax4": jax4.result.cost, "scipy": sp_cost},
                agree_t=max(abs(j1t[n] - sp_values[n]) / abs(sp_values[n]) for n in NAMES),
                iters={"jax1": jax1.result.iterations, "scipy": f"{sp_res.nfev} nfev, {sp_res.njev} njev"},
                nfev_jax=jax1.result.function_evaluations,
            )
        )
        r = rows[-1]
        print(
            f"{r['case']:18s} jax(1 start) {r['times']['jax1'][0]:.3f} s  jax(4) {r['times']['jax4'][0]:.3f} s  "
            f"scipy {r['times']['scipy'][0]:.3f} s  errors {r['err']}  agree {r['agree']:.1e}",
            flush=True,
        )
    lines = [
        "# Shoe fit benchmark: wobblejax vs scipy.optimize.least_squares",
        "",
        "Generated by `python benchmarks/bench_fit.py`. Same pendulum curves (M = 8.5 kg; v0 = 0.6, 1.0,",
        "1.4 m/s; 10 kHz; simulated from Table 2 at rtol 1e-11, noise s.d. 1% of the largest peak force),",
        "same start (a, c x3; b, d, e +20%), same coordinates (log a, logit(b/4), log c, logit(d/4),",
        f"logit(e/4)), same solver tolerances (rtol {RTOL:g}, atol {ATOL:g}) and ftol = xtol = gtol = {TOL:g}.",
        "",
        "- **wobblejax**: `fit_shoe`, Levenberg-Marquardt with the Jacobian by forward-mode autodiff through",
        "  diffrax (Tsit5), compiled once; *1 start* is the same work as scipy, *4 starts* is the default",
        "  multi-start (the given start plus three random ones, raced).",
        "- **scipy**: `least_squares` (TRF, 2-point finite differences) on `solve_ivp` (DOP853, the stronger",
        "  of scipy's explicit solvers at these tolerances), pure Python right-hand side.",
        "",
        f"Warm wall time over {args.repeats} alternating repeats: min (median). Speed-up = scipy min / wobblejax min.",
        "",
        "| case | scipy | wobblejax, 1 start | speed-up | wobblejax, 4 starts | speed-up "
        "| wobblejax, 1 start, rtol 1e-10 | speed-up | cold (compile + fit) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        t = r["times"]
        lines.append(
            f"| {r['case']} | {t['scipy'][0]:.3f} s ({t['scipy'][1]:.3f}) | {t['jax1'][0]:.3f} s ({t['jax1'][1]:.3f}) "
            f"| **{t['scipy'][0] / t['jax1'][0]:.1f}x** | {t['jax4'][0]:.3f} s ({t['jax4'][1]:.3f}) "
            f"| {t['scipy'][0] / t['jax4'][0]:.1f}x | {t['jax1t'][0]:.3f} s ({t['jax1t'][1]:.3f}) "
            f"| {t['scipy'][0] / t['jax1t'][0]:.1f}x | {r['cold']:.1f} s |"
        )
    speed = {k: [r["times"]["scipy"][0] / r["times"][k][0] for r in rows] for k in ("jax1", "jax4", "jax1t")}
    lines += [
        "",
        f"Goal (issue 5): equal accuracy and a warm fit at least 5x faster. For the same work (one start,"
        f" same tolerances) wobblejax is {min(speed['jax1']):.0f}-{max(speed['jax1']):.0f}x faster; with the"
        f" solver tightened to rtol 1e-10 (about 20x more accurate than scipy at rtol 1e-8, below) still"
        f" {min(speed['jax1t']):.0f}-{max(speed['jax1t']):.0f}x. The default four-start fit does about four"
        f" times the work and is {min(speed['jax4']):.1f}-{max(speed['jax4']):.1f}x faster than scipy's single"
        " start, so below the 5x goal in some cases: a like-for-like comparison is the one-start column.",
        "The cold call (first fit of a given data shape) is dominated by XLA compilation.",
    ]
    lines += [
        "",
        "Accuracy: largest relative error of a-e against Table 2 (noise-free: the fit's own error; with",
        "noise: the statistical error, the same for both if they find the same optimum), and how far the",
        "two optima are apart.",
        "",
        "| case | scipy | wobblejax, 1 start | wobblejax, 4 starts | wobblejax, rtol 1e-10 "
        "| wobblejax vs scipy (rtol 1e-8 / 1e-10) | cost (scipy / wobblejax) | iterations |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        e, c = r["err"], r["cost"]
        lines.append(
            f"| {r['case']} | {e['scipy']:.1e} | {e['jax1']:.1e} | {e['jax4']:.1e} | {e['jax1t']:.1e} "
            f"| {r['agree']:.1e} / {r['agree_t']:.1e} | {c['scipy']:.8g} / {c['jax1']:.8g} "
            f"| scipy {r['iters']['scipy']}; wobblejax {r['iters']['jax1']} "
            f"({r['nfev_jax']} residual + Jacobian evaluations) |"
        )
    lines += [
        "",
        "## Environment",
        "",
        f"- Date: {datetime.datetime.now().astimezone().strftime('%Y-%m-%d %H:%M %Z')}",
        f"- Machine: {platform.system()} {platform.machine()}, {os.cpu_count()} logical CPUs, CPU only"
        f" (load average {load_start:.1f} at the start, {os.getloadavg()[0]:.1f} at the end: the machine was"
        " shared, which is why the minimum is the figure to compare)",
        f"- Python {platform.python_version()}, numpy {np.__version__}, scipy {__import__('scipy').__version__},"
        f" jax {__import__('jax').__version__}, diffrax {__import__('diffrax').__version__}",
        "",
    ]
    Path(args.out).write_text("\n".join(lines))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
