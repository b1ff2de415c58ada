"""``flythrough poses SPEC -o FILE``: write every frame's pose as JSON, CSV or a nerfstudio camera path.

JSON and CSV also give each frame's clearance: the camera's distance to the nearest surface of the scene.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from flythrough.camera import shot_poses
from flythrough.check import shot_check
from flythrough.cli.files import write_text
from flythrough.export import FORMATS, nerfstudio_path, poses_csv, poses_table
from flythrough.spec import load_spec


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("poses", help="write every frame's camera pose to a file",
                                   description=__doc__.split(":", 1)[1].strip())
    parser.add_argument("spec", type=Path, help="the shot's TOML file")
    parser.add_argument("-o", "--output", type=Path, required=True, help="the file to write")
    parser.add_argument("--format", choices=FORMATS, default=None,
                        help="json (default; csv when the file ends in .csv) or nerfstudio (camera_path.json)")
    parser.add_argument("--overwrite", action="store_true", help="replace the file if it exists")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    shot = load_spec(args.spec)
    poses = shot_poses(shot)
    out = shot.output
    kind = args.format or ("csv" if args.output.suffix.lower() == ".csv" else "json")
    clearance = shot_check(shot, poses=poses).frame_clearance if kind != "nerfstudio" else None
    if kind == "csv":
        text = poses_csv(poses, clearance=clearance)
    elif kind == "json":
        table = poses_table(poses, width=out.width, height=out.height, fps=out.fps, clearance=clearance)
        text = json.dumps(table, indent=1)
    else:
        data = nerfstudio_path(poses, width=out.width, height=out.height, fps=out.fps, duration=out.duration,
                               closed=shot.path.closed)
        text = json.dumps(data, indent=1)
    write_text(args.output, text, overwrite=args.overwrite)
    print(f"wrote {len(poses)} poses ({kind}) to {args.output}")
    return 0
