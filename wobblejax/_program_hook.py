"""Where a program store plugs into the numerics, from above.

``simulate``, ``metrics``, ``sensitivity``, one start of a fit and one chunk of a sweep each run one
whole jitted program of concrete arrays. By default that is the module's own jitted function, traced
and compiled in this process. A program store (``_programs``: compiled executables kept on disk, so
that a later process neither traces nor compiles) is installed here by whoever opts in: the command
line, or ``wobblejax.enable_compilation_cache()`` from the API. The numerics then hand the store the
program as a function of flat arrays. This module imports nothing of the package: the store sits
above the numerics and the numerics do not know it.
"""

from __future__ import annotations

from collections.abc import Callable

_STORE: list[Callable] = []  # the installed store's run(name, build, args, *, wait=True, **static)


def install(run: Callable) -> None:
    """Run the numerics' programs through ``run`` from now on (in this process)."""
    _STORE[:] = [run]


def uninstall() -> None:
    """Back to each module's own jitted functions."""
    _STORE.clear()


def store_for(inputs, model=None) -> Callable | None:
    """The installed store's ``run``, or None where the caller runs its own jitted function: no store
    is installed, an input is traced (the call is inside the caller's jit, grad or vmap: the program
    is part of the caller's), or ``model`` is defined outside the package (the store's key hashes the
    package's source, not the model's: a changed model could reuse a stale program)."""
    if not _STORE:
        return None
    import jax  # the numerics that ask have imported it; the command line installs without it

    if any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(inputs)):
        return None
    if model is not None and not type(model).__module__.startswith("wobblejax."):
        return None
    return _STORE[0]
