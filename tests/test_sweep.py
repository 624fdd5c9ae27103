"""Sweeps and batches: against per-member simulate calls, shapes, CSV, one compile, failures, kill + resume."""

import csv
import os
import signal
import subprocess
import sys
import textwrap
import time

import equinox as eqx
import jax
import numpy as np
import pytest

import wobblejax as wj
from wobblejax import _sweep
from wobblejax.cli import main as cli_main

FIELDS = list(wj.METRIC_KEYS) + ["has_impact_peak", "has_active_peak", "took_off"]
CHUNK = 4  # one chunk shape for (almost) every test here: each new shape is a compile


def _single(body, shoe, v0, **kw):
    run = wj.simulate(body, shoe, v0=v0, throw=False, **kw)
    return wj.metrics(run), int(run.status)


@pytest.mark.slow
def test_grid_matches_per_member_simulate_and_mass_ratio_keeps_totals():
    body = wj.Body(k1=7e3)
    v0s, ratios = np.array([0.35, 0.9]), np.array([0.5, 2.0])
    res = wj.sweep(body, wj.Shoe.soft(), v0=v0s, r_lm=ratios, c4=[1500.0], save_dt=1e-4)  # simulate's grid
    assert res.shape == (2, 2, 1) and list(res.grid) == ["v0", "r_lm", "c4"]
    assert res.metrics.impact_peak.shape == (2, 2, 1) and isinstance(res.metrics, wj.Metrics)
    total = float(body.m1 + body.m2)
    for i, v0 in enumerate(v0s):
        for j, r in enumerate(ratios):
            member = wj.replace(body, m1=total * r / (1 + r), m2=total / (1 + r), c4=1500.0)
            m, status = _single(member, wj.Shoe.soft(), v0)
            assert status == 0 and res.status[i, j, 0] == 0
            for name in FIELDS:
                np.testing.assert_allclose(getattr(res.metrics, name)[i, j, 0], getattr(m, name), rtol=1e-12)
    # r_lm = m1/m2 moves mass between m1 and m2: a heavier m1 gives a larger impact peak (section 3).
    assert res.metrics.impact_peak[1, 1, 0] > res.metrics.impact_peak[1, 0, 0]


@pytest.mark.slow
def test_batch_save_grid_keeps_the_core_accuracy():
    """The batch path samples at the solver's steps (at BATCH_RTOL): peaks must still match an
    independent scipy DOP853 solution (1e-5 relative, 10 us), and the same solve sampled on
    simulate's uniform 0.1 ms grid to within its tolerance."""
    import reference as ref

    cases = [(ref.TABLE1, ref.HARD, 0.6), (ref.TABLE1, ref.SOFT, 1.1)]
    rng = np.random.default_rng(7)
    for _ in range(2):  # random bodies and shoes, e != 1 (a kink of |v|^e at v1 = 0)
        body = {k: v * rng.uniform(0.8, 1.2) for k, v in ref.TABLE1.items()}
        shoe = dict(ref.HARD, b=rng.uniform(1.3, 1.6), d=rng.uniform(0.65, 0.85), e=rng.uniform(0.9, 1.15))
        cases.append((body, shoe, rng.uniform(0.3, 1.0)))
    stack = lambda key, k: np.array([c[key][k] for c in cases])  # noqa: E731
    bodies = wj.Body(**{k: stack(0, k) for k in wj.Body.FIELDS})
    shoes = wj.Shoe(**{k: stack(1, k) for k in wj.Shoe.FIELDS})
    v0s = np.array([c[2] for c in cases])
    batch = wj.simulate_batch(bodies, shoes, v0s, chunk_size=CHUNK)
    uniform = wj.simulate_batch(bodies, shoes, v0s, save_dt=1e-4, rtol=_sweep.BATCH_RTOL, chunk_size=CHUNK)
    assert np.all(batch.status == 0)
    for i, (body, shoe, v0) in enumerate(cases):
        expected = ref.metrics(body=body, shoe=shoe, v0=v0)
        for peak, time_ in (("impact_peak", "impact_time"), ("active_peak", "active_time")):
            got = getattr(batch.metrics, peak)[i]
            assert got == pytest.approx(expected[peak], rel=1e-5), (i, peak)
            assert abs(getattr(batch.metrics, time_)[i] - expected[time_]) < 10e-6, (i, time_)
            # Two samplings of one solve (its steps, its dense output every 0.1 ms): within its tolerance.
            assert got == pytest.approx(getattr(uniform.metrics, peak)[i], rel=_sweep.BATCH_RTOL), (i, peak)


