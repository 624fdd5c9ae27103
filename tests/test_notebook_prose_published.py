"""The conclusions of published_figures.ipynb and posterior.ipynb are computed from their numbers: other numbers,
other words (notebooks/_prose_published.py, fed plain numbers here; no simulation)."""

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "notebooks"))

import _prose_published as prose  # noqa: E402
import _published_fit as pf  # noqa: E402

T = {t.key: t for t in pf.TARGETS}
A, B, C, D = ("fig2a", "mass"), ("fig2a", "mass", "sweeps"), ("fig2a", "mass", "sweeps", "contact"), ("mass", "contact")


def feats(missed=()):
    """Every target met (the paper's value), except those in ``missed`` (10 sigma off, on the failing side)."""
    out = {}
    for t in pf.TARGETS:
        off = 10 * t.sigma if t.key in missed else 0.0
        out[t.key] = t.value - off if t.kind == "at_least" else t.value + off
    return out


def values(**factors):
    return {n: pf.TABLE1[n] * factors.get(n, 1.0) for n in pf.FREE}


def fit(groups, missed=(), contact_ms=math.nan, tau=0.5, **factors):
    return {"groups": groups, "values": values(**factors), "feats": feats(missed), "tau": tau, "contact_ms": contact_ms}


def figures_inputs():
    """A negative result: Table 1 misses the headline figure, no scanned value reaches it, fit C misses the time."""
    fac = np.geomspace(0.1, 10, 5)
    return {
        "quick": False,
        "table1": feats(("peak", "time", "m2_inc", "f_380")),
        "table1_values": dict(pf.TABLE1),
        "units": {n: "u" for n in pf.FREE},
        "window_ms": 600.0,
        "table1_contact_ms": math.nan,
        "scan": {
            "m1": (fac, np.array([900.0, 1000, 1100, 1380, 1500]), np.array([7.0, 8, 9, 11, 12])),
            "v0": (fac, np.array([300.0, 600, 900, 1300, 2000]), np.array([23.0, 15, 9, 7, 5])),
        },
        "fits": {
            "A: Fig. 2a": fit(A, ("m1_min", "m1_max"), m1=5.0, v0=0.5),
            "B: Fig. 2a + sweeps": fit(B, ("time", "v0_inc"), c1=2.5),
            "C: everything": fit(C, ("time", "m2_inc"), contact_ms=320.0, k2=40.0),
            "D: contact time only": fit(D, ("peak", "time"), contact_ms=383.0, v0=3.0),
        },
        "loose": fit(B, ("time", "v0_inc"), tau=2.0, k2=15.0),
        "contact_law": {"as printed": (910.0, 8.7), "a / 10": (math.nan, math.nan)},
    }


def test_table1_count_and_met_flip():
    inputs = figures_inputs()
    text = prose.table1_paragraph(inputs)
    assert "meets 10 of the 14 targets" in text and "misses the headline figure badly" in text
    assert "the m2 increments (" in text and "does not leave the ground within 600 ms" in text
    inputs["table1"].update(peak=T["peak"].value, time=T["time"].value, m2_inc=T["m2_inc"].value + 100)
    inputs["table1_contact_ms"] = 385.0
    text = prose.table1_paragraph(inputs)
    assert "meets 12 of the 14 targets" in text and "headline" not in text
    assert "the m2 increments (186 vs 86 N)" in text and "leaves the ground after 385 ms" in text


def test_scan_typo_and_verdict_flip():
    inputs = figures_inputs()
    text = prose.figures_conclusions(inputs)
    assert "**Not a single typo.**" in text and "the closest are m1 x3.16 (1380 N at 11.0 ms" in text
    assert "appears only at v0 x0.1 (0.06 u), with an impact peak of 300 N." in text
    assert "**This is a negative result: no small change to Table 1 and v0 reproduces" in text
    inputs["scan"]["m1"][1][4], inputs["scan"]["m1"][2][4] = T["peak"].value, T["time"].value  # one value does it
    text = prose.figures_conclusions(inputs)
    assert "**A single typo could do it.** M1 x10 gives 1353 N at 23.0 ms" in text
    assert "negative result" not in text and "**A single misprinted value reproduces the headline figure:**" in text
    inputs["fits"]["C: everything"] = fit(C, (), contact_ms=379.0, k2=40.0)  # the joint fit meets everything
    text = prose.figures_conclusions(inputs)
    assert "**A change to Table 1 and v0 reproduces the reported figures together:** fit C meets all 14" in text
    assert "most a factor 40" in text


