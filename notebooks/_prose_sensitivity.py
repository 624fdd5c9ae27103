"""The readings of local_sensitivity.ipynb and sobol.ipynb, composed from their numbers.

Plain functions of plain numbers, dicts and arrays (no simulation), so that tests can feed them other
numbers and see the words change. Paper values (Liu & Nigg 2000, section 3 / Fig. 3) are the
specification and enter as defaults; every statement about the model comes from the arguments.
"""

from __future__ import annotations

import math

import numpy as np

from wobblejax._reproduce import _compare  # 'lower' / 'much lower' (beyond a factor 1.5): the report's rule

LOWER_MASSES, UPPER_MASSES = ("m1", "m2"), ("m3", "m4")
MASS_NAMES = {"m1": "lower rigid mass", "m2": "lower wobbling mass", "m3": "upper rigid mass",
              "m4": "upper wobbling mass"}  # fmt: skip
#: Inputs by the part of the model they belong to (section 2: k1, c1 couple m1-m3, k2, c2 m1-m2, k3 m2-m3,
#: k4, k5, c4 m3-m4).
GROUPS = {
    "the touchdown velocity": ("v0",),
    "the shoe's contact law": ("a", "b", "c", "d", "e"),
    "the lower body": ("m1", "m2", "k2", "c2"),
    "the couplings of lower and upper body": ("k1", "c1", "k3"),
    "the upper body": ("m3", "m4", "k4", "k5", "c4"),
}
UPPER_BODY = GROUPS["the upper body"]


def _num(x: float) -> str:
    """Two decimals from 0.1 up, two significant digits below (0.033, 0.0066)."""
    return f"{x:.2f}" if abs(x) >= 0.1 else f"{x:.2g}"


def _span(lo: float, hi: float) -> str:
    """'2-19', or '-7 to 9' where the range starts below 0 (whole numbers)."""
    return f"{lo:.0f}-{hi:.0f}" if round(lo) >= 0 else f"{lo:.0f} to {hi:.0f}"


def _join(words: list[str]) -> str:
    words = list(words)
    if len(words) <= 1:
        return "".join(words)
    return ", ".join(words[:-1]) + " and " + words[-1]


def _per_shoe(values: dict[str, float]) -> str:
    """'0.51 hard, 0.47 soft'."""
    return ", ".join(f"{_num(v)} {shoe}" for shoe, v in values.items())


def _ranked(row: dict[str, float], names=None) -> list[str]:
    """Parameters of ``row`` (or ``names``) by decreasing |value|."""
    return sorted(names or row, key=lambda p: -abs(row[p]))


def _groups(params: list[str]) -> str:
    """'the shoe's contact law (b, d, a), the touchdown velocity v0 and the lower body (m1)', in the order
    of ``params``."""
    order = []
    for p in params:
        group = next(g for g, members in GROUPS.items() if p in members)
        if group not in order:
            order.append(group)
    parts = []
    for g in order:
        members = [p for p in params if p in GROUPS[g]]
        parts.append(f"{g} {members[0]}" if GROUPS[g] == ("v0",) else f"{g} ({', '.join(members)})")
    return _join(parts)


# ------------------------------------------------------------------------------- local sensitivity


