import gc
import os
import sys
from pathlib import Path

import jax
import pytest

jax.config.update("jax_enable_x64", True)
sys.path.insert(0, str(Path(__file__).parent))  # the independent scipy reference

from wobblejax._programs import enable_compilation_cache  # noqa: E402

enable_compilation_cache(os.environ.get("WOBBLEJAX_CACHE_DIR"))


def pytest_collection_modifyitems(config, items):
    """Slow tests first (a stable sort, the same on every xdist worker): the longest ones (notebooks,
    fresh processes) then start while the short ones fill in, instead of running alone at the end."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture(autouse=True, scope="module")
def _free_compiled_programs_after_each_module():
    """Each xdist worker runs many modules in one process, and JAX keeps every program it compiled:
    freed after each module (a later module that needs one loads it from the persistent cache, or compiles it
    again where it compiled in under 0.5 s), so that a
    worker's memory is that of one module, not of the whole suite's."""
    yield
    jax.clear_caches()
    gc.collect()
