"""The conclusions of notebooks/published_figures.ipynb and notebooks/posterior.ipynb, composed from their numbers.

Plain functions of plain numbers, dicts and arrays: each notebook's last cell gathers what it computed into one
dict (``inputs``) and displays ``figures_conclusions(inputs)`` or ``posterior_conclusions(inputs)``, so that a
test can feed them other numbers and see the words follow (tests/test_notebook_prose_published.py). The paper's
values (1353 N, 23 ms, ...) are the specification and come from the targets of ``_published_fit``; every other
number, and every word that depends on one (met or missed, above or below, the verdict), comes from the inputs.
"""

from __future__ import annotations

import math

import _published_fit as pf
import numpy as np

TARGET = {t.key: t for t in pf.TARGETS}
CONTACT_MS, CONTACT_TOL_MS = 380.0, 30.0  # section 4's "about 380 ms", met within 30 ms (the notebook's rule)

#: How the prose names each target, and the unit of its value.
NAMES = {
    "peak": ("the impact peak", "N"),
    "time": ("the time to the impact peak", "ms"),
    "hard_minus_soft": ("hard above soft", "N"),
    "mass": ("the body mass", "kg"),
    "v0_inc": ("the v0 increments", "N"),
    "m1_min": ("the smallest m1 increment", "N"),
    "m1_max": ("the largest m1 increment", "N"),
    "m2_inc": ("the m2 increments", "N"),
    "rlm_inc": ("the r_lm increments", "N"),
    "m3_inc": ("the small m3 effect", "N"),
    "m4_inc": ("the absent m4 effect", "N"),
    "rum_inc": ("the r_um effect", "N"),
    "f_350": ("still in contact at 350 ms", "N"),
    "f_380": ("off the ground at 380 ms", "N"),
}
HEADLINE = ("peak", "time")
CONTACT_KEYS = ("f_350", "f_380")
MASS_SWEEPS = ("m1_min", "m1_max", "m2_inc", "rlm_inc", "m3_inc", "m4_inc", "rum_inc")  # Fig. 3: the masses

#: What each free parameter is, and the words for more and for less of it.
ROLES = {
    "m1": ("lower rigid mass", "heavier", "lighter"),
    "m2": ("lower wobbling mass", "heavier", "lighter"),
    "m3": ("upper rigid mass", "heavier", "lighter"),
    "m4": ("upper wobbling mass", "heavier", "lighter"),
    "k1": ("leg spring k1", "stiffer", "softer"),
    "k2": ("lower wobbling-mass spring k2", "stiffer", "softer"),
    "k3": ("upper leg spring k3", "stiffer", "softer"),
    "k4": ("upper wobbling-mass spring k4", "stiffer", "softer"),
    "c1": ("leg damper c1", "stronger", "weaker"),
    "c2": ("lower wobbling-mass damper c2", "stronger", "weaker"),
    "c4": ("upper wobbling-mass damper c4", "stronger", "weaker"),
    "v0": ("touchdown", "faster", "slower"),
}


# --------------------------------------------------------------------------- words and numbers


def join(items) -> str:
    """'a', 'a and b', 'a, b and c'."""
    items = list(items)
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def span(lo: float, hi: float, fmt: str = "{:.0f}") -> str:
    """'302-754', or '302' where both ends read the same."""
    a, b = fmt.format(lo), fmt.format(hi)
    return a if a == b else f"{a}-{b}"


def capital(text: str) -> str:
    return text[:1].upper() + text[1:]


def _num(value: float, unit: str) -> str:
    if not np.isfinite(value):
        return "n/a"
    if unit == "N":
        return f"{value:.0f}" if abs(value) >= 20 else f"{value:.1f}"
    return f"{value:.1f}"


def sigmas(key: str, value: float) -> float:
    """How far a value misses its target, in sigmas (0 for a satisfied one-sided bound; inf if not finite)."""
    t = TARGET[key]
    if not np.isfinite(value):
        return math.inf
    r = (value - t.value) / t.sigma
    if t.kind == "at_least":
        r = min(r, 0.0)
    elif t.kind == "at_most":
        r = max(r, 0.0)
    return abs(r)


