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
import re
import sys
import time
import warnings
import zlib
from collections.abc import Callable
from pathlib import Path

from ._atomic import atomic_path
from ._config import cache_dir, enable_jax_cache
from ._program_hook import install

# jax and numpy are imported by the functions that use them: the command line installs the store
# before it knows whether a command will need jax (``--help`` and input errors import none).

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


def enable_compilation_cache(path: str | os.PathLike | None = None) -> Path | None:
    """Keep what is compiled across processes: JAX's persistent compilation cache in ``path`` (default
    ``$WOBBLEJAX_CACHE_DIR``, else ``~/.cache/wobblejax/jax``) and, in its ``programs/`` folder, whole
    programs (``simulate``'s solve, ``metrics``, ``sensitivity``, the sweep's chunks, the shoe and
    stance fits' loops), so that a later process neither traces nor compiles them. The command line turns both on;
    from the API they are off until this is called. Returns the folder, or None where it cannot be
    used (one warning; everything still runs, compiled in this process).
    ``WOBBLEJAX_PROGRAM_CACHE=0`` keeps JAX's cache and leaves the programs out."""
    where = enable_jax_cache(path)
    if enabled():
        install(run)
    return where


def enabled() -> bool:
    """Programs are stored unless ``WOBBLEJAX_PROGRAM_CACHE=0`` or the process has no cache folder."""
    return os.environ.get("WOBBLEJAX_PROGRAM_CACHE", "1") not in ("0", "false", "no", "") and cache_dir() is not None


def folder() -> Path | None:
    """Where the programs are kept: ``programs/`` in the compilation cache folder of ``_config``
    (None where the process has no cache folder: nothing is stored)."""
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

        import jax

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


def _spec(a):
    """Shape, dtype and (for an array spread over several devices) sharding of an input."""
    import jax
    import numpy as np

    sharding = getattr(a, "sharding", None)
    spread = sharding is not None and len(sharding.device_set) > 1
    return jax.ShapeDtypeStruct(np.shape(a), a.dtype, sharding=sharding if spread else None)


def _key(name: str, static: dict, args) -> str:
    import jax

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
    import jax
    from jax.experimental.serialize_executable import deserialize_and_load

    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    form, blob, in_tree, out_tree, device_ids, lapack = pickle.loads(zlib.decompress(data))
    if form != _FORMAT:
        raise ValueError(f"not a stored program ({form!r})")
    if lapack:
        _register_lapack()
    by_id = {d.id: d for d in jax.devices()}
    return deserialize_and_load(blob, in_tree, out_tree, execution_devices=[by_id[i] for i in device_ids])


def _register_lapack() -> None:
    """A loaded program's LAPACK calls (a fit's linear solves) need jaxlib's table of LAPACK
    kernels, which JAX fills in when it first lowers a linear-algebra operation, and a load does not:
    lower one (a 2x2 solve; nothing is compiled or run)."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    jax.jit(jnp.linalg.solve).lower(np.eye(2), np.ones(2))


class _Unstorable(Exception):
    """The program holds host callbacks (or other effects), which an executable cannot carry to
    another process."""


def _serialized(name: str, compiled, device_ids: list[int]) -> bytes:
    from jax.experimental.serialize_executable import serialize

    text = compiled.as_text()
    if re.search(r'custom_call_target="[^"]*callback', text):  # jax's Python callbacks (equinox's checks)
        raise _Unstorable(f"program {name} has host callbacks")
    try:
        blob, in_tree, out_tree = serialize(compiled)
        lapack = 'custom_call_target="lapack_' in text
        return zlib.compress(pickle.dumps((_FORMAT, blob, in_tree, out_tree, device_ids, lapack)), 1)
    except Exception as err:  # e.g. a program JAX cannot serialise
        raise _Unstorable(f"program {name}: {type(err).__name__}: {err}") from None


def _device_ids(args) -> list[int]:
    """The devices a program of ``args`` runs on, in the order its executable holds them: the mesh of
    an input spread over several devices, else the one device that its inputs are on."""
    import jax

    for leaf in jax.tree_util.tree_leaves(args):
        sharding = getattr(leaf, "sharding", None)
        if isinstance(sharding, jax.sharding.NamedSharding) and len(sharding.device_set) > 1:
            return [int(d.id) for d in sharding.mesh.devices.flat]
    for leaf in jax.tree_util.tree_leaves(args):
        if isinstance(leaf, jax.Array):
            return [int(next(iter(leaf.sharding.device_set)).id)]
    return [int((jax.config.jax_default_device or jax.devices()[0]).id)]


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
    Without a store (``WOBBLEJAX_PROGRAM_CACHE=0``) it is a plain ``jit`` of ``build()``.
    """
    import jax
    import numpy as np

    done = (lambda out: jax.tree_util.tree_map(np.asarray, out)) if wait else (lambda out: out)
    args = jax.tree_util.tree_map(lambda a: a if isinstance(a, jax.Array) else np.asarray(a), tuple(args))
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
            data = _serialized(name, call, _device_ids(args))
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

    import jax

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
