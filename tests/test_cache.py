"""Compiled programs are kept across processes: the stored executables of ``_programs`` (no tracing,
lowering or compiling in a second process), beside JAX's persistent compilation cache for the rest."""

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

# Run in a fresh process: compile (or load) one solve, and report what the cache did, by module name.
_PROBE = r"""
import json, logging, sys
events = {"hit": [], "miss": [], "refused": []}
class Log(logging.Handler):
    def emit(self, record):
        text = record.getMessage()
        name = text.split("'")[1] if "'" in text else ""
        if "cache hit for" in text: events["hit"].append(name)
        elif "CACHE MISS for" in text: events["miss"].append(name)
        elif "host callbacks" in text: events["refused"].append(name)
log = logging.getLogger("jax._src.compiler")
log.addHandler(Log()); log.setLevel(logging.DEBUG)
import wobblejax as wj
from wobblejax._programs import enable_compilation_cache
enable_compilation_cache(sys.argv[1])
run = wj.simulate(wj.Body(), wj.Shoe.hard(), t1=0.05)
assert int(run.status) == 0
from wobblejax import _programs
print(json.dumps({**events, "loaded": _programs.EVENTS["loaded"], "traced": _programs.EVENTS["traced"]}))
"""


def _probe(cache_dir) -> dict:
    done = subprocess.run([sys.executable, "-c", _PROBE, str(cache_dir)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_second_process_loads_the_solve_from_the_cache(tmp_path):
    first = _probe(tmp_path)
    solve = [name for name in first["miss"] if "solve" in name]  # jit__solve, or the stored jit_wobblejax_solve
    assert solve, first  # the first process compiled the solve ...
    assert not first["refused"], f"programs JAX refused to cache (host callbacks): {first['refused']}"
    assert any(tmp_path.iterdir())  # ... and wrote it
    assert first["traced"] == ["solve"], first  # compiled and stored as a program of _programs
    second = _probe(tmp_path)
    assert second["loaded"] == ["solve"] and not second["traced"], second  # the second loaded it ...
    assert not [name for name in second["miss"] if "solve" in name], second  # ... and compiled nothing of it


_EQUINOX_FIRST = r"""
import json, sys, warnings
import equinox  # before wobblejax: its runtime checks stay host callbacks (EQX_ON_ERROR unset)
import wobblejax as wj
from wobblejax import _programs
from wobblejax._programs import enable_compilation_cache
enable_compilation_cache(sys.argv[1])
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    peaks = [float(wj.metrics(wj.simulate(wj.Body(), shoe, t1=0.05)).impact_peak)
             for shoe in (wj.Shoe.hard(), wj.Shoe.soft())]
print(json.dumps({"peaks": peaks, "unstored": _programs.EVENTS["unstored"],
                  "warnings": [str(w.message) for w in caught if "host callbacks" in str(w.message)]}))
"""


@pytest.mark.slow
def test_equinox_imported_first_still_simulates_with_one_warning(tmp_path):
    """A user who imports equinox (or diffrax, optimistix) before wobblejax gets programs with host
    callbacks, which a stored executable cannot carry: they run under a plain jit, with one warning that
    says why and how to keep the compile, and give the numbers of a normal process."""
    import reference as ref

    done = subprocess.run([sys.executable, "-c", _EQUINOX_FIRST, str(tmp_path)], capture_output=True, text=True,
                          timeout=600, env={k: v for k, v in os.environ.items() if k != "EQX_ON_ERROR"})  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert "solve" in out["unstored"] and len(out["warnings"]) == 1 and "import wobblejax first" in out["warnings"][0]
    want = [ref.metrics(ref.TABLE1, shoe, 0.6, t1=0.05)["impact_peak"] for shoe in (ref.HARD, ref.SOFT)]
    np.testing.assert_allclose(out["peaks"], want, rtol=1e-5)


# The command line's simulate in a fresh process: what _programs and JAX's compiler did, and whether
# diffrax was imported (a stored program needs only jax).
_COMMAND = r"""
import json, logging, sys
misses = []
class Log(logging.Handler):
    def emit(self, record):
        if "CACHE MISS for" in record.getMessage() and "wobblejax_" in record.getMessage(): misses.append(1)
log = logging.getLogger("jax._src.compiler"); log.addHandler(Log()); log.setLevel(logging.DEBUG)
from wobblejax.cli import main
code = main(["simulate", "--t1", "0.05", "--json", "--no-progress"])
from wobblejax import _programs
print(json.dumps({"code": code, "events": _programs.EVENTS, "diffrax": "diffrax" in sys.modules,
                  "equinox": "equinox" in sys.modules, "compiled": len(misses)}))
"""


def _command(cache_dir) -> tuple[dict, dict, str]:
    env = {**os.environ, "WOBBLEJAX_CACHE_DIR": str(cache_dir)}
    done = subprocess.run([sys.executable, "-c", _COMMAND], capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    lines = done.stdout.strip().splitlines()
    report = json.loads(lines[-1])
    return report, json.loads("\n".join(lines[:-1])), done.stderr


@pytest.mark.slow
def test_second_process_runs_the_stored_program_without_tracing(tmp_path):
    first, out1, _ = _command(tmp_path)
    assert first["code"] == 0 and first["events"]["traced"] == ["simulate"], first
    assert first["compiled"] >= 1, first  # the first process compiled the stored program
    assert list((tmp_path / "programs").glob("simulate-*.jaxexe")), list(tmp_path.rglob("*"))
    second, out2, _ = _command(tmp_path)
    assert second["events"] == {"traced": [], "loaded": ["simulate"], "damaged": [], "unstored": []}, second
    assert second["compiled"] == 0, second  # its compile came from JAX's cache
    assert not second["diffrax"] and not second["equinox"], "the warm path imported diffrax or equinox"
    assert out1 == out2 and out2["impact_peak_N"] > 0


@pytest.mark.slow
def test_a_damaged_entry_is_traced_again_with_a_warning(tmp_path):
    _command(tmp_path)
    (entry,) = (tmp_path / "programs").glob("simulate-*.jaxexe")
    entry.write_bytes(entry.read_bytes()[: entry.stat().st_size // 2])  # a torn write
    report, out, stderr = _command(tmp_path)
    assert report["events"]["damaged"] == ["simulate"] and report["events"]["traced"] == ["simulate"], report
    assert "damaged" in stderr and out["impact_peak_N"] > 0
    report, _, _ = _command(tmp_path)  # and stored again, whole
    assert report["events"]["loaded"] == ["simulate"], report


# In this process, on a tiny program: keys, staleness and damage (no solve: fast).


@pytest.fixture
def programs(tmp_path, monkeypatch):
    from wobblejax import _config, _programs

    monkeypatch.setattr(_config, "_ENABLED", [tmp_path])
    monkeypatch.setattr(_programs, "_CALLABLES", {})
    monkeypatch.setattr(_programs, "EVENTS", {"traced": [], "loaded": [], "damaged": [], "unstored": []})
    return _programs


def _double():
    return lambda x: {"y": 2.0 * x}


def test_a_stored_program_is_loaded_and_gives_the_same_result(programs):
    x = np.arange(3.0)
    assert np.array_equal(programs.run("double", _double, (x,))["y"], 2 * x)
    programs._CALLABLES.clear()  # as a new process
    assert np.array_equal(programs.run("double", _double, (x + 1,))["y"], 2 * (x + 1))
    assert programs.EVENTS == {"traced": ["double"], "loaded": ["double"], "damaged": [], "unstored": []}
    programs.run("double", _double, (np.arange(4.0),))  # another shape: another program
    assert programs.EVENTS["traced"] == ["double", "double"]


def test_a_stale_entry_is_never_used(programs, monkeypatch):
    """An edited source file (or another version of jax, diffrax ...) changes every key."""
    x = np.arange(3.0)
    programs.run("double", _double, (x,))
    programs._CALLABLES.clear()
    monkeypatch.setattr(programs, "_SOURCE_HASH", ["a different source"])
    triple = lambda: lambda x: {"y": 3.0 * x}  # noqa: E731  (the edited program)
    assert np.array_equal(programs.run("double", triple, (x,))["y"], 3 * x)
    assert programs.EVENTS["loaded"] == [] and programs.EVENTS["traced"] == ["double", "double"]
    # ... and the static arguments are part of the key too
    programs._CALLABLES.clear()
    programs.run("double", triple, (x,), factor=3)
    assert programs.EVENTS["traced"] == ["double"] * 3


def test_the_source_hash_covers_every_source_file(programs):
    from pathlib import Path

    import wobblejax

    files = sorted(Path(wobblejax.__file__).parent.rglob("*.py"))
    assert Path(programs.__file__) in files and len(files) > 20
    assert len(programs.source_hash()) == 64


def test_a_damaged_entry_warns_and_is_replaced(programs, tmp_path):
    x = np.arange(3.0)
    programs.run("double", _double, (x,))
    (entry,) = (tmp_path / "programs").glob("double-*.jaxexe")
    entry.write_bytes(b"not a program")
    programs._CALLABLES.clear()
    with pytest.warns(UserWarning, match="damaged"):
        assert np.array_equal(programs.run("double", _double, (x,))["y"], 2 * x)
    assert programs.EVENTS["damaged"] == ["double"]
    programs._CALLABLES.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        programs.run("double", _double, (x,))  # stored again, whole
    assert programs.EVENTS["loaded"] == ["double"]


def test_clear_removes_the_stored_programs(programs, tmp_path):
    programs.run("double", _double, (np.arange(3.0),))
    assert programs.clear() == 1 and not list((tmp_path / "programs").iterdir())


def test_a_compile_is_stored_whole_when_compiled_again(programs, monkeypatch, tmp_path):
    """An executable that JAX loaded from its own cache serialises without its machine code (loading
    that copy fails: "Function ... not found"), so a stored program is never compiled through JAX's
    cache: its compile is not written there, and a second compile of the same program (its entry
    removed) is stored whole."""
    import jax

    threshold = jax.config.jax_persistent_cache_min_compile_time_secs
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)  # JAX would keep any compile
    try:
        x = np.arange(3.0)
        programs.run("double", _double, (x,))
        jax_cache = Path(jax.config.jax_compilation_cache_dir)
        assert not list(jax_cache.glob("*wobblejax_double*")), "JAX's cache holds a stored program's compile"
        for path in (tmp_path / "programs").iterdir():
            path.unlink()
        programs._CALLABLES.clear()
        programs.run("double", _double, (x,))  # compiled again, stored again
        programs._CALLABLES.clear()
        assert np.array_equal(programs.run("double", _double, (x + 1,))["y"], 2 * (x + 1))
        assert programs.EVENTS["loaded"] == ["double"] and programs.EVENTS["damaged"] == [], programs.EVENTS
    finally:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", threshold)


_LAPACK = r"""
import json, sys
import numpy as np
import wobblejax  # noqa: F401  (float64)
from wobblejax import _config, _programs
_programs.enable_compilation_cache(sys.argv[1])
import jax.numpy as jnp
a = np.array([[4.0, 1.0], [1.0, 3.0]]); b = np.array([1.0, 2.0])
out = _programs.run("solve2", lambda: lambda a, b: {"x": jnp.linalg.solve(a, b)}, (a, b))
print(json.dumps({"x": out["x"].tolist(), "events": _programs.EVENTS}))
"""


def test_a_stored_program_with_lapack_calls_runs_in_a_fresh_process(tmp_path):
    """A program whose executable calls LAPACK (the fits' linear solves) loads and runs in a process
    that has lowered nothing (jaxlib fills its LAPACK table when lowering; a crash here before)."""
    outs = []
    for _ in range(2):
        done = subprocess.run([sys.executable, "-c", _LAPACK, str(tmp_path)], capture_output=True, text=True,
                              timeout=300)  # fmt: skip
        assert done.returncode == 0, (done.returncode, done.stderr[-2000:])
        outs.append(json.loads(done.stdout.strip().splitlines()[-1]))
    assert outs[0]["events"]["traced"] == ["solve2"] and outs[1]["events"]["loaded"] == ["solve2"], outs
    np.testing.assert_allclose(outs[1]["x"], np.linalg.solve([[4.0, 1.0], [1.0, 3.0]], [1.0, 2.0]), rtol=1e-14)


_SWEEP = r"""
import json, sys
from wobblejax.cli import main
code = main(["sweep", "v0=0.2:1.0:3", "--plot", "s.png", "--no-progress"])
from wobblejax import _programs
heavy = [m for m in ("diffrax", "equinox", "optimistix", "matplotlib.pyplot", "scipy") if m in sys.modules]
print(json.dumps({"code": code, "events": _programs.EVENTS, "heavy": heavy}))
"""


@pytest.mark.slow
def test_a_warm_sweep_with_a_figure_imports_neither_diffrax_nor_pyplot(tmp_path):
    """The second run of ``sweep --plot``: the stored batch program, a bare matplotlib figure; none of
    the solve's, the fits' or pyplot's imports (each costs a warm command ~0.2-0.5 s)."""
    env = {**os.environ, "WOBBLEJAX_CACHE_DIR": str(tmp_path / "cache")}
    reports = []
    for _ in range(2):
        done = subprocess.run([sys.executable, "-c", _SWEEP], capture_output=True, text=True, timeout=900, env=env,
                              cwd=tmp_path)  # fmt: skip
        assert done.returncode == 0, done.stderr[-3000:]
        reports.append(json.loads(done.stdout.strip().splitlines()[-1]))
    first, second = reports
    assert first["code"] == 0 and first["events"]["traced"] == ["batch"], first
    assert second["events"]["loaded"] == ["batch"] and not second["events"]["traced"], second
    assert second["heavy"] == [], second
    assert (tmp_path / "s.png").stat().st_size > 10_000


# The store is opt-in from the API: a plain process runs the numerics' own jitted functions (the store
# is not even imported); after ``wj.enable_compilation_cache`` the same call goes through it, and the
# two give the same Run to the last bit.
_OPT_IN = r"""
import json, sys
import numpy as np
import wobblejax as wj
plain = wj.simulate(wj.Body(), wj.Shoe.hard(), t1=0.05)
imported = "wobblejax._programs" in sys.modules
wj.enable_compilation_cache(sys.argv[1])
from wobblejax import _programs
stored = wj.simulate(wj.Body(), wj.Shoe.hard(), t1=0.05)
same = all(np.array_equal(np.asarray(getattr(plain, n)), np.asarray(getattr(stored, n)))
           for n in ("ts", "states", "grf", "status", "num_steps", "fine_ts", "fine_states"))
peak = float(wj.metrics(stored).impact_peak) == float(wj.metrics(plain).impact_peak)
print(json.dumps({"imported": imported, "traced": _programs.EVENTS["traced"], "same": same, "peak": peak}))
"""


def test_the_store_is_opt_in_from_the_api_and_changes_no_bit(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "WOBBLEJAX_CACHE_DIR"}
    done = subprocess.run([sys.executable, "-c", _OPT_IN, str(tmp_path)], capture_output=True, text=True,
                          timeout=600, env=env)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out == {"imported": False, "traced": ["solve", "metrics"], "same": True, "peak": True}, out
