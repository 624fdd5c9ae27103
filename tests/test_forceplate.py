"""The force-plate reader and the stance finder: formats, bad input, and the shipped real trial."""

import json
import math

import numpy as np
import pytest

import wobblejax as wj
from wobblejax import _stances
from wobblejax.cli import main

RATE = 300.0


def _stance_train(n_stances=4, rate=RATE, contact=0.24, flight=0.12, peak=1800.0, lead=0.05):
    """A synthetic trace of half-sine stances (N) separated by flight, starting and ending in flight."""
    period = contact + flight
    t = np.arange(0.0, lead + n_stances * period + lead, 1.0 / rate)
    f = np.zeros_like(t)
    for k in range(n_stances):
        s = (t - lead - k * period) / contact
        inside = (s > 0) & (s < 1)
        f[inside] = peak * np.sin(np.pi * s[inside])
    return t, f


def _write(path, header, rows, sep="\t", pre=""):
    text = pre + sep.join(header) + "\n" + "\n".join(sep.join(f"{v:.10g}" for v in row) for row in rows) + "\n"
    path.write_text(text)
    return path


def test_example_trial_ships_and_reads():
    path = wj.example_trial()
    assert path.is_file() and (path.parent / "README.md").read_text().count("10.7717/peerj.3298")
    trace = wj.read_force_plate(path, rate=300, vertical="Fy")
    assert trace.time.shape == (9000,) and trace.rate == 300
    assert trace.time[1] - trace.time[0] == pytest.approx(1 / 300)
    assert trace.force.max() == pytest.approx(1885.22)


@pytest.mark.parametrize("sep", ["\t", ",", "  "])
def test_delimited_sample_index_and_seconds_agree(tmp_path, sep):
    t, f = _stance_train()
    index = np.arange(1, t.size + 1)
    a = wj.read_force_plate(_write(tmp_path / "a.txt", ["Time", "Fx", "Fy"], zip(index, 0 * f, f), sep), rate=RATE,
                            vertical="Fy")  # fmt: skip
    b = wj.read_force_plate(_write(tmp_path / "b.txt", ["time_ms", "Fz"], zip(t * 1e3, f / 1e3), sep), unit="kN")
    np.testing.assert_allclose(a.time, t, atol=1e-12)
    np.testing.assert_allclose(b.time, t, atol=1e-9)
    np.testing.assert_allclose(b.force, f, rtol=1e-5, atol=1e-3)
    assert b.rate == pytest.approx(RATE)


def test_opensim_mot(tmp_path):
    t, f = _stance_train(2)
    pre = f"walk_grf.mot\nversion=1\nnRows={t.size}\nnColumns=4\ninDegrees=yes\nendheader\n"
    path = _write(tmp_path / "g.mot", ["time", "ground_force_vx", "ground_force_vy", "ground_force_vz"],
                  zip(t, 0 * f, f, 0 * f), pre=pre)  # fmt: skip
    trace = wj.read_force_plate(path)  # the one *_vy column is the vertical one
    assert trace.column == "ground_force_vy"
    np.testing.assert_allclose(trace.force, f, rtol=1e-5, atol=1e-3)
    no_end = tmp_path / "bad.mot"
    no_end.write_text(path.read_text().replace("endheader\n", ""))
    with pytest.raises(ValueError, match="endheader"):
        wj.read_force_plate(no_end)


def test_bad_files_one_line_with_line_numbers(tmp_path):
    t, f = _stance_train()
    rows = [list(r) for r in zip(np.arange(1, t.size + 1), f)]
    rows[40][1] = math.nan
    path = _write(tmp_path / "nan.txt", ["Time", "Fy"], rows)
    with pytest.raises(ValueError, match=r"nan.txt:42: Fy: 'nan' is not a finite number"):
        wj.read_force_plate(path, rate=RATE, vertical="Fy")
    path = _write(tmp_path / "idx.txt", ["Time", "Fy"], zip(np.arange(1, t.size + 1), f))
    with pytest.raises(ValueError, match="counts samples.*--rate"):
        wj.read_force_plate(path, vertical="Fy")
    path = _write(tmp_path / "sec.txt", ["time_s", "Fx", "Fy"], zip(t, f, f))
    with pytest.raises(ValueError, match="rate 250 Hz does not match"):
        wj.read_force_plate(path, rate=250, vertical="Fy")
    with pytest.raises(ValueError, match="which column is the vertical"):
        wj.read_force_plate(path)
    with pytest.raises(ValueError, match="no column 'Fz'"):
        wj.read_force_plate(path, vertical="Fz")
    path = _write(tmp_path / "neg.txt", ["time_s", "Fy"], zip(t, -f))
    with pytest.raises(ValueError, match="mostly negative"):
        wj.read_force_plate(path)