def chart_reading(elasticities: dict, parameters: dict, impact_peaks: dict, *, area: float = 2.0,
                  matters: float = 0.1, negligible: float = 0.01) -> str:  # fmt: skip
    """The reading of the elasticity chart of local_sensitivity.ipynb (markdown).

    Args:
        elasticities: {shoe: {"impact_peak": {parameter: d ln F / d ln p}, "active_peak": {...}}}.
        parameters: {shoe: {parameter: value}} where they were taken (shoe a-e needed).
        impact_peaks: {shoe: impact peak (N)}.
        area: the contact-area factor A_c of the running model (section 2).
        matters: |elasticity| from which an input is listed as governing a peak.
        negligible: |elasticity| below which an input barely matters.
    """
    shoes = list(elasticities)
    imp = {s: elasticities[s]["impact_peak"] for s in shoes}
    act = {s: elasticities[s]["active_peak"] for s in shoes}
    text = [f"Reading the chart (an input is listed where |elasticity| >= {matters}, i.e. {matters:g}% per 1%; "
            f"it barely matters below {negligible}):", ""]  # fmt: skip

    # The impact peak: its leading inputs, the masses' order, the upper-body masses against the threshold.
    lead = {s: [p for p in _ranked(imp[s]) if abs(imp[s][p]) >= matters] for s in shoes}
    same = all(lead[s] == lead[shoes[0]] for s in shoes)
    listing = (", ".join(lead[shoes[0]]) + " (both shoes)" if same
               else "; ".join(f"{', '.join(lead[s])} ({s} shoe)" for s in shoes))  # fmt: skip
    everyone = [p for p in _ranked({p: max(abs(imp[s][p]) for s in shoes) for p in imp[shoes[0]]})
                if any(p in lead[s] for s in shoes)]  # fmt: skip
    masses = {s: _ranked(imp[s], LOWER_MASSES + UPPER_MASSES) for s in shoes}
    first, second = masses[shoes[0]][:2]
    same_order = all(masses[s][:2] == [first, second] for s in shoes)
    ratio = max(abs(imp[s][second]) / abs(imp[s][first]) if imp[s][first] else math.inf for s in shoes)
    less = "much less" if ratio < 1 / 3 else "less"
    if same_order:
        order = (f"Of the masses, {first} comes first ({_per_shoe({s: imp[s][first] for s in shoes})}) and "
                 f"{second} {less} ({_per_shoe({s: imp[s][second] for s in shoes})})")  # fmt: skip
    else:
        order = (
            "The order of the masses depends on the shoe ("
            + "; ".join(f"{', '.join(masses[s])} {s}" for s in shoes)
            + ")"
        )
    upper = max(abs(imp[s][p]) for s in shoes for p in UPPER_MASSES)
    upper_words = (f"while the upper-body masses m3 and m4 barely matter (elasticities below {negligible}: "
                   f"at most {_num(upper)})" if upper < negligible else
                   f"and the upper-body masses m3 and m4 matter too (elasticity up to {_num(upper)}, not below "
                   f"{negligible})")  # fmt: skip
    text.append(
        f"The **impact peak** is governed, by decreasing |elasticity|, by {listing}: {_groups(everyone)}. "
        f"{order}, {upper_words}."
    )

    # The active peak: its two leading inputs; 'the reverse' when its leading mass is an upper-body one and the
    # impact peak's a lower-body one.
    top2 = {s: _ranked(act[s])[:2] for s in shoes}
    act_mass = {s: _ranked(act[s], LOWER_MASSES + UPPER_MASSES)[0] for s in shoes}
    imp_mass = {s: masses[s][0] for s in shoes}
    reverse = all(act_mass[s] in UPPER_MASSES and imp_mass[s] in LOWER_MASSES for s in shoes)
    dominated = all(set(top2[s]) == set(UPPER_MASSES) for s in shoes)
    rest = {s: [p for p in _ranked(act[s])[2:] if abs(act[s][p]) >= matters] for s in shoes}
    if dominated:
        lead_active = " and ".join(f"the {MASS_NAMES[p]} {p} ({_per_shoe({s: act[s][p] for s in shoes})})"
                                   for p in _ranked(act[shoes[0]], UPPER_MASSES))  # fmt: skip
        active = f"it is dominated by {lead_active}, its two largest elasticities"
    else:
        active = "its two largest elasticities are " + "; ".join(
            f"{' and '.join(f'{p} ({_num(act[s][p])})' for p in top2[s])} ({s} shoe)" for s in shoes
        )
    after = "; ".join(f"{_join(rest[s])} ({s} shoe)" for s in shoes if rest[s])
    text.append("")
    text.append(f"The **active peak** is {'the reverse' if reverse else 'not the reverse'}: {active}"
                + (f", followed by {after}." if after else "."))  # fmt: skip

    # The paper's Fig. 3 split, as the inequalities it states.
    failed = [f"a lower-body mass lowers the {s}-shoe impact peak" for s in shoes
              if not all(imp[s][p] > 0 for p in LOWER_MASSES)]  # fmt: skip
    if upper >= negligible:
        failed.append("the upper-body masses change the impact peak")
    failed += [f"an upper-body mass lowers the {s}-shoe active peak" for s in shoes
               if not all(act[s][p] > 0 for p in UPPER_MASSES)]  # fmt: skip
    if not reverse:
        failed.append("the leading masses of the two peaks are not lower and upper body")
    fig3 = ("(a-c: lower-body masses raise the impact peak; d-f: upper-body masses raise the active peak and leave "
            "the impact peak almost unchanged)")  # fmt: skip
    text.append("")
    if not failed:
        text.append(f"This is the split of the paper's Fig. 3 {fig3}, here as one number per parameter.")
    else:
        text.append(f"This is not the split of the paper's Fig. 3 {fig3}: {'; '.join(failed)}.")

    # The exponent b: its sign, and the deformation scale that makes it negative.
    b_el = {s: imp[s]["b"] for s in shoes}
    x = {s: (impact_peaks[s] / (area * parameters[s]["a"])) ** (1 / parameters[s]["b"]) for s in shoes}
    largest = all(_ranked(imp[s])[0] == "b" for s in shoes)
    sign = "negative" if all(v < 0 for v in b_el.values()) else "not negative for every shoe"
    b_text = (f"The elasticity of the exponent b ({_per_shoe(b_el)}) is {sign}"
              + (", and the largest of the impact peak in magnitude" if largest else "") + ". ")  # fmt: skip
    if all(v < 0 for v in b_el.values()) and all(v < 1.0 for v in x.values()):
        b_text += ("Its size is partly a matter of units: `a` is in N/m^b, and the elastic term alone would carry "
                   "the impact peak at a deformation (F / (A_c a))^(1/b) of "
                   + ", ".join(f"{1e3 * x[s]:.1f} mm ({s})" for s in shoes)
                   + ", below 1 m, so raising b at fixed a lowers `a x^b` (a softer shoe, a lower peak).")  # fmt: skip
    else:
        b_text += ("The deformation scale (F / (A_c a))^(1/b) is " + ", ".join(f"{x[s]:.3g} m ({s})" for s in shoes)
                   + ".")  # fmt: skip
    if len(shoes) == 2:
        s0, s1 = shoes
        changed = []
        for p in ("a", "b", "c", "d", "e"):
            v0, v1 = parameters[s0][p], parameters[s1][p]
            if v0 != v1:
                size = "slightly " if abs(v1 / v0 - 1) < 0.05 else ""
                changed.append(f"a {size}{'larger' if v1 > v0 else 'smaller'} {p} ({v0:g} -> {v1:g})")
        b_text += (f" The {s1} shoe of Table 2 differs from the {s0} one only by " + _join(changed) + "."
                   if changed else f" The {s1} and {s0} shoes have the same contact parameters.")  # fmt: skip
    text.append("")
    text.append(b_text)
    return "\n".join(text)


