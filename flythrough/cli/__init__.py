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

# Command name -> (module under flythrough.cli, its one line in `--help`), in the order `--help` lists them.
COMMANDS = {
    "validate": ("validate", "check a spec file against its scene and summarise its shot"),
    "poses": ("poses", "write every frame's camera pose to a file"),
    "init": ("init", "write a starter spec orbiting a mesh"),
    "import": ("import_path", "turn captured cameras (nerfstudio, transforms.json, COLMAP) into a spec"),
    "render": ("render", "render a shot's frames to PNG files"),
    "video": ("video", "encode frames to mp4, webm or GIF"),
    "sheet": ("sheet", "contact sheet of a frame directory"),
    "preview": ("preview", "plot the camera path or its timing (PNG or SVG)"),
    "curves": ("curves", "plot key points under every curve family, or the basis functions"),
    "edit": ("edit", "edit a spec's keys in the browser (viser)"),
    "cache": ("cache", "clear or show the cache of scene-only results"),
}


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The top-level parser; only the command ``argv`` names is imported and registered in full.

    Each command module imports its part of the library (matplotlib, scipy, pyrender ...) only when it runs, and
    the others are listed by their one line, so ``flythrough --help`` and ``flythrough CMD --help`` start fast.
    """
    parser = argparse.ArgumentParser(prog="flythrough", description="Offline camera flythroughs.")
    parser.add_argument("--version", action="version", version=f"flythrough {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    named = next((word for word in argv or () if not word.startswith("-")), None)
    for name, (module, summary) in COMMANDS.items():
        if name == named:
            importlib.import_module(f"flythrough.cli.{module}").register(subparsers, summary)
        else:
            subparsers.add_parser(name, help=summary, add_help=False)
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