def test_stances_synthetic_counts_and_contact_times():
    t, f = _stance_train(5, contact=0.24)
    found = wj.stances(wj.ForcePlate(t, f, RATE), threshold=50.0)
    assert len(found) == 5 and not found.dropped
    # exact crossing of a half sine at 50 N: contact = 0.24 (1 - 2 asin(50/1800)/pi)
    exact = 0.24 * (1 - 2 * math.asin(50 / 1800) / math.pi)
    # linear interpolation of a sine between samples: within a tenth of a sample
    np.testing.assert_allclose(found.metric("contact_time_s"), exact, atol=0.1 / RATE)
    cut = wj.stances(wj.ForcePlate(t[30:-60], f[30:-60], RATE), threshold=50.0)
    assert len(cut) == 3 and len(cut.dropped) == 2 and any("cut off" in w for w in cut.warnings)



def test_one_foots_force_counts_half_the_body_weight():
    """Over whole strides a steady runner's mean vertical force is body weight on a plate under both
    feet and half of it in one foot's column (OpenSim's R_/L_ground_force_vy): the column of one foot
    is told apart by its stances leaving the plate empty for most of each stride."""
    both_t, both_f = _stance_train(7, contact=0.24, flight=0.12)
    one_t, one_f = _stance_train(4, contact=0.24, flight=0.48)  # the other foot's stance and two flights
    both = wj.stances(wj.ForcePlate(both_t, both_f, RATE))
    one = wj.stances(wj.ForcePlate(one_t, one_f, RATE))
    assert not both.one_foot and one.one_foot and any("one foot" in w for w in one.warnings)
    mean_one = np.mean(one_f[one[0].first:one[2].first])
    assert one.body_weight_N == pytest.approx(2 * mean_one, rel=1e-12)
    assert both.body_weight_N == pytest.approx(np.mean(both_f[both[0].first:both[6].first]), rel=1e-12)
    assert one.body_weight_N == pytest.approx(both.body_weight_N, rel=0.02)  # the same runner, seen both ways
    mass = both.body_weight_N / wj.GRAVITY
    np.testing.assert_allclose(wj.stances(wj.ForcePlate(one_t, one_f, RATE), mass=mass).metric("active_peak_BW"),
                               one.metric("active_peak_N") / (mass * wj.GRAVITY), rtol=1e-12)  # fmt: skip
    with pytest.raises(ValueError, match="neither the body weight of the .* nor half of it"):
        wj.stances(wj.ForcePlate(one_t, one_f, RATE), mass=3 * mass)

def test_stances_bad_input():
    t, f = _stance_train(1, lead=0.0)
    with pytest.raises(ValueError, match="no full stance.*cut off"):
        wj.stances(wj.ForcePlate(t[5:-5], f[5:-5], RATE))
    with pytest.raises(ValueError, match="no stance: the force never"):
        wj.stances(wj.ForcePlate(t, 0.01 * f, RATE))
    t, f = _stance_train(6)
    weight = np.mean(f[int(0.05 * RATE):int((0.05 + 4 * 0.36) * RATE)]) / wj.GRAVITY
    wj.stances(wj.ForcePlate(t, f, RATE), mass=weight)
    with pytest.raises(ValueError, match="largest 1.8 N.*in kN"):
        wj.stances(wj.ForcePlate(t, f / 1e3, RATE), mass=weight)  # kN read as N, at the default threshold
    with pytest.raises(ValueError, match="whole strides.*kN or BW"):
        wj.stances(wj.ForcePlate(t, f / 1e3, RATE), mass=weight, threshold=0.02)


def _hand_count(force, threshold, rate=RATE, longer_than=30):
    """The data README's rule, written independently: runs of samples above threshold, > 30 long."""
    above = np.r_[False, force > threshold, False]
    edges = np.flatnonzero(np.diff(above.astype(int)))
    runs = [(a, b) for a, b in zip(edges[::2], edges[1::2]) if b - a > longer_than]
    return [(a, b) for a, b in runs if a > 0 and b < force.size]


