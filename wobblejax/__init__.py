"""wobblejax: a differentiable JAX simulator of the Liu & Nigg (2000) running-impact model.

The names below are imported on first use (``wj.simulate`` imports jax, diffrax and the solve), so
``import wobblejax`` and the command line's ``--help`` and input errors cost no jax import.
"""

import importlib as _importlib
import os as _os
import sys as _sys

try:  # the installed distribution's version (pyproject.toml), not a second copy of it
    from importlib.metadata import version as _dist_version

    __version__ = _dist_version("wobblejax")
except Exception:  # pragma: no cover - running from a tree that is not installed
    __version__ = "0+unknown"

# float64 throughout: set now if jax is imported already, else through its environment variable
# (read when jax is imported); the first use of a name below sets it again.
if "jax" in _sys.modules:
    _sys.modules["jax"].config.update("jax_enable_x64", True)
else:
    _os.environ["JAX_ENABLE_X64"] = "1"
# Equinox's runtime checks (inside diffrax) are host callbacks, and JAX's persistent compilation
# cache refuses programs that hold one: with EQX_ON_ERROR=nan they become NaN instead, and the
# solves report failures as status codes that the API checks on the host (``raise_on_failure``).
# Set only if equinox is not imported yet and the user has not chosen (docs/cache.md).
if "equinox" not in _sys.modules:
    _os.environ.setdefault("EQX_ON_ERROR", "nan")

#: Public name -> the module (under wobblejax) that defines it.
_EXPORTS = {
    **dict.fromkeys(("read_grf_c3d",), "_c3d"),
    **dict.fromkeys(("Comparison", "ModelScore", "compare"), "_compare"),
    **dict.fromkeys(("enable_compilation_cache",), "_programs"),
    **dict.fromkeys(("contact_force",), "_contact"),
    **dict.fromkeys(("FitResult", "fit"), "_fit"),
    **dict.fromkeys(("ShoeFit", "fit_shoe"), "_fit_shoe"),
    **dict.fromkeys(("HeldOut", "StanceFit", "fit_stances", "score_heldout"), "_fit_stances"),
    **dict.fromkeys(("EXAMPLE_TRIALS", "ForcePlate", "example_trial", "read_force_plate"), "_forceplate"),
    **dict.fromkeys(("BodyFit", "Profile", "fit_body", "profile_likelihood", "synthetic_grf"), "_fit_body"),
    **dict.fromkeys(("GrfCurve", "PendulumCurve", "read_grf_csv", "read_pendulum_csv"), "_io"),
    **dict.fromkeys(("METRIC_KEYS", "metrics"), "_metrics"),
    **dict.fromkeys(("STATE_NAMES", "total_energy", "touchdown_state", "vector_field"), "_model"),
    **dict.fromkeys(("MODELS", "Model", "get_model", "register_model"), "models"),
    **dict.fromkeys(("PARAMETERS",), "_names"),
    **dict.fromkeys(("GRAVITY", "Body", "Shoe", "replace"), "_params"),
    **dict.fromkeys(("PendulumRun", "pendulum"), "_pendulum"),
    **dict.fromkeys(("SOBOL_RANGES", "SensitivityTable", "SobolResult", "gradient", "sensitivity", "sobol"),
                    "_sensitivity"),
    **dict.fromkeys(("STATUS", "Run", "SolveError", "simulate"), "_simulate"),
    **dict.fromkeys(("Stance", "Stances", "join_trials", "stances"), "_stances"),
    **dict.fromkeys(("StudyResult", "study"), "_study"),
    "lowpass": "_lowpass",
    "Metrics": "_results",
    **dict.fromkeys(("BatchResult", "SweepResult", "simulate_batch", "sweep"), "_sweep"),
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = "models" if name == "models" else _EXPORTS.get(name)  # models: the subpackage and its registry
    if module is None:
        raise AttributeError(f"module 'wobblejax' has no attribute {name!r}")
    import jax

    jax.config.update("jax_enable_x64", True)
    # A first look-up may come inside a traced function (``jax.jit(lambda p: wj.metrics(...))``): the
    # import runs eagerly, so that no module-level constant becomes a tracer of that trace.
    with jax.ensure_compile_time_eval():
        loaded = _importlib.import_module(f"wobblejax.{module}")
    value = loaded if name == "models" else getattr(loaded, "register" if name == "register_model" else name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