def test_batch_metrics_between_far_apart_steps_match_reference():
    """At the default rtol the solver's steps near an impact peak can be 1.3 ms apart: the metrics
    polish each feature on the solution itself (one Tsit5 step from a sample), not only on the
    interpolant between samples. Members 3, 37 and 49 of this draw (flat low-v0 impact peaks, and a
    maximum loading rate inside the band) missed the reference by up to 3e-4 without the polish."""
    import reference as ref

    rng = np.random.default_rng(11)
    n = 64
    body_draw = {k: v * rng.uniform(0.7, 1.3, n) for k, v in ref.TABLE1.items()}
    shoe_draw = dict(a=1e6 * rng.uniform(0.7, 1.3, n), b=rng.uniform(1.3, 1.6, n), c=2e4 * rng.uniform(0.7, 1.3, n),
                     d=rng.uniform(0.65, 0.85, n), e=rng.uniform(0.9, 1.15, n))  # fmt: skip
    v0_draw = rng.uniform(0.2, 1.2, n)
    picked = np.array([3, 37, 49, 0, 1])
    bodies = wj.Body(**{k: v[picked] for k, v in body_draw.items()})
    shoes = wj.Shoe(**{k: v[picked] for k, v in shoe_draw.items()})
    batch = wj.simulate_batch(bodies, shoes, v0_draw[picked], chunk_size=CHUNK)
    assert np.all(batch.status == 0)
    for row, i in enumerate(picked):
        body, shoe = ({k: v[i] for k, v in draw.items()} for draw in (body_draw, shoe_draw))
        expected = ref.metrics(body=body, shoe=shoe, v0=v0_draw[i], with_max_loading_rate=True)
        for peak, time_ in (("impact_peak", "impact_time"), ("active_peak", "active_time")):
            assert getattr(batch.metrics, peak)[row] == pytest.approx(expected[peak], rel=1e-5), (i, peak)
            assert abs(getattr(batch.metrics, time_)[row] - expected[time_]) < 10e-6, (i, time_)
        rate = expected["impact_peak"] / expected["impact_time"]
        assert batch.metrics.loading_rate[row] == pytest.approx(rate, rel=2e-5), i
        assert batch.metrics.max_loading_rate[row] == pytest.approx(expected["max_loading_rate"], rel=1e-4), i


