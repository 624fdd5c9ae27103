"""The ``wobblejax`` command line: a thin front over the API (parse, call, print)."""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from ._atomic import check_writable
from ._commands._common import UserError

#: Subcommand modules under wobblejax._commands, in the order ``--help`` lists them.
COMMANDS = ("simulate", "reproduce", "sensitivity", "sweep", "fit_body", "pendulum", "fit_shoe")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="wobblejax", description="Liu & Nigg (2000) running-impact model, in JAX.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        module = importlib.import_module(f"wobblejax._commands.{name.replace('-', '_')}")
        command = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(command)
        command.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    import equinox as eqx

    from ._config import enable_compilation_cache

    enable_compilation_cache()
    warnings.formatwarning = lambda message, *_, **__: f"wobblejax {args.command}: warning: {message}\n"
    try:
        # Every output file is checked before any work, so a bad path never costs a run, and one
        # bad path among several never leaves the others written.
        for name, suffix in (("csv", None), ("plot", ".png"), ("grf_plot", ".png")):
            if getattr(args, name, None):
                check_writable(getattr(args, name), suffix=suffix)
        return int(args._run(args) or 0)
    except (UserError, ValueError, OSError) as err:
        print(f"wobblejax {args.command}: error: {err}", file=sys.stderr)
        return 2
    except eqx.EquinoxRuntimeError as err:  # a check inside the compiled solve (e.g. the step limit)
        print(f"wobblejax {args.command}: error: the solve failed: {_runtime_message(err)} "
              "(are the inputs extreme? check --set, --v0, --t1)", file=sys.stderr)  # fmt: skip
        return 1
    except MemoryError:
        print(f"wobblejax {args.command}: error: not enough memory for this request (fewer samples or members)",
              file=sys.stderr)  # fmt: skip
        return 2
    except Exception as err:
        if "RESOURCE_EXHAUSTED" not in str(err):
            raise
        print(f"wobblejax {args.command}: error: not enough memory for this request (fewer samples or members): "
              f"{str(err).strip().splitlines()[0][:200]}", file=sys.stderr)  # fmt: skip
        return 2
    except KeyboardInterrupt:
        print(f"wobblejax {args.command}: interrupted", file=sys.stderr)
        return 130


def _runtime_message(err: Exception) -> str:
    """The one informative line of an equinox runtime error (its text starts with stack traces)."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    for line in lines:
        if line.startswith("equinox.EquinoxRuntimeError:"):
            return line.split(":", 1)[1].strip()
    return lines[0] if lines else type(err).__name__


if __name__ == "__main__":
    sys.exit(main())
