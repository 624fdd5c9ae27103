"""Builds notebooks/published_figures.ipynb (cells below) and executes it with nbclient.

Run: python notebooks/_published_build.py [--no-execute]. WOBBLEJAX_QUICK=1 executes the quick mode.
"""

import sys
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).parent

CELLS = [
    (
        "md",
        r"""# Which parameters reproduce the published figures?

Liu & Nigg (2000) report, for the hard shoe and the Table 1 body: an impact peak of **1353 N at about 23 ms**,
**hard above soft**, the **impact-peak increments** of the section-3 sweeps (v0: up to 222 N; m1: 161 to 172 N;
m2: up to 86 N; r_lm: up to 126 N; m3: up to 5 N; m4: no effect; r_um: up to 8 N) and a **contact time of
about 380 ms** (section 4). What the model gives with Table 1 and Table 2 as printed is computed in section 1
below (and by `wobblejax reproduce`).

Here the differentiable model asks the inverse question: what is the **smallest change to Table 1 and to the
touchdown velocity v0** that reproduces the reported figures, and which of them can be met **together**?

* Every reported number is a residual `(model - paper) / sigma`, sigma being the tolerance its wording allows
  (15 N on 1353 N, 1 ms on "about 23 ms", 5 N on the increments, ...); "hard > soft" and the contact time are
  one-sided. A target counts as **met** within 2 sigma (a one-sided bound: at most 1 sigma short).
  The contact time enters through two GRF values of a 600 ms run (still in contact at 350 ms: F >= 100 N,
  sigma 50 N; off the ground at 380 ms: F <= 0, sigma 10 N), because a contact time does not exist (NaN) while
  the model has not left the ground; the real contact time of each fit is in the last row of the target tables
  (met within 30 ms).
* The size of the change is a penalty `log(theta / theta_Table1) / tau` on each of the 12 free values
  (m1-m4, k1-k4, c1, c2, c4, v0; k5 stays 18 kN/m because only k4 + k5 enters the equations), tau = 0.5:
  a factor e^0.5 = 1.65 costs as much as missing one target by one sigma.
* The same Levenberg-Marquardt loop as the shoe and body fits (`wj.fit`) minimises the sum of
  squares, with gradients through diffrax in forward mode. The shoe (Table 2) and A_c = 2 are not changed.

The helper code (targets, features, fit) is in `notebooks/_published_fit.py`. Set `WOBBLEJAX_QUICK=1` for a
fast run (Fig. 2a targets only, few iterations), as the test suite does. The conclusions at the end are composed
from the numbers of the run that produced them (`notebooks/_prose_published.py`).""",
    ),
    (
        "code",
        r"""import io, os, sys, time
sys.path.insert(0, os.path.abspath("") if os.path.basename(os.path.abspath("")) == "notebooks" else "notebooks")
import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from IPython.display import Image, Markdown, display

import wobblejax as wj
import _published_fit as pf

wj.enable_compilation_cache()


def show(fig):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    display(Image(data=buf.getvalue()))


QUICK = os.environ.get("WOBBLEJAX_QUICK", "") not in ("", "0")
CONFIG = pf.Config(families=not QUICK, long=not QUICK)
GROUPS = {"A: Fig. 2a": ("fig2a", "mass")} if QUICK else {
    "A: Fig. 2a": ("fig2a", "mass"),
    "B: Fig. 2a + sweeps": ("fig2a", "mass", "sweeps"),
    "C: everything": ("fig2a", "mass", "sweeps", "contact"),
    "D: contact time only": ("mass", "contact"),
}
MAX_ITER = 4 if QUICK else 60
TAU, TAU_LOOSE = 0.5, 2.0  # the penalty scale of the fits, and of the looser fit B of section 3
t_start = time.perf_counter()
print("quick mode" if QUICK else "full mode", "| jax", __import__("jax").__version__)""",
    ),
    ("md", "## 1. Table 1 as printed\n\nThe model's value of every target, Table 1 and v0 = 0.6 m/s:"),
    (
        "code",
        r"""def target_table(columns, contact=None):
    rows = ["| target | paper | " + " | ".join(columns) + " |", "|---|---|" + "---|" * len(columns)]
    for t in pf.TARGETS:
        cells = []
        for feats in columns.values():
            v = feats[t.key]
            verdict = "(met)" if pf.met(t.key, v) else "**(not met)**"
            cells.append("n/a" if not np.isfinite(v) else f"{v:.1f} {verdict}")
        rows.append(f"| {t.what} | {t.paper} | " + " | ".join(cells) + " |")
    if contact is not None:  # the real contact time, from a 600 ms run (not a fit target: see above)
        cells = []
        for ct in contact.values():
            verdict = "(met)" if abs(ct - 380) <= 30 else "**(not met)**"
            cells.append(f"{ct:.0f} {verdict}" if np.isfinite(ct) else "no take-off in 600 ms **(not met)**")
        rows.append("| contact time (ms), from a 600 ms run | about 380 ms | " + " | ".join(cells) + " |")
    return "\n".join(rows)

table1 = pf.evaluate({}, CONFIG)
display(Markdown(target_table({"Table 1 as printed": table1},
                              None if QUICK else {"Table 1 as printed": pf.contact_time_ms({})})))""",
    ),
    (
        "md",
        r"""## 2. A typo? One value at a time

If a single value of Table 1 were misprinted (a slipped digit, a unit), scaling that one value should bring the
hard-shoe impact peak to 1353 N **and** its time to about 23 ms. Each curve scales one parameter by factors from
1/10 to 10; the star is the paper's figure.""",
    ),
    (
        "code",
        r"""factors = np.geomspace(0.1, 10, 5 if QUICK else 25)
scan = pf.scan_single(pf.FREE, factors)
fig, ax = plt.subplots(figsize=(7.5, 5), layout="constrained")
cmap = plt.get_cmap("tab20")
best_single = {}
for i, (name, (fac, peak, tms)) in enumerate(scan.items()):
    ax.plot(tms, peak, "-", color=cmap(i), lw=1.4, label=name)
    ax.plot(tms[fac > 1][:1], peak[fac > 1][:1], ">", color=cmap(i), ms=5)  # direction of increase
    dist = np.hypot((peak - 1353) / 15, (tms - 23) / 1.0)
    k = int(np.nanargmin(dist)) if np.isfinite(dist).any() else 0
    best_single[name] = (fac[k], peak[k], tms[k], dist[k])
ax.plot(table1["time"], table1["peak"], "ko", ms=7, label="Table 1")
ax.plot(23, 1353, "r*", ms=16, label="paper: 1353 N at 23 ms")
ax.set_xlabel("time to the impact peak (ms)")
ax.set_ylabel("impact peak, hard shoe (N)")
ax.set_title("One Table 1 value (or v0) scaled by 0.1 to 10 at a time\n(arrowhead: first factor above 1; "
             "curves leaving the frame go off-scale)", fontsize=10)
ax.set_ylim(0, 3000)
ax.set_xlim(2, 26)
ax.grid(alpha=0.3)
ax.legend(ncol=3, fontsize=8, frameon=False)
show(fig)
rows = ["| parameter | best factor | impact peak (N) | at (ms) | distance (sigmas) |", "|---|---|---|---|---|"]
for name, (f, pk, tm, d) in sorted(best_single.items(), key=lambda kv: kv[1][3]):
    rows.append(f"| {name} | {f:.3g} | {pk:.0f} | {tm:.1f} | {d:.1f} |")
display(Markdown("\n".join(rows)))""",
    ),
    (
        "md",
        r"""## 3. The smallest joint change, target group by target group

Four fits, each from Table 1 and (full mode) also from the other fits' optima, the best kept:
**A** the Fig. 2a numbers (1353 N, 23 ms, hard > soft, 75 kg); **B** A plus the section-3 sweep increments;
**C** everything, contact time included; **D** the contact time (and 75 kg) alone, to see whether a take-off by
380 ms is possible at all.""",
    ),
    (
        "code",
        r"""fits = {}
for label, groups in GROUPS.items():
    t0 = time.perf_counter()
    tries = [None] + [f[0].values for f in fits.values()]
    best = None
    for start in tries:
        result, feats = pf.fit_targets(groups, tau=TAU, config=CONFIG, max_iter=MAX_ITER, start=start)
        if best is None or result.cost < best[0].cost:
            best = (result, feats)
    fits[label] = best
    print(f"{label:24s} cost {best[0].cost:9.3f}  {best[0].iterations:3d} iterations  "
          f"{time.perf_counter() - t0:6.1f} s  ({best[0].reason})")

rows = ["| parameter | Table 1 | " + " | ".join(fits) + " |", "|---|---|" + "---|" * len(fits)]
for n in pf.FREE:
    unit = "m/s" if n == "v0" else wj.Body.UNITS[n]
    cells = [f"{r.values[n]:.4g} (x{r.values[n] / pf.TABLE1[n]:.2f})" for r, _ in fits.values()]
    rows.append(f"| {n} ({unit}) | {pf.TABLE1[n]:.4g} | " + " | ".join(cells) + " |")
display(Markdown("**Fitted values (factor on Table 1)**\n\n" + "\n".join(rows)))
columns = {"Table 1": table1, **{k: f for k, (_, f) in fits.items()}}
contact_ms = None if QUICK else {"Table 1": pf.contact_time_ms({}),
                                 **{k: pf.contact_time_ms(r.values) for k, (r, _) in fits.items()}}
display(Markdown("**Targets at each optimum**\n\n" + target_table(columns, contact_ms)))""",
    ),
    (
        "code",
        r"""def met_summary(feats, groups):
    wanted = [t for t in pf.TARGETS if t.group in groups and np.isfinite(feats[t.key])]
    ok = [t for t in wanted if pf.met(t.key, feats[t.key])]
    missed = [t.what for t in wanted if not pf.met(t.key, feats[t.key])]
    return len(ok), len(wanted), missed

for label, (result, feats) in fits.items():
    n_ok, n_all, missed = met_summary(feats, GROUPS[label])
    big = sorted(((abs(np.log(result.values[n] / pf.TABLE1[n])), n) for n in pf.FREE), reverse=True)[:3]
    print(f"{label}: {n_ok} of {n_all} targets met; largest changes: "
          + ", ".join(f"{n} x{result.values[n] / pf.TABLE1[n]:.2f}" for _, n in big))
    for m in missed:
        print(f"    not met: {m}")
    print(f"    weakest direction of the fit (Fisher, log coordinates): "
          + ", ".join(f"{w:+.2f} {n}" for n, w in
                      sorted(result.weakest_direction().items(), key=lambda kv: -abs(kv[1]))[:4]))""",
    ),
    (
        "md",
        r"""Is the conflict with the penalty, or between the targets? The same fit B with a four times looser
penalty (tau = 2: a factor e^2 = 7.4 costs one sigma):""",
    ),
    (
        "code",
        r"""if not QUICK:
    loose, loose_feats = min(
        (pf.fit_targets(GROUPS["B: Fig. 2a + sweeps"], tau=TAU_LOOSE, config=CONFIG, max_iter=MAX_ITER, start=start)
         for start in [None] + [r.values for r, _ in fits.values()]),
        key=lambda rf: rf[0].cost,
    )
    n_ok, n_all, missed = met_summary(loose_feats, GROUPS["B: Fig. 2a + sweeps"])
    print(f"B with tau = 2: {n_ok} of {n_all} targets met; impact peak {loose_feats['peak']:.0f} N at "
          f"{loose_feats['time']:.1f} ms; v0 increment {loose_feats['v0_inc']:.0f} N; "
          f"m1 increments {loose_feats['m1_min']:.0f}-{loose_feats['m1_max']:.0f} N")
    print("factors on Table 1: " + ", ".join(f"{n} x{loose.values[n] / pf.TABLE1[n]:.2f}" for n in pf.FREE))
    for m in missed:
        print(f"    not met: {m}")""",
    ),
    (
        "code",
        r"""hard = wj.Shoe.hard()
t1 = 0.25 if QUICK else 0.6
curves = [("Table 1, v0 = 0.6 m/s", {}, "k")]
curves += [(label, r.values, c) for (label, (r, _)), c in zip(fits.items(), ["C3", "C0", "C2", "C4"])]
contact = {}
fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), layout="constrained")
for label, values, color in curves:
    body = pf._body(values)
    run = wj.simulate(body, hard, v0=values.get("v0", 0.6), t1=t1, save_dt=1e-4)
    m = wj.metrics(run)
    contact[label] = float(m.contact_time)
    for ax in axes:
        ax.plot(np.asarray(run.ts) * 1e3, np.asarray(run.grf), color=color, lw=1.4, label=label)
axes[0].set_xlim(0, 60)
axes[0].plot(23, 1353, "r*", ms=14, label="paper: 1353 N at 23 ms")
axes[0].set_title("Impact phase, hard shoe", fontsize=10)
axes[1].axvline(380, color="0.5", ls="--", lw=1, label="paper: contact ~380 ms")
axes[1].set_title(f"Whole simulated window ({1e3 * t1:.0f} ms), hard shoe", fontsize=10)
for ax in axes:
    ax.set_xlabel("time since touchdown (ms)")
    ax.set_ylabel("vertical GRF (N)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
handles, labels = axes[0].get_legend_handles_labels()
h1, l1 = axes[1].get_legend_handles_labels()
fig.legend(handles + h1[-1:], labels + l1[-1:], loc="outside lower center", ncol=4, fontsize=8, frameon=False)
show(fig)
for label, ct in contact.items():
    shown = f"{1e3 * ct:.0f} ms" if np.isfinite(ct) else f"no take-off within {1e3 * t1:.0f} ms"
    print(f"contact time, {label}: {shown}")""",
    ),
    (
        "md",
        r"""## 4. Outside Table 1: the contact law

Besides the Table 1 values, the time to the impact peak depends on the stiffness of the contact law, which
Table 2 (not Table 1) gives. For reference only, and not part of the fits above (the question was Table 1 and
v0): the Table 1 body on the hard shoe with the contact-area factor A_c or the contact law's scale a reduced.""",
    ),
    (
        "code",
        r"""rows = ["| contact law | impact peak (N) | at (ms) |", "|---|---|---|"]
contact_law = {}
for label, shoe, area in [
    ("Table 2 hard, A_c = 2 (as printed)", hard, 2.0),
    ("Table 2 hard, A_c = 1", hard, 1.0),
    ("hard, a / 10, A_c = 2", wj.replace(hard, a=1e5), 2.0),
    ("hard, a / 10 and c / 10, A_c = 2", wj.replace(hard, a=1e5, c=2e3), 2.0),
]:
    m = wj.metrics(wj.simulate(wj.Body(), shoe, v0=0.6, t1=pf.SHORT_T1, save_dt=pf.SHORT_DT, area=area))
    peak, at = float(m.impact_peak), 1e3 * float(m.impact_time)
    contact_law[label] = (peak, at)
    rows.append(f"| {label} | {peak:.0f} | {at:.1f} |" if np.isfinite(peak) else f"| {label} | none in 50 ms | |")
display(Markdown("\n".join(rows)))
print(f"notebook wall time {time.perf_counter() - t_start:.0f} s")""",
    ),
    (
        "code",
        r"""# Checks that keep this notebook honest when the suite runs it.
direct = wj.metrics(wj.simulate(wj.Body(), wj.Shoe.hard(), v0=0.6, t1=pf.SHORT_T1, save_dt=pf.SHORT_DT))
assert abs(table1["peak"] - float(direct.impact_peak)) < 1e-6 * table1["peak"]
table1_cost = {}
for label, (result, feats) in fits.items():
    w = np.array([1.0 if t.group in GROUPS[label] else 0.0 for t in pf.TARGETS])
    r0 = np.asarray(pf.target_residuals({k: np.float64(v) for k, v in table1.items()}, w))
    assert result.cost < 0.5 * np.nansum(r0**2), label  # every fit improves on Table 1
print("checks passed")""",
    ),
    ("code", "CONCLUSIONS"),
]

