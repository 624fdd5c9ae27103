"""Whole programs compiled once and kept on disk, so that a later process neither traces nor compiles.

JAX's persistent compilation cache (``_config``) saves the XLA compile of a program, but every new
process still traces the Python code and lowers it to StableHLO before it can look the compile up:
seconds per command. Here a top-level program (a function of flat arrays returning a dict or tuple
of arrays) is traced, compiled and its executable stored (``jax.experimental.serialize_executable``);
a later process loads the executable and calls it: no tracing, no lowering, no compile, no diffrax
import (XLA's own deserialisation of the executable is what remains: ~0.8 s for simulate's).

An entry's key holds the program's name and static arguments, the shapes, dtypes and shardings of its
inputs, the devices, the CPU (its model and instruction-set flags: an executable holds machine code),
``XLA_FLAGS``, the versions of jax, jaxlib, diffrax, equinox and optax, the flags that change tracing
(x64, ``EQX_ON_ERROR``) and a hash of every source file of the package: an edit, an upgrade or another
machine makes a new key, so a stale entry is never used. A damaged entry (it cannot be read or
loaded) is compiled again, with a warning. Entries are written beside their final name and moved
into place (``os.replace``), so concurrent writers are safe. The entries live in ``programs/`` inside
the compilation cache folder: ``clear()`` (or removing that folder) empties it;
``WOBBLEJAX_PROGRAM_CACHE=0`` turns it off, as does a process without a usable cache folder. Like
JAX's own cache, an entry is trusted code: the folder must be the user's own.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import pickle
import platform
import sys
import time
import warnings
import zlib
from collections.abc import Callable
from pathlib import Path

import jax
import numpy as np

from ._atomic import atomic_path

log = logging.getLogger(__name__)

#: What this process did, per program name (for tests and benchmarks): ``traced`` (compiled now, a
#: first run or a new key), ``loaded`` (from disk), ``damaged`` (an entry that had to be redone),
#: ``unstored`` (a program with host callbacks: run under a plain jit, not stored).
EVENTS: dict[str, list[str]] = {"traced": [], "loaded": [], "damaged": [], "unstored": []}
#: Seconds per step, per program name, in this process: ``read`` (read the stored entry and load its
#: executable), ``compile`` (trace, lower and compile the Python program: always a fresh compile, see
#: ``_compile``), ``first_call`` (run it once).
TIMINGS: dict[str, dict[str, float]] = {}

_CALLABLES: dict[str, Callable] = {}  # key -> the compiled program (this process)
_SOURCE_HASH: list[str] = []
_FORMAT = "wobblejax-executable-2"  # the layout of an entry (a new layout is a new key)


def enabled() -> bool:
    """Programs are stored unless ``WOBBLEJAX_PROGRAM_CACHE=0`` or the process has no cache folder."""
    from ._config import cache_dir

    return os.environ.get("WOBBLEJAX_PROGRAM_CACHE", "1") not in ("0", "false", "no", "") and cache_dir() is not None


def folder() -> Path | None:
    """Where the programs are kept: ``programs/`` in the compilation cache folder of ``_config``
    (None where the process has no cache folder: nothing is stored)."""
    from ._config import cache_dir

    where = cache_dir()
    return None if where is None else where / "programs"


def clear() -> int:
    """Remove every stored program (and forget this process's); returns how many files were removed."""
    _CALLABLES.clear()
    removed = 0
    where = folder()
    if where is not None and where.is_dir():
        for path in where.iterdir():
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
                removed += 1
    return removed


def source_hash() -> str:
    """sha256 of the package's source files and of the versions and flags that change a trace."""
    if not _SOURCE_HASH:
        from importlib.metadata import PackageNotFoundError, version

        digest = hashlib.sha256()
        root = Path(__file__).parent
        for path in sorted(root.rglob("*.py")):
            digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
        for dist in ("jax", "jaxlib", "diffrax", "equinox", "optax"):
            try:
                digest.update(f"{dist}={version(dist)};".encode())
            except PackageNotFoundError:
                digest.update(f"{dist}=none;".encode())
        digest.update(f"x64={jax.config.jax_enable_x64};eqx={os.environ.get('EQX_ON_ERROR')};".encode())
        _SOURCE_HASH.append(digest.hexdigest())
    return _SOURCE_HASH[0]


def _machine() -> str:
    """The CPU an executable's machine code is compiled for: its model and instruction-set flags
    (``/proc/cpuinfo`` on Linux), else what ``platform`` knows."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return f"{platform.machine()};{platform.processor()}"
    wanted = [line for line in text.splitlines() if line.split(":")[0].strip() in ("model name", "flags", "Features")]
    return f"{platform.machine()};" + ";".join(sorted(set(wanted)))


def _spec(a) -> jax.ShapeDtypeStruct:
    """Shape, dtype and (for an array spread over several devices) sharding of an input."""
    sharding = getattr(a, "sharding", None)
    spread = sharding is not None and len(sharding.device_set) > 1
    return jax.ShapeDtypeStruct(np.shape(a), a.dtype, sharding=sharding if spread else None)


def _key(name: str, static: dict, args) -> str:
    devices = jax.devices()
    leaves, tree = jax.tree_util.tree_flatten(jax.tree_util.tree_map(_spec, args))
    spec = {
        "format": _FORMAT,
        "name": name,
        "static": {k: repr(v) for k, v in sorted(static.items())},
        "inputs": [str(tree)] + [(list(s.shape), str(s.dtype), str(s.sharding)) for s in leaves],
        "devices": [len(devices), devices[0].platform, devices[0].client.platform_version],
        "machine": _machine(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "source": source_hash(),
        "python": sys.version_info[:2],
    }
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:40]


def _load(path: Path):
    """The stored program at ``path`` as a callable ``Compiled``, or None if there is none; raises if
    it is damaged."""
    from jax.experimental.serialize_executable import deserialize_and_load

    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    form, blob, in_tree, out_tree, device_ids, lapack = pickle.loads(zlib.decompress(data))
    if form != _FORMAT:
        raise ValueError(f"not a stored program ({form!r})")
    if lapack:  # its LAPACK calls (e.g. a fit's linear solves) need jaxlib's LAPACK table, which
        from jax._src.lax.linalg import initialize_lapack  # lowering fills in, and a load does not

        initialize_lapack()
    by_id = {d.id: d for d in jax.devices()}
    return deserialize_and_load(blob, in_tree, out_tree, execution_devices=[by_id[i] for i in device_ids])


class _Unstorable(Exception):
    """The program holds host callbacks (or other effects), which an executable cannot carry to
    another process."""


def _serialized(name: str, compiled) -> bytes:
    from jax.experimental.serialize_executable import serialize

    unloaded = getattr(compiled._executable, "_unloaded_executable", None)
    if unloaded is None or unloaded.host_callbacks or unloaded.ordered_effects or unloaded.unordered_effects:
        raise _Unstorable(f"program {name} has host callbacks or effects")
    try:
        blob, in_tree, out_tree = serialize(compiled)
        device_ids = [int(d.id) for d in compiled._executable.xla_executable.local_devices()]
        lapack = 'custom_call_target="lapack_' in compiled.as_text()
        return zlib.compress(pickle.dumps((_FORMAT, blob, in_tree, out_tree, device_ids, lapack)), 1)
    except Exception as err:  # e.g. a callback that cannot be pickled
        raise _Unstorable(f"program {name}: {type(err).__name__}: {err}") from None


def _store(path: Path, data: bytes) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            tmp.write_bytes(data)
    except OSError as err:  # a read-only cache still runs the program, it only does not keep it
        warnings.warn(f"cannot store the compiled program in {path.parent}: {err}", stacklevel=3)


def run(name: str, build: Callable[[], Callable], args, *, wait: bool = True, **static):
    """Call program ``name`` on ``args`` (arrays, or dicts and tuples of them: numbers and numpy
    arrays, or jax arrays placed on the devices); ``build()`` returns its function (of ``args``,
    returning a dict or tuple of arrays), built only if the program is not stored yet.

    ``static`` are the values ``build`` closes over (they are part of the key). Returns the outputs
    as numpy arrays, in the function's structure; ``wait=False``: as the jax arrays of a call that
    may still be running (JAX's asynchronous dispatch; the caller reads them when it needs them).
    Without a store (``WOBBLEJAX_PROGRAM_CACHE=0``) it is a plain ``jit`` of ``build()``; under
    ``jax.distributed`` too, returning its global jax arrays.
    """
    done = (lambda out: jax.tree_util.tree_map(np.asarray, out)) if wait else (lambda out: out)
    args = jax.tree_util.tree_map(lambda a: a if isinstance(a, jax.Array) else np.asarray(a), tuple(args))
    if jax.process_count() > 1:  # global arrays, over other processes' devices too: the caller gathers
        return jax.jit(build())(*args)
    if not enabled():
        return done(jax.jit(build())(*args))
    key = f"{name}-{_key(name, static, args)}"
    call = _CALLABLES.get(key)
    if call is not None:
        return done(call(*args))
    path = folder() / f"{key}.jaxexe"
    times = TIMINGS.setdefault(name, {})
    clock = time.perf_counter()
    try:
        call = _load(path)
    except Exception as err:  # damaged: compile again below and overwrite it
        _damaged(name, path, err)
        call = None
    times["read"] = time.perf_counter() - clock
    if call is not None:
        clock = time.perf_counter()
        try:
            out = jax.block_until_ready(call(*args))
        except Exception as err:  # an executable that loads but does not run on these inputs
            _damaged(name, path, err)
            call = None
        else:
            times["first_call"] = time.perf_counter() - clock
            EVENTS["loaded"].append(name)
            log.debug("program %s loaded from %s", name, path)
    if call is None:
        clock = time.perf_counter()
        call = _compile(build(), f"wobblejax_{key.replace('-', '_')}", args)
        times["compile"] = time.perf_counter() - clock
        try:
            data = _serialized(name, call)
        except _Unstorable:
            # Equinox's runtime checks are host callbacks unless EQX_ON_ERROR=nan, which
            # `import wobblejax` sets only if equinox is not imported yet: run it, do not store it.
            _warn_unstorable(name)
        else:
            EVENTS["traced"].append(name)
            _store(path, data)
        clock = time.perf_counter()
        out = jax.block_until_ready(call(*args))
        times["first_call"] = time.perf_counter() - clock
    _CALLABLES[key] = call
    return done(out)


def _compile(program: Callable, label: str, args):
    """A fresh XLA compile of ``program`` on ``args``, never one read from JAX's persistent cache: an
    executable that JAX loaded from its cache serialises without its machine code (XLA 0.10: loading
    that copy fails with "Function ... not found"). The program is named by its key (JAX's cache keys
    hash the name, so no entry of JAX's matches it) and JAX does not write it to its own cache (this
    store keeps it)."""

    def named(*a):
        return program(*a)

    named.__name__ = named.__qualname__ = label
    threshold = jax.config.jax_persistent_cache_min_compile_time_secs
    jax.config.update("jax_persistent_cache_min_compile_time_secs", float("inf"))
    try:
        return jax.jit(named).lower(*args).compile()
    finally:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", threshold)


def _warn_unstorable(name: str) -> None:
    """Once a process: a program that cannot be stored, and why (equinox's host callbacks, kept either
    by the user's own ``EQX_ON_ERROR`` or by equinox imported before wobblejax could set it to nan)."""
    EVENTS["unstored"].append(name)
    if len(EVENTS["unstored"]) > 1:
        return
    chosen = os.environ.get("EQX_ON_ERROR")
    if chosen and chosen != "nan":
        why = f"EQX_ON_ERROR={chosen} keeps equinox's runtime checks as host callbacks"
        fix = "set EQX_ON_ERROR=nan"
    else:
        why = "equinox was imported before wobblejax, with EQX_ON_ERROR unset"
        fix = "import wobblejax first, or set EQX_ON_ERROR=nan,"
    warnings.warn(f"wobblejax: the {name} program holds host callbacks ({why}): it runs, but is compiled again "
                  f"in every process; {fix} to keep its compile", stacklevel=4)  # fmt: skip


def _damaged(name: str, path: Path, err: Exception) -> None:
    EVENTS["damaged"].append(name)
    warnings.warn(f"the stored program {path.name} is damaged ({type(err).__name__}: {str(err)[:120]}); "
                  "compiling it again", stacklevel=4)  # fmt: skip
    with contextlib.suppress(OSError):
        path.unlink()


# ------------------------------------------------------------------ the commands' programs


def simulate_with_metrics(body, shoe, *, v0: float, t1: float, area: float = 2.0) -> dict:
    """``simulate`` (defaults of the command line) and ``metrics`` of one run, as ONE stored program.

    Returns numpy arrays: ``ts``, ``states``, ``grf``, ``status``, ``num_steps``, ``fine_ts``,
    ``fine_states`` and ``metrics`` ({Metrics field: value}). On a failed solve (status != 0) it
    raises the error ``simulate`` raises (by running it), so the messages stay those of the API.
    """
    from ._names import BODY_FIELDS, DEFAULT_ATOL, DEFAULT_MAX_STEPS, DEFAULT_RTOL, DEFAULT_SAVE_DT, SHOE_FIELDS

    settings = dict(t1=float(t1), save_dt=DEFAULT_SAVE_DT, max_steps=DEFAULT_MAX_STEPS)

    def build():
        import dataclasses

        from ._metrics import run_metrics
        from ._params import Body, Shoe
        from ._simulate import simulate

        def program(body_values, shoe_values, v0, area, rtol, atol):
            body = Body(**dict(zip(BODY_FIELDS, body_values, strict=True)))
            shoe = Shoe(**dict(zip(SHOE_FIELDS, shoe_values, strict=True)))
            run = simulate(body, shoe, v0=v0, area=area, rtol=rtol, atol=atol, throw=False, **settings)
            found = run_metrics(run)
            return dict(
                ts=run.ts, states=run.states, grf=run.grf, status=run.status, num_steps=run.num_steps,
                fine_ts=run.fine_ts, fine_states=run.fine_states,
                metrics={f.name: getattr(found, f.name) for f in dataclasses.fields(found)},
            )  # fmt: skip

        return program

    body_values = np.array([float(getattr(body, n)) for n in BODY_FIELDS])
    shoe_values = np.array([float(getattr(shoe, n)) for n in SHOE_FIELDS])
    args = (body_values, shoe_values, float(v0), float(area), DEFAULT_RTOL, DEFAULT_ATOL)
    out = run("simulate", build, args, **settings)
    if int(out["status"]) != 0:  # the API's own error (and message), from the API's own solve
        from ._simulate import simulate

        simulate(body, shoe, v0=v0, area=area, **settings)
        raise RuntimeError(f"the solve failed with status {int(out['status'])}")  # not reached
    return out


def metrics_dict(found: dict) -> dict:
    """``Metrics.to_dict()`` of a program's {field: value}: plain numbers keyed by their SI names."""
    from ._names import METRIC_KEYS

    out = {key: float(found[name]) for name, key in METRIC_KEYS.items()}
    out.update({flag: bool(found[flag]) for flag in ("has_impact_peak", "has_active_peak", "took_off")})
    return out


def as_run(out: dict, body, shoe, area: float = 2.0):
    """A :class:`wobblejax.Run` of ``simulate_with_metrics``'s outputs (imports the solver's module)."""
    import jax.numpy as jnp

    from ._simulate import Run

    fields = ("ts", "states", "grf", "status", "num_steps", "fine_ts", "fine_states")
    return Run(body=body, shoe=shoe, area=jnp.asarray(area), **{n: jnp.asarray(out[n]) for n in fields})


def jacobian_forward(body, shoe, v0, area, rtol, atol, names, t1, save_dt, max_steps):
    """``_sensitivity._jacobian_forward`` of concrete scalar inputs as a stored program: the same
    ``(values, d_body, d_shoe, d_v0, status)``, with ``d_body``, ``d_shoe`` a Body and a Shoe."""
    from ._names import BODY_FIELDS, SHOE_FIELDS
    from ._params import Body, Shoe, unchecked

    settings = dict(names=tuple(names), t1=float(t1), save_dt=float(save_dt), max_steps=int(max_steps))

    def build():
        from ._sensitivity import _jacobian_forward

        def program(body_values, shoe_values, v0, area, rtol, atol):
            body = Body(**dict(zip(BODY_FIELDS, body_values, strict=True)))
            shoe = Shoe(**dict(zip(SHOE_FIELDS, shoe_values, strict=True)))
            values, d_body, d_shoe, d_v0, status = _jacobian_forward(body, shoe, v0, area, rtol, atol, *settings.values())
            d_body = {n: getattr(d_body, n) for n in BODY_FIELDS}
            return values, d_body, {n: getattr(d_shoe, n) for n in SHOE_FIELDS}, d_v0, status

        return program

    body_values = np.array([float(getattr(body, n)) for n in BODY_FIELDS])
    shoe_values = np.array([float(getattr(shoe, n)) for n in SHOE_FIELDS])
    args = (body_values, shoe_values) + tuple(np.asarray(x, np.float64) for x in (v0, area, rtol, atol))
    values, d_body, d_shoe, d_v0, status = run("jacobian_forward", build, args, **settings)
    return values, *unchecked({**d_body, **d_shoe}), d_v0, status  # derivatives: no range check


def batch(mesh, t1: float, rows: int, members: dict, area, rtol, atol, max_steps, model=None):
    """``_batch.compiled(mesh, t1, rows, model)(members, area, rtol, atol, max_steps)`` as a stored
    program (``members`` sharded over the mesh's devices, as ``_sweep._launch_chunk`` places them);
    returns its jax arrays without waiting for them (the sweep starts the next chunk meanwhile). A
    model from outside the package runs the compiled function itself (not stored)."""
    from .models import DEFAULT

    model = DEFAULT if model is None else model
    if not _packaged(model):
        from ._batch import compiled

        return compiled(mesh, t1, rows, model)(members, area, rtol, atol, max_steps)

    def build():  # only where the program is not stored: a warm sweep imports neither _batch nor diffrax
        from ._batch import compiled

        return compiled(mesh, t1, rows, model)

    devices = [int(d.id) for d in mesh.devices.flat]
    key = {} if model == DEFAULT else {"model": repr(model)}  # the default's key as before
    return run("batch", build, (members, area, rtol, atol, max_steps), wait=False, t1=float(t1), rows=int(rows),
               mesh=(mesh.axis_names, mesh.devices.shape, devices), **key)  # fmt: skip


def run_start(u0, fixed, data, tols, ref_u, ref_info, residuals, cfg):
    """``_fit._run_start`` (one start of a fit: the whole optimisation loop) as a stored program,
    one per residual function, settings and data shapes, called once per start.

    Only for the shoe fit's residuals (their source is in the key) and the named methods; another
    (a user's function, an optax object, the body and stance fits) runs ``_run_start`` itself.
    """
    from ._fit import _run_start

    module, qualname = getattr(residuals, "__module__", ""), getattr(residuals, "__qualname__", "")
    # The shoe fit only (fit-shoe): the body and stance fits' data hold static grids and longer
    # programs, and run ``_run_start`` itself.
    ours = f"{module}.{qualname}" == "wobblejax._fit_shoe.shoe_residuals" and isinstance(cfg.method, str)
    if not ours or any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(data)):
        return _run_start(u0, fixed, data, tols, ref_u, ref_info, residuals, cfg)
    leaves, tree = jax.tree_util.tree_flatten(data)
    # Array leaves are the program's inputs; any other leaf (e.g. a static save grid) is part of the
    # program, closed over and in the key.
    arrays = [isinstance(leaf, (jax.Array, np.ndarray, np.generic, float, int)) for leaf in leaves]
    statics = [leaf for leaf, a in zip(leaves, arrays, strict=True) if not a]

    def build():
        def program(u0, fixed, array_leaves, tols, ref_u, ref_info):
            it, st = iter(array_leaves), iter(statics)
            data = jax.tree_util.tree_unflatten(tree, [next(it) if a else next(st) for a in arrays])
            return tuple(_run_start(u0, fixed, data, tols, ref_u, ref_info, residuals, cfg))

        return program

    args = (u0, fixed, tuple(leaf for leaf, a in zip(leaves, arrays, strict=True) if a), tols, ref_u, ref_info)
    return run("fit_start", build, args, residuals=f"{module}.{qualname}", cfg=cfg, data=str(tree),
               statics=repr(statics))


def solve(body, shoe, y0, area, t1, rtol, atol, *, n_save: int, max_steps: int, adjoint, n_fine: int = 0, model=None):
    """``_simulate._solve`` of concrete inputs with the default adjoint as a stored program (the
    same Run); under the caller's jit/grad/vmap, with another adjoint, or for a model from outside the
    package (its source is not in the key), ``_solve`` itself."""
    import diffrax
    import jax.numpy as jnp

    from ._names import SHOE_FIELDS
    from ._params import Shoe
    from ._simulate import Run, _solve
    from .models import DEFAULT

    model = DEFAULT if model is None else model
    inputs = (body, shoe, y0, area, t1, rtol, atol)
    traced = any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(inputs))
    ours = _packaged(model)
    if traced or not ours or type(adjoint) is not diffrax.RecursiveCheckpointAdjoint or adjoint.checkpoints is not None:
        return _solve(*inputs, n_save=n_save, max_steps=max_steps, adjoint=adjoint, n_fine=n_fine, model=model)
    settings = dict(n_save=int(n_save), max_steps=int(max_steps), n_fine=int(n_fine))
    fields = ("ts", "states", "grf", "status", "num_steps", "fine_ts", "fine_states")
    key = {} if model == DEFAULT else {"model": repr(model)}  # the default's key as before
    body_fields = model.body_fields

    def build():
        def program(body_values, shoe_values, y0, area, t1, rtol, atol):
            body = model.make_body(dict(zip(body_fields, body_values, strict=True)))
            shoe = Shoe(**dict(zip(SHOE_FIELDS, shoe_values, strict=True)))
            run = _solve(body, shoe, y0, area, t1, rtol, atol, adjoint=adjoint, model=model, **settings)
            return {n: getattr(run, n) for n in fields}

        return program

    body_values = np.stack([np.asarray(getattr(body, n)) for n in body_fields])
    shoe_values = np.stack([np.asarray(getattr(shoe, n)) for n in SHOE_FIELDS])
    out = run("solve", build, (body_values, shoe_values, y0, area, t1, rtol, atol), **settings, **key)
    arrays = {n: None if out[n] is None else jnp.asarray(out[n]) for n in fields}
    return Run(body=body, shoe=shoe, area=jnp.asarray(area), model=model, **arrays)


def _packaged(model) -> bool:
    """Whether ``model`` is defined inside the package, whose source hash is in every key (a model
    from elsewhere could change without changing its key: it is not stored)."""
    return type(model).__module__.startswith("wobblejax.")