def two_kg_steps(values: np.ndarray, peak: np.ndarray, grad: np.ndarray, step_kg: float = 2.0):
    """(increments, integrals): the impact peak's increments over each ``step_kg`` of a uniform sweep and the
    composite Simpson integral of its gradient over the same steps (the check of the notebook's sweep cell)."""
    values, peak, grad = (np.asarray(a, float) for a in (values, peak, grad))
    h = values[1] - values[0]
    per = int(round(step_kg / h))
    simpson = lambda g: h / 3 * (g[0] + g[-1] + 4 * g[1:-1:2].sum() + 2 * g[2:-1:2].sum())
    increments = peak[per::per] - peak[:-per:per]
    integrals = np.array([simpson(grad[i : i + per + 1]) for i in range(0, len(values) - 1, per)])
    return increments, integrals


def _against_band(lo: float, hi: float, band: tuple[float, float], close: float) -> str:
    """Where [lo, hi] lies against the paper's band: 'inside', 'overlapping', 'close to', 'above', 'below'."""
    b_lo, b_hi = band
    if lo >= b_lo and hi <= b_hi:
        return "inside"
    if lo <= b_hi and hi >= b_lo:
        return "overlapping"
    gap = b_lo - hi if hi < b_lo else lo - b_hi
    if gap <= close * b_hi:
        return f"close to (within {close:.0%} of)"
    return "below" if hi < b_lo else "above"


