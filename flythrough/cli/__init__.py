"""The ``flythrough`` command: parse arguments, call the library, map errors to exit codes.

Each subcommand lives in its own small module of this package with two functions:
``register(subparsers)`` adds its parser (``set_defaults(run=run)``), ``run(args) -> int`` calls the library.
Exit codes: 0 success, 2 bad input (:class:`~flythrough.errors.InputError`), 1 failure while working,
130 interrupted (Ctrl-C). Messages go to stderr without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from flythrough import __version__
from flythrough.errors import FlythroughError, InputError

# Module names under flythrough.cli, in the order `--help` lists them.
COMMANDS = ("validate", "poses", "init", "import_path", "render", "video", "sheet", "preview", "curves")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand whose module is present."""
    parser = argparse.ArgumentParser(prog="flythrough", description="Offline camera flythroughs.")
    parser.add_argument("--version", action="version", version=f"flythrough {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"flythrough.cli.{name}")
        except ModuleNotFoundError as error:
            if error.name != f"flythrough.cli.{name}":
                raise
            continue
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except InputError as error:
        print(f"flythrough {args.command}: error: {error}", file=sys.stderr)
        return 2
    except FlythroughError as error:
        print(f"flythrough {args.command}: failed: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"flythrough {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
