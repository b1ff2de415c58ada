"""``flythrough import camera_path.json -o SPEC``: turn a nerfstudio camera path into a spec reproducing it."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from flythrough.cli.files import write_text
from flythrough.errors import InputError
from flythrough.export import import_nerfstudio, shot_data, to_toml
from flythrough.spec import parse_spec


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("import", help="turn a nerfstudio camera_path.json into a spec",
                                   description=__doc__.split(":", 1)[1].strip())
    parser.add_argument("camera_path", type=Path, help="a nerfstudio camera_path.json")
    parser.add_argument("-o", "--output", type=Path, required=True, help="the spec file to write")
    scene = parser.add_mutually_exclusive_group(required=True)
    scene.add_argument("--mesh", type=Path, help="the mesh the spec films")
    scene.add_argument("--builtin", help="or a built-in scene")
    parser.add_argument("--overwrite", action="store_true", help="replace the spec if it exists")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    try:
        data = json.loads(args.camera_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputError(f"{args.camera_path}: cannot read a camera path: {error}") from None
    if not isinstance(data, dict):
        raise InputError(f"{args.camera_path}: expected a JSON object with camera_path, got {type(data).__name__}")
    spec = args.output.resolve()
    scene = {"mesh": str(args.mesh.resolve())} if args.mesh else {"builtin": args.builtin}
    shot = parse_spec(import_nerfstudio(data, scene=scene), source=spec)
    header = f"flythrough shot imported from {args.camera_path}: camera i of it is key i (and frame i) here."
    data = shot_data(shot, folder=spec.parent)
    data["output"]["frames"] = shot.output.frames
    data["output"].pop("duration")
    write_text(spec, to_toml(data, header=header), overwrite=args.overwrite)
    print(f"wrote {args.output}: {len(shot.path.position.keys)} keys, {shot.output.frames} frames")
    return 0