def fig3_reading(sweeps: dict, impact_peak: float, impact_time: float, *, m1_band=(161.0, 172.0), m2_max=86.0,
                 paper_peak=1353.0, paper_time=0.023, close=0.10, trend=0.05, agree=1e-3) -> str:  # fmt: skip
    """The comparison of the mass sweeps with the paper's Fig. 3a, 3b (markdown).

    Args:
        sweeps: {"m1": {"values", "peak", "d_m1", "d_m2"}, "m2": {...}}: the sweep (kg), the impact peak (N)
            and its derivatives (N/kg) along it (hard shoe).
        impact_peak, impact_time: the model's hard-shoe impact peak at Table 1 (N, s).
        m1_band: the paper's impact-peak increments per 2 kg of m1 (N, Fig. 3a); m2_max: its largest per
            2 kg of m2 (N, Fig. 3b); paper_peak, paper_time: its impact peak at Table 1 (N, s).
        close: a gradient range outside the paper's band but within this fraction of it is "close to" it; an
            impact peak or time further than this fraction from the paper's is a disagreement.
        trend: relative change from the light to the heavy end below which the gradient "stays".
        agree: largest relative difference between the integrated gradient and the increments for which the
            derivatives "match" the model's increments (Simpson's error grows as the grid step^4: pass the
            tolerance of the notebook's check for its grid).
    """
    band = (m1_band[0] / 2, m1_band[1] / 2)
    s1, s2 = sweeps["m1"], sweeps["m2"]
    v1, g1 = np.asarray(s1["values"], float), np.asarray(s1["d_m1"], float)
    light = g1[v1 <= v1[0] + 2.0 + 1e-9]  # the first 2 kg of the sweep
    where = _against_band(light.min(), light.max(), band, close)
    inc1, int1 = two_kg_steps(v1, s1["peak"], g1)
    inc2, int2 = two_kg_steps(s2["values"], s2["peak"], s2["d_m2"])
    h = v1[1] - v1[0]

    change = g1[-1] / light.mean() - 1
    moves = "falls" if change < -trend else "rises" if change > trend else "stays near"
    steps = inc1[-1] / inc1[0] - 1
    shrink = "shrink" if steps < -trend else "grow" if steps > trend else "stay about equal"
    in_band = all(m1_band[0] <= i <= m1_band[1] for i in inc1)
    m1_text = (f"Along the m1 sweep the gradient is {_span(light.min(), light.max())} N/kg over its first 2 kg "
               f"({v1[0]:g}-{v1[0] + 2:g} kg), {where} the paper's {band[0]:g}-{band[1]:g} N/kg "
               f"({m1_band[0]:g}-{m1_band[1]:g} N per 2 kg), {'and' if moves == 'stays near' else 'but'} it "
               f"{moves} {'' if moves == 'stays near' else 'to '}{g1[-1]:.0f} N/kg at {v1[-1]:g} kg, "
               f"so the 2 kg increments {shrink} "
               f"({inc1[0]:.0f} -> {inc1[-1]:.0f} N) "
               + ("as the paper's, which stay at" if in_band else "where the paper's stay at")
               + f" {m1_band[0]:g}-{m1_band[1]:g} N.")  # fmt: skip

    g2 = np.asarray(s2["d_m2"], float)
    sign = ("positive everywhere (the paper's direction)" if g2.min() > 0 else
            "negative everywhere (against the paper's direction)" if g2.max() < 0 else
            "of both signs (the paper's is positive)")  # fmt: skip
    size = _compare(float(inc2.max()), m2_max, "larger", "smaller")
    but = "but" if g2.min() > 0 and "smaller" in size else "and"
    m2_text = (
        f"Along the m2 sweep the gradient is {sign}, {but} {size}: {_span(g2.min(), g2.max())} N/kg, i.e. "
        f'{_span(inc2.min(), inc2.max())} N per 2 kg against the paper\'s "up to {m2_max:g} N".'
    )

    rel = max(np.max(np.abs(int1 / inc1 - 1)), np.max(np.abs(int2 / inc2 - 1)))
    peak_words = (f"{_compare(impact_peak, paper_peak, 'higher', 'lower')} and "
                  f"{_compare(1e3 * impact_time, 1e3 * paper_time, 'later', 'earlier')}")  # fmt: skip
    differs = (not in_band or "much" in size or g2.min() <= 0 or abs(impact_peak / paper_peak - 1) > close
               or abs(impact_time / paper_time - 1) > close)  # fmt: skip
    model = (f"Both come with this simulator's impact peak at Table 1 ({impact_peak:.0f} N at "
             f"{1e3 * impact_time:.1f} ms, hard shoe), {peak_words} than the paper's {paper_peak:g} N at "
             f"~{1e3 * paper_time:g} ms")  # fmt: skip
    check = (f"largest relative difference {rel:.1e}, {'within' if rel <= agree else 'beyond'} the tolerance "
             f"{agree:g}; Simpson's rule on the {h:g} kg grid")  # fmt: skip
    if rel <= agree:
        derivs = (f"the disagreement with the paper is in the forward model, not in its derivatives, which match the "
                  f"model's own increments above ({check})" if differs else
                  f"the model's derivatives match its own increments above ({check})")  # fmt: skip
    else:
        derivs = (f"the derivatives do not match the model's own increments above ({check}), so they cannot decide "
                  "where the disagreement lies")  # fmt: skip
    return f"**Against Fig. 3.** {m1_text} {m2_text} {model}: {derivs}."