def said(key: str, value: float, numbers: bool = True) -> str:
    """A target as the prose names it, with the model's value beside the paper's: 'the m2 increments (26 vs 86 N)'."""
    name, unit = NAMES[key]
    if not numbers:
        return name
    t = TARGET[key]
    if t.kind == "equal":
        return f"{name} ({_num(value, unit)} vs {t.value:g} {unit})"
    return f"{name} ({'by ' if key == 'hard_minus_soft' else ''}{_num(value, unit)} {unit})"


def split(feats: dict, groups=None, skip=()) -> tuple[list[str], list[str]]:
    """(met, missed) target keys among those computed (finite), in the given groups (all if None)."""
    met, missed = [], []
    for t in pf.TARGETS:
        if t.key in skip or (groups is not None and t.group not in groups) or not np.isfinite(feats.get(t.key, np.nan)):
            continue
        (met if pf.met(t.key, feats[t.key]) else missed).append(t.key)
    return met, missed


def headline(feats: dict) -> str:
    """'910 N at 8.7 ms against 1353 N at 23 ms'."""
    p, t = TARGET["peak"], TARGET["time"]
    return f"{feats['peak']:.0f} N at {feats['time']:.1f} ms against {p.value:g} N at {t.value:g} ms"


def headline_sigmas(feats: dict) -> float:
    """Distance of (impact peak, its time) from the paper's, in sigmas."""
    return float(np.hypot(sigmas("peak", feats["peak"]), sigmas("time", feats["time"])))


def factor(values: dict, base: dict, name: str) -> float:
    return values[name] / base[name]


def largest_changes(values: dict, base: dict, n: int = 3, at_least: float = 1.1) -> list[str]:
    """The (up to) n parameters changed most (in log), largest first, leaving out those changed by less than a
    factor ``at_least`` (the largest one is always named)."""
    ranked = sorted(values, key=lambda k: -abs(math.log(factor(values, base, k))))
    return ranked[:1] + [
        k for k in ranked[1:n] if max(factor(values, base, k), 1 / factor(values, base, k)) >= at_least
    ]


def value_phrase(name: str, values: dict, base: dict, units: dict) -> str:
    """'m1 = 33.0 kg (x5.37)'."""
    v = values[name]
    shown = f"{v:.0f}" if abs(v) >= 1000 else f"{v:.3g}"
    return f"{name} = {shown} {units[name]} (x{factor(values, base, name):.2f})"


def describe(name: str, f: float) -> str:
    """'a 5.4 times heavier lower rigid mass', 'a 2.2 times slower touchdown'."""
    role, more, less = ROLES[name]
    return f"a {f:.2g} times {more} {role}" if f >= 1 else f"a {1 / f:.2g} times {less} {role}"


def spread(values: dict, base: dict) -> float:
    """The largest factor (or its inverse) by which any parameter moved."""
    return max(max(f, 1 / f) for f in (factor(values, base, k) for k in values))


def contact_ok(ms: float) -> bool:
    return bool(np.isfinite(ms) and abs(ms - CONTACT_MS) <= CONTACT_TOL_MS)


def contact_phrase(ms: float, window_ms: float) -> str:
    if not np.isfinite(ms):
        return f"does not leave the ground within {window_ms:.0f} ms"
    return f"leaves the ground after {ms:.0f} ms"


# --------------------------------------------------------------------------- published_figures.ipynb


def _fit(inputs: dict, groups) -> tuple[str, dict] | tuple[None, None]:
    """The fit of exactly these target groups: (its letter, its entry), or (None, None) if it was not run."""
    for label, f in inputs["fits"].items():
        if set(f["groups"]) == set(groups):
            return label.split(":")[0], f
    return None, None


def table1_paragraph(inputs: dict) -> str:
    feats, window = inputs["table1"], inputs["window_ms"]
    met, missed = split(feats)
    long_enough = window >= CONTACT_MS + CONTACT_TOL_MS
    out = f"**Table 1 as printed** meets {len(met)} of the {len(met) + len(missed)} targets" + (
        f": {join(said(k, feats[k], k not in HEADLINE) for k in met)}." if met else "."
    )
    misses = []
    head_missed = [k for k in HEADLINE if k in missed]
    if head_missed == list(HEADLINE):
        badly = " badly" if headline_sigmas(feats) > 10 else ""
        misses.append(f"the headline figure{badly} ({headline(feats)}, {headline_sigmas(feats):.0f} sigma away)")
    elif head_missed:
        misses.append(said(head_missed[0], feats[head_missed[0]]))
    misses += [said(k, feats[k]) for k in missed if k not in HEADLINE and not (long_enough and k == "f_380")]
    tail = []
    if misses:
        tail.append(f"It misses {join(misses)}")
    if long_enough:
        tail.append(f"it {contact_phrase(inputs['table1_contact_ms'], window)}")
    if tail:
        out += " " + capital(", and ".join(tail)) + "."
    return out


