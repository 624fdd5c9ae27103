"""The force-plate metrics after the zero-lag low-pass (issue 29), against references written here with scipy."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import butter, filtfilt

import wobblejax as wj
from wobblejax import _lowpass
from wobblejax._commands import _forceplate_args
from wobblejax.cli import main

RATE = 300.0
SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "rbds"
TRIALS = [(wj.example_trial(), 69.0)] + [(SHARED / name, mass) for name, mass in
                                         (("RBDS002runT25forces.txt", 80.0), ("RBDS002runT45forces.txt", 80.0))
                                         if (SHARED / name).exists()]  # fmt: skip


def _reference_filter(force, cutoff=50.0):
    """A 2nd-order Butterworth forward and back (transfer-function form, not the package's sections)."""
    b, a = butter(2, cutoff / (RATE / 2))
    return filtfilt(b, a, force)


def test_lowpass_equals_a_scipy_filtfilt_and_records_itself():
    trace = wj.read_force_plate(wj.example_trial(), rate=RATE, vertical="Fy")
    filtered = wj.lowpass(trace, 50.0)
    np.testing.assert_allclose(filtered.force, _reference_filter(trace.force), rtol=0, atol=1e-8)
    assert filtered.lowpass_hz == 50.0 and filtered.lowpass_order == 4
    np.testing.assert_array_equal(filtered.raw_force, trace.force)
    assert _forceplate_args.DEFAULT_LOWPASS_HZ == _lowpass.DEFAULT_LOWPASS_HZ  # the CLI's copy (no scipy at --help)
    # the zero lag: a filtered symmetric pulse peaks where the pulse does
    t = np.arange(600) / RATE
    pulse = wj.ForcePlate(time=t, force=np.exp(-(((t - 1.0) / 0.02) ** 2)), rate=RATE)
    assert t[np.argmax(wj.lowpass(pulse, 30.0).force)] == pytest.approx(1.0, abs=0.5 / RATE)


def _independent_metrics(trace, threshold=20.0, cutoff=50.0):
    """The stance metrics in a few lines: touchdown where the raw force first exceeds the threshold
    (linear crossing), impact = first local maximum of the filtered force within 50 ms above 30% of
    the stance's peak with a dip of 0.5% of that peak after it; max loading rate = the largest
    central-difference slope of the filtered force at the samples within 20-80% of it on the rise."""
    f, g = trace.force, _reference_filter(trace.force, cutoff)
    slope = np.gradient(g) * RATE
    above = f > threshold
    starts = np.flatnonzero(above[1:] & ~above[:-1]) + 1
    out = []
    for a in starts:
        b = a + int(np.argmax(~above[a:])) if (~above[a:]).any() else len(f)
        if b == len(f) or (b - a) / RATE <= 0.1:
            continue
        td = (a - 1) + (threshold - f[a - 1]) / (f[a] - f[a - 1])
        seg = g[a:b]
        t = (np.arange(a, b) - td) / RATE
        peak = seg.max()
        found = None
        for i in range(1, len(seg) - 1):
            if t[i] > 0.05:
                break
            if seg[i - 1] < seg[i] >= seg[i + 1] and seg[i] >= 0.3 * peak:
                later = seg[i + 1 :]
                higher = np.flatnonzero(later > seg[i])
                low = later[: higher[0]] if higher.size else later
                if low.size and seg[i] - low.min() >= 0.005 * peak:
                    found = i
                    break
        if found is None:
            out.append((math.nan, math.nan, math.nan))
            continue
        rise = np.arange(found)
        band = rise[(seg[rise] >= 0.2 * seg[found]) & (seg[rise] <= 0.8 * seg[found])]
        out.append((seg[found], t[found], slope[a + band].max() if band.size else math.nan))
    return np.array(out)


@pytest.mark.parametrize("path, mass", TRIALS, ids=[p.name for p, _ in TRIALS])
def test_stance_metrics_agree_with_an_independent_computation(path, mass):
    trace = wj.read_force_plate(path, rate=RATE, vertical="Fy")
    found = wj.stances(trace, mass=mass)  # the default: 50 Hz
    ref = _independent_metrics(trace)
    assert len(ref) == len(found)
    peak, time = found.metric("impact_peak_N"), found.metric("impact_time_s")
    np.testing.assert_array_equal(np.isfinite(peak), np.isfinite(ref[:, 0]))  # the same stances have a peak
    seen = np.isfinite(peak)
    assert seen.any()
    # the package refines the peak between samples (parabola); the reference takes the sample
    np.testing.assert_allclose(peak[seen], ref[seen, 0], rtol=0.01)
    np.testing.assert_allclose(time[seen], ref[seen, 1], atol=0.5 / RATE + 1e-9)
    rate = found.metric("max_loading_rate_N_per_s")[seen]
    both = np.isfinite(ref[seen, 2])
    assert both.mean() > 0.8
    # the package also reads the slope at the band's interpolated ends: never below the sample maximum
    assert np.all(rate[both] >= ref[seen, 2][both] * (1 - 1e-9))
    assert np.median(rate[both] / ref[seen, 2][both]) == pytest.approx(1.0, abs=0.1)


def _noise_sd(trace):
    """The treadmill's noise SD (N): the residual above 100 Hz over the stances, times sqrt(3) (a
    third of the band of white noise at 300 Hz)."""
    found = wj.stances(trace, lowpass=None)
    inside = np.concatenate([np.arange(s.first, s.last + 1) for s in found])
    return float(np.sqrt(np.mean((trace.force - _reference_filter(trace.force, 100.0))[inside] ** 2)) * math.sqrt(3))


def _synthetic(force_of_t, t_end, noise_sd, n=40, seed=1):
    """A 300 Hz trace of n stances ``force_of_t`` (N, of s since contact, 0 to t_end) at random sample
    phases with Gaussian noise of ``noise_sd`` N in contact, 0.1 s of zeros between them."""
    rng = np.random.default_rng(seed)
    pieces = [np.zeros(30)]
    for _ in range(n):
        t = np.arange(rng.uniform(0, 1 / RATE), t_end, 1 / RATE)
        f = force_of_t(t)
        pieces += [np.maximum(f + rng.normal(0, noise_sd, f.size) * (f > 0), 0.0), np.zeros(30)]
    force = np.concatenate(pieces)
    return wj.ForcePlate(time=np.arange(force.size) / RATE, force=force, rate=RATE, source="synthetic")


@pytest.mark.slow
def test_the_default_filter_recovers_a_models_own_metrics_from_noisy_samples():
    """A model stance with its impact where real ones are (~32 ms), sampled at 300 Hz with the
    shipped trial's noise: the default filter gives its impact peak within 2% and 2 ms and its
    instantaneous loading rate within 10% (medians of 40 stances); the raw samples do not."""
    sd = _noise_sd(wj.read_force_plate(wj.example_trial(), rate=RATE, vertical="Fy"))
    assert 15 < sd < 60  # tens of newtons (README of the data)
    base = wj.Shoe.hard()
    shoe = wj.Shoe(a=base.a * 0.1, b=base.b, c=base.c * 0.1, d=base.d, e=base.e)
    run = wj.simulate(wj.Body.for_mass(69.0), shoe, v0=1.0, t1=0.25, save_dt=1e-5)
    m = wj.metrics(run)
    ts, grf, t_act, f_act = np.asarray(run.ts), np.asarray(run.grf), float(m.active_time), float(m.active_peak)
    assert 0.02 < float(m.impact_time) < 0.045

    def stance(t):  # the model to its active peak, then a half-cosine to zero (it cannot take off)
        return np.where(t <= t_act, np.interp(t, ts, grf), f_act * 0.5 * (1 + np.cos(np.pi * (t - t_act) / 0.1)))

    trace = _synthetic(stance, t_act + 0.1, sd)
    errors = {}
    for cutoff in (_lowpass.DEFAULT_LOWPASS_HZ, None):
        found = wj.stances(trace, lowpass=cutoff)
        peak = found.metric("impact_peak_N")
        seen = np.isfinite(peak)
        assert len(found) == 40 and seen.sum() >= 36
        errors[cutoff] = (np.median(peak[seen]) / float(m.impact_peak) - 1,
                          np.median(found.metric("impact_time_s")[seen]) - float(m.impact_time),
                          np.median(found.metric("max_loading_rate_N_per_s")[seen]) / float(m.max_loading_rate) - 1)
    peak_err, time_err, rate_err = errors[_lowpass.DEFAULT_LOWPASS_HZ]
    assert abs(peak_err) <= 0.02 and abs(time_err) <= 0.002 and abs(rate_err) <= 0.10, errors
    raw_peak, raw_time, _ = errors[None]
    assert abs(raw_peak) > 0.02 or abs(raw_time) > 0.002, errors  # what the filter is for


def test_a_forefoot_stance_has_no_impact_peak_but_an_early_loading_rate():
    """A stance that rises straight to its active peak (no impact transient) with the treadmill's
    noise: after the default filter an impact peak in at most 10% of stances, and the early loading
    rate (13% of stance) in every stance."""
    sd = 30.0

    def stance(t):
        return 2000.0 * np.sin(np.pi * t / 0.22) ** 1.5

    trace = _synthetic(stance, 0.22, sd)
    filtered = wj.stances(trace)
    raw = wj.stances(trace, lowpass=None)
    assert len(filtered) == len(raw) == 40
    assert filtered.summary()["n_with_impact_peak"] <= 4
    assert raw.summary()["n_with_impact_peak"] >= filtered.summary()["n_with_impact_peak"]
    early = filtered.metric("early_loading_rate_N_per_s")
    assert np.all(np.isfinite(early))
    # independent: the rise through 20-80% of the force at 13% of stance of the noise-free curve
    f13 = stance(0.13 * 0.22)
    t = np.linspace(0, 0.13 * 0.22, 20001)
    f = stance(t)
    t20, t80 = t[np.argmax(f >= 0.2 * f13)], t[np.argmax(f >= 0.8 * f13)]
    assert np.median(early) == pytest.approx(0.6 * f13 / (t80 - t20), rel=0.1)


def test_bad_cutoffs_and_short_traces_are_one_line_errors(tmp_path, capsys):
    trace = wj.read_force_plate(wj.example_trial(), rate=RATE, vertical="Fy")
    for cutoff, match in ((150.0, "Nyquist"), (400.0, "Nyquist"), (-5.0, "> 0"), (0.0, "> 0"), (math.nan, "> 0")):
        with pytest.raises(ValueError, match=match):
            wj.lowpass(trace, cutoff)
    with pytest.raises(ValueError, match="even integer"):
        wj.lowpass(trace, 50.0, order=3)
    with pytest.raises(ValueError, match="already low-passed"):
        wj.lowpass(wj.lowpass(trace, 50.0), 40.0)
    with pytest.raises(ValueError, match="already low-passed at 50 Hz"):
        wj.stances(wj.lowpass(trace, 50.0), lowpass=40.0)
    assert len(wj.stances(wj.lowpass(trace, 40.0), lowpass=None)) == 81  # a filtered trace read as it is
    path = str(wj.example_trial())
    assert main(["stances", path, "--rate", "300", "--vertical", "Fy", "--lowpass", "150"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Nyquist" in err and "Traceback" not in err
    for value in ("-1", "abc", "0"):  # refused by the parser itself: exit 2, one line
        with pytest.raises(SystemExit) as stop:
            main(["stances", path, "--rate", "300", "--vertical", "Fy", f"--lowpass={value}"])
        assert stop.value.code == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--lowpass" in err
    short = tmp_path / "short.txt"
    short.write_text("Time\tFy\n" + "".join(f"{k + 1}\t{500.0 if 2 < k < 7 else 0.0}\n" for k in range(9)))
    assert main(["stances", str(short), "--rate", "300", "--vertical", "Fy"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "too few for the low-pass filter" in err


def test_every_output_says_the_filter(tmp_path, capsys):
    path = str(wj.example_trial())
    assert main(["stances", path, "--rate", "300", "--vertical", "Fy", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["inputs"]["lowpass_hz"] == 50.0 and out["inputs"]["lowpass_order"] == 4
    assert out["ensemble"]["filter"]["kind"].startswith("low-pass 50 Hz (4th-order zero-lag")
    assert out["ensemble"]["n_with_impact_peak"] == sum(s["has_impact_peak"] for s in out["stances"])
    assert main(["stances", path, "--rate", "300", "--vertical", "Fy", "--lowpass", "none", "--json"]) == 0
    raw = json.loads(capsys.readouterr().out)
    assert raw["inputs"]["lowpass_hz"] is None and raw["ensemble"]["filter"]["kind"].startswith("raw samples")
    # the contact times do not depend on the filter (touchdown and toe-off on the raw samples)
    assert [s["contact_time_s"] for s in raw["stances"]] == [s["contact_time_s"] for s in out["stances"]]
    assert main(["stances", path, "--rate", "300", "--vertical", "Fy"]) == 0
    assert "low-pass 50 Hz" in capsys.readouterr().out
    table = tmp_path / "st.csv"
    assert main(["stances", path, "--rate", "300", "--vertical", "Fy", "--csv", str(table)]) == 0
    header, first = table.read_text().splitlines()[:2]
    assert header.endswith("lowpass_hz,lowpass_order") and first.endswith(",50,4")
