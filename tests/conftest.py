import os
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)
sys.path.insert(0, str(Path(__file__).parent))  # the independent scipy reference

from wobblejax._config import enable_compilation_cache  # noqa: E402

enable_compilation_cache(os.environ.get("WOBBLEJAX_CACHE_DIR"))