def scan_search(scan: dict) -> dict:
    """From the one-at-a-time scan {name: (factors, peaks, times)}: every point that meets the headline figure,
    the closest point per parameter (distance in sigmas), and the points whose time to the peak is met."""
    hits, closest, late = [], [], []
    for name, (fac, peak, tms) in scan.items():
        fac, peak, tms = (np.asarray(a, float) for a in (fac, peak, tms))
        dist = np.array([np.hypot(sigmas("peak", p), sigmas("time", t)) for p, t in zip(peak, tms)])
        for f, p, t in zip(fac, peak, tms):
            if pf.met("peak", p) and pf.met("time", t):
                hits.append((name, f, p, t))
            if pf.met("time", t):
                late.append((name, f, p, t))
        if np.isfinite(dist).any():
            k = int(np.argmin(dist))
            closest.append((dist[k], name, fac[k], peak[k], tms[k]))
    lo = min(float(np.min(s[0])) for s in scan.values())
    hi = max(float(np.max(s[0])) for s in scan.values())
    count = max(len(s[0]) for s in scan.values())
    return {"hits": hits, "closest": sorted(closest), "late": late, "range": (lo, hi), "count": count}


def typo_paragraph(inputs: dict) -> str:
    s = scan_search(inputs["scan"])
    base, units = inputs["table1_values"], inputs["units"]
    lo, hi = s["range"]
    head = f"{TARGET['peak'].value:g} N *at* {TARGET['time'].value:g} ms"
    if s["hits"]:
        out = (
            "**A single typo could do it.** "
            + capital(join(f"{n} x{f:.3g} gives {p:.0f} N at {t:.1f} ms" for n, f, p, t in s["hits"]))
            + f", within 2 sigma of {head}."
        )
    else:
        closest = [f"{n} x{f:.3g} ({p:.0f} N at {t:.1f} ms, {d:.1f} sigma away)" for d, n, f, p, t in s["closest"][:2]]
        out = (
            f"**Not a single typo.** No one value of Table 1, nor v0, scaled by any of {s['count']} factors from"
            f" {lo:.3g} to {hi:.3g}, brings the hard-shoe impact peak to {head} (both within 2 sigma): the closest are"
            f" {join(closest)}."
        )
    if s["late"]:
        names = sorted({n for n, *_ in s["late"]})
        where = []
        for n in names:
            fs = [f for m, f, *_ in s["late"] if m == n]
            peaks = [p for m, _, p, _ in s["late"] if m == n]
            where.append(
                f"{n} x{span(min(fs), max(fs), '{:.2g}')}"
                + (f" ({span(min(fs) * base[n], max(fs) * base[n], '{:.2g}')} {units[n]})" if n == "v0" else "")
                + f", with {'an impact peak of ' if not where else ''}{span(min(peaks), max(peaks))} N"
            )
        only = "only " if len(s["late"]) < sum(len(v[0]) for v in inputs["scan"].values()) else ""
        out += (
            f" A peak as late as {TARGET['time'].value:g} ms (within {2 * TARGET['time'].sigma:g} ms) appears {only}at"
            f" {', and at '.join(where)}."
        )
    else:
        out += (
            f" No scanned value brings the time to the impact peak within {2 * TARGET['time'].sigma:g} ms of"
            f" {TARGET['time'].value:g} ms."
        )
    return out


def fit_a_paragraph(inputs: dict) -> str:
    letter, fit = _fit(inputs, ("fig2a", "mass"))
    if fit is None:
        return ""
    base, units, feats, values = inputs["table1_values"], inputs["units"], fit["feats"], fit["values"]
    met, missed = split(feats, fit["groups"])
    big = largest_changes(values, base)
    if not missed:
        out = f"**Fig. 2a alone can be met** (fit {letter}, all {len(met)} targets), but only with "
    else:
        out = (
            f"**Fig. 2a alone is not met** (fit {letter} meets {len(met)} of its {len(met) + len(missed)} targets,"
            f" missing {join(said(k, feats[k]) for k in missed)}), even with "
        )
    out += (
        join(value_phrase(n, values, base, units) for n in big)
        + ": "
        + join(describe(n, factor(values, base, n)) for n in big)
        + "."
    )
    s_met, s_missed = split(feats, ("sweeps",))
    if s_missed:
        out += (
            f" That body contradicts the section-3 sweeps it was not fitted to: it misses {len(s_missed)} of their"
            f" {len(s_met) + len(s_missed)} targets, {join(said(k, feats[k]) for k in s_missed)}."
        )
    elif s_met:
        out += f" That body also meets all {len(s_met)} targets of the section-3 sweeps, which it was not fitted to."
    return out