# ------------------------------------------------------------------------------------------ Sobol


def _tiers(st: dict[str, float], leading: float, small: float, measurable: float):
    """(leading: ST >= leading, minor: leading > ST >= small, tiny: small > ST >= measurable), each by decreasing
    ST, and the not measurable ones (ST < measurable) in the order of ``st``."""
    ranked = sorted(st, key=lambda p: -st[p])
    return (
        [p for p in ranked if st[p] >= leading],
        [p for p in ranked if small <= st[p] < leading],
        [p for p in ranked if measurable <= st[p] < small],
        [p for p in st if st[p] < measurable],
    )


SHOE_NAMES = {"a": "elastic coefficient", "b": "elastic exponent", "c": "damping coefficient",
              "d": "damping's deformation exponent", "e": "damping's velocity exponent"}  # fmt: skip


def _share(x: float) -> str:
    """A share of variance to two decimals, without '-0.00'."""
    return "0.00" if abs(x) < 0.005 else f"{x:.2f}"


def _label(p: str) -> str:
    if p == "v0":
        return "the touchdown velocity v0"
    if p in MASS_NAMES:
        return f"the {MASS_NAMES[p]} {p}"
    return f"the shoe's {SHOE_NAMES[p]} {p}" if p in SHOE_NAMES else f"the body's {p}"


