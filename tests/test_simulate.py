"""The simulator against an independent scipy DOP853 reference (tests/reference.py)."""

import jax
import numpy as np
import pytest
import reference as ref

import wobblejax as wj

SHOES = {"hard": (wj.Shoe.hard, ref.HARD), "soft": (wj.Shoe.soft, ref.SOFT)}


def _random_case(seed):
    rng = np.random.default_rng(seed)
    body = {k: v * rng.uniform(0.7, 1.3) for k, v in ref.TABLE1.items()}
    shoe = dict(ref.HARD if seed % 2 else ref.SOFT)
    shoe.update(a=shoe["a"] * rng.uniform(0.6, 1.5), b=rng.uniform(1.2, 1.7), c=shoe["c"] * rng.uniform(0.6, 1.5),
                d=rng.uniform(0.6, 0.9), e=rng.uniform(0.9, 1.2))  # fmt: skip
    return body, shoe, rng.uniform(0.3, 1.0)


@pytest.mark.parametrize("name", SHOES)
def test_trace_matches_reference(name):
    make, ref_shoe = SHOES[name]
    run = wj.simulate(wj.Body(), make())
    ts, grf, states, *_ = ref.solve(shoe=ref_shoe)
    np.testing.assert_allclose(run.ts, ts, atol=1e-15)
    np.testing.assert_allclose(run.grf, grf, rtol=0, atol=1e-4 * grf.max())
    np.testing.assert_allclose(run.states[:, :4], states[:, :4], rtol=0, atol=2e-8)  # m (20 nm)
    assert run.grf.shape == (2501,) and run.states.shape == (2501, 8)
    assert int(run.status) == 0


def _assert_metrics_close(m, expected):
    for peak, time in (("impact_peak", "impact_time"), ("active_peak", "active_time")):
        assert float(getattr(m, peak)) == pytest.approx(expected[peak], rel=1e-5), peak
        assert abs(float(getattr(m, time)) - expected[time]) < 10e-6, time
    np.testing.assert_allclose(m.loading_rate, expected["impact_peak"] / expected["impact_time"], rtol=2e-5)


@pytest.mark.parametrize("name", SHOES)
def test_metrics_match_reference_at_defaults(name):
    make, ref_shoe = SHOES[name]
    m = wj.metrics(wj.simulate(wj.Body(), make()))
    _assert_metrics_close(m, ref.metrics(shoe=ref_shoe))
    assert bool(m.has_impact_peak) and bool(m.has_active_peak)


@pytest.mark.parametrize("seed", range(6))
def test_metrics_match_reference_at_random_parameters(seed):
    body, shoe, v0 = _random_case(seed)
    expected = ref.metrics(body=body, shoe=shoe, v0=v0)
    m = wj.metrics(wj.simulate(wj.Body(**body), wj.Shoe(**shoe), v0=v0))
    assert "impact_peak" in expected, "the draw should have an impact peak"
    _assert_metrics_close(m, expected)


CUSP = dict(b=0.5175, e=0.5)  # e < 1: |v1|^e has an unbounded derivative where v1 changes sign, after the peak


@pytest.mark.parametrize("change, v0", [(dict(b=0.75), 1.0), (dict(b=0.67, e=0.31), 1.0), (dict(d=0.375), 1.0),
                                       (dict(d=0.5625), 1.0), (CUSP, 1.0)])
@pytest.mark.slow
def test_impact_within_a_few_samples_of_touchdown_matches_reference(change, v0):
    """Impacts at 1.1, 0.75 and 0.92 ms: on the 0.1 ms grid alone the maximum loading rate was 44% and
    76% high and the impact time 2.6% early (issue 15); the fine first 2 ms must hold the contract.
    With d = 0.375 the 20% level comes 6 us after touchdown: on uniform 10 us fine samples the
    maximum loading rate was 2.3x the reference's; with d = 0.5625 the impact comes at 3.8 ms, after
    the fine window, but the 20% level inside its first 0.1 ms: the grid alone was 1.2e-4 low (both
    found by tests/test_properties.py). CUSP: the interpolant of the 10 us samples does not follow
    F past the peak, where v1 changes sign: unpolished, the impact peak was 1.1e-4 high; on a 10 us
    save grid (which had no geometric head) the maximum loading rate was 32% high."""
    expected = ref.metrics(shoe={**ref.HARD, **change}, v0=v0, with_max_loading_rate=True)
    shoe = wj.replace(wj.Shoe.hard(), **change)
    for save_dt in (1e-4, 5e-4) + ((1e-5,) if change is CUSP else ()):  # and independent of the save step
        m = wj.metrics(wj.simulate(wj.Body(), shoe, v0=v0, save_dt=save_dt))
        assert float(m.impact_peak) == pytest.approx(expected["impact_peak"], rel=1e-5), save_dt
        assert abs(float(m.impact_time) - expected["impact_time"]) < 10e-6, save_dt
        assert float(m.max_loading_rate) == pytest.approx(expected["max_loading_rate"], rel=1e-5), save_dt
        if save_dt == 1e-4 and "contact_time" in expected:  # the contact time (2.3 and 1.6 ms) is refined on the samples: save-step bound
            assert abs(float(m.contact_time) - expected["contact_time"]) < 10e-6, save_dt
        np.testing.assert_allclose(m.loading_rate, expected["impact_peak"] / expected["impact_time"], rtol=2e-5)


