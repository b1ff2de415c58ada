"""``flythrough import CAMERAS -o SPEC``: turn a captured camera sequence into a spec.

CAMERAS is a nerfstudio camera_path.json, a nerfstudio/instant-ngp transforms.json or a COLMAP text model
(images.txt, with cameras.txt beside it for the fov, or their folder), recognised by content. Without --keys or
--smoothing every camera becomes a key (frame i is camera i); with them the path is smoothed by least squares
into a few keys of a natural (C2) spline over the capture's own arc length and re-paced at constant speed.
The path is closed when the file says so (nerfstudio's is_cycle), else when the last camera lies within 2% of
the capture's path length of the first; --closed/--open override that. --keyframes keys the spec by a nerfstudio
viewer path's keyframes instead (editable: a few keys with their tension, transition times, orientations and
fovs) and says in its header how close that comes to the file's camera_path.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from flythrough.cli.arguments import integer_at_least, positive_float
from flythrough.cli.dataparser import read_dataparser, read_json
from flythrough.cli.files import write_text
from flythrough.errors import InputError, SpecError
from flythrough.safeio import check_output

if TYPE_CHECKING:
    from flythrough.capture.build import Imported


def register(subparsers: argparse._SubParsersAction, summary: str) -> None:
    parser = subparsers.add_parser("import", help=summary, description=__doc__.split(":", 1)[1].strip())
    parser.add_argument("cameras", type=Path, metavar="CAMERAS",
                        help="camera_path.json, transforms.json, or a COLMAP images.txt (or its folder)")
    parser.add_argument("-o", "--output", type=Path, required=True, help="the spec file to write")
    scene = parser.add_mutually_exclusive_group(required=True)
    scene.add_argument("--mesh", type=Path, help="the mesh the spec films")
    scene.add_argument("--builtin", help="or a built-in scene")
    smooth = parser.add_mutually_exclusive_group()
    smooth.add_argument("--keys", type=integer_at_least(2), metavar="N",
                        help="fit N keys by least squares (a loop needs at least 3)")
    smooth.add_argument("--smoothing", type=positive_float, metavar="S",
                        help="fit the fewest keys that stay within S (scene units, RMS) of the captured positions")
    smooth.add_argument("--keyframes", action="store_true",
                        help="a nerfstudio viewer path: key the spec by its keyframes (tension, transitions, "
                             "orientation, fov), not its cameras")
    loop = parser.add_mutually_exclusive_group()
    loop.add_argument("--closed", dest="closed", action="store_true", default=None, help="make the path a loop")
    loop.add_argument("--open", dest="closed", action="store_false", help="make the path open")
    parser.add_argument("--dataparser-transforms", type=Path, metavar="FILE",
                        help="a nerfstudio path in a trained model's frame: map it back to the data's (the mesh's) "
                             "world with the dataparser_transforms.json ns-train wrote beside the model")
    parser.add_argument("--overwrite", action="store_true", help="replace the spec if it exists")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from flythrough.capture.build import fitted, per_camera
    from flythrough.capture.keyframes import keyframed
    from flythrough.capture.nerfstudio import read_camera_path, read_keyframes
    from flythrough.capture.read import read_capture, read_viewer_file

    check_output(args.output, overwrite=args.overwrite, what="spec file")  # before anything resolves a link
    spec = args.output.absolute()  # never .resolve(): a symlink at -o must be refused, not followed
    scene = {"mesh": str(args.mesh.resolve())} if args.mesh else {"builtin": args.builtin}
    model = read_dataparser(args.dataparser_transforms)
    if args.keyframes:
        if args.closed is not None:
            raise InputError("--closed/--open: with --keyframes the file's is_cycle decides")
        data = read_viewer_file(args.cameras)
        keyframes = _from_model(read_keyframes(data), model, data, args.cameras)
        capture = _from_model(read_camera_path(data), model, data, args.cameras) if data.get("camera_path") else None
        imported = keyframed(keyframes, scene=scene, sampled=capture, source=args.cameras)
        _write(args, spec, imported, list(dict.fromkeys([*keyframes.warnings, *(capture.warnings if capture else ())])))
        return 0
    capture = read_capture(args.cameras)
    if model is not None:
        if capture.kind != "nerfstudio camera_path":
            raise InputError(f"--dataparser-transforms: {args.cameras} is a {capture.kind}, not a nerfstudio camera "
                             "path (a dataset's transforms.json is in the data's world already)")
        capture = _from_model(capture, model, read_json(args.cameras, "camera path"), args.cameras)
    if args.keys is None and args.smoothing is None:
        imported = per_camera(capture, scene=scene, closed=args.closed)
    else:
        imported = fitted(capture, scene=scene, keys=args.keys, smoothing=args.smoothing, closed=args.closed,
                          source=args.cameras.name)
    _write(args, spec, imported, capture.warnings)
    return 0


def _from_model(cameras, model: tuple | None, data: dict, source: Path):
    """A capture or the viewer's keyframes taken from the trained model's frame back to the data's world."""
    if model is None:
        return cameras
    if "applied_transform" in data:
        raise InputError(f"{source}: has applied_transform, so it is in a dataset's world already, not a trained "
                         "model's; leave out --dataparser-transforms")
    import dataclasses

    from flythrough.export.nerfstudio import from_model

    return dataclasses.replace(cameras, camera_to_world=from_model(cameras.camera_to_world, *model))


def _write(args: argparse.Namespace, spec: Path, imported: Imported, warnings: Sequence[str]) -> None:
    """Validate the spec data, warn about what was not carried over, write the TOML with its header."""
    from flythrough.export.spec_text import shot_data, to_toml
    from flythrough.spec import parse_spec

    try:
        shot = parse_spec(imported.data, source=spec)
    except SpecError as error:  # the input's fault, not the (not yet written) spec's
        lines = "\n".join(f"  - {problem}" for problem in error.problems)
        raise InputError(f"{args.cameras}: its cameras make no valid spec ({len(error.problems)} problem(s); "
                         f"nothing was written to {args.output}):\n{lines}") from None
    # the fields a reader looks for first, and those set away from their defaults; numbers kept exact (round trips)
    essential = {"output.width", "output.height", "output.fps", "output.dir", "path.closed"}
    data = shot_data(shot, folder=spec.parent, keep=essential)
    if "frames" in imported.data["output"]:  # one frame per camera: the count is what must survive
        data["output"]["frames"] = shot.output.frames
        data["output"].pop("duration", None)
    for warning in warnings:
        print(f"flythrough import: warning: {warning}", file=sys.stderr)
    write_text(spec, to_toml(data, header=imported.header), overwrite=args.overwrite)
    print(f"wrote {args.output}: {imported.summary}")
