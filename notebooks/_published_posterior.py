"""Builds notebooks/posterior.ipynb and executes it with nbclient (WOBBLEJAX_QUICK=1: quick mode).

Run: python notebooks/_published_posterior.py [--no-execute]
"""

CELLS = [
    (
        "md",
        r"""# Beyond the Laplace intervals: NUTS posteriors of the shoe fit and the body fit

The fits of wobblejax (`fit_shoe`, `fit_body`) report 95% intervals from the Gauss-Newton (Laplace)
approximation: a Gaussian in the fit's coordinates u (log a, log c, logit of the exponents over (0, 4); log of
every body parameter), with covariance `s^2 (J^T J)^-1`. Here the same model is sampled exactly with the
No-U-Turn Sampler (blackjax, the optional extra `bayes`), and the two are compared.

The posterior is the one the Laplace approximation approximates: the Gaussian likelihood of the force
residuals with the fit's residual SD `s` (plug-in), and a flat prior in u (log-uniform on scales). Its gradient
comes from forward-mode autodiff through diffrax (`J^T r`, one tangent per parameter), wrapped as a
`custom_vjp` so that blackjax can call `jax.grad`. If the model were linear in u, the two would agree exactly;
differences measure the curvature of the model over the interval.

Data: synthetic, with known truth and 1% Gaussian force noise: two pendulum impacts of the Table 2 hard shoe
(8.5 kg at 0.8 and 1.2 m/s), and an 80 ms GRF of a Table 1 runner on the hard shoe with k1, c1, k2, c2 free.
`WOBBLEJAX_QUICK=1` runs a handful of NUTS steps only (for the test suite). The conclusions at the end are
composed from the numbers of the run that produced them (`notebooks/_prose_published.py`).""",
    ),
    (
        "code",
        r"""import io, os, time
import numpy as np
import jax, jax.numpy as jnp
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from IPython.display import Image, Markdown, display
import blackjax

import wobblejax as wj

wj.enable_compilation_cache()
QUICK = os.environ.get("WOBBLEJAX_QUICK", "") not in ("", "0")
N_WARM, N_SAMPLES = (10, 10) if QUICK else (400, 1000)
t_start = time.perf_counter()
print("quick mode" if QUICK else "full mode", "| blackjax", blackjax.__version__)


def show(fig):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    display(Image(data=buf.getvalue()))""",
    ),
    ("md", "## The posterior in the fit's coordinates, and NUTS"),
    (
        "code",
        r"""def log_posterior(result):
    '''log p(u | data) + const for the free parameters of a FitResult, in its coordinates u: the fit's own
    residuals (``result.residual_function``, its data and fixed values bound).'''
    resid = result.residual_function
    s2 = result.residual_sd**2

    @jax.custom_vjp
    def logp(u):
        r = resid(u)
        return -0.5 * jnp.sum(r**2) / s2

    def fwd(u):  # value and gradient in one forward-mode pass: J^T r
        jac, r = jax.jacfwd(lambda v: (lambda o: (o, o))(resid(v)), has_aux=True)(u)
        value = -0.5 * jnp.sum(r**2) / s2
        ok = jnp.isfinite(value)  # a failed solve: zero density
        return jnp.where(ok, value, -jnp.inf), jnp.where(ok, -(jac.T @ r) / s2, 0.0)

    logp.defvjp(fwd, lambda g, ct: (ct * g,))
    return logp, jnp.asarray(result.u)


def run_nuts(logp, u0, cov_u, seed=0):
    '''NUTS from the fit's optimum. Full mode: blackjax's window adaptation (step size and a dense mass
    matrix learnt from the chain, independent of the Laplace covariance). Quick mode: no adaptation (one
    compile less), the Laplace covariance as the mass matrix.'''
    k_warm, k_run = jax.random.split(jax.random.PRNGKey(seed))
    if QUICK:
        state = blackjax.nuts.init(u0, logp)
        params = {"step_size": 0.5, "inverse_mass_matrix": jnp.asarray(cov_u)}
    else:
        warm = blackjax.window_adaptation(blackjax.nuts, logp, is_mass_matrix_diagonal=False)
        (state, params), _ = warm.run(k_warm, u0, num_steps=N_WARM)
    kernel = blackjax.nuts(logp, **params).step

    @jax.jit
    def sample(key, state):
        def one(state, key):
            state, info = kernel(key, state)
            return state, (state.position, info.num_integration_steps, info.is_divergent, info.acceptance_rate)
        return jax.lax.scan(one, state, jax.random.split(key, N_SAMPLES))

    _, (pos, steps, div, acc) = sample(k_run, state)
    return np.asarray(pos), {"steps": float(np.mean(steps)), "divergent": int(np.sum(div)),
                             "acceptance": float(np.mean(acc))}


def ess(x):
    '''Effective sample size of one chain (initial positive sequence of autocorrelations).'''
    x = np.asarray(x, float) - np.mean(x)
    n = x.size
    if n < 4 or np.var(x) == 0:
        return float(n)
    f = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n] / (np.var(x) * n)
    s = 0.0
    for k in range(1, n - 1, 2):
        pair = acf[k] + acf[k + 1]
        if pair < 0:
            break
        s += pair
    return float(n / (1 + 2 * s))


def compare(result, pos, truth, units):
    theta = np.stack(list(result.to_values(pos).values()), axis=1)
    rows = ["| parameter | truth | fit | Laplace 95% | NUTS 95% (2.5-97.5%) | NUTS median "
            "| width NUTS / Laplace | ESS |",
            "|---|---|---|---|---|---|---|---|"]
    summary = {}
    for i, n in enumerate(result.names):
        lo, hi = result.ci95[n]
        q = np.percentile(theta[:, i], [2.5, 50, 97.5])
        ratio = (q[2] - q[0]) / (hi - lo)
        summary[n] = dict(laplace=(float(lo), float(hi)), nuts=(float(q[0]), float(q[2])), median=float(q[1]),
                          ratio=float(ratio), ess=ess(pos[:, i]))
        rows.append(f"| {n} ({units[n]}) | {truth[n]:.4g} | {result.values[n]:.4g} | [{lo:.4g}, {hi:.4g}] | "
                    f"[{q[0]:.4g}, {q[2]:.4g}] | {q[1]:.4g} | {ratio:.2f} | {summary[n]['ess']:.0f} |")
    display(Markdown("\n".join(rows)))
    return theta, summary


def plot_marginals(result, pos, truth, title):
    names = result.names
    fig, axes = plt.subplots(1, len(names), figsize=(3.0 * len(names), 3.0), layout="constrained")
    sd_u = np.sqrt(np.diag(result.covariance_u))
    u_truth = result.to_u(truth)
    for i, (n, ax) in enumerate(zip(names, axes)):
        u = pos[:, i]
        u_hat = result.u[i]
        grid = np.linspace(u_hat - 4 * sd_u[i], u_hat + 4 * sd_u[i], 200)
        ax.hist(u, bins=30 if not QUICK else 5, density=True, color="C0", alpha=0.5, label="NUTS")
        ax.plot(grid, np.exp(-0.5 * ((grid - u_hat) / sd_u[i]) ** 2) / (sd_u[i] * np.sqrt(2 * np.pi)), "C3",
                label="Laplace")
        ax.axvline(u_truth[i], color="k", ls="--", lw=1, label="truth")
        kind = {"log": f"log {n}", "interval": f"logit({n}/4)"}.get(result.transforms[n].split(":")[0], n)
        ax.set_xlabel(kind)
        ax.set_yticks([])
    axes[0].set_ylabel("posterior density")
    axes[0].legend(fontsize=7, frameon=False)
    fig.suptitle(title, fontsize=10)
    show(fig)""",
    ),
    (
        "md",
        r"""## 1. The shoe fit (Table 2 hard shoe, two pendulum impacts, 1% noise)

The five contact-law parameters a-e, fitted with `wj.fit_shoe` and then sampled.""",
    ),
    (
        "code",
        r"""hard, mass = wj.Shoe.hard(), 8.5
curves = [wj.PendulumCurve.from_run(wj.pendulum(hard, mass, v), noise=0.01, seed=k, source=f"v0 = {v} m/s")
          for k, v in enumerate((0.8, 1.2))]
shoe_fit = wj.fit_shoe(curves, mass, starts=4)
res_s = shoe_fit.result
print(f"shoe fit: RMSE {res_s.rmse:.2f} N, {res_s.iterations} iterations, {res_s.reason}, {res_s.wall_time_s:.1f} s")

logp_s, u_s = log_posterior(res_s)
assert np.isclose(float(logp_s(u_s)), -0.5 * res_s.dof, rtol=1e-6)  # -cost / s^2 = -(n - P) / 2 at the optimum
t0 = time.perf_counter()
pos_s, info_s = run_nuts(logp_s, u_s, res_s.covariance_u)
info_s["wall_s"] = time.perf_counter() - t0
print(f"NUTS: {N_SAMPLES} samples after {N_WARM} warm-up, {info_s['wall_s']:.0f} s; "
      f"{info_s['steps']:.1f} leapfrog steps per sample, acceptance {info_s['acceptance']:.2f}, "
      f"{info_s['divergent']} divergent")
truth_s = {n: float(getattr(hard, n)) for n in wj.Shoe.FIELDS}
theta_s, sum_s = compare(res_s, pos_s, truth_s, {**wj.Shoe.UNITS, "b": "-", "d": "-", "e": "-"})
plot_marginals(res_s, pos_s, truth_s,
               "Shoe fit: NUTS posterior (histogram) and Laplace approximation (line), fit coordinates")""",
    ),
    (
        "md",
        r"""## 2. The body fit (Table 1 runner, 80 ms of GRF, hard shoe, 1% noise)

k1, c1, k2, c2 fitted with `wj.fit_body` (v0 = 0.6 m/s and the other values known), then sampled.""",
    ),
    (
        "code",
        r"""free = ("k1", "c1", "k2", "c2")
ts_b, grf_b = wj.synthetic_grf(wj.Body(), hard, t1=0.08, dt=5e-4, noise=0.01, seed=0)
body_fit = wj.fit_body(ts_b, grf_b, hard, free=free, init={n: 1.3 * float(getattr(wj.Body(), n)) for n in free}, starts=1)
res_b = body_fit.result
print(f"body fit: RMSE {res_b.rmse:.2f} N, {res_b.iterations} iterations, {res_b.reason}, {res_b.wall_time_s:.1f} s")
logp_b, u_b = log_posterior(res_b)
assert np.isclose(float(logp_b(u_b)), -0.5 * res_b.dof, rtol=1e-6)
t0 = time.perf_counter()
pos_b, info_b = run_nuts(logp_b, u_b, res_b.covariance_u, seed=1)
info_b["wall_s"] = time.perf_counter() - t0
print(f"NUTS: {N_SAMPLES} samples after {N_WARM} warm-up, {info_b['wall_s']:.0f} s; "
      f"{info_b['steps']:.1f} leapfrog steps per sample, acceptance {info_b['acceptance']:.2f}, "
      f"{info_b['divergent']} divergent")
truth_b = {n: float(getattr(wj.Body(), n)) for n in free}
theta_b, sum_b = compare(res_b, pos_b, truth_b, wj.Body.UNITS)
plot_marginals(res_b, pos_b, truth_b,
               "Body fit: NUTS posterior (histogram) and Laplace approximation (line), log coordinates")""",
    ),
    (
        "code",
        r"""# Posterior correlations beside the Laplace ones (the most correlated pair of each fit).
pairs = {}
for label, res, pos in (("shoe", res_s, pos_s), ("body", res_b, pos_b)):
    c_nuts = np.corrcoef(pos.T)
    c_lap = res.correlation
    off = np.abs(np.where(np.eye(len(res.names), dtype=bool), 0, c_lap))
    i, j = np.unravel_index(np.argmax(off), off.shape)
    pairs[label] = (res.names[i], res.names[j], float(c_lap[i, j]), float(c_nuts[i, j]))
    print(f"{label}: most correlated pair {res.names[i]}-{res.names[j]}: "
          f"Laplace {c_lap[i, j]:+.3f}, NUTS {c_nuts[i, j]:+.3f}")
if not QUICK:
    for label, summary in (("shoe", sum_s), ("body", sum_b)):
        for n, s in summary.items():
            assert 0.7 < s["ratio"] < 1.4, (label, n, s)  # the Laplace width is the posterior's, to within 30-40%
print(f"notebook wall time {time.perf_counter() - t_start:.0f} s")""",
    ),
    ("code", "CONCLUSIONS"),
]

