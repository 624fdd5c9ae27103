"""An independent reference for the tests: the section-2 model in plain numpy, solved with scipy.

Written apart from the package (no wobblejax imports) so that the tests compare two implementations.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar

G = 9.81
TABLE1 = dict(m1=6.15, m2=6.0, m3=12.58, m4=50.34, k1=6e3, k2=6e3, k3=10e3, k4=10e3, k5=18e3,
              c1=300.0, c2=650.0, c4=1900.0)  # fmt: skip
SOFT = dict(a=1.0e6, b=1.56, c=2.0e4, d=0.73, e=1.0)
HARD = dict(a=1.0e6, b=1.38, c=2.0e4, d=0.75, e=1.0)


def grf(x1, v1, shoe, area):
    x1 = np.asarray(x1, float)
    v1 = np.asarray(v1, float)
    xp = np.where(x1 > 0, x1, 0.0)
    force = area * (shoe["a"] * xp ** shoe["b"] + shoe["c"] * xp ** shoe["d"] * np.sign(v1) * np.abs(v1) ** shoe["e"])
    return np.where(x1 > 0, np.maximum(force, 0.0), 0.0)


def rhs(t, y, p, shoe, area):
    x1, x2, x3, x4, v1, v2, v3, v4 = y
    f = float(grf(x1, v1, shoe, area))
    a1 = (p["m1"] * G - f - p["k1"] * (x1 - x3) - p["k2"] * (x1 - x2) - p["c1"] * (v1 - v3)
          - p["c2"] * (v1 - v2)) / p["m1"]  # fmt: skip
    a2 = (p["m2"] * G + p["k2"] * (x1 - x2) - p["k3"] * (x2 - x3) + p["c2"] * (v1 - v2)) / p["m2"]
    a3 = (p["m3"] * G + p["k1"] * (x1 - x3) + p["k3"] * (x2 - x3) - (p["k4"] + p["k5"]) * (x3 - x4)
          + p["c1"] * (v1 - v3) - p["c4"] * (v3 - v4)) / p["m3"]  # fmt: skip
    a4 = (p["m4"] * G + (p["k4"] + p["k5"]) * (x3 - x4) + p["c4"] * (v3 - v4)) / p["m4"]
    return [v1, v2, v3, v4, a1, a2, a3, a4]


def solve(body=None, shoe=None, v0=0.6, t1=0.25, area=2.0, dt=1e-4, rtol=1e-10, atol=1e-13, y0=None):
    """Dense DOP853 solution; returns (ts, grf, states, dense) with dense(t) -> state."""
    body = {**TABLE1, **(body or {})}
    shoe = shoe or HARD
    y0 = [0.0] * 4 + [v0] * 4 if y0 is None else list(y0)
    n = int(round(t1 / dt)) + 1
    ts = np.linspace(0.0, t1, n)
    sol = solve_ivp(rhs, (0.0, t1), y0, method="DOP853", rtol=rtol, atol=atol, t_eval=ts, dense_output=True,
                    args=(body, shoe, area))  # fmt: skip
    assert sol.success, sol.message
    force = grf(sol.y[0], sol.y[4], shoe, area)
    return ts, force, sol.y.T, lambda t: sol.sol(t), body, shoe, area


def _force_at(dense, shoe, area):
    return lambda t: float(grf(dense(t)[0], dense(t)[4], shoe, area))


def metrics(body=None, shoe=None, v0=0.6, t1=0.25, area=2.0):
    """Impact peak (first local max in 50 ms), active peak (max after the following minimum), both
    refined with a bounded scalar search on the dense solution; contact time by brentq."""
    ts, force, _, dense, body, shoe, area = solve(body, shoe, v0, t1, area)
    f_at = _force_at(dense, shoe, area)
    out = {}
    inner = np.arange(1, len(ts) - 1)
    local_max = inner[(force[inner] > force[inner - 1]) & (force[inner] >= force[inner + 1])]
    local_min = inner[(force[inner] < force[inner - 1]) & (force[inner] <= force[inner + 1])]
    impact = [i for i in local_max if ts[i] <= 0.05]
    if impact:
        i = impact[0]
        r = minimize_scalar(lambda t: -f_at(t), bounds=(ts[i - 1], ts[i + 1]), method="bounded",
                            options={"xatol": 1e-12})  # fmt: skip
        out["impact_peak"], out["impact_time"] = -r.fun, r.x
        minima = [j for j in local_min if j > i]
        j0 = minima[0] if minima else len(ts)
        if j0 < len(ts):
            j = j0 + 1 + int(np.argmax(force[j0 + 1:]))
            r = minimize_scalar(lambda t: -f_at(t), bounds=(ts[j - 1], ts[min(j + 1, len(ts) - 1)]),
                                method="bounded", options={"xatol": 1e-12})  # fmt: skip
            out["active_peak"], out["active_time"] = -r.fun, r.x
        off = [k for k in range(i, len(ts) - 1) if force[k] > 0 and force[k + 1] <= 0]
        if off:
            k = off[0]
            out["contact_time"] = brentq(lambda t: float(dense(t)[0]) if False else f_at(t) - 1e-9, ts[k], ts[k + 1])
    return out
