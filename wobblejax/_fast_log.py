"""The natural logarithm of positive float64 numbers, in operations XLA vectorises.

XLA's CPU ``log`` costs several times this one (and its ``exp``) an element; the contact law takes two
logarithms in every evaluation of the vector field, so they are a large share of the batch integrator's
loop, which takes them from here (``_batch._loop_field``; everything else keeps ``jnp.log``). The
measurements: benchmarks/RESULTS.md, "What was tried".

The method: x = m 2^e with m in [sqrt(1/2), sqrt(2)) read from the bits, then
log x = e log 2 + 2 atanh(s) with s = (m - 1) / (m + 1), |s| <= 3 - 2 sqrt(2), and 2 atanh(s) as
its series 2 s + s z (2/3 + 2 z/5 + ...) in z = s^2 to 1e-17; log 2 in two parts, so that
e log 2 is exact. Within 2 ulp of numpy's ``log`` (tests/test_contact.py).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

_LN2_HI = 6.93147180369123816490e-01  # log 2 to 32 bits: e * _LN2_HI is exact for |e| < 2^20
_LN2_LO = 1.90821492927058770002e-10  # log 2 - _LN2_HI
#: 2/3, 2/5, ...: the series' coefficients after its first term; z^10 / 23 < 1e-17 for |s| <= 0.172.
_SERIES = tuple(2.0 / (2 * k + 3) for k in range(10))


@jax.custom_jvp
def log_positive(x: jax.Array) -> jax.Array:
    """log x for normal float64 x > 0; x <= 0 and subnormal x give no meaningful value (guard them
    with a ``where``, as ``_contact._safe_log`` does: XLA's CPU code reads a subnormal as 0)."""
    bits = jax.lax.bitcast_convert_type(x, jnp.int64)
    exponent = (bits >> 52) - 1023
    mantissa = jax.lax.bitcast_convert_type((bits & 0x000FFFFFFFFFFFFF) | 0x3FF0000000000000, jnp.float64)  # [1, 2)
    high = mantissa > math.sqrt(2.0)
    m = jnp.where(high, 0.5 * mantissa, mantissa)
    e = (exponent + high).astype(jnp.float64)
    f = m - 1.0  # exact
    s = f / (2.0 + f)
    z = s * s
    series = _SERIES[-1]
    for c in reversed(_SERIES[:-1]):
        series = series * z + c
    return e * _LN2_HI + (2.0 * s + (s * z * series + e * _LN2_LO))


@log_positive.defjvp
def _log_positive_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    return log_positive(x), dx / x