def sweeps_paragraph(inputs: dict) -> str:
    letter, fit = _fit(inputs, ("fig2a", "mass", "sweeps"))
    loose = inputs.get("loose")
    if fit is None or loose is None:
        return ""
    base, units, feats = inputs["table1_values"], inputs["units"], fit["feats"]
    time_b, time_loose = pf.met("time", feats["time"]), pf.met("time", loose["feats"]["time"])
    when = f"{TARGET['time'].value:g} ms"
    if not time_b and not time_loose:
        out = f"**The {when} time to the impact peak cannot be met together with the sweeps.**"
    elif time_b:
        out = f"**The {when} time to the impact peak can be met together with the sweeps** (fit {letter})."
    else:
        out = f"**The {when} time to the impact peak can be met together with the sweeps only with a looser penalty.**"
    met, missed = split(feats, fit["groups"])
    big = [n for n in largest_changes(fit["values"], base, 4)]
    named = [k for k in met if k not in HEADLINE]
    out += (
        f" With the section-3 increments in the fit ({letter}), {join(said(k, feats[k], False) for k in named)}"
        f" {'is' if len(named) == 1 else 'are'} met with changes of at most a factor"
        f" {spread(fit['values'], base):.2g} ({', '.join(value_phrase(n, fit['values'], base, units) for n in big)})"
    )
    head_missed = [k for k in HEADLINE if k in missed]
    out += (
        f", but the impact peak is {headline(feats)}."
        if head_missed
        else f", the impact peak included ({headline(feats)})."
    )
    rest = [k for k in missed if k not in HEADLINE]
    if rest:
        out += f" {capital(join(said(k, feats[k]) for k in rest))} stay out of reach."
    lf, lv = loose["feats"], loose["values"]
    ratio = loose["tau"] / fit["tau"]
    further = (
        "much further"
        if spread(lv, base) > 2 * spread(fit["values"], base)
        else ("further" if spread(lv, base) > spread(fit["values"], base) else "no further")
    )
    out += (
        f" A {ratio:g} times looser penalty (tau = {loose['tau']:g}) lets the fit move {further} (at most a factor"
        f" {spread(lv, base):.2g}: {', '.join(f'{n} x{factor(lv, base, n):.2f}' for n in largest_changes(lv, base))})"
        f" and the impact peak {'still ' if not time_loose else ''}comes at {lf['time']:.1f} ms, "
    )
    if not time_loose:
        out += "so the conflict is between the targets, not with the penalty."
    else:
        out += f"within 2 sigma of {when}: it was the penalty that kept fit {letter} from it."
    v0 = {label.split(":")[0]: f["feats"]["v0_inc"] for label, f in inputs["fits"].items()}
    v0[f"{letter} with tau = {loose['tau']:g}"] = lf["v0_inc"]
    v0 = {k: v for k, v in v0.items() if np.isfinite(v)}
    target = TARGET["v0_inc"]
    lo, hi = min(v0.values()), max(v0.values())
    if all(v > target.value and not pf.met("v0_inc", v) for v in v0.values()):
        out += (
            f" The model's largest v0 increment is above {target.value:g} N in every fit, the looser one included"
            f" ({span(lo, hi)} N)."
        )
    else:
        ok = [k for k, v in v0.items() if pf.met("v0_inc", v)]
        fits_meet = f"fit {ok[0]} meets it" if len(ok) == 1 else f"fits {join(ok)} meet it"
        out += (
            f" The model's largest v0 increment is {span(lo, hi)} N over the fits against up to"
            f" {target.value:g} N" + (f"; {fits_meet}." if ok else "; no fit meets it.")
        )
    return out


