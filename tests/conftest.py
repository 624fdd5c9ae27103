import os
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)
sys.path.insert(0, str(Path(__file__).parent))  # the independent scipy reference

from wobblejax._config import enable_compilation_cache  # noqa: E402

enable_compilation_cache(os.environ.get("WOBBLEJAX_CACHE_DIR"))


def pytest_collection_modifyitems(config, items):
    """Slow tests first (a stable sort, the same on every xdist worker): the longest ones (notebooks,
    fresh processes) then start while the short ones fill in, instead of running alone at the end."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
