"""The paper's experiments (sections 2 and 3) rerun, checked against its stated numbers, and reported."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ._metrics import Metrics, metrics
from ._names import RATIOS  # the mass-ratio sweeps hold each pair's sum constant (section 2)
from ._params import GRAVITY, Body, Shoe, replace
from ._plot.grf import loading_end
from ._simulate import Run, simulate

T1 = 0.25  # s, "the first 250 ms after touchdown" (section 2)
V0 = 0.6  # m/s (section 2)
CONTACT_T1 = 0.6  # s, long enough to see the paper's 380 ms contact time, if the model takes off

#: The one-at-a-time sweeps of section 2 (hard shoe), values as printed. "m5" in the text is m4 (Fig. 3e caption).
SWEEPS = {
    "fig2c": ("v0", "touchdown velocity v0 (m/s)", [0.2, 0.4, 0.6, 0.8, 1.0]),
    "fig3a": ("m1", "lower rigid mass m1 (kg)", [2.15, 4.15, 6.15, 8.15, 10.15]),
    "fig3b": ("m2", "lower wobbling mass m2 (kg)", [2.0, 4.0, 6.0, 8.0, 10.0]),
    "fig3c": ("r_lm", "lower mass ratio r_lm = m1/m2", [0.22, 0.52, 1.03, 2.04, 5.08]),
    "fig3d": ("m3", "upper rigid mass m3 (kg)", [6.58, 9.58, 12.58, 15.58, 18.58]),
    "fig3e": ("m4", "upper wobbling mass m4 (kg)", [38.34, 44.34, 50.34, 56.34, 62.34]),
    "fig3f": ("r_um", "upper mass ratio r_um = m3/m4", [0.12, 0.25, 0.42, 0.64]),
}


def table1_value(param: str) -> float:
    """The value of a swept quantity in Table 1 (v0: section 2's 0.6 m/s); ratios exact (m1/m2 = 1.025)."""
    body = Body()
    if param == "v0":
        return V0
    if param in RATIOS:
        top, bottom = RATIOS[param]
        return float(getattr(body, top)) / float(getattr(body, bottom))
    return float(getattr(body, param))


@dataclass
class Family:
    """Runs of one sweep: parameter name, axis label, values (as simulated), runs and their metrics.

    ``printed`` are the paper's values; they differ from ``values`` only where the paper rounds
    Table 1's mass ratio (1.03 for m1/m2 = 1.025, 0.25 for m3/m4 = 0.2499): that member is run at
    the exact ratio, so the family holds the Table 1 run itself. ``table1``: its index (or None).
    """

    name: str
    label: str
    values: list[float]
    runs: list[Run]
    metrics: list[Metrics]
    printed: list[float] = field(default_factory=list)
    table1: int | None = None

    def series(self, metric: str) -> np.ndarray:
        return np.array([float(getattr(m, metric)) for m in self.metrics])

    def increments(self, metric: str = "impact_peak") -> np.ndarray:
        """Change of a metric between consecutive sweep values (N)."""
        return np.diff(self.series(metric))

    def value_label(self, k: int) -> str:
        """``1.025 (Table 1; printed 1.03)``, ``6.15 (Table 1)`` or ``8.15``."""
        value, printed = self.values[k], (self.printed or self.values)[k]
        if k != self.table1:
            return f"{value:g}"
        return f"{value:.4g} (Table 1; printed {printed:g})" if value != printed else f"{value:g} (Table 1)"

    @property
    def held(self) -> str:
        """``m1 + m2 = 12.15 kg held constant`` for a mass-ratio family, else ``""``."""
        if self.name not in RATIOS:
            return ""
        top, bottom = RATIOS[self.name]
        total = float(getattr(Body(), top)) + float(getattr(Body(), bottom))
        return f"{top} + {bottom} = {total:g} kg held constant"


@dataclass
class Claim:
    """One statement of the paper beside the model's own figure for it."""

    what: str
    paper: str
    model: str
    agrees: bool
    note: str = ""


@dataclass
class Results:
    hard: Run
    soft: Run
    long_hard: Run
    families: dict[str, Family]
    stiffness: tuple[tuple[float, float, float, float], ...]
    claims: list[Claim] = field(default_factory=list)
    elapsed_s: float = 0.0


def _member(param: str, value: float) -> tuple[Body, float]:
    body = Body()
    if param == "v0":
        return body, value
    if param in ("r_lm", "r_um"):
        return body.with_ratios(**{param: value}), V0

    return replace(body, **{param: value}), V0


def run_family(param: str, label: str, values, shoe: Shoe, *, t1: float = T1) -> Family:
    """Simulate each value; a printed value within 1% of Table 1's (a rounded ratio) runs at Table 1's."""
    target = table1_value(param)
    used = [target if abs(v / target - 1) < 0.01 else float(v) for v in values]
    table1 = next((k for k, v in enumerate(used) if v == target), None)
    runs = []
    for value in used:
        body, v0 = _member(param, value)
        runs.append(simulate(body, shoe, v0=v0, t1=t1))
    return Family(param, label, used, runs, [metrics(r) for r in runs], list(values), table1)


#: A stretch of the GRF-displacement curve counts as straight while its local slope dF/dx varies by
#: at most this factor (max/min).
STRAIGHT_FACTOR = 1.2


def straightest(x: np.ndarray, f: np.ndarray) -> tuple[int, int]:
    """(i, j): the longest stretch x[i]..x[j] (in x) over which the local slope dF/dx of a curve is
    positive and varies by at most ``STRAIGHT_FACTOR``; x increasing."""
    slope = np.gradient(f, x)
    best = (0, 0)
    for i in range(len(x) - 1):
        if not slope[i] > 0:
            continue
        hi, lo = np.maximum.accumulate(slope[i:]), np.minimum.accumulate(slope[i:])
        ok = (lo > 0) & (hi <= STRAIGHT_FACTOR * lo)
        j = i + (len(ok) - 1 if ok.all() else int(np.argmin(ok)) - 1)
        if x[j] - x[i] > x[best[1]] - x[best[0]]:
            best = (i, j)
    return best


def loading_stiffness(run: Run) -> tuple[tuple[float, float, float, float], ...]:
    """Slopes (N/m) of GRF against m3's displacement in the loading phase (Fig. 2b, touchdown to the
    active peak): region 1 from touchdown to the impact peak, region 2 from the following GRF
    minimum to the active peak. Each is a least-squares line over the region's straight part (the
    longest stretch where dF/dx3 varies by at most ``STRAIGHT_FACTOR``), returned as
    (slope N/m, intercept N, x3 from m, x3 to m) per region."""

    m = metrics(run)
    ts, f, x3 = np.asarray(run.ts), np.asarray(run.grf), np.asarray(run.states[:, 2])
    end = loading_end(run, m)
    i_peak = int(np.searchsorted(ts, float(m.impact_time)))
    i_min = i_peak + int(np.argmin(f[i_peak : end + 1]))
    out = []
    for lo, hi in ((0, i_peak), (i_min, end)):
        i, j = straightest(x3[lo : hi + 1], f[lo : hi + 1])
        part = slice(lo + i, lo + j + 1) if j - i >= 2 else slice(lo, hi + 1)  # no straight part: the whole region
        slope, intercept = np.polyfit(x3[part], f[part], 1)
        out.append((float(slope), float(intercept), float(x3[part][0]), float(x3[part][-1])))
    return tuple(out)


def run_experiments(progress: Callable[[str], None] = lambda s: None) -> Results:
    """Every simulation of sections 2 and 3 (Table 1, Table 2 as printed)."""
    start = time.perf_counter()
    hard, soft = Shoe.hard(), Shoe.soft()
    progress("Fig. 2a: soft and hard shoes")
    run_hard, run_soft = simulate(Body(), hard, v0=V0, t1=T1), simulate(Body(), soft, v0=V0, t1=T1)
    progress(f"contact time: hard shoe over {CONTACT_T1:g} s")
    long_hard = simulate(Body(), hard, v0=V0, t1=CONTACT_T1)
    families = {}
    for key, (param, label, values) in SWEEPS.items():
        progress(f"{key}: {param} in {values}")
        families[key] = run_family(param, label, values, hard)
    results = Results(run_hard, run_soft, long_hard, families, loading_stiffness(run_hard))
    results.claims = check_claims(results)
    results.elapsed_s = time.perf_counter() - start
    return results


def _range(values: np.ndarray) -> str:
    lo, hi = float(np.min(values)), float(np.max(values))
    return f"{lo:.0f} to {hi:.0f} N" if abs(hi - lo) >= 0.5 else f"{lo:.1f} N"


def check_claims(r: Results) -> list[Claim]:
    """The numbers the paper states (section 3 and 4), each beside the model's value."""
    mh, ms, ml = metrics(r.hard), metrics(r.soft), metrics(r.long_hard)
    fam = r.families
    weight = float(Body().total_mass) * GRAVITY
    peak, t_peak = float(mh.impact_peak), float(mh.impact_time)
    claims = [
        Claim("Impact peak, hard shoe (Fig. 2a)", "1353 N", f"{peak:.0f} N", abs(peak / 1353 - 1) < 0.05,
              f"{100 * (peak / 1353 - 1):+.0f}%; agreement: within 5%"),
        Claim("Time to the impact peak", "about 23 ms", f"{1e3 * t_peak:.1f} ms", abs(1e3 * t_peak - 23) < 3,
              "agreement: within 3 ms"),
        Claim("Impact peak in body weights", "about 2 BW", f"{peak / weight:.2f} BW", abs(peak / weight - 2) < 0.25,
              f"BW = {weight:.0f} N (75.07 kg); agreement: within 0.25 BW"),
        Claim("Hard shoe: greater impact peak than soft", "hard > soft",
              f"{peak:.0f} N vs {float(ms.impact_peak):.0f} N", peak > float(ms.impact_peak)),
        Claim("Hard shoe: higher loading rate than soft", "hard > soft",
              f"{float(mh.loading_rate) / 1e3:.0f} vs {float(ms.loading_rate) / 1e3:.0f} kN/s (average)",
              float(mh.loading_rate) > float(ms.loading_rate)),
    ]
    k1, k2 = (region[0] for region in r.stiffness)
    claims.append(Claim("GRF vs m3 displacement: two stiffness regions (Fig. 2b)", "two regions",
                        f"{k1 / 1e3:.0f} then {k2 / 1e3:.0f} kN/m", max(k1, k2) > 2 * min(k1, k2),
                        "least-squares slopes over the straight part (local slope within a factor "
                        f"{STRAIGHT_FACTOR:g}) of touchdown to impact peak and of the following minimum to the "
                        "active peak; 'two regions' if one is over twice the other"))  # fmt: skip
    v0_inc = fam["fig2c"].increments()
    claims.append(Claim("v0 0.2 to 1.0 m/s: impact peak increments (Fig. 2c)", "up to 222 N",
                        f"up to {v0_inc.max():.0f} N ({_range(v0_inc)})", abs(v0_inc.max() / 222 - 1) < 0.1,
                        "increments between consecutive values; agreement: within 10%"))
    for key, what, paper, target in (
        ("fig3a", "m1 2.15 to 10.15 kg: impact peak increments (Fig. 3a)", "161 to 172 N", (161, 172)),
        ("fig3b", "m2 2 to 10 kg: impact peak increments (Fig. 3b)", "up to 86 N", 86),
        ("fig3c", "r_lm 0.22 to 5.08: impact peak increments (Fig. 3c)", "up to 126 N", 126),
        ("fig3d", "m3 6.58 to 18.58 kg: impact peak increments (Fig. 3d)", "up to 5 N", 5),
        ("fig3f", "r_um 0.12 to 0.64: impact peak increments (Fig. 3f)", "up to 8 N", 8),
    ):
        inc = fam[key].increments()
        if isinstance(target, tuple):
            ok = abs(inc.min() / target[0] - 1) < 0.1 and abs(inc.max() / target[1] - 1) < 0.1
            shown = _range(inc)
        else:
            ok = abs(np.abs(inc).max() - target) <= max(0.1 * target, 1.0)
            shown = f"up to {np.abs(inc).max():.1f} N ({_range(inc)})"
        claims.append(Claim(what, paper, shown, bool(ok), "agreement: within 10% (1 N for small effects)"))
    m4_inc = fam["fig3e"].increments()
    claims.append(Claim("m4 38.34 to 62.34 kg: impact peak (Fig. 3e)", "no effect",
                        f"changes {_range(m4_inc)} per step", bool(np.abs(m4_inc).max() < 1.0),
                        "'no effect' read as under 1 N per 6 kg step"))  # fmt: skip
    for key, what in (("fig3d", "m3"), ("fig3e", "m4")):
        act = fam[key].increments("active_peak")
        claims.append(Claim(f"{what} increases the active peak (Fig. 3{key[-1]})", "great increases",
                            f"increments {_range(act)}", bool(np.all(act > 0))))  # fmt: skip
    act_um = fam["fig3f"].series("active_peak")
    claims.append(Claim("r_um: small effect on the active peak (Fig. 3f)", "small",
                        f"range {act_um.max() - act_um.min():.0f} N over r_um 0.12 to 0.64",
                        bool(act_um.max() - act_um.min() < 0.05 * act_um.mean()), "'small' read as under 5%"))
    if bool(ml.took_off):
        ct = float(ml.contact_time)
        claims.append(Claim("Contact time (section 4)", "about 380 ms", f"{1e3 * ct:.0f} ms", abs(ct - 0.38) < 0.03))
    else:
        f = np.asarray(r.long_hard.grf)
        claims.append(Claim("Contact time (section 4)", "about 380 ms",
                            f"no take-off in {1e3 * CONTACT_T1:.0f} ms", False,
                            f"passive model: GRF falls to a minimum of {f[len(f) // 3:].min():.0f} N and settles "
                            f"towards body weight ({weight:.0f} N)"))  # fmt: skip
    return claims


# ------------------------------------------------------------------------------------------------ report
def _table(rows: list[list[str]], header: list[str]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def claims_table(claims: list[Claim]) -> str:
    """The published-vs-model table, markdown."""
    rows = [[c.what, c.paper, c.model, "agrees" if c.agrees else "**differs**", c.note] for c in claims]
    return _table(rows, ["statement (section 3)", "paper", "model (Tables 1, 2 as printed)", "", "note"])


def claims_console(claims: list[Claim]) -> str:
    """The published-vs-model table for the terminal: one aligned row per statement."""
    rows = [("", "statement", "paper", "model")]
    rows += [("ok" if c.agrees else "DIFF", c.what, c.paper, c.model) for c in claims]
    widths = [max(len(row[i]) for row in rows) for i in range(3)]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(row[:3], widths, strict=True)) + "  " + row[3]
                     for row in rows)  # fmt: skip