# Members of 2048 random draws (every field 0.3-3x Tables 1-2, v0 0.05-3 m/s; numpy seed 7) that
# missed an rtol-1e-10 solve before 2026-12-16's fixes, each for a reason of its own.
WIDE_DRAWS = {
    # d = 0.27: the error of the first step grows like its length^(1 + d); from 1 us the batch's
    # impact peak was 1.7e-5 and its maximum loading rate 21% off (a first step of 1 ns now).
    "soft contact (d = 0.27)": (dict(m1=11.0358, m2=4.70761, m3=28.3745, m4=108.643, k1=9709.68, k2=12000.2,
                                     k3=11259.1, k4=6845.58, k5=48371.1, c1=611.85, c2=1331.65, c4=2983.96),
                                dict(a=819123.0, b=2.192, c=47132.3, d=0.273241, e=1.58484), 1.62591),
    # take-off inside a 3.6 ms step: the root of F's Taylor series at the step's start was 2.7 ms late.
    "take-off in a long step": (dict(m1=8.1457, m2=7.23486, m3=4.31291, m4=31.3723, k1=12982.9, k2=16753.7,
                                     k3=6796.43, k4=23481.7, k5=24893.2, c1=276.008, c2=1524.73, c4=2625.39),
                                dict(a=2991620.0, b=2.67289, c=18209.6, d=1.71704, e=2.96376), 2.41692),
    # the first maximum at 50.6 ms, in a step that starts before 50 ms: not an impact peak.
    "first maximum past 50 ms": (dict(m1=15.4087, m2=16.9677, m3=32.9663, m4=32.7732, k1=16837.1, k2=7163.32,
                                      k3=22824.7, k4=26271.6, k5=29820.0, c1=378.406, c2=976.445, c4=2723.8),
                                 dict(a=445874.0, b=1.8415, c=22533.5, d=1.51565, e=2.3632), 1.23813),
    # d = 0.23, the impact at 72 us, before simulate's first 0.1 ms sample: simulate saw no impact
    # peak (dF/dt is computed as 0 at touchdown), and its geometric head from 0.1 us put the maximum
    # loading rate 14% low (the 20% level comes at ~30 ns).
    "impact before the first sample": (dict(m1=3.72477, m2=10.6094, m3=37.6068, m4=136.395, k1=3305.5,
                                            k2=3533.47, k3=21417.1, k4=23788.6, k5=17681.3, c1=729.582,
                                            c2=1376.22, c4=1641.9),
                                       dict(a=1384960.0, b=1.012, c=24607.7, d=0.227039, e=1.53064), 1.77638),
    # two active maxima 1.2 N apart: the step ends around the larger were lower than around the other.
    "two active maxima": (dict(m1=13.5778, m2=15.3517, m3=10.4391, m4=60.8827, k1=16987.9, k2=1892.9, k3=17081.3,
                               k4=23704.2, k5=11285.3, c1=195.353, c2=1550.83, c4=4347.22),
                          dict(a=2438060.0, b=1.50162, c=6485.16, d=2.18395, e=1.12859), 0.881703),
    # b = 0.51, e = 1.81: sign(v)|v|^e has an unbounded derivative where v1 changes sign, at the
    # impact peak; Newton on F's Taylor series in the batch's 3.7 us step went 1.9 us astray and
    # reported a peak 2.1e-5 above the maximum (found by the property test in a fresh clone).
    "a peak where v1 changes sign": (dict(m1=2.4984375, m2=4.5, m3=12.58, m4=50.34, k1=6e3, k2=6e3, k3=10e3,
                                          k4=10e3, k5=18e3, c1=450.0, c2=1300.0, c4=1900.0),
                                     dict(a=578125.0, b=0.512109375, c=50000.0, d=0.57421875, e=1.8125), 2.3125),
    # e = 0.69, the impact at 3 ms: simulate's interpolant of the 0.1 ms grid missed the cusp (2.5e-5).
    "a cusp on the grid": (dict(m1=8.00102, m2=10.4347, m3=15.8181, m4=48.7105, k1=15919.8, k2=5369.5,
                                k3=9380.62, k4=7750.48, k5=37892.8, c1=789.559, c2=1279.68, c4=918.166),
                           dict(a=2329740.0, b=1.03626, c=32531.9, d=1.13203, e=0.694523), 0.1353),
    # b = 0.65: a sharp active peak at 1 ms, after the fine window's impact: simulate's grid 1.9e-5 low.
    "a sharp active peak": (dict(m1=12.4329, m2=3.8359, m3=28.7518, m4=73.5441, k1=14807.8, k2=13632.6,
                                 k3=26245.4, k4=14946.2, k5=46407.8, c1=508.947, c2=211.01, c4=5117.12),
                            dict(a=1226440.0, b=0.650435, c=46107.1, d=0.469661, e=2.46089), 2.88138),
}