def contact_paragraph(inputs: dict) -> str:
    d_letter, d = _fit(inputs, ("mass", "contact"))
    c_letter, c = _fit(inputs, ("fig2a", "mass", "sweeps", "contact"))
    if d is None or c is None:
        return ""
    base, window = inputs["table1_values"], inputs["window_ms"]
    fits = {label.split(":")[0]: f for label, f in inputs["fits"].items()}
    reached = [k for k, f in fits.items() if contact_ok(f["contact_ms"])]
    together = [k for k in reached if all(pf.met(h, fits[k]["feats"][h]) for h in HEADLINE)]
    when = f"{CONTACT_MS:g} ms"
    if together:
        out = f"**The {when} contact time can be reached together with the impact figures** (fit {join(together)})."
    elif reached:
        out = f"**The {when} contact time can be reached, but not together with the impact figures.**"
    else:
        out = f"**No fit reaches the {when} contact time.**"
    big = largest_changes(d["values"], base, 2)
    out += (
        f" The passive model {contact_phrase(d['contact_ms'], window)} with "
        f"{join(describe(n, factor(d['values'], base, n)) for n in big)} (fit {d_letter}: "
        f"{', '.join(value_phrase(n, d['values'], base, inputs['units']) for n in big)}), and then the impact peak"
        f" is {d['feats']['peak']:.0f} N at {d['feats']['time']:.1f} ms."
    )
    ct = c["contact_ms"]
    if not np.isfinite(ct):
        timing = f"does not leave the ground within {window:.0f} ms"
    elif contact_ok(ct):
        timing = f"leaves the ground at about the right time ({ct:.0f} ms)"
    else:
        timing = f"leaves the ground too {'early' if ct < CONTACT_MS else 'late'} ({ct:.0f} ms)"
    big = largest_changes(c["values"], base, 2)
    out += (
        f" The joint fit ({c_letter}) {timing}, and only with "
        f"{join(describe(n, factor(c['values'], base, n)) for n in big)}."
    )
    met, missed = split(c["feats"], c["groups"], skip=CONTACT_KEYS)
    if "time" in missed:
        out += f" Even then the impact peak comes at {c['feats']['time']:.1f} ms"
        rest = [k for k in missed if k != "time"]
        out += f", and it misses {join(said(k, c['feats'][k], False) for k in rest)}." if rest else "."
    elif missed:
        out += f" It misses {join(said(k, c['feats'][k]) for k in missed)}."
    else:
        out += f" It meets all {len(met)} other targets."
    if not together:
        out += (
            f' Section 4 calls the {when} "estimated"; with these parameters it does not look like a simulated'
            " number of this model."
        )
    return out


