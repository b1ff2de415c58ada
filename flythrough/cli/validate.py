"""``flythrough validate SPEC``: check a spec file against its scene and summarise its shot.

The scene is loaded and the whole path measured against it and against every moving object at the same times:
clearance, surface crossings, time inside closed meshes or objects, occlusion of the look-at point, near-plane
cuts and objects that pass through the static scene; and how fast the view turns. Exit 0 when the shot is
valid, 2 when the spec or the scene is wrong or a collision (or a turn faster than path.max_turn_rate) breaks
the spec's path.collisions policy.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction, summary: str) -> None:
    parser = subparsers.add_parser("validate", help=summary,
                                   description=__doc__.split(":", 1)[1].strip())
    parser.add_argument("spec", type=Path, help="the shot's TOML file")
    parser.add_argument("--json", action="store_true", help="print the whole summary as JSON (same exit status)")
    parser.set_defaults(run=run)


def _exposure_line(exposure: dict) -> str:
    parts = [f"{exposure['samples']} sample(s) a frame"]
    if exposure["motion_samples"]:
        parts.append(f"shutter {exposure['shutter']:g} ({360 * exposure['shutter']:g} degrees)")
    if exposure["lens_samples"]:
        lens = f"f/{exposure['f_stop']:g}" if exposure["f_stop"] else f"aperture {exposure['aperture']:g}"
        focus = exposure["focus"]
        parts.append(f"{lens}, focus {focus if isinstance(focus, str) else f'{focus:g}'}")
    return "; ".join(parts) if len(parts) > 1 else f"{parts[0]} (pinhole, no motion blur)"


def run(args: argparse.Namespace) -> int:
    from flythrough.spec import load_spec

    written = load_spec(args.spec)  # refused before the pipeline and the checks are imported
    from flythrough.animation.camera import motion_summary
    from flythrough.animation.turning import paced
    from flythrough.checks.summary import shot_summary
    from flythrough.run.pipeline import produce

    production = produce(paced(written), written=written)  # a rig without a pose for every frame is not valid
    shot, check = production.shot, production.check
    if shot.path.sampler is not None:
        return _sampled(shot, production.poses, check, as_json=args.json)
    summary = shot_summary(shot, motion_summary(shot), check, production.turns)
    status = 2 if summary["errors"] else 0
    if args.json:
        print(json.dumps(summary, indent=1))
        return status
    keys = ", ".join(f"{name} {len(channel.keys)}" for name, channel in shot.path.channels.items())
    scene = shot.scene.mesh or f"builtin {shot.scene.builtin!r}"
    clearance = summary["clearance"]
    print(f"{shot.source}: {'valid' if not status else 'INVALID'}")
    print(f"  scene      {scene}")
    print(f"  keys       {keys} ({'closed' if shot.path.closed else 'open'}, sync = {shot.path.sync!r})")
    print(f"  view       {shot.path.view}")
    for item in shot.objects:
        what = f"node {item.node_name!r}" if item.node_name else f"mesh {item.mesh}"
        print(f"  object     {item.name!r}: {what}, position keys {len(item.position.keys)}, "
              f"orientation {item.view or 'rest'}")
    print(f"  length     {summary['length']:.6g} (path length in scene units)")
    print(f"  duration   {shot.output.duration:.6g} s at {shot.output.fps:g} fps, {shot.output.frames} frames "
          f"of {shot.output.width}x{shot.output.height}")
    print(f"  speed      {summary['speed']['min']:.6g} .. {summary['speed']['max']:.6g} units/s")
    turn = summary["turn_rate"]
    print(f"  turn rate  max {turn['max']:.4g} deg/s at {turn['time']:.3f} s (frame {turn['frame']})")
    print(f"  exposure   {_exposure_line(summary['exposure'])}")
    if clearance["min"] is None:
        print("  clearance  no surfaces to measure")
    else:
        mesh = _nearest(clearance)
        print(f"  clearance  min {clearance['min']:.6g}{mesh} at t = {clearance['time']:.3f} s (frame "
              f"{clearance['frame']}, nearest position key {clearance['key']})")
    objects = f", {len(check.intersections)} object-scene intersection(s)" if shot.objects else ""
    print(f"  checked    {len(check.collisions)} collision(s), {len(check.occlusions)} occlusion(s), "
          f"{len(check.near_cuts)} near-plane cut(s){objects}; {check.substeps} sample(s) per frame step")
    print(f"  output     {shot.output.dir / shot.output.pattern}")
    for warning in summary["warnings"]:
        print(f"  warning    {warning}")
    for error in summary["errors"]:
        print(f"flythrough validate: error: {shot.source}: {error}", file=sys.stderr)
    return status


def _nearest(clearance: dict) -> str:
    """' to 'mesh'', or ' to object 'car' ('car_body')' for a moving object's part; '' for neither."""
    if clearance["object"]:
        part = f" ({clearance['mesh']!r})" if clearance["mesh"] else ""
        return f" to object {clearance['object']!r}{part}"
    return f" to {clearance['mesh']!r}" if clearance["mesh"] else ""


def _sampled(shot: object, poses: object, check: object, *, as_json: bool) -> int:
    """The summary of a sampler shot: its views, their distances from the target and from the scene."""
    from flythrough.checks.scene_checks import finite

    path = shot.path
    status = 2 if check.errors else 0
    import numpy as np

    distance = np.linalg.norm(poses.position - np.asarray(path.target), axis=1)
    if as_json:
        print(json.dumps({"valid": not status, "sampler": path.sampler, "views": path.count, "seed": path.seed,
                          "target": list(path.target), "frames": shot.output.frames,
                          "distance": {"min": float(distance.min()), "max": float(distance.max())},
                          "clearance": {"min": finite(check.min_clearance), "frame": check.min_frame,
                                        "mesh": check.min_mesh, "object": check.min_object},
                          "collisions": [interval.as_dict() for interval in check.collisions],
                          "errors": list(check.errors), "warnings": list(check.warnings)}, indent=1))
        return status
    print(f"{shot.source}: {'valid' if not status else 'INVALID'}")
    print(f"  scene      {shot.scene.mesh or f'builtin {shot.scene.builtin!r}'}")
    print(f"  views      {path.count} from sampler {path.sampler!r} (seed {path.seed}), looking at {list(path.target)}")
    print(f"  distance   {distance.min():.6g} .. {distance.max():.6g} from the target")
    if math.isfinite(check.min_clearance):
        nearest = _nearest({"mesh": check.min_mesh, "object": check.min_object})
        print(f"  clearance  min {check.min_clearance:.6g}{nearest} (view {check.min_frame})")
    print(f"  frames     {shot.output.frames} of {shot.output.width}x{shot.output.height}")
    print(f"  output     {shot.output.dir / shot.output.pattern}")
    for warning in check.warnings:
        print(f"  warning    {warning}")
    for error in check.errors:
        print(f"flythrough validate: error: {shot.source}: {error}", file=sys.stderr)
    return status