@pytest.mark.slow
def test_wide_random_draws_that_failed_match_the_reference():
    """The batch and simulate on WIDE_DRAWS against the scipy reference: every metric that exists
    within 1e-5, times within 10 us (or, for a flat peak, where the reference's F is within 1e-6 of
    the peak: tests/test_properties.py), and the same metrics missing. Eight members, two chunks of
    the module's one chunk shape."""
    import reference as ref

    draws = list(WIDE_DRAWS.values())
    bodies = wj.Body(**{k: np.array([b[k] for b, _, _ in draws]) for k in wj.Body.FIELDS})
    shoes = wj.Shoe(**{k: np.array([s[k] for _, s, _ in draws]) for k in wj.Shoe.FIELDS})
    batch = wj.simulate_batch(bodies, shoes, np.array([v for *_, v in draws]), chunk_size=CHUNK)
    assert np.all(batch.status == 0)
    for row, (name, (body, shoe, v0)) in enumerate(WIDE_DRAWS.items()):
        expected = ref.metrics(body=body, shoe=shoe, v0=v0, with_max_loading_rate=True)
        *_, dense, ref_body, ref_shoe, area = ref.solve(body, shoe, v0)
        force = ref._force_at(dense, ref_shoe, area)
        single, status = _single(wj.Body(**body), wj.Shoe(**shoe), v0)
        assert status == 0
        for source, got in (("batch", {k: float(getattr(batch.metrics, k)[row]) for k in wj.METRIC_KEYS}),
                            ("simulate", {k: float(getattr(single, k)) for k in wj.METRIC_KEYS})):  # fmt: skip
            # A take-off before the "active peak": that is a second touchdown, not in the contract (docs/metrics.md).
            lands_again = expected.get("contact_time", np.inf) < expected.get("active_time", -np.inf)
            for key in ("impact_peak", "impact_time", "active_peak", "active_time", "max_loading_rate",
                        "contact_time"):  # fmt: skip
                if key.startswith("active") and ("impact_peak" not in expected or lands_again):
                    continue  # the reference looks for an active peak only after an impact peak
                if key not in expected:
                    assert np.isnan(got[key]), (name, source, key, got[key])
                elif key.endswith("_time"):
                    peak = expected.get(key.replace("_time", "_peak"))
                    flat = peak is not None and force(got[key]) > peak * (1 - 1e-6)
                    assert abs(got[key] - expected[key]) < 10e-6 or flat, (name, source, key, got[key], expected[key])
                else:
                    assert got[key] == pytest.approx(expected[key], rel=1e-5), (name, source, key, got[key])


@pytest.mark.slow
def test_batch_of_one_body_at_a_list_of_velocities():
    res = wj.simulate_batch(wj.Body(), wj.Shoe.hard(), [0.4, 0.8], chunk_size=CHUNK)
    assert res.shape == (2,) and np.all(res.status == 0)
    assert res.metrics.impact_peak[1] > res.metrics.impact_peak[0]  # faster touchdown, larger peak


def test_csv_round_trip(tmp_path):
    res = wj.sweep(wj.Body(), wj.Shoe.hard(), k2=[4e3, 8e3], v0=[0.3, 0.6, 1.0], chunk_size=CHUNK)
    path = tmp_path / "sweep.csv"
    res.to_csv(path)
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6
    points = res.points()
    for flat, row in enumerate(rows):
        idx = np.unravel_index(flat, res.shape)
        assert float(row["k2"]) == points["k2"][idx] and float(row["v0"]) == points["v0"][idx]
        for name, key in wj.METRIC_KEYS.items():
            value = getattr(res.metrics, name)[idx]
            assert (row[key] == "" and np.isnan(value)) or float(row[key]) == value, key
        assert int(row["status"]) == res.status[idx]
        assert bool(int(row["took_off"])) == bool(res.metrics.took_off[idx])
    assert not [p for p in tmp_path.iterdir() if p.name != "sweep.csv"]  # no temporary left behind


@pytest.mark.slow
def test_one_compile_per_shape_and_padded_last_chunk():
    shoe = wj.Shoe.hard()
    wj.sweep(wj.Body(), shoe, v0=np.linspace(0.3, 1.0, 5), chunk_size=4, save_dt=1e-4)
    chunk = _sweep._grid_chunk()
    before = eqx.debug.get_num_traces(chunk)
    res = wj.sweep(wj.Body(c1=250.0), wj.Shoe.soft(), k3=np.linspace(8e3, 12e3, 7), chunk_size=4, save_dt=1e-4)
    assert eqx.debug.get_num_traces(chunk) == before, "a sweep with the same chunk shape must not retrace"
    assert res.chunks_computed == 2 and res.status.shape == (7,)
    m, _ = _single(wj.Body(c1=250.0, k3=12e3), wj.Shoe.soft(), 0.6)
    np.testing.assert_allclose(res.metrics.active_peak[-1], m.active_peak, rtol=1e-12)  # the padded chunk