def reading_paragraph(inputs: dict) -> str:
    feats = inputs["table1"]
    c_letter, c = _fit(inputs, ("fig2a", "mass", "sweeps", "contact"))
    s = scan_search(inputs["scan"])
    out = "**What the identified parameters say.**"
    if all(np.isfinite(feats[k]) for k in MASS_SWEEPS):
        met = [k for k in MASS_SWEEPS if pf.met(k, feats[k])]
        miss = {k: sigmas(k, feats[k]) for k in MASS_SWEEPS if k not in met}
        head = {k: sigmas(k, feats[k]) for k in HEADLINE}
        out += f" Table 1 as printed meets {len(met)} of the {len(MASS_SWEEPS)} targets of the mass sweeps (Fig. 3)"
        if miss:
            out += (
                f" and misses the {'other' if len(miss) == 1 else 'others'} by"
                f" {span(min(miss.values()), max(miss.values()))} sigma"
                f" ({join(f'{NAMES[k][0]} {v:.0f}' for k, v in miss.items())})"
            )
        out += f"; it misses the impact peak by {head['peak']:.0f} sigma and its time by {head['time']:.0f} sigma."
        if min(head.values()) > max(miss.values(), default=0.0):
            out += (
                " The printed masses are closer to the mass sweeps than to the headline figure, which is the outlier."
            )
        else:
            out += " The headline figure is no worse a match for the printed masses than the mass sweeps are."
    spans = {}
    for name, (_, _, tms) in inputs["scan"].items():
        tms = np.asarray(tms, float)
        if name != "v0" and np.isfinite(tms).any():
            spans[name] = (float(np.nanmin(tms)), float(np.nanmax(tms)))
    if spans:
        top = sorted(spans, key=lambda n: -(spans[n][1] - spans[n][0]))[:2]
        out += (
            " Of the Table 1 values, "
            + join(top)
            + (" moves" if len(top) == 1 else " move")
            + " the time to the impact peak most in the scan of"
            " section 2 (" + join(f"{n} {spans[n][0]:.1f}-{spans[n][1]:.1f} ms" for n in top) + ");"
        )
    if inputs.get("contact_law"):
        laws = [
            f"{label}: " + (f"{pk:.0f} N at {at:.1f} ms" if np.isfinite(pk) else "no impact peak within 50 ms")
            for label, (pk, at) in inputs["contact_law"].items()
        ]
        out += " the contact law (Table 2, section 4) moves it too: " + "; ".join(laws) + "."
    elif spans:
        out = out[:-1] + "."
    if c is None:
        return out + (
            "\n\nQuick run: the sweeps and the joint fit were not run, so this run gives no verdict on"
            " whether a small change to Table 1 and v0 reproduces the reported figures together."
        )
    c_met, c_missed = split(c["feats"], c["groups"])
    c_all = not c_missed and contact_ok(c["contact_ms"])
    if not s["hits"] and not c_all:
        out += (
            "\n\nThe likeliest readings are:\n\n"
            "* the DADS contact element differed from Table 2 and the printed equation (not a Table 1 change), or\n"
            "* the reported figures came from a different simulation than the one Table 1 describes.\n\n"
            "Neither a single misprinted Table 1 value nor a different touchdown velocity explains them. "
            "**This is a negative result: no small change to Table 1 and v0 reproduces the reported figures"
            " together.**"
        )
    elif c_all:
        out += (
            f"\n\n**A change to Table 1 and v0 reproduces the reported figures together:** fit {c_letter} meets"
            f" all {len(c_met)} targets and leaves the ground after {c['contact_ms']:.0f} ms, with changes of at"
            f" most a factor {spread(c['values'], inputs['table1_values']):.2g}."
        )
    else:
        n, f, p, t = s["hits"][0]
        out += (
            f"\n\n**A single misprinted value reproduces the headline figure:** {n} x{f:.3g} gives {p:.0f} N at"
            f" {t:.1f} ms; the joint fit ({c_letter}) still misses {len(c_missed)} of its targets."
        )
    return out


CAVEATS = (
    "Caveats: the optima may be local. Each fit was started from Table 1 and from the earlier fits' optima, "
    "and the best was kept. The tolerances (sigma), the contact-time surrogate and the penalty scale are "
    "choices, stated above."
)


def figures_conclusions(inputs: dict) -> str:
    """The conclusions of published_figures.ipynb (markdown), from the numbers its cells computed."""
    title = (
        "## Conclusions (quick run, WOBBLEJAX_QUICK=1: Fig. 2a targets and fit A only, few iterations)"
        if inputs["quick"]
        else "## Conclusions (full run)"
    )
    parts = [
        title,
        table1_paragraph(inputs),
        typo_paragraph(inputs),
        fit_a_paragraph(inputs),
        sweeps_paragraph(inputs),
        contact_paragraph(inputs),
        reading_paragraph(inputs),
        CAVEATS,
    ]
    return "\n\n".join(p for p in parts if p)


# --------------------------------------------------------------------------- posterior.ipynb

MATCH_RATIO = (0.8, 1.25)  # "match": every NUTS width within these factors of the Laplace width, ...
MATCH_SHIFT = 0.25  # ... every NUTS interval end within this share of the Laplace width of the Laplace end, ...
MATCH_CORR = 0.05  # ... and each fit's most correlated pair within this, NUTS against Laplace
MATCH_TEST = (
    f"NUTS widths {MATCH_RATIO[0]:g}-{MATCH_RATIO[1]:g} times the Laplace ones, interval ends within"
    f" {MATCH_SHIFT:.0%} of the Laplace width of each other, the most correlated pair within {MATCH_CORR:g}"
)


def _overlap(a, b) -> float:
    inter = min(a[1], b[1]) - max(a[0], b[0])
    union = max(a[1], b[1]) - min(a[0], b[0])
    return max(inter, 0.0) / union if union > 0 else 1.0


