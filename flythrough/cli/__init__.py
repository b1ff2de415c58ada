"""The ``flythrough`` command: parse arguments, call the library, map errors to exit codes.

Each subcommand lives in its own small module of this package with two functions:
``register(subparsers)`` adds its parser (``set_defaults(run=run)``), ``run(args) -> int`` calls the library.
Exit codes: 0 success, 2 bad input (:class:`~flythrough.errors.InputError`), 1 failure while working,
128 + the signal when stopped: 130 by Ctrl-C (SIGINT), 143 by SIGTERM (a batch system's stop), the status a
shell reports for a process killed by that signal. Both are handled alike: the work stops cleanly (whole
files only, partial outputs removed, child processes ended) with a message; 141 (SIGPIPE's) without one when
the reader of stdout goes away (``... | head``). Messages go to stderr without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import warnings
from collections.abc import Sequence

from flythrough import __version__
from flythrough.errors import FlythroughError, InputError

# Command name -> module under flythrough.cli, in the order `--help` lists them.
COMMANDS = {
    "validate": "validate",
    "poses": "poses",
    "init": "init",
    "import": "import_path",
    "render": "render",
    "video": "video",
    "sheet": "sheet",
    "preview": "preview",
    "curves": "curves",
    "edit": "edit",
}


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The top-level parser; when ``argv`` names a command, only that command's module is imported.

    Each command module imports its part of the library (matplotlib, scipy, pyrender ...), so loading just the
    one asked for keeps start-up short; ``--help`` and unknown commands load them all.
    """
    parser = argparse.ArgumentParser(prog="flythrough", description="Offline camera flythroughs.")
    parser.add_argument("--version", action="version", version=f"flythrough {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    named = next((word for word in argv or () if not word.startswith("-")), None)
    wanted = [named] if named in COMMANDS else list(COMMANDS)
    for name in wanted:
        importlib.import_module(f"flythrough.cli.{COMMANDS[name]}").register(subparsers)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the main thread is, so it unwinds exactly like Ctrl-C."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(argv).parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _terminate)
    show = warnings.showwarning
    warnings.showwarning = lambda message, *_, **__: print(  # one line each, no source line
        f"flythrough {args.command}: warning: {message}", file=sys.stderr
    )
    try:
        status = int(args.run(args) or 0)
        sys.stdout.flush()  # here, where a closed pipe is caught, not at exit
        return status
    except InputError as error:
        print(f"flythrough {args.command}: error: {error}", file=sys.stderr)
        return 2
    except FlythroughError as error:
        print(f"flythrough {args.command}: failed: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as stop:
        sig = signal.SIGTERM if isinstance(stop, Terminated) else signal.SIGINT
        print(f"flythrough {args.command}: interrupted ({sig.name})", file=sys.stderr)
        return 128 + sig
    except BrokenPipeError:  # the reader went away (`... | head`): stop quietly, as a killed pipe writer would
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    finally:
        signal.signal(signal.SIGTERM, previous)
        warnings.showwarning = show


if __name__ == "__main__":
    sys.exit(main())