@pytest.mark.slow
def test_failing_members_are_flagged_and_the_rest_finish():
    n = 4
    columns = {f: np.full(n, float(getattr(wj.Body(), f))) for f in wj.Body.FIELDS}
    columns["m1"][1] = -1.0  # invalid value: flagged, not raised
    columns["c1"][2] = 3e7  # a very stiff leg damper: needs far more steps than max_steps allows
    # Built by unflattening, which (unlike Body(...)) does not validate: the batch must flag it.
    bodies = jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(wj.Body()), list(columns.values()))
    v0s = np.array([0.5, 0.6, 0.7, -0.5])  # member 3: invalid touchdown velocity (moving up), as in simulate
    res = wj.simulate_batch(bodies, wj.Shoe.hard(), v0s, max_steps=400, chunk_size=CHUNK)
    assert res.status.tolist() == [0, 1, 2, 1]
    assert res.failures() == {"invalid input": 2, "maximum number of solver steps reached": 1}
    for name in wj.METRIC_KEYS:
        assert np.all(np.isnan(getattr(res.metrics, name)[1:])), name
    assert not res.metrics.has_impact_peak[1:].any()
    # The healthy member is untouched by its failing neighbours: equal to a batch of itself alone ...
    alone = wj.simulate_batch(wj.Body(), wj.Shoe.hard(), np.array([0.5]), max_steps=400, chunk_size=CHUNK)
    np.testing.assert_allclose(res.metrics.impact_peak[0], alone.metrics.impact_peak[0], rtol=1e-12)
    # ... and to simulate within the accuracy contract (the batch samples at solver steps, not a grid).
    m, status = _single(wj.Body(), wj.Shoe.hard(), 0.5, max_steps=400)
    assert status == 0
    np.testing.assert_allclose(res.metrics.impact_peak[0], m.impact_peak, rtol=1e-6)


def test_member_outgrowing_the_default_step_buffer_is_rerun_not_failed():
    # c1 = 3e4 N s/m needs ~580 steps for 0.25 s, more than the default buffer (256): the batch reruns
    # that member with simulate's own step limit instead of flagging it.
    c1 = np.array([300.0, 3e4, 300.0, 300.0])
    res = wj.simulate_batch(wj.Body(c1=c1), wj.Shoe.hard(), np.array([0.5, 0.6, 0.7, 0.8]), chunk_size=CHUNK)
    assert res.status.tolist() == [0, 0, 0, 0]
    assert res.num_steps[1] > _sweep.BatchSettings.checked(0.25, 2.0, None, 1e-7, 1e-10, None).max_steps > res.num_steps[0]
    for i in range(4):
        m, status = _single(wj.Body(c1=float(c1[i])), wj.Shoe.hard(), 0.5 + 0.1 * i)
        assert status == 0
        np.testing.assert_allclose(res.metrics.impact_peak[i], m.impact_peak, rtol=1e-6)
        np.testing.assert_allclose(res.metrics.active_peak[i], m.active_peak, rtol=1e-6)


def test_bad_sweep_arguments_raise_one_line_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown sweep parameter 'k9'"):
        wj.sweep(k9=[1.0])
    with pytest.raises(ValueError, match="r_lm sets m1 and m2"):
        wj.sweep(m1=[6.0], r_lm=[1.0])
    with pytest.raises(ValueError, match="needs out="):
        wj.sweep(v0=[0.5], resume=True)
    out = tmp_path / "runs" / "run"  # out= is created with its parents, like mkdir -p
    v0s = [0.5, 0.6, 0.7, 0.8]
    wj.sweep(v0=v0s, out=out, chunk_size=CHUNK)
    assert {p.name for p in out.iterdir()} == {".lock", "manifest.json", "chunk_000000.npz"}  # .lock: the folder claim
    with pytest.raises(ValueError, match="already holds a sweep"):
        wj.sweep(v0=v0s, out=out, chunk_size=CHUNK)
    with pytest.raises(ValueError, match="different sweep"):
        wj.sweep(v0=v0s[:3] + [0.9], out=out, resume=True, chunk_size=CHUNK)


