"""Process-wide JAX settings used by the CLI and the tests."""

from __future__ import annotations

import os
import sys
from pathlib import Path

_ENABLED: list[Path] = []  # the folder enable_compilation_cache chose last


def cache_dir() -> Path:
    """The compilation cache folder: the one ``enable_compilation_cache`` turned on, else
    ``$WOBBLEJAX_CACHE_DIR``, else ``~/.cache/wobblejax/jax``. The stored programs of ``_programs``
    live in its ``programs/`` subfolder; removing the folder clears both."""
    if _ENABLED:
        return _ENABLED[-1]
    return Path(os.environ.get("WOBBLEJAX_CACHE_DIR") or Path.home() / ".cache" / "wobblejax" / "jax")


def enable_compilation_cache(path: str | os.PathLike | None = None) -> Path:
    """Turn on JAX's persistent compilation cache so repeated runs do not recompile.

    The directory is ``path``, else ``cache_dir()``. If jax is not imported yet this only sets its
    environment variables (read when it is), so the command line can turn the cache on before it
    knows whether it will need jax at all.
    """
    where = Path(path) if path else cache_dir()
    where.mkdir(parents=True, exist_ok=True)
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
