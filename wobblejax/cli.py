"""The ``wobblejax`` command line: a thin front over the API (parse, call, print)."""

from __future__ import annotations

import argparse
import importlib
import sys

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
    try:
        return int(args._run(args) or 0)
    except (UserError, ValueError, OSError) as err:
        print(f"wobblejax {args.command}: error: {err}", file=sys.stderr)
        return 2
    except eqx.EquinoxRuntimeError as err:
        print(f"wobblejax {args.command}: error: {str(err).strip().splitlines()[0]}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"wobblejax {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