_CHILD = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    import wobblejax as wj
    from wobblejax import _sweep
    from wobblejax._programs import enable_compilation_cache
    enable_compilation_cache()
    inner = _sweep._finish_chunk
    def slow(*a, **k):  # make each chunk slow enough to be killed half way
        time.sleep(0.4)
        return inner(*a, **k)
    _sweep._finish_chunk = slow
    wj.sweep(wj.Body(), wj.Shoe.hard(), v0=np.linspace(0.2, 1.2, 32), chunk_size=4, out=sys.argv[1], progress=False)
    """
)


def test_sigkill_then_resume_loses_nothing_and_recomputes_nothing(tmp_path):
    out = tmp_path / "sweep"
    env = dict(os.environ, JAX_ENABLE_X64="1", JAX_PLATFORMS="cpu")
    child = subprocess.Popen([sys.executable, "-c", _CHILD, str(out)], env=env, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(out.glob("chunk_*.npz"))) < 3 and child.poll() is None:
        time.sleep(0.02)
    child.send_signal(signal.SIGKILL)
    _, err = child.communicate(timeout=60)
    assert child.returncode == -signal.SIGKILL, err.decode()[-2000:]
    done = sorted(out.glob("chunk_*.npz"))
    assert 3 <= len(done) < 8, f"the kill should land half way, found {len(done)} of 8 chunks"
    stamps = {p.name: p.stat().st_mtime_ns for p in done}

    res = wj.sweep(wj.Body(), wj.Shoe.hard(), v0=np.linspace(0.2, 1.2, 32), chunk_size=4, out=out, resume=True)
    assert res.chunks_loaded == len(done) and res.chunks_computed == 8 - len(done)
    assert {p.name: p.stat().st_mtime_ns for p in done} == stamps, "finished chunks must not be rewritten"
    fresh = wj.sweep(wj.Body(), wj.Shoe.hard(), v0=np.linspace(0.2, 1.2, 32), chunk_size=4)
    for name in FIELDS + ["status"]:
        a = res.status if name == "status" else getattr(res.metrics, name)
        b = fresh.status if name == "status" else getattr(fresh.metrics, name)
        np.testing.assert_array_equal(a, b, err_msg=name)
    again = wj.sweep(wj.Body(), wj.Shoe.hard(), v0=np.linspace(0.2, 1.2, 32), chunk_size=4, out=out, resume=True)
    assert again.chunks_computed == 0 and again.chunks_loaded == 8
    # a chunk file damaged outside wobblejax (cut short) is computed again, not a crash
    damaged = out / "chunk_000001.npz"
    damaged.write_bytes(damaged.read_bytes()[:100])
    repaired = wj.sweep(wj.Body(), wj.Shoe.hard(), v0=np.linspace(0.2, 1.2, 32), chunk_size=4, out=out, resume=True)
    assert repaired.chunks_computed == 1 and repaired.chunks_loaded == 7
    np.testing.assert_array_equal(repaired.metrics.impact_peak, fresh.metrics.impact_peak)


def test_cli_sweep_writes_csv_and_plot(tmp_path, capsys):
    csv_path, png = tmp_path / "s.csv", tmp_path / "s.png"
    argv = ["sweep", "v0=0.4:0.8:3", "k1=5e3,7e3", "--shoe", "soft", "--chunk-size", str(CHUNK)]
    rc = cli_main(argv + ["--csv", str(csv_path), "--plot", str(png)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "6 grid points (3x2); all ok" in text
    with open(csv_path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    pairs = np.array([(float(r["v0"]), float(r["k1"])) for r in rows][:3])
    np.testing.assert_allclose(pairs, [(0.4, 5e3), (0.4, 7e3), (0.6, 5e3)], rtol=1e-15)
    assert png.stat().st_size > 10_000
    api = wj.sweep(wj.Body(), wj.Shoe.soft(), v0=np.array([0.4, 0.6, 0.8]), k1=[5e3, 7e3], chunk_size=CHUNK)
    assert float(rows[-1]["impact_peak_N"]) == pytest.approx(float(api.metrics.impact_peak[-1, -1]), rel=1e-12)
    m, _ = _single(wj.Body(k1=7e3), wj.Shoe.soft(), 0.8)
    assert float(rows[-1]["impact_peak_N"]) == pytest.approx(float(m.impact_peak), rel=1e-6)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["sweep", "v0=1:2"], "start:stop:count"),
        (["sweep", "m1=-1,6"], "m1 must be finite and > 0"),
        (["sweep", "q=1,2"], "unknown sweep parameter 'q'"),
        (["sweep", "v0=0.5", "--resume"], "--resume needs --out"),
    ],
)
def test_cli_sweep_bad_input(argv, message, capsys, tmp_path):
    assert cli_main(argv + ["--csv", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())
