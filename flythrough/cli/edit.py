"""``flythrough edit SPEC|MESH``: a browser keyframe editor on the renderer's own maths (viser).

Opens a local web page showing the scene, the camera path, its look-at path, the keys as draggable gizmos and
camera frusta, with a timeline that looks through the rig's camera. Save validates and writes the spec keeping
its comments; started from a mesh it writes <mesh stem>.toml beside it (asking before replacing a file).
Only this machine can connect unless --host says otherwise. Ctrl-C stops (exit 0 when everything is saved).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from flythrough.cli.arguments import integer_at_least


def register(subparsers: argparse._SubParsersAction, summary: str) -> None:
    parser = subparsers.add_parser("edit", help=summary,
                                   description=__doc__.split(":", 1)[1].strip(),
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("spec", metavar="SPEC|MESH", help="a spec (.toml) to edit, or a mesh / built-in scene")
    parser.add_argument("--port", type=integer_at_least(0), default=8080, help="port to serve on (default: 8080)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="interface to listen on (default: 127.0.0.1, this machine only; 0.0.0.0 opens the "
                             "editor to the network)")
    parser.add_argument("--no-browser", dest="browser", action="store_false", help="do not open a browser")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from flythrough.edit import EditSession
    from flythrough.edit.app import run_editor

    source = Path(args.spec)
    if source.suffix.lower() == ".toml":
        session = EditSession.from_spec(source)
    else:
        session = EditSession.from_mesh(args.spec)
        if session.path.exists():
            print(f"note: {session.path} exists; Save asks before replacing it (to edit it: flythrough edit "
                  f"{session.path})")
    return run_editor(session, host=args.host, port=args.port, open_browser=args.browser)
