"""``flythrough cache clear|info``: the user's cache of scene-only results ($XDG_CACHE_HOME/flythrough).

It keeps what depends only on a scene's content (the collision geometry, the automatic orbit's framing points),
so a second validate or render of the same scene skips that work; at most FLYTHROUGH_CACHE_MB megabytes
(default 2048, 0 turns it off), least recently used first out. Clearing it only costs time.
"""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction, summary: str) -> None:
    parser = subparsers.add_parser("cache", help=summary, description=__doc__.split(":", 1)[1].strip())
    parser.add_argument("action", choices=("clear", "info"), help="clear: remove every entry; info: where and how big")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from flythrough.output import cache

    if args.action == "clear":
        files, size = cache.clear()
        print(f"{cache.cache_root()}: removed {files} file(s), {size / 2**20:.1f} MB")
        return 0
    files, size = cache.usage()
    limit = cache.cache_limit() / 2**20
    print(f"{cache.cache_root()}: {files} file(s), {size / 2**20:.1f} MB of at most {limit:.0f} MB")
    return 0
