"""Process-wide JAX settings used by the CLI and the tests."""

from __future__ import annotations

import os
from pathlib import Path

import jax


def enable_compilation_cache(path: str | os.PathLike | None = None) -> Path:
    """Turn on JAX's persistent compilation cache so repeated runs do not recompile.

    The directory is ``path``, else ``$WOBBLEJAX_CACHE_DIR``, else ``~/.cache/wobblejax/jax``.
    """
    where = Path(path or os.environ.get("WOBBLEJAX_CACHE_DIR") or Path.home() / ".cache" / "wobblejax" / "jax")
    where.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(where))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return where
