"""The readings of local_sensitivity.ipynb and sobol.ipynb are computed from their numbers: other numbers,
other words (notebooks/_prose_sensitivity.py, fed plain numbers; no simulation)."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "notebooks"))

from _prose_sensitivity import chart_reading, fig3_reading, sobol_reading, two_kg_steps  # noqa: E402

PARAMS = ("m1", "m2", "m3", "m4", "k1", "k2", "k3", "k4", "k5", "c1", "c2", "c4", "a", "b", "c", "d", "e", "v0")
SHOES = {"hard": dict(a=1e6, b=1.4, c=2e4, d=0.75, e=1.0), "soft": dict(a=1e6, b=1.6, c=2e4, d=0.74, e=1.0)}
RANGES = {"v0": (0.5, 1.0), "b": (1.4, 1.6), "d": (0.74, 0.75)}


def _row(**values):
    return {p: values.get(p, 0.0) for p in PARAMS}


def _elasticities(impact, active):
    return {shoe: {"impact_peak": _row(**impact), "active_peak": _row(**active)} for shoe in SHOES}


def test_chart_reading_follows_the_elasticities():
    paper_like = _elasticities(dict(m1=0.6, m2=0.05, m3=0.004, v0=0.9, b=-2.0, a=0.3),
                               dict(m4=0.7, m3=0.2, m2=0.05, v0=0.15))  # fmt: skip
    text = chart_reading(paper_like, SHOES, {"hard": 900.0, "soft": 700.0})
    assert "by b, v0, m1, a (both shoes)" in text
    assert "m1 comes first (0.60 hard, 0.60 soft) and m2 much less" in text
    assert "barely matter (elasticities below 0.01: at most 0.004)" in text
    assert "The **active peak** is the reverse: it is dominated by the upper wobbling mass m4" in text
    assert "This is the split of the paper's Fig. 3" in text
    assert "differs from the hard one only by a larger b (1.4 -> 1.6) and a slightly smaller d (0.75 -> 0.74)" in text
    x = 1e3 * (900.0 / 2e6) ** (1 / 1.4)
    assert f"{x:.1f} mm (hard)" in text and "is negative, and the largest of the impact peak" in text

    other = _elasticities(dict(m2=0.5, m1=0.2, m3=0.03, v0=0.9, b=0.1), dict(v0=0.5, m1=0.3, m4=0.1, m3=0.05))
    text = chart_reading(other, SHOES, {"hard": 900.0, "soft": 700.0})
    assert "by v0, m2, m1, b (both shoes)" in text
    assert "m2 comes first" in text and "m1 less (0.20 hard" in text and "much less" not in text
    assert "matter too (elasticity up to 0.03, not below 0.01)" in text and "m4 barely matter" not in text
    assert "The **active peak** is not the reverse: its two largest elasticities are v0 (0.50) and m1 (0.30)" in text
    assert "This is not the split of the paper's Fig. 3" in text and "the upper-body masses change" in text
    assert "is negative" not in text and "partly a matter of units" not in text


def _sweep(values, gradient, start):
    """A sweep whose peak is the exact integral of ``gradient``, a polynomial in (value - first value): Simpson's
    rule integrates it exactly up to cubics."""
    u = values - values[0]
    polynomial = np.polynomial.Polynomial(gradient)
    return values, start + polynomial.integ()(u), polynomial(u)


def _sweeps(m1_gradient, m2_gradient):
    v1, p1, g1 = _sweep(np.linspace(2.15, 10.15, 33), m1_gradient, 600.0)
    v2, p2, g2 = _sweep(np.linspace(2.0, 10.0, 33), m2_gradient, 900.0)
    return {"m1": dict(values=v1, peak=p1, d_m1=g1), "m2": dict(values=v2, peak=p2, d_m2=g2)}


def test_two_kg_steps_integrate_the_gradient():
    s = _sweeps((80.0, 3.0, -0.4), (1.0,))["m1"]
    increments, integrals = two_kg_steps(s["values"], s["peak"], s["d_m1"])
    assert len(increments) == 4
    np.testing.assert_allclose(integrals, increments, rtol=1e-12)
    np.testing.assert_allclose(increments[0], s["peak"][8] - s["peak"][0], rtol=1e-12)


def test_fig3_reading_follows_the_sweeps():
    agrees = fig3_reading(_sweeps((83.0,), (40.0,)), 1353.0, 0.023)
    assert "gradient is 83-83 N/kg over its first 2 kg (2.15-4.15 kg), inside the paper's 80.5-86 N/kg" in agrees
    assert "and it stays near 83 N/kg at 10.15 kg, so the 2 kg increments stay about equal (166 -> 166 N)" in agrees
    assert "as the paper's, which stay at 161-172 N" in agrees
    assert "positive everywhere (the paper's direction), but smaller: 40-40 N/kg, i.e. 80-80 N per 2 kg" in agrees
    assert "(1353 N at 23.0 ms, hard shoe), higher and earlier" not in agrees  # equal numbers: the rule's 'lower'
    assert "the model's derivatives match its own increments above (largest relative difference" in agrees
    assert "within the tolerance 0.001; Simpson's rule on the 0.25 kg grid" in agrees and "disagreement" not in agrees

    # A falling m1 gradient, an m2 gradient of both signs, a low early impact peak.
    falls = fig3_reading(_sweeps((110.0, -4.0), (9.0, -2.0)), 900.0, 0.009)
    assert "gradient is 102-110 N/kg over its first 2 kg (2.15-4.15 kg), above the paper's" in falls
    assert "but it falls to 78 N/kg at 10.15 kg, so the 2 kg increments shrink (212 -> 164 N)" in falls
    assert "where the paper's stay at" in falls
    assert "of both signs (the paper's is positive), and much smaller: -7 to 9 N/kg, i.e. -10 to 14 N per 2 kg" in falls
    assert "lower and much earlier than the paper's 1353 N" in falls
    assert "the disagreement with the paper is in the forward model, not in its derivatives" in falls

    # Derivatives that do not integrate to the increments.
    wrong = _sweeps((83.0,), (40.0,))
    wrong["m1"]["d_m1"] = 1.1 * wrong["m1"]["d_m1"]
    text = fig3_reading(wrong, 900.0, 0.009)
    assert "do not match the model's own increments above (largest relative difference 1.0e-01, beyond" in text
    assert "forward model" not in text
    assert "close to (within 10% of) the paper's" in fig3_reading(_sweeps((90.0,), (40.0,)), 900.0, 0.009)


def _indices(impact, active):
    return {"impact_peak": _row(**impact), "active_peak": _row(**active)}


def test_sobol_reading_follows_the_indices():
    st = _indices(dict(v0=0.5, m1=0.3, b=0.15, m2=0.02, c1=0.004), dict(m4=0.6, m3=0.2, v0=0.15, k4=0.0005))
    s1 = _indices(dict(v0=0.49, m1=0.29, b=0.15, m2=0.02, c1=0.004), dict(m4=0.6, m3=0.2, v0=0.15, k1=0.01))
    text = sobol_reading(s1, st, 512, 10240, RANGES)
    assert "(N = 512, 10240 simulations;" in text and "full run" not in text
    assert ("impact peak's variance comes from the touchdown velocity v0 (0.50), the lower rigid mass m1 (0.30) and "
            "the shoe's elastic exponent b (0.15); m2 contributes 0.01-0.05 (0.02); c1 contributes < 0.01;")\
        in text  # fmt: skip
    assert "c1 contributes < 0.01; m3, m4, k1, k2, k3, k4, k5, c2, c4, a, c, d and e nothing measurable" in text
    assert "k4 contributes < 0.01; m1, m2, k1" in text  # ST 0.0005: measurable (0.001 at three decimals)
    assert "The upper body (m3, m4, k4, k5, c4) explains 0.80 of it alone" in text
    assert "the S1 sum to 0.95 (impact) and 0.96 (active), within 0.05 of 1: the peaks are close to additive" in text
    assert "This is the paper's Fig. 3 statement" in text
    assert "b's share (ST = 0.15 of the impact peak)" in text and "(b 1.4-1.6, d 0.74-0.75)" in text

    st = _indices(dict(m4=0.4, v0=0.3, m1=0.1), dict(m1=0.5, m3=0.2))
    s1 = _indices(dict(m4=0.3, v0=0.2, m1=0.1), dict(m1=0.4, m3=0.1))
    text = sobol_reading(s1, st, 2048, 40960, RANGES)
    assert "(N = 2048, 40960 simulations;" in text
    assert "comes from the upper wobbling mass m4 (0.40), the touchdown velocity v0 (0.30)" in text
    assert "not within 0.05 of 1 for the impact peak and the active peak: interactions (or the sampling error of this"\
        " N) carry 0.40 of the impact peak's variance; interactions" in text  # fmt: skip
    assert "(largest ST - S1: 0.10)" in text and "close to additive" not in text
    assert "This is not the paper's Fig. 3 statement" in text and "the leading mass is m4 for the impact peak" in text
    assert "m3, m4 reach ST = 0.40 for the impact peak" in text
    over = _indices(dict(v0=0.5, m1=0.3, b=0.18), dict(m4=0.7, m3=0.25, v0=0.15))  # S1 of the active peak: 1.1
    text = sobol_reading(over, over, 64, 1280, RANGES)
    assert "not within 0.05 of 1 for the active peak: a sum above 1 (active) is sampling error of this N" in text
    assert "interactions" not in text and "(N = 64, 1280 simulations;" in text