def sobol_reading(S1: dict, ST: dict, n_base: int, n_evaluations: int, ranges: dict, *, n_dropped: int = 0,
                  leading=0.05, small=0.01, measurable=0.0005, additive=0.05) -> str:  # fmt: skip
    """The reading of the Sobol indices of sobol.ipynb (markdown).

    Args:
        S1, ST: {metric: {parameter: index}} for "impact_peak" and "active_peak".
        n_base, n_evaluations: the base sample size N and the number of simulations they come from.
        ranges: {parameter: (low, high, ...)} sampled.
        n_dropped: base-sample blocks left out of the estimators (a member without a peak).
        leading, small, measurable: ST thresholds of a leading input, a small one (below: "< small each")
            and a measurable one (the default 0.0005 is 0.000 at the three decimals of the notebook's table).
        additive: the peaks are "close to additive" when the S1 sum to 1 within this.
    """
    dropped = f", {n_dropped} of {n_base} blocks dropped for a missing peak" if n_dropped else ""
    text = [f"**Reading the indices** (N = {n_base}, {n_evaluations} simulations{dropped}; an input is listed with its "
            f"total index ST where ST >= {leading}, grouped at {small}-{leading} and below {small}, and counted as "
            f"nothing measurable below {measurable}):", ""]  # fmt: skip
    for m, name in (("impact_peak", "impact"), ("active_peak", "active")):
        lead, minor, tiny, none = _tiers(ST[m], leading, small, measurable)
        words = _join([f"{_label(p)} ({_share(ST[m][p])})" for p in lead]) or f"no single input (all ST < {leading})"
        if minor:
            verb = "contributes" if len(minor) == 1 else "contribute"
            each = "" if len(minor) == 1 else " each"
            words += f"; {_join(minor)} {verb} {small}-{leading}{each} ({', '.join(_num(ST[m][p]) for p in minor)})"
        if tiny:
            words += f"; {_join(tiny)} " + (
                f"contributes < {small}" if len(tiny) == 1 else f"contribute < {small} each"
            )
        if none:
            words += f"; {_join(none)} nothing measurable"
        upper = sum(S1[m][p] for p in UPPER_BODY)
        text.append(f"- The {name} peak's variance comes from {words}. The upper body ({', '.join(UPPER_BODY)}) "
                    f"explains {_share(upper)} of it alone (sum of S1).")  # fmt: skip

    sums = {m: sum(S1[m].values()) for m in ("impact_peak", "active_peak")}
    gap = max(ST[m][p] - S1[m][p] for m in sums for p in ST[m])
    worst = max(((m, p) for m in sums for p in ST[m]), key=lambda mp: ST[mp[0]][mp[1]] - S1[mp[0]][mp[1]])
    if all(abs(s - 1) <= additive for s in sums.values()):
        add = (f"S1 ~ ST (largest ST - S1: {gap:.2f}, {worst[1]} for the {worst[0].split('_')[0]} peak) and the S1 sum "
               f"to {sums['impact_peak']:.2f} (impact) and {sums['active_peak']:.2f} (active), within {additive} of 1: "
               "the peaks are close to additive in the inputs over these ranges.")  # fmt: skip
    else:
        off = [m.split("_")[0] for m in sums if abs(sums[m] - 1) > additive]
        why = [f"a sum above 1 ({m}) is sampling error of this N" if sums[m + "_peak"] > 1 else
               f"interactions (or the sampling error of this N) carry {1 - sums[m + '_peak']:.2f} of the {m} peak's "
               "variance" for m in off]  # fmt: skip
        add = (f"The S1 sum to {sums['impact_peak']:.2f} (impact) and {sums['active_peak']:.2f} (active), not within "
               f"{additive} of 1 for {_join([f'the {m} peak' for m in off])}: {'; '.join(why)} "
               f"(largest ST - S1: {gap:.2f}).")  # fmt: skip

    mass = {m: max(LOWER_MASSES + UPPER_MASSES, key=lambda p: ST[m][p]) for m in sums}
    upper_impact = max(ST["impact_peak"][p] for p in UPPER_MASSES)
    holds = mass["impact_peak"] in LOWER_MASSES and mass["active_peak"] in UPPER_MASSES and upper_impact < small
    statement = "(lower-body masses set the impact peak, upper-body masses the active peak)"
    if holds:
        fig3 = f"This is the paper's Fig. 3 statement {statement} over a population rather than one body."
    else:
        fig3 = (f"This is not the paper's Fig. 3 statement {statement}: the leading mass is {mass['impact_peak']} "
                f"for the impact peak and {mass['active_peak']} for the active peak, and m3, m4 reach ST = "
                f"{upper_impact:.2f} for the impact peak.")  # fmt: skip

    b_lo, b_hi = ranges["b"][:2]
    d_lo, d_hi = ranges["d"][:2]
    caveat = (f"The indices are properties of the ranges: v0 ({ranges['v0'][0]:g}-{ranges['v0'][1]:g} m/s) and the "
              "masses are drawn from the paper's sweeps, while the shoe exponents span only Table 2's hard-soft "
              "difference "
              f"(b {b_lo:g}-{b_hi:g}, d {d_lo:g}-{d_hi:g}), so b's share (ST = {ST['impact_peak']['b']:.2f} of the "
              "impact peak) would grow with a wider (e.g. measured) range of shoes.")  # fmt: skip
    text += ["", f"{add} {fig3} {caveat}"]
    return "\n".join(text)
