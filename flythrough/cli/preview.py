"""``flythrough preview SPEC -o FILE``: plot the camera path (or with --timing its pacing) before rendering.

The path plot shows the position and look-at curves in top, front and side projections and in 3-D, the keys
numbered, the control polygon of approximating families, a camera frustum every few frames and the scene's
bounding box. --timing plots the speed of the camera and of the look-at point over time, the distance-time
curve with its keys and the raw uniform-parameter speed for comparison.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from flythrough.cli.plots import add_output_arguments, checked_output, write_plot
from flythrough.preview import path_figure, scene_box, timing_figure
from flythrough.spec import load_spec


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("preview", help="plot the camera path or its timing (PNG or SVG)",
                                   description=__doc__.split(":", 1)[1].strip(),
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("spec", type=Path, help="the shot's TOML file")
    parser.add_argument("--timing", action="store_true",
                        help="plot speed, distance-time and parameter curves instead of the path")
    parser.add_argument("--no-bounds", dest="bounds", action="store_false",
                        help="do not load the scene for its bounding box (faster for big meshes)")
    add_output_arguments(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    output, size = checked_output(args)
    shot = load_spec(args.spec)
    if args.timing:
        from flythrough.camera import shot_poses
        from flythrough.check import shot_check
        from flythrough.preview.timing import ClearanceData

        poses = shot_poses(shot)
        check = shot_check(shot, poses=poses)
        data = ClearanceData(time=poses.time, clearance=check.frame_clearance, near=check.near,
                             threshold=shot.camera.clearance)
        return write_plot(timing_figure(shot, size=size, clearance=data), output, "the timing preview")
    bounds = scene_box(shot) if args.bounds else None
    return write_plot(path_figure(shot, size=size, bounds=bounds), output, "the path preview")
