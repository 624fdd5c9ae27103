"""The ``wobblejax`` command line: a thin front over the API (parse, call, print).

Each subcommand is one module under ``wobblejax._commands`` with ``NAME``, ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``. Its module-level imports must not import jax or
matplotlib (``--help``, argument errors and bad values then answer at once); ``run`` imports the
heavy modules after checking its input. A new command is one module and one line in ``COMMANDS``.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import logging
import os
import sys
import warnings

from ._commands._common import UserError, outputs
from ._programs import enable_compilation_cache

#: Subcommand name -> the module that implements it, in the order ``--help`` lists them.
COMMANDS = {
    "simulate": "wobblejax._commands.simulate",
    "reproduce": "wobblejax._commands.reproduce",
    "sensitivity": "wobblejax._commands.sensitivity",
    "sweep": "wobblejax._commands.sweep",
    "stances": "wobblejax._commands.stances",
    "compare": "wobblejax._commands.compare",
    "fit-body": "wobblejax._commands.fit_body",
    "identify": "wobblejax._commands.identify",
    "study": "wobblejax._commands.study",
    "pendulum": "wobblejax._commands.pendulum",
    "fit-shoe": "wobblejax._commands.fit_shoe",
    "models": "wobblejax._commands.models",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="wobblejax", description="Liu & Nigg (2000) running-impact model, in JAX.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    for name, path in COMMANDS.items():
        module = importlib.import_module(path)
        command = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(command)
        if not any("--no-progress" in action.option_strings for action in command._actions):
            command.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")
        command.set_defaults(_run=module.run)
    return parser


def _use_every_core() -> None:
    """One XLA CPU device per core, so that batches and sweeps shard over all of them; only where the
    user set no XLA_FLAGS. Works here because importing wobblejax starts no JAX backend (the flag is
    read when the first one starts)."""
    if "XLA_FLAGS" not in os.environ:
        os.environ["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={os.cpu_count() or 1}"


def _short_lived_process() -> None:
    """Settings for the console script's own process (not a call from Python, whose JAX may already
    be running): every core; the cyclic garbage collector run far less often (a full collection
    walks the millions of objects that importing jax and matplotlib make, a large part of a short
    command; garbage still goes, later); numpy's BLAS on one thread (its idle threads spin on the cores the
    XLA program needs; wobblejax's own arithmetic runs in XLA)."""
    _use_every_core()
    gc.set_threshold(100_000, 50, 100)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("MPLBACKEND", "Agg")  # figures go to files; also skips matplotlib's backend search


def _exit_now(code: int) -> None:
    """End the process without tearing down JAX's compiled programs and the interpreter's objects
    (~0.3 s): every output is written and closed by now; only the standard streams and logging need
    flushing."""
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:
            code = code or 1  # e.g. a closed pipe: the output did not all arrive
    os._exit(code)


def main(argv: list[str] | None = None) -> int:
    if argv is None:  # the console script
        _short_lived_process()
        _exit_now(_main(None))
    return _main(argv)


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.formatwarning = lambda message, *_, **__: f"wobblejax {args.command}: warning: {message}\n"
    # JAX's persistent cache and the program store, before jax is imported (only its environment
    # variables); no usable folder: one warning
    enable_compilation_cache()
    try:
        # Every output file is checked before any work, so a bad path never costs a run, and the
        # files land together at the end: a failure leaves none of them written.
        with outputs(args):
            return int(args._run(args) or 0)
    except BrokenPipeError:
        # the reader of stdout has gone (`... | head`): stop quietly, as a Unix filter does (128 + SIGPIPE)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except (UserError, ValueError, OSError) as err:
        print(f"wobblejax {args.command}: error: {err}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"wobblejax {args.command}: error: not enough memory for this request (fewer samples or members)",
              file=sys.stderr)  # fmt: skip
        return 2
    except KeyboardInterrupt:
        print(f"wobblejax {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as err:
        if _is_solve_failure(err):
            print(f"wobblejax {args.command}: error: the solve failed: {_runtime_message(err)} "
                  "(are the inputs extreme? check --set, --v0, --t1)", file=sys.stderr)  # fmt: skip
            return 1
        if "RESOURCE_EXHAUSTED" not in str(err):
            raise
        print(f"wobblejax {args.command}: error: not enough memory for this request (fewer samples or members): "
              f"{str(err).strip().splitlines()[0][:200]}", file=sys.stderr)  # fmt: skip
        return 2


def _is_solve_failure(err: Exception) -> bool:
    """A failed solve: wobblejax's SolveError, or a check inside equinox (only imported if used)."""
    simulate, equinox = sys.modules.get("wobblejax._simulate"), sys.modules.get("equinox")
    return (simulate is not None and isinstance(err, simulate.SolveError)) or (
        equinox is not None and isinstance(err, equinox.EquinoxRuntimeError)
    )


def _runtime_message(err: Exception) -> str:
    """The one informative line of a solve error (an equinox error's text starts with stack traces)."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    for line in lines:
        if line.startswith("equinox.EquinoxRuntimeError:"):
            return line.split(":", 1)[1].strip()
    return lines[0] if lines else type(err).__name__


if __name__ == "__main__":
    sys.exit(main())
