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

from flythrough import __version__, stops
from flythrough.errors import FlythroughError, InputError
from flythrough.stops import Terminated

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


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(argv).parse_args(argv)
    previous = {signal.SIGTERM: signal.signal(signal.SIGTERM, stops.handle)}
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not where the parent ignores Ctrl-C
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, stops.handle)
    show = warnings.showwarning
    warnings.showwarning = lambda message, *_, **__: print(  # one line each, no source line
        f"flythrough {args.command}: warning: {message}", file=sys.stderr
    )
    try:
        status = int(args.run(args) or 0)
        stops.check()  # a stop a library swallowed is still a stop, not a success
        sys.stdout.flush()  # here, where a closed pipe is caught, not at exit
        return status
    except KeyboardInterrupt as stop:
        return _interrupted(args.command, signal.SIGTERM if isinstance(stop, Terminated) else signal.SIGINT)
    except BrokenPipeError:  # the reader went away (`... | head`): stop quietly, as a killed pipe writer would
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except Exception as error:
        if stops.received() is not None:  # the consequence of a stop a library swallowed (a module missing ...)
            return _interrupted(args.command, signal.Signals(stops.received()))
        if isinstance(error, InputError):
            print(f"flythrough {args.command}: error: {error}", file=sys.stderr)
            return 2
        if isinstance(error, FlythroughError):
            print(f"flythrough {args.command}: failed: {error}", file=sys.stderr)
            return 1
        raise
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        stops.clear()  # the stop ended this command; library code run after it in this process starts afresh
        warnings.showwarning = show


def _interrupted(command: str, sig: signal.Signals) -> int:
    print(f"flythrough {command}: interrupted ({sig.name})", file=sys.stderr)
    return 128 + sig

if __name__ == "__main__":
    sys.exit(main())
