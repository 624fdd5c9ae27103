"""Process-wide JAX settings used by the CLI and the tests."""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path

_ENABLED: list[Path] = []  # the folder enable_jax_cache chose last
_UNUSABLE: list[str] = []  # why this process runs without a cache (the first reason), once one was refused


def cache_dir() -> Path | None:
    """The compilation cache folder: the one ``enable_jax_cache`` turned on, else
    ``$WOBBLEJAX_CACHE_DIR``, else ``$HOME/.cache/wobblejax/jax``; None where the process has none
    (``enable_jax_cache`` could not make it, or ``HOME`` is set but empty or relative, where
    ``~`` would be the file system's root or the working folder). The stored programs of
    ``_programs`` live in its ``programs/`` subfolder; removing the folder clears both."""
    if _ENABLED:
        return _ENABLED[-1]
    if _UNUSABLE:
        return None
    if os.environ.get("WOBBLEJAX_CACHE_DIR"):
        return Path(os.environ["WOBBLEJAX_CACHE_DIR"])
    home = os.environ.get("HOME")
    if home is not None and not os.path.isabs(home):
        return None
    return Path(home or Path.home()) / ".cache" / "wobblejax" / "jax"


def cache_enabled() -> bool:
    """Whether ``enable_jax_cache`` turned a cache on in this process."""
    return bool(_ENABLED)


def _unusable(why: str) -> None:
    """Run without a cache from now on, and say so once on stderr (a warning: the run goes on)."""
    if not _UNUSABLE:
        warnings.warn(f"running without a compilation cache ({why}): every compile is done again", stacklevel=3)
    _UNUSABLE.append(why)
    _ENABLED.clear()


def enable_jax_cache(path: str | os.PathLike | None = None) -> Path | None:
    """Turn on JAX's persistent compilation cache so repeated runs do not recompile (the public
    ``wobblejax.enable_compilation_cache`` also installs the program store, ``_programs``).

    The directory is ``path``, else ``cache_dir()``. If jax is not imported yet this only sets its
    environment variables (read when it is), so the command line can turn the cache on before it
    knows whether it will need jax at all. A folder that cannot be made or written (a file, a
    read-only or missing place, no usable ``HOME``) is not an error: the process runs without a
    cache, with one warning, and None is returned.
    """
    where = Path(path) if path else cache_dir()
    if where is None:
        _unusable("HOME is empty or relative and WOBBLEJAX_CACHE_DIR is not set")
        return None
    try:
        where.mkdir(parents=True, exist_ok=True)
        if not os.access(where, os.W_OK | os.X_OK):
            raise PermissionError("not writable")
    except OSError as err:
        _unusable(f"cannot use {where}: {err.strerror or err}")
        return None
    _UNUSABLE.clear()
    _ENABLED.append(where)
    settings = {
        "jax_compilation_cache_dir": str(where),
        "jax_persistent_cache_min_compile_time_secs": 0.5,
        "jax_persistent_cache_min_entry_size_bytes": 0,
    }
    jax = sys.modules.get("jax")
    for name, value in settings.items():
        if jax is None:
            os.environ[name.upper()] = str(value)
        else:
            jax.config.update(name, value)
    return where