def test_fits_paragraphs_follow_the_fits():
    inputs = figures_inputs()
    a = prose.fit_a_paragraph(inputs)
    assert "**Fig. 2a alone can be met** (fit A, all 4 targets)" in a and "a 5 times heavier lower rigid mass" in a
    assert "it misses 2 of their 8 targets" in a
    b = prose.sweeps_paragraph(inputs)
    assert "cannot be met together with the sweeps" in b and "the conflict is between the targets" in b
    assert "much further" in b and "above 222 N in every fit" not in b and "fits A, C and D meet it" in b
    for f in inputs["fits"].values():
        f["feats"]["v0_inc"] = 400.0
    inputs["loose"]["feats"].update(time=T["time"].value, v0_inc=400.0)  # the looser penalty reaches 23 ms
    b = prose.sweeps_paragraph(inputs)
    assert "only with a looser penalty" in b and "it was the penalty that kept fit B from it" in b
    assert "above 222 N in every fit, the looser one included (400 N)" in b
    c = prose.contact_paragraph(inputs)
    assert "can be reached, but not together with the impact figures" in c and "too early (320 ms)" in c
    assert (
        "a 40 times stiffer lower wobbling-mass spring k2" in c
        and "and it misses the v0 increments and the m2 increments." in c
    )
    inputs["fits"]["D: contact time only"]["feats"] = feats()
    assert "can be reached together with the impact figures** (fit D)" in prose.contact_paragraph(inputs)


def test_quick_run_gives_no_verdict():
    inputs = figures_inputs()
    inputs.update(
        quick=True, loose=None, contact_law={}, window_ms=250.0, fits={"A: Fig. 2a": fit(A, ("time",), v0=0.5)}
    )
    for k in pf.KEYS[4:]:
        inputs["table1"][k] = math.nan
        inputs["fits"]["A: Fig. 2a"]["feats"][k] = math.nan
    text = prose.figures_conclusions(inputs)
    assert "quick run" in text and "gives no verdict" in text and "negative result" not in text
    assert "meets 2 of the 4 targets" in text and "**Fig. 2a alone is not met** (fit A meets 3 of its 4" in text
    assert "leave the ground" not in text  # a 250 ms window says nothing about a 380 ms contact


def posterior_inputs():
    def s(lap, nuts, ratio=1.0, ess=600.0):
        return {"laplace": lap, "nuts": nuts, "median": 0.5 * (nuts[0] + nuts[1]), "ratio": ratio, "ess": ess}

    return {
        "quick": False,
        "n_warm": 400,
        "n_samples": 1000,
        "fits": {
            "shoe": {
                "summary": {"a": s((0.9, 1.1), (0.91, 1.1), 0.95, 580.0), "b": s((1.3, 1.4), (1.3, 1.4), 1.0)},
                "truth": {"a": 1.0, "b": 1.35},
                "units": {"a": "N", "b": "-"},
                "pair": ("a", "b", 0.997, 0.996),
                "nuts_s": 80.0,
                "steps": 45.0,
                "divergent": 0,
                "fit_s": 3.0,
            },
            "body": {
                "summary": {
                    "k2": s((4000.0, 8000.0), (3800.0, 7600.0), 0.95, 790.0),
                    "c1": s((299.0, 310.0), (299.5, 310.0), 0.96),
                },
                "truth": {"k2": 6000.0, "c1": 300.0},
                "units": {"k2": "N/m", "c1": "N s/m"},
                "pair": ("k2", "c1", 0.5, 0.5),
                "nuts_s": 20.0,
                "steps": 5.0,
                "divergent": 0,
                "fit_s": 1.0,
            },
        },
    }


def test_posterior_prose_follows_the_numbers():
    inputs = posterior_inputs()
    text = prose.posterior_conclusions(inputs)
    assert "**For these fits the Laplace intervals match the posterior** (the test here:" in text
    assert "For all four parameters" in text and "ratios 0.95-1.00" in text and "within 5%" in text
    assert "The posterior correlations match too" in text
    assert "There were no divergences, and the effective sample sizes were 580-790 of 1000" in text
    assert "k2 of the body fit (the loosest, a factor 2.0 wide)" in text and "sits 5% below" in text
    assert "**Both cover the truth** for every parameter of both fits (c1 of the body fit sits near the lower" in text
    assert "are enough" in text and "a and b are nearly collinear, correlation +0.997" in text
    inputs["fits"]["body"]["summary"]["k2"].update(ratio=1.6, nuts=(5000.0, 11000.0))
    inputs["fits"]["body"]["divergent"] = 3
    inputs["fits"]["shoe"]["truth"]["b"] = 1.5
    text = prose.posterior_conclusions(inputs)
    assert "do not match the posterior everywhere" in text and "the width of k2 (body fit) is 1.60 times" in text
    assert "were 3 divergent transitions" in text and "would not be enough" in text
    assert "**Not every interval covers the truth:** 6 of the 8 intervals do; the Laplace interval of b" in text
    assert "misses it by 100.0% of its width (upper end 1.4, truth 1.5)" in text
    assert "sits 25-38% above" in text and "Both cover" not in text
    inputs = posterior_inputs()
    inputs["fits"]["shoe"]["pair"] = ("a", "b", 0.997, 0.9)  # NUTS disagrees on the correlation only
    text = prose.posterior_conclusions(inputs)
    assert "the most correlated pair of the shoe fit differs by more than 0.05" in text
    assert "The posterior correlations differ (" in text
