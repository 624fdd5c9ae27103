"""Sharded sweeps: 2 host devices, and 2 processes on loopback (jax.distributed, gloo), equal to one device."""

import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import wobblejax as wj

pytestmark = pytest.mark.slow  # fresh processes, each compiling the batch

V0S = np.linspace(0.25, 1.15, 7)  # odd: the last chunk is padded
K1S = [5e3, 7e3]
FIELDS = list(wj.METRIC_KEYS) + ["has_impact_peak", "has_active_peak", "took_off"]

_WORK = textwrap.dedent(
    """
    import numpy as np, wobblejax as wj
    from wobblejax import _sweep
    from wobblejax._config import enable_compilation_cache
    enable_compilation_cache()
    res = wj.sweep(wj.Body(), wj.Shoe.hard(), v0=np.linspace(0.25, 1.15, 7), k1=[5e3, 7e3], chunk_size=4)
    out = {name: getattr(res.metrics, name) for name in FIELDS}
    out["status"] = res.status
    out["devices"] = np.array([len(jax.devices()), len(jax.local_devices()), _sweep._mesh().devices.size])
    # Kill-and-resume store, shared by the processes: written by process 0, read back by all.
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


def test_two_host_devices_equal_one_device(tmp_path):
    out = tmp_path / "two_devices.npz"
    env = _env(XLA_FLAGS="--xla_force_host_platform_device_count=2")
    proc = subprocess.run([sys.executable, "-c", _prelude(out) + _WORK], env=env, capture_output=True, timeout=300)
    assert proc.returncode == 0, proc.stderr.decode()[-3000:]
    assert _assert_equal_to_single_device(out) == [2, 2, 2]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_processes_on_loopback_equal_one_device(tmp_path):
    port = _free_port()
    procs = []
    for pid in range(2):
        init = (
            "jax.config.update('jax_cpu_collectives_implementation', 'gloo')\n"
            f"jax.distributed.initialize(coordinator_address='127.0.0.1:{port}', num_processes=2, process_id={pid})\n"
        )
        code = _prelude(tmp_path / f"process{pid}.npz") + init + _WORK
        procs.append(subprocess.Popen([sys.executable, "-c", code], env=_env(), stderr=subprocess.PIPE))
    errors = []
    for proc in procs:
        try:
            _, err = proc.communicate(timeout=300)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
        errors.append(err.decode()[-3000:])
    assert [p.returncode for p in procs] == [0, 0], "\n".join(errors)
    for pid in range(2):  # every process gets the whole result, in member order
        assert _assert_equal_to_single_device(tmp_path / f"process{pid}.npz") == [2, 1, 2]