#: The last cell gathers the numbers the conclusions speak of (plain floats and dicts) ...
GATHER = r"""# The conclusions, composed from the numbers above by notebooks/_prose_published.py.
import sys
sys.path.insert(0, os.path.abspath("") if os.path.basename(os.path.abspath("")) == "notebooks" else "notebooks")
import _prose_published as prose

inputs = {
    "quick": QUICK,
    "n_warm": N_WARM,
    "n_samples": N_SAMPLES,
    "fits": {
        label: {"summary": summary, "truth": truth, "units": units, "pair": pairs[label],
                "nuts_s": info["wall_s"], "steps": info["steps"], "divergent": info["divergent"],
                "fit_s": res.wall_time_s}
        for label, summary, truth, units, info, res in (
            ("shoe", sum_s, truth_s, {**wj.Shoe.UNITS, "b": "-", "d": "-", "e": "-"}, info_s, res_s),
            ("body", sum_b, truth_b, wj.Body.UNITS, info_b, res_b),
        )
    },
}"""
#: ... and displays the text composed from them.
DISPLAY = r"""
display(Markdown(prose.posterior_conclusions(inputs)))"""
CONCLUSIONS = GATHER + DISPLAY


if __name__ == "__main__":
    from _published_build import write

    write(CELLS, CONCLUSIONS, "posterior.ipynb")
