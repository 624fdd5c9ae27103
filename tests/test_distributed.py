"""Sharded sweeps: 2 host devices equal one device; a sweep under jax.distributed is refused (Dask is
the engine beyond one process)."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import wobblejax as wj

V0S = np.linspace(0.25, 1.15, 7)  # odd: the last chunk is padded
K1S = [5e3, 7e3]
FIELDS = list(wj.METRIC_KEYS) + ["has_impact_peak", "has_active_peak", "took_off"]

_WORK = textwrap.dedent(
    """
    import numpy as np, wobblejax as wj
    from wobblejax import _sweep
    from wobblejax._programs import enable_compilation_cache
    enable_compilation_cache()
    res = wj.sweep(wj.Body(), wj.Shoe.hard(), v0=np.linspace(0.25, 1.15, 7), k1=[5e3, 7e3], chunk_size=4)
    out = {name: getattr(res.metrics, name) for name in FIELDS}
    out["status"] = res.status
    out["devices"] = np.array([len(jax.devices()), len(jax.local_devices()), _sweep._mesh().devices.size])
    # Kill-and-resume store on two devices.
    kw = dict(v0=np.linspace(0.25, 1.15, 7), k1=[5e3, 7e3], chunk_size=4, out=STORE)
    first = wj.sweep(wj.Body(), wj.Shoe.hard(), **kw)
    again = wj.sweep(wj.Body(), wj.Shoe.hard(), resume=True, **kw)
    assert (first.chunks_computed, again.chunks_computed, again.chunks_loaded) == (4, 0, 4)
    np.testing.assert_array_equal(again.metrics.active_peak, res.metrics.active_peak)
    np.savez(OUT, **out)
    """
)


def _env(**extra):
    env = dict(os.environ, JAX_ENABLE_X64="1", JAX_PLATFORMS="cpu")
    env.pop("XLA_FLAGS", None)
    env.update(extra)
    return env


def _prelude(out, fields=FIELDS):
    store = str(Path(out).parent / "store")
    return (
        f"import jax\njax.config.update('jax_enable_x64', True)\nOUT = {str(out)!r}\nSTORE = {store!r}\n"
        f"FIELDS = {fields!r}\n"
    )


def _assert_equal_to_single_device(path):
    single = wj.sweep(wj.Body(), wj.Shoe.hard(), v0=V0S, k1=K1S, chunk_size=4)
    with np.load(path) as got:
        np.testing.assert_array_equal(got["status"], single.status)
        for name in FIELDS:
            np.testing.assert_allclose(got[name], getattr(single.metrics, name), rtol=1e-12, atol=0, err_msg=name)
        return got["devices"].tolist()


@pytest.mark.slow  # a fresh process compiling the batch
def test_two_host_devices_equal_one_device(tmp_path):
    out = tmp_path / "two_devices.npz"
    env = _env(XLA_FLAGS="--xla_force_host_platform_device_count=2")
    proc = subprocess.run([sys.executable, "-c", _prelude(out) + _WORK], env=env, capture_output=True, timeout=300)
    assert proc.returncode == 0, proc.stderr.decode()[-3000:]
    assert _assert_equal_to_single_device(out) == [2, 2, 2]


def test_a_sweep_under_jax_distributed_is_refused_with_the_way_that_works(monkeypatch):
    """Several processes of one jax.distributed program: a sweep runs on Dask instead (one line)."""
    import jax

    monkeypatch.setattr(jax, "process_count", lambda: 2)
    with pytest.raises(ValueError, match="Dask cluster.*not under jax.distributed"):
        wj.sweep(wj.Body(), wj.Shoe.hard(), v0=[0.5, 0.6])