@pytest.mark.parametrize("threshold, lo, hi", [(50.0, 0.227, 0.253), (20.0, 0.237, 0.267)])
def test_real_trial_stances_match_the_hand_count(threshold, lo, hi):
    trace = wj.read_force_plate(wj.example_trial(), rate=300, vertical="Fy")
    found = wj.stances(trace, threshold=threshold, mass=69.0)
    hand = _hand_count(trace.force, threshold)
    assert len(found) == len(hand) == 81
    ct = found.metric("contact_time_s")
    hand_ct = np.array([b - a for a, b in hand]) / RATE
    assert np.max(np.abs(ct - hand_ct)) <= 1 / RATE  # within one sample
    assert lo - 1 / RATE <= ct.min() and ct.max() <= hi + 1 / RATE
    assert found.body_weight_N / wj.GRAVITY == pytest.approx(69.0, rel=0.05)
    impact = found.metric("impact_peak_N")
    # After the default 50 Hz low-pass, runner 8's impact is a plateau in most stances (no dip of 0.5% of
    # the peak after it): an impact peak in a minority, ~1.0-1.3 kN where there is one (README).
    seen = np.isfinite(impact)
    assert 10 <= seen.sum() < 81 and 900 < np.median(impact[seen]) < 1400
    assert found.summary()["n_with_impact_peak"] == seen.sum()
    assert np.all(found.metric("impact_time_s")[seen] < found.metric("active_time_s")[seen])
    assert np.all(np.isfinite(found.metric("early_loading_rate_N_per_s")))  # needs no impact peak
    # In body weights: of mass * g when the mass is given, else of the mean force over whole strides.
    for key, bw_key in _stances.BW_KEYS.items():
        np.testing.assert_allclose(found.metric(bw_key), found.metric(key) / (69.0 * wj.GRAVITY), rtol=1e-12)
    unweighed = wj.stances(trace, threshold=threshold)
    np.testing.assert_allclose(unweighed.metric("impact_peak_BW")[seen], impact[seen] / found.body_weight_N,
                               rtol=1e-12)  # fmt: skip
    assert unweighed.summary()["normalised_by"] == "mean force over whole strides"


@pytest.mark.slow
def test_stance_metrics_follow_wj_metrics_on_a_model_curve():
    run = wj.simulate(wj.Body(), wj.Shoe.hard(), t1=0.25, save_dt=1 / 3000)
    m = wj.metrics(run).to_dict()
    got = _stances.curve_metrics(np.asarray(run.ts), np.asarray(run.grf))
    assert got["impact_peak_N"] == pytest.approx(m["impact_peak_N"], rel=2e-3)
    assert got["impact_time_s"] == pytest.approx(m["impact_time_s"], abs=1e-4)
    assert got["active_peak_N"] == pytest.approx(m["active_peak_N"], rel=2e-3)
    assert got["loading_rate_N_per_s"] == pytest.approx(m["loading_rate_N_per_s"], rel=5e-3)
    assert got["max_loading_rate_N_per_s"] == pytest.approx(m["max_loading_rate_N_per_s"], rel=2e-2)


def test_body_for_mass():
    table = wj.Body()
    b = wj.Body.for_mass(69.0)
    assert float(b.total_mass) == pytest.approx(69.0)
    assert float(b.m3 / b.m4) == pytest.approx(float(table.m3 / table.m4))
    assert float(b.k1) == float(table.k1)
    assert float(wj.Body.for_mass(69.0, m1=5.0).m1) == 5.0
    with pytest.raises(ValueError, match="mass must be finite and > 0"):
        wj.Body.for_mass(0.0)


def test_cli_stances_json_and_bad_input(tmp_path, capsys):
    path = str(wj.example_trial())
    assert main(["stances", path, "--rate", "300", "--vertical", "Fy", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["stances"]) == 81 and out["ensemble"]["n_stances"] == 81
    assert {"touchdown_s", "toe_off_s", "contact_time_s", "impact_peak_N", "impact_peak_BW",
            "max_loading_rate_BW_per_s"} <= set(out["stances"][0])  # fmt: skip
    first = next(s for s in out["stances"] if s["has_impact_peak"])
    assert first["impact_peak_BW"] == pytest.approx(first["impact_peak_N"] / out["ensemble"]["normalised_by_N"])
    assert out["inputs"]["lowpass_hz"] == 50.0 and out["ensemble"]["filter"]["order"] == 4
    assert out["units"]["loading_rate_BW_per_s"] == "BW/s"
    plot, table = tmp_path / "s.png", tmp_path / "s.csv"
    assert main(["stances", path, "--rate", "300", "--vertical", "Fy", "--mass", "69", "--unit", "kN",
                 "--plot", str(plot), "--csv", str(table)]) == 2  # fmt: skip
    assert "whole strides" in capsys.readouterr().err and not plot.exists() and not table.exists()
    assert main(["stances", path, "--vertical", "Fy"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--rate" in err
    assert main(["stances", path, "--rate", "300", "--vertical", "Fy", "--plot", str(plot), "--csv", str(table)]) == 0
    assert plot.stat().st_size > 0 and len(table.read_text().splitlines()) == 82
