"""Property tests (hypothesis) over wide Body/Shoe/v0 draws: what must hold for every member.

Ranges: every Body and Shoe field 0.3x-3x its Table 1 / Table 2 (hard shoe) value (the exponents
b, d, e at most 4, their valid range), v0 0.05-3 m/s.
Each example draws a batch of members, so that the compiled shapes (a vmapped simulate of 4, a
batch chunk of 4) are compiled once for the whole test.
"""

import jax
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import wobblejax as wj

MEMBERS = 4
BODY, SHOE = wj.Body(), wj.Shoe.hard()
NAMES = list(wj.Body.FIELDS) + list(wj.Shoe.FIELDS)
BASE = {n: float(getattr(BODY, n)) for n in wj.Body.FIELDS} | {n: float(getattr(SHOE, n)) for n in wj.Shoe.FIELDS}
FLAGS = {"impact_peak": "has_impact_peak", "impact_time": "has_impact_peak", "loading_rate": "has_impact_peak",
         "max_loading_rate": "has_impact_peak", "active_peak": "has_active_peak", "active_time": "has_active_peak",
         "contact_time": "took_off"}  # fmt: skip
TIMES = ("impact_time", "active_time", "contact_time")

# Scales of each field; the contact law's exponents b, d, e are valid up to 4 (so b stops at 2.9x).
member = st.tuples(*[st.floats(0.3, min(3.0, 4.0 / BASE[n]) if n in "bde" else 3.0) for n in NAMES],
                   st.floats(0.05, 3.0))  # fmt: skip


@jax.jit
def _simulate_all(values, v0):
    def one(vals, v):
        body = wj.Body(**{n: vals[i] for i, n in enumerate(wj.Body.FIELDS)})
        shoe = wj.Shoe(**{n: vals[len(wj.Body.FIELDS) + i] for i, n in enumerate(wj.Shoe.FIELDS)})
        run = wj.simulate(body, shoe, v0=v, throw=False)
        return run.grf, run.status, wj.metrics(run)

    return jax.vmap(one)(values, v0)


def _bounced(m, k) -> bool:
    """The GRF returned to zero before the active peak: that "active peak" is a second touchdown."""
    return bool(m.took_off[k]) and bool(m.has_active_peak[k]) and float(m.contact_time[k]) < float(m.active_time[k])


@pytest.mark.slow
@settings(max_examples=20, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(member, min_size=MEMBERS, max_size=MEMBERS))
def test_every_member_is_sound_and_simulate_equals_the_batch(draws):
    scales = np.array([d[:-1] for d in draws])
    values = scales * np.array([BASE[n] for n in NAMES])
    v0 = np.array([d[-1] for d in draws])
    grf, status, m = _simulate_all(values, v0)
    grf, status = np.asarray(grf), np.asarray(status)
    cols = {n: values[:, i] for i, n in enumerate(NAMES)}
    batch = wj.simulate_batch(wj.Body(**{n: cols[n] for n in wj.Body.FIELDS}),
                              wj.Shoe(**{n: cols[n] for n in wj.Shoe.FIELDS}), v0, chunk_size=MEMBERS)  # fmt: skip
    np.testing.assert_array_equal(batch.status, status)
    assert set(status.tolist()) <= {0, 2}, status  # valid inputs: ok, or the step limit
    for k in range(MEMBERS):
        where = dict(zip(NAMES, values[k], strict=True)) | {"v0": v0[k]}
        if status[k] == 2:  # the step limit, in simulate as in the batch (asserted above): nothing to compare
            continue
        assert np.all(np.isfinite(grf[k])) and np.all(grf[k] >= 0), where
        for res in (m, batch.metrics):
            for name, flag in FLAGS.items():
                value, has = float(getattr(res, name)[k]), bool(getattr(res, flag)[k])
                assert not np.isinf(value), (name, where)
                assert np.isnan(value) != has, (name, value, has, where)
        for name in FLAGS:
            if name.startswith("active") and _bounced(m, k):
                continue  # a second touchdown after a flight phase: not part of the contract (README)
            a, b = float(getattr(m, name)[k]), float(getattr(batch.metrics, name)[k])
            if np.isnan(a) or np.isnan(b):
                assert np.isnan(a) and np.isnan(b), (name, a, b, where)
            elif name in TIMES:
                assert abs(a - b) < 10e-6, (name, a, b, where)
            else:
                assert a == pytest.approx(b, rel=1e-5), (name, a, b, where)
