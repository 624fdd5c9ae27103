"""The compiled programs are stored in JAX's persistent compilation cache and loaded by the next process."""

import json
import subprocess
import sys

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
from wobblejax._config import enable_compilation_cache
enable_compilation_cache(sys.argv[1])
run = wj.simulate(wj.Body(), wj.Shoe.hard(), t1=0.05)
assert int(run.status) == 0
print(json.dumps(events))
"""


def _probe(cache_dir) -> dict:
    done = subprocess.run([sys.executable, "-c", _PROBE, str(cache_dir)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_second_process_loads_the_solve_from_the_cache(tmp_path):
    first = _probe(tmp_path)
    solve = [name for name in first["miss"] if "_solve" in name]
    assert solve, first  # the first process compiled the solve ...
    assert not first["refused"], f"programs JAX refused to cache (host callbacks): {first['refused']}"
    assert any(tmp_path.iterdir())  # ... and wrote it
    second = _probe(tmp_path)
    assert set(solve) <= set(second["hit"]), second  # the second loaded it
    assert not [name for name in second["miss"] if "_solve" in name], second