#: m1, m2 at 0.3x Table 1 on a soft-rising shoe: the foot leaves the ground at 0.92 ms and lands
#: again 72 us later, between the 0.9 and 1.0 ms samples (found by tests/test_properties.py).
FLIGHT = (dict(m1=1.9090905228882102, m2=1.8, m3=36.156636601204184, m4=59.557360072193376, k1=9963.28765999544,
               k2=6600.0, k3=12003.556204895944, k4=14578.200792742273, k5=26240.761426936093,
               c1=720.5853048676867, c2=1484.7346970250537, c4=1192.5525643492542),
          dict(a=410129.72387625324, b=0.5287578576678859, c=60000.0, d=0.225, e=0.990823777765802), 0.9871644336793508)


def test_a_flight_between_grid_samples_is_found():
    """The take-off of a 72 us flight inside the first 2 ms, where no 0.1 ms sample is airborne: on
    the grid alone simulate saw no take-off; the batch's steps saw it. Reference: the first zero of
    the scipy solution's GRF on 1 us samples, by brentq."""
    from scipy.optimize import brentq

    body, shoe, v0 = FLIGHT
    *_, dense, ref_body, ref_shoe, area = ref.solve(body, shoe, v0, t1=0.002)
    force = ref._force_at(dense, ref_shoe, area)
    ts = np.arange(1e-4, 2e-3, 1e-6)  # after the impact peak (44 us)
    f = np.array([force(t) for t in ts])
    k = int(np.argmax((f[:-1] > 0) & (f[1:] <= 0)))
    assert f[k] > 0 and f[k + 1] <= 0
    expected = brentq(lambda t: force(t) - 1e-9, ts[k], ts[k + 1], xtol=1e-14)
    assert 0.9e-3 < expected < 1.0e-3  # between two grid samples, with F > 0 at both
    m = wj.metrics(wj.simulate(wj.Body(**body), wj.Shoe(**shoe), v0=v0))
    assert bool(m.took_off)
    assert abs(float(m.contact_time) - expected) < 10e-9


def test_peaks_do_not_depend_on_save_step():
    fine = wj.metrics(wj.simulate(wj.Body(), wj.Shoe.hard(), save_dt=1e-4))
    coarse = wj.metrics(wj.simulate(wj.Body(), wj.Shoe.hard(), save_dt=5e-4))
    assert float(coarse.impact_peak) == pytest.approx(float(fine.impact_peak), rel=1e-5)
    assert abs(float(coarse.impact_time) - float(fine.impact_time)) < 5e-6


def test_max_loading_rate_against_reference_slope():
    ts, grf, *_ = ref.solve(shoe=ref.HARD, dt=1e-6, t1=0.02)
    peak = grf[: np.argmax(grf) + 1]
    slope = np.gradient(peak, ts[: len(peak)])
    band = (peak >= 0.2 * peak.max()) & (peak <= 0.8 * peak.max())
    m = wj.metrics(wj.simulate(wj.Body(), wj.Shoe.hard()))
    assert float(m.max_loading_rate) == pytest.approx(slope[band].max(), rel=1e-4)


def test_user_initial_state():
    y0 = np.array([0.0, 0.0, 0.001, 0.002, 0.5, 0.6, 0.7, 0.8])
    run = wj.simulate(wj.Body(), wj.Shoe.hard(), y0=y0)
    ts, grf, *_ = ref.solve(y0=y0)
    np.testing.assert_allclose(run.grf, grf, rtol=0, atol=1e-4 * grf.max())


@pytest.mark.slow
def test_jit_vmap():
    # Gradients through simulate + metrics are tested against finite differences in test_gradients.
    body, shoe = wj.Body(), wj.Shoe.hard()
    v0s = np.array([0.4, 0.6, 0.8])
    batched = jax.vmap(lambda v: wj.metrics(wj.simulate(body, shoe, v0=v)).impact_peak)(v0s)
    single = [float(wj.metrics(wj.simulate(body, shoe, v0=v)).impact_peak) for v in v0s]
    np.testing.assert_allclose(batched, single, rtol=1e-12)
    assert np.all(np.diff(batched) > 0)


def test_missing_features_are_nan_with_flags():
    # No damping in the contact and a very soft heel: the GRF rises without a peak in 50 ms.
    run = wj.simulate(wj.Body(), wj.Shoe(a=2e4, b=1.0, c=0.0, d=1.0, e=1.0), t1=0.25)
    m = wj.metrics(run)
    assert not bool(m.has_impact_peak)
    assert np.isnan(float(m.impact_peak)) and np.isnan(float(m.loading_rate))
    assert not bool(m.took_off) and np.isnan(float(m.contact_time))