#: The last cell gathers the numbers the conclusions speak of (plain floats, dicts and arrays) ...
GATHER = r"""# The conclusions, composed from the numbers above by notebooks/_prose_published.py.
import _prose_published as prose

inputs = {
    "quick": QUICK,
    "table1": table1,
    "table1_values": dict(pf.TABLE1),
    "units": {**wj.Body.UNITS, "v0": "m/s"},
    "window_ms": 1e3 * t1,
    "table1_contact_ms": 1e3 * contact["Table 1, v0 = 0.6 m/s"],
    "scan": {name: tuple(np.asarray(a, float) for a in fpt) for name, fpt in scan.items()},
    "fits": {label: {"groups": GROUPS[label], "values": dict(r.values), "feats": f, "tau": TAU,
                     "contact_ms": 1e3 * contact[label]} for label, (r, f) in fits.items()},
    "loose": None if QUICK else {"groups": GROUPS["B: Fig. 2a + sweeps"], "values": dict(loose.values),
                                 "feats": loose_feats, "tau": TAU_LOOSE},
    "contact_law": contact_law,
}"""
#: ... and displays the text composed from them.
DISPLAY = r"""
display(Markdown(prose.figures_conclusions(inputs)))"""
CONCLUSIONS = GATHER + DISPLAY


def build(cells, conclusions: str = "") -> nbformat.NotebookNode:
    """A notebook of ("md" | "code", source) cells; the cell whose source is "CONCLUSIONS" becomes
    ``conclusions`` (the code that composes them from the notebook's results)."""
    nb = new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    for kind, src in cells:
        src = conclusions if src == "CONCLUSIONS" else src
        nb.cells.append(new_markdown_cell(src) if kind == "md" else new_code_cell(src))
    return nb


def write(cells, conclusions: str, name: str) -> None:
    """Build, execute (unless --no-execute) and save notebooks/NAME with its outputs."""
    nb = build(cells, conclusions)
    if "--no-execute" not in sys.argv:
        from nbclient import NotebookClient

        NotebookClient(nb, timeout=3000, kernel_name="python3", resources={"metadata": {"path": str(HERE)}}).execute()
    nbformat.write(nb, HERE / name)


if __name__ == "__main__":
    write(CELLS, CONCLUSIONS, "published_figures.ipynb")
