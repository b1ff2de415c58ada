"""``flythrough preview SPEC -o FILE``: plot the camera path (or its pacing, or the view at its keys) before rendering.

The path plot shows the position and look-at curves in top, front and side projections and in 3-D, the keys
numbered, the control polygon of approximating families, a camera frustum every few frames, and the scene
itself (orthographic renders) in its bounding box. --keys renders what the camera sees at each position key.
--timing plots the speed of the camera and of the look-at point over time, the distance-time curve with its
keys and the raw uniform-parameter speed for comparison.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from flythrough.cli.plots import add_output_arguments, checked_output, write_plot
from flythrough.errors import InputError


def register(subparsers: argparse._SubParsersAction, summary: str) -> None:
    parser = subparsers.add_parser("preview", help=summary,
                                   description=__doc__.split(":", 1)[1].strip(),
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("spec", type=Path, help="the shot's TOML file")
    what = parser.add_mutually_exclusive_group()
    what.add_argument("--timing", action="store_true",
                      help="plot speed, distance-time and parameter curves instead of the path")
    what.add_argument("--keys", action="store_true",
                      help="a strip of small renders: what the camera sees at each position key (and start, end)")
    parser.add_argument("--no-bounds", dest="bounds", action="store_false",
                        help="do not load the scene (no bounding box, no scene drawn behind the path; faster for "
                             "big meshes)")
    add_output_arguments(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from flythrough.animation.turning import paced
    from flythrough.preview import path_figure, scene_box, timing_figure
    from flythrough.preview.backdrop import SceneBackdrop
    from flythrough.spec import load_spec

    output, size = checked_output(args)
    shot = paced(load_spec(args.spec))
    if shot.path.sampler is not None:
        raise InputError(f"{args.spec}: a sampler shot ({shot.path.sampler!r}, {shot.path.count} views) has no path "
                         "to plot; render it and look at the views with flythrough sheet")
    if args.timing:
        from flythrough.preview.timing import ClearanceData, TurnData
        from flythrough.run.pipeline import produce

        production = produce(shot)
        poses, check = production.poses, production.check
        data = ClearanceData(time=poses.time, clearance=check.frame_clearance, near=check.near,
                             threshold=shot.camera.clearance)
        turning = TurnData(time=poses.time, rate=production.turns.rate.rate, cap=shot.path.max_turn_rate)
        figure = timing_figure(shot, size=size, clearance=data, turning=turning)
        return write_plot(figure, output, "the timing preview")
    if args.keys:
        from flythrough.preview.keys import key_strip_figure

        return write_plot(key_strip_figure(shot), output, "the key views")
    if not args.bounds:
        return write_plot(path_figure(shot, size=size), output, "the path preview")
    with SceneBackdrop(shot) as backdrop:
        figure = path_figure(shot, size=size, bounds=scene_box(shot), backdrop=backdrop)
    return write_plot(figure, output, "the path preview")
