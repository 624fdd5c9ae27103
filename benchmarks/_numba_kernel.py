"""A compiled per-simulation kernel for the benchmark: the section-2 model, Dormand-Prince 5(4), numba.

Benchmark-only (numba is the ``bench`` extra). Written apart from the package so that the benchmark
compares two implementations of the same model. One simulation per ``prange`` iteration, all cores.
"""

from __future__ import annotations

import math

import numba
import numpy as np

G = 9.81
# Parameter vector layout: m1 m2 m3 m4 k1 k2 k3 k4 k5 c1 c2 c4 a b c d e area
NPAR = 18

# Dormand-Prince 5(4) tableau (Dormand & Prince 1980), with Hairer's 4th-order dense output.
C2, C3, C4, C5 = 1 / 5, 3 / 10, 4 / 5, 8 / 9
A21 = 1 / 5
A31, A32 = 3 / 40, 9 / 40
A41, A42, A43 = 44 / 45, -56 / 15, 32 / 9
A51, A52, A53, A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
A61, A62, A63, A64, A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
A71, A73, A74, A75, A76 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
E1, E3, E4, E5, E6, E7 = 71 / 57600, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40
D1, D3, D4 = -12715105075 / 11282082432, 87487479700 / 32700410799, -10690763975 / 1880347072
D5, D6, D7 = 701980252875 / 199316789632, -1453857185 / 822651844, 69997945 / 29380423


@numba.njit(cache=True, fastmath=False, inline="always")
def _grf(x1, v1, p):
    if x1 <= 0.0:
        return 0.0
    sv = 0.0
    if v1 > 0.0:
        sv = v1 ** p[16]
    elif v1 < 0.0:
        sv = -((-v1) ** p[16])
    f = p[17] * (p[12] * x1 ** p[13] + p[14] * x1 ** p[15] * sv)
    return f if f > 0.0 else 0.0


@numba.njit(cache=True, inline="always")
def _rhs(y, p, out):
    x1, x2, x3, x4, v1, v2, v3, v4 = y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7]
    f = _grf(x1, v1, p)
    leg = p[4] * (x1 - x3) + p[9] * (v1 - v3)
    lw = p[5] * (x1 - x2) + p[10] * (v1 - v2)
    ul = p[6] * (x2 - x3)
    uw = (p[7] + p[8]) * (x3 - x4) + p[11] * (v3 - v4)
    out[0], out[1], out[2], out[3] = v1, v2, v3, v4
    out[4] = G - (f + leg + lw) / p[0]
    out[5] = G + (lw - ul) / p[1]
    out[6] = G + (leg + ul - uw) / p[2]
    out[7] = G + uw / p[3]


@numba.njit(cache=True)
def _dfdt(y, p, k):
    """dF/dt along the flow, by a central difference of F along the vector field (for peak refinement)."""
    _rhs(y, p, k)
    h = 1e-7
    fp = _grf(y[0] + h * k[0], y[4] + h * k[4], p)
    fm = _grf(y[0] - h * k[0], y[4] - h * k[4], p)
    return (fp - fm) / (2 * h)


@numba.njit(cache=True)
def _refine(ts, f, dfs, j):
    """Maximum of the cubic Hermite interpolant of (F, dF/dt) around sample j; returns (t, F)."""
    n = ts.shape[0]
    i = j if dfs[j] > 0 else j - 1
    if i < 0 or i > n - 2 or not (dfs[i] > 0 and dfs[i + 1] <= 0):
        return ts[j], f[j]
    h = ts[i + 1] - ts[i]
    f0, f1, d0, d1 = f[i], f[i + 1], h * dfs[i], h * dfs[i + 1]
    # p(s) = f0 + d0 s + c2 s^2 + c3 s^3
    c2 = 3 * (f1 - f0) - 2 * d0 - d1
    c3 = 2 * (f0 - f1) + d0 + d1
    s = d0 / (d0 - d1)
    for _ in range(8):
        g = d0 + 2 * c2 * s + 3 * c3 * s * s
        gg = 2 * c2 + 6 * c3 * s
        if gg >= 0:
            break
        s = min(max(s - g / gg, 0.0), 1.0)
    return ts[i] + s * h, f0 + d0 * s + c2 * s * s + c3 * s * s * s