def family_table(fam: Family) -> str:
    rows = []
    for k, m in enumerate(fam.metrics):
        rows.append([fam.value_label(k), f"{float(m.impact_peak):.1f}", f"{1e3 * float(m.impact_time):.2f}",
                     f"{float(m.active_peak):.1f}", f"{1e3 * float(m.active_time):.1f}",
                     f"{float(m.loading_rate) / 1e3:.1f}"])  # fmt: skip
    return _table(rows, [fam.label, "impact peak (N)", "at (ms)", "active peak (N)", "at (ms)", "loading rate (kN/s)"])


def _compare(model: float, paper: float, more: str, less: str) -> str:
    """'lower', 'much lower' (beyond a factor 1.5) ... : the model's value against the paper's."""
    word = more if model > paper else less
    return f"much {word}" if max(model, paper) > 1.5 * min(model, paper) else word


def results_discussion(r: Results) -> str:
    """The report's reading of the comparison, from the numbers of ``r`` and its claims."""
    mh, ml = metrics(r.hard), metrics(r.long_hard)
    grf = np.asarray(r.long_hard.grf)
    return discussion_text(r.claims, float(mh.impact_peak), float(mh.impact_time),
                           float(ml.contact_time) if bool(ml.took_off) else None,
                           float(grf[-max(1, len(grf) // 10):].mean()), float(Body().total_mass) * GRAVITY)  # fmt: skip


def discussion_text(claims: list[Claim], impact_peak: float, impact_time: float, contact_time: float | None,
                    final_grf: float, weight: float) -> str:
    """Every sentence computed from its numbers: the impact peak (N) and its time (s) of the hard shoe,
    the contact time (s; None without take-off), the mean GRF over the last tenth of the long run (N)
    and body weight (N)."""
    differ = [c for c in claims if not c.agrees]
    agree = [c for c in claims if c.agrees]
    t_peak = 1e3 * impact_time
    text = [
        f"With Table 1 and Table 2 exactly as printed, {len(agree)} of {len(claims)} statements "
        f"are met and {len(differ)} are not.",
        "",
        f"- The hard-shoe impact peak is {impact_peak:.0f} N at {t_peak:.1f} ms: "
        f"{_compare(impact_peak, 1353, 'higher', 'lower')} and {_compare(t_peak, 23, 'later', 'earlier')} "
        "than the published 1353 N at about 23 ms.",
    ]
    if agree:
        text.append("- Met: " + "; ".join(c.what for c in agree) + ".")
    if differ:
        text.append("- Not met: " + "; ".join(f"{c.what} (paper {c.paper}, model {c.model})" for c in differ) + ".")
        text.append(
            "- Possible reasons, none of which this report can decide: a typo in Table 1 or 2 (a single printed "
            "value that is off), units (Table 1 prints K5 in kg/s; read here as 18 kN/m), a different initial "
            "condition (e.g. the upper body landing with a different velocity or pre-compressed springs rather than "
            "all masses at rest length moving at v0), or a DADS-specific detail of the contact element. "
            "`notebooks/published_figures.ipynb` uses the model's gradients to search for the smallest change to "
            "Table 1 and v0 that would reproduce the published figures together, and reports what can and cannot "
            "be met. Zadpoor & Nikooyan (2006, J. Biomech. 39:388-390) found independently that the model as "
            "printed, simulated correctly, does not give the published numbers.")
    if contact_time is not None:
        text.append(f"- The model leaves the ground at {1e3 * contact_time:.0f} ms (the paper estimates about 380 ms).")
    else:
        settles = abs(final_grf / weight - 1) < 0.2
        end = (f"settles towards body weight ({final_grf:.0f} N over the last tenth; BW {weight:.0f} N)" if settles
               else f"averages {final_grf:.0f} N over the last tenth (BW {weight:.0f} N)")
        text.append(f"- The passive model does not leave the ground within {1e3 * CONTACT_T1:.0f} ms: the GRF {end}, "
                    "so the model has no contact time to set beside the paper's estimated 380 ms.")
    text.append("- No parameter was tuned: every number here is the model as printed.")
    return "\n".join(text)