def _shift(s) -> float:
    """How far the NUTS interval's ends lie from the Laplace interval's, at most, in Laplace widths."""
    (llo, lhi), (nlo, nhi) = s["laplace"], s["nuts"]
    return max(abs(nlo - llo), abs(nhi - lhi)) / (lhi - llo)


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def posterior_conclusions(inputs: dict) -> str:
    """The conclusions of posterior.ipynb (markdown): NUTS against Laplace, from the numbers its cells computed.

    ``inputs["fits"]``: {label: {"summary": {name: {"laplace": (lo, hi), "nuts": (lo, hi), "median", "ratio",
    "ess"}}, "truth": {name: value}, "units": {name: unit}, "pair": (a, b, laplace corr, nuts corr),
    "nuts_s", "steps", "divergent", "fit_s"}}."""
    fits, n_samples = inputs["fits"], inputs["n_samples"]
    rows = [(label, n, s) for label, f in fits.items() for n, s in f["summary"].items()]
    ratios = [s["ratio"] for *_, s in rows]
    overlaps = [_overlap(s["laplace"], s["nuts"]) for *_, s in rows]
    bad_width = [(lb, n, s) for lb, n, s in rows if not MATCH_RATIO[0] <= s["ratio"] <= MATCH_RATIO[1]]
    bad_shift = [(lb, n, s) for lb, n, s in rows if _shift(s) > MATCH_SHIFT]
    bad_corr = [lb for lb, f in fits.items() if abs(f["pair"][2] - f["pair"][3]) > MATCH_CORR]
    match = not (bad_width or bad_shift or bad_corr)
    if inputs["quick"]:
        title = (
            f"## Conclusions (quick run, WOBBLEJAX_QUICK=1: {n_samples} NUTS steps without adaptation, per fit;"
            " far too few for a posterior, so read the words below as a test of the code only)"
        )
    else:
        title = f"## Conclusions (full run: {n_samples} NUTS samples after {inputs['n_warm']} warm-up steps, per fit)"
    counted = {1: "one", 2: "both", 3: "three", 4: "four", 5: "five", 6: "six", 7: "seven", 8: "eight", 9: "nine"}
    n_all = counted.get(len(rows), str(len(rows)))
    if match:
        first = f"**For these fits the Laplace intervals match the posterior** (the test here: {MATCH_TEST})."
    else:
        fails = [f"the width of {n} ({lb} fit) is {s['ratio']:.2f} times the Laplace one" for lb, n, s in bad_width]
        fails += [f"an end of {n} ({lb} fit) moved by {_shift(s):.0%} of the Laplace width" for lb, n, s in bad_shift]
        fails += [f"the most correlated pair of the {lb} fit differs by more than {MATCH_CORR:g}" for lb in bad_corr]
        first = (
            f"**For these fits the Laplace intervals do not match the posterior everywhere** (the test here:"
            f" {MATCH_TEST}): {join(fails)}."
        )
    dev = math.ceil(round(100 * max(abs(r - 1) for r in ratios), 6))  # in %, rounded up
    first += (
        f" For {'all ' if len(rows) > 2 else ''}{n_all} parameters the NUTS 95% interval is within {dev}% of the"
        f" Laplace width (ratios {min(ratios):.2f}-{max(ratios):.2f}) and overlaps it"
        + (" almost entirely (by" if min(overlaps) >= 0.9 else " by")
        + f" at least {math.floor(100 * min(overlaps))}% of their joint extent"
        + (")." if min(overlaps) >= 0.9 else ".")
    )
    pairs = "; ".join(
        f"{label} {a}-{b} {lap:+.3f} / {nuts:+.3f}"
        for label, (a, b, lap, nuts) in ((label, f["pair"]) for label, f in fits.items())
    )
    first += (
        f" The posterior correlations {'differ' if bad_corr else 'match'}{' too' if match else ''} (most correlated"
        f" pair, Laplace / NUTS: {pairs})."
    )
    div = sum(f["divergent"] for f in fits.values())
    ess = [s["ess"] for *_, s in rows]
    first += (
        f" There {'were no divergences' if div == 0 else f'were {div} divergent transitions'}, and the"
        f" effective sample sizes were {min(ess):.0f}-{max(ess):.0f} of {n_samples}."
    )
    # The largest difference: the interval whose ends moved most, in Laplace widths.
    label, n, s = max(rows, key=lambda r: _shift(r[2]))
    (llo, lhi), (nlo, nhi) = s["laplace"], s["nuts"]
    wide = {(lb, m): ss["laplace"][1] / ss["laplace"][0] for lb, m, ss in rows if ss["laplace"][0] > 0}
    loosest = max(wide, key=wide.get) if wide else None
    d_lo, d_hi = 100 * (nlo / llo - 1), 100 * (nhi / lhi - 1)
    if d_lo < 0 and d_hi < 0:
        where = f"sits {span(min(-d_lo, -d_hi), max(-d_lo, -d_hi))}% below"
    elif d_lo > 0 and d_hi > 0:
        where = f"sits {span(min(d_lo, d_hi), max(d_lo, d_hi))}% above"
    else:
        where = "is wider than" if d_lo < 0 else "is narrower than"
    tail = ""
    if nlo > 0 and s["median"] > nlo:
        lower, upper = math.log(s["median"] / nlo), math.log(nhi / s["median"])
        if lower > 1.1 * upper:
            tail = f" has a longer lower tail (in log, {lower / upper:.2f} times the upper one around its median), so"
        elif upper > 1.1 * lower:
            tail = f" has a longer upper tail (in log, {upper / lower:.2f} times the lower one around its median), so"
    what = f"{n} of the {label} fit"
    if (label, n) == loosest:
        what += f" (the loosest, a factor {wide[loosest]:.1f} wide)"
    unit = fits[label]["units"].get(n, "")
    first += (
        f" The largest difference: {what}{tail or ':'} its NUTS interval [{_fmt(nlo)}, {_fmt(nhi)}] {unit}"
        f" {where} the Laplace one [{_fmt(llo)}, {_fmt(lhi)}] (its ends moved by up to {_shift(s):.0%} of the"
        " Laplace width)."
    )
    # Coverage of the truth: inside both intervals? near an edge?
    missed, edges = [], []
    for label, n, s in rows:
        truth = fits[label]["truth"][n]
        near = []
        for kind, name in (("laplace", "Laplace"), ("nuts", "NUTS")):
            lo, hi = s[kind]
            pos = (truth - lo) / (hi - lo) if hi > lo else 0.5
            if pos < 0 or pos > 1:
                below = pos < 0
                missed.append(
                    f"the {name} interval of {n} ({label} fit) misses it by {abs(pos if below else pos - 1):.1%} of"
                    f" its width ({'lower' if below else 'upper'} end {lo if below else hi:.6g}, truth {truth:.6g})"
                )
            elif pos < 0.1 or pos > 0.9:
                near.append((name, "lower" if pos < 0.5 else "upper"))
        if near:
            sides = {side for _, side in near}
            edges.append(
                f"{n} of the {label} fit sits near the {join(sorted(sides))} edge of the"
                f" {join(name for name, _ in near)} interval{'s' if len(near) > 1 else ''}"
            )
    if not missed:
        second = f"**Both cover the truth** for every parameter of {'both fits' if len(fits) == 2 else 'every fit'}" + (
            f" ({join(edges)})." if edges else "."
        )
    else:
        covered = len(rows) * 2 - len(missed)
        second = (
            f"**Not every interval covers the truth:** {covered} of the {2 * len(rows)} intervals do; "
            + "; ".join(missed)
            + (f"; {join(edges)}." if edges else ".")
        )
    # Cost.
    slow = max(fits, key=lambda k: fits[k]["nuts_s"])
    why = {}
    for label, f in fits.items():
        a, b, lap, _ = f["pair"]
        why[label] = f"{f['nuts_s']:.0f} s for the {label} fit ({f['steps']:.1f} leapfrog steps per sample"
        if label == slow and abs(lap) > 0.99 and len(fits) > 1:
            why[label] += f"; {a} and {b} are nearly collinear, correlation {lap:+.3f}"
        why[label] += ")"
    took = join(f"the {label} fit took {f['fit_s']:.1f} s" for label, f in fits.items())
    third = (
        "**Cost.** The Laplace intervals come with a fit, from its Jacobian at the optimum, at no extra solve"
        f" ({took}, compilation, if any, included). NUTS took {join(why[label] for label in fits)}, each leapfrog"
        " step one solve of the model with gradients."
    )
    third += (
        " For well-determined fits like these the Laplace intervals are enough."
        if match
        else " Here the Laplace intervals alone would not be enough."
    )
    third += (
        " NUTS pays off where a fit reports a parameter as poorly determined (e.g. m4 and c4 over the first"
        " 30 ms, which `fit_body` reports as poorly determined: `tests/test_identify.py`). That case is not"
        " sampled here: with a flat prior on log m4 its posterior is improper, so it needs a proper prior first."
    )
    return "\n\n".join([title, f"* {first}", f"* {second}", f"* {third}"])