@numba.njit(cache=True)
def simulate_one(p, v0, ts, rtol, atol, out, at_steps=False):
    """Integrate one touchdown from 0 to ts[-1], sampling at ts (s) with the dense output, or, if
    ``at_steps``, at the accepted steps themselves (no interpolation, as wobblejax's batch path); write
    impact peak/time, active peak/time (N, s) and the accepted step count to out[0:5]."""
    t1 = ts[-1]
    if at_steps:
        ts = np.empty(4097)
        ts[0] = 0.0
    n = ts.shape[0]
    y = np.zeros(8)
    for i in range(4, 8):
        y[i] = v0
    kk = np.empty((7, 8))
    k1, k2, k3, k4, k5, k6, k7 = kk[0], kk[1], kk[2], kk[3], kk[4], kk[5], kk[6]
    yt, yn = np.empty(8), np.empty(8)
    ys = np.empty((n, 8))
    _rhs(y, p, k1)
    t, h, steps, isave = 0.0, 1e-5, 0, 0
    ys[0, :] = y
    isave = 1
    while t < t1 and steps < 100000:
        if t + h > t1:
            h = t1 - t
        for i in range(8):
            yt[i] = y[i] + h * A21 * k1[i]
        _rhs(yt, p, k2)
        for i in range(8):
            yt[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i])
        _rhs(yt, p, k3)
        for i in range(8):
            yt[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i])
        _rhs(yt, p, k4)
        for i in range(8):
            yt[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i])
        _rhs(yt, p, k5)
        for i in range(8):
            yt[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i])
        _rhs(yt, p, k6)
        for i in range(8):
            yn[i] = y[i] + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i])
        _rhs(yn, p, k7)
        err = 0.0
        for i in range(8):
            sk = atol + rtol * max(abs(y[i]), abs(yn[i]))
            e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]) / sk
            err += e * e
        err = math.sqrt(err / 8)
        if err <= 1.0:
            tn = t + h
            if at_steps and isave < n:
                ts[isave] = tn
                ys[isave, :] = yn
                isave += 1
            # dense output at the save times in (t, tn]
            while not at_steps and isave < n and ts[isave] <= tn + 1e-15:
                th = (ts[isave] - t) / h
                th1 = 1.0 - th
                for i in range(8):
                    r2 = yn[i] - y[i]
                    r3 = h * k1[i] - r2
                    r4 = r2 - h * k7[i] - r3
                    r5 = h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i])
                    ys[isave, i] = y[i] + th * (r2 + th1 * (r3 + th * (r4 + th1 * r5)))
                isave += 1
            t = tn
            for i in range(8):
                y[i] = yn[i]
                k1[i] = k7[i]
            steps += 1
            fac = 0.9 * err ** -0.2 if err > 0 else 10.0
            h *= min(10.0, max(0.2, fac))
        else:
            h *= max(0.2, 0.9 * err ** -0.2)
    # Peak extraction, the same definitions as wobblejax.metrics: impact = first local maximum within
    # 50 ms, active = largest GRF after the first local minimum that follows it; both refined between
    # samples on a cubic Hermite interpolant of F and dF/dt (wobblejax: quintic, exact derivatives).
    if at_steps:
        n = isave
        ts = ts[:n]
    f = np.empty(n)
    for i in range(n):
        f[i] = _grf(ys[i, 0], ys[i, 4], p)
    imp = -1
    for i in range(1, n - 1):
        if ts[i] > 0.05:
            break
        if f[i] > f[i - 1] and f[i] >= f[i + 1]:
            imp = i
            break
    out[0] = out[1] = out[2] = out[3] = np.nan
    out[4] = steps
    if imp < 0:
        return
    dfs = np.zeros(n)
    for i in range(imp - 1, imp + 2):
        dfs[i] = _dfdt(ys[i], p, yt)
    out[1], out[0] = _refine(ts, f, dfs, imp)
    mn = -1
    for i in range(imp + 1, n - 1):
        if f[i] < f[i - 1] and f[i] <= f[i + 1]:
            mn = i
            break
    if mn < 0:
        return
    act = mn + 1
    for i in range(mn + 1, n):
        if f[i] > f[act]:
            act = i
    if act >= n - 1:
        return
    for i in range(act - 1, act + 2):
        dfs[i] = _dfdt(ys[i], p, yt)
    out[3], out[2] = _refine(ts, f, dfs, act)


@numba.njit(cache=True, parallel=True)
def simulate_batch(params, v0s, ts, rtol, atol, at_steps=False):
    """params (n, 18), v0s (n,), save times ts (or, if at_steps, only its end ts[-1]) -> (n, 5):
    impact peak (N), time (s), active peak (N), time (s), steps."""
    n = v0s.shape[0]
    out = np.empty((n, 5))
    for i in numba.prange(n):
        simulate_one(params[i], v0s[i], ts, rtol, atol, out[i], at_steps)
    return out


def param_vector(body: dict, shoe: dict, area: float = 2.0) -> np.ndarray:
    keys = ("m1", "m2", "m3", "m4", "k1", "k2", "k3", "k4", "k5", "c1", "c2", "c4")
    return np.array([body[k] for k in keys] + [shoe[k] for k in "abcde"] + [area], float)
