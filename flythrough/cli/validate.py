"""``flythrough validate SPEC``: check a spec file and summarise its shot (exit 0 only if it is valid)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from flythrough.camera import motion_summary, shot_poses
from flythrough.errors import SpecError
from flythrough.spec import load_spec
from flythrough.turning import frame_turn_rates, paced, violations


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("validate", help="check a spec file and summarise its shot",
                                   description=__doc__.split(":", 1)[1].strip())
    parser.add_argument("spec", type=Path, help="the shot's TOML file")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON (same exit status)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    written = load_spec(args.spec)
    shot = paced(written)
    shot_poses(shot)  # a rig that cannot give every frame a pose (look-at on the camera) is not valid
    summary = motion_summary(shot)
    turning = frame_turn_rates(shot)
    errors = violations(shot, turning)
    warnings = []
    if shot is not written:
        change = (f"grew from {written.output.duration:.6g} s to {shot.output.duration:.6g} s"
                  if shot.output.duration != written.output.duration else "kept")
        warnings.append(f"path.retime: re-paced under max_turn_rate = {shot.path.max_turn_rate:g} deg/s; the "
                        f"duration {change}")
    if args.json:
        print(json.dumps({
            "frames": shot.output.frames, "duration": shot.output.duration, "length": summary.length,
            "speed": {"min": summary.min_speed, "max": summary.max_speed},
            "turn_rate": {"max": turning.max, "time": turning.time, "frame": turning.frame},
            "warnings": warnings, "errors": errors,
        }, indent=2))
        return 2 if errors else 0
    if errors:
        raise SpecError(shot.source, errors)
    keys = ", ".join(f"{name} {len(channel.keys)}" for name, channel in shot.path.channels.items())
    scene = shot.scene.mesh or f"builtin {shot.scene.builtin!r}"
    print(f"{shot.source}: valid")
    print(f"  scene      {scene}")
    print(f"  keys       {keys} ({'closed' if shot.path.closed else 'open'}, sync = {shot.path.sync!r})")
    print(f"  view       {shot.path.view}")
    print(f"  length     {summary.length:.6g} (path length in scene units)")
    print(f"  duration   {shot.output.duration:.6g} s at {shot.output.fps:g} fps, {shot.output.frames} frames "
          f"of {shot.output.width}x{shot.output.height}")
    print(f"  speed      {summary.min_speed:.6g} .. {summary.max_speed:.6g} units/s")
    print(f"  turn rate  max {turning.max:.4g} deg/s at {turning.time:.3f} s (frame {turning.frame})")
    for warning in warnings:
        print(f"  note       {warning}")
    print(f"  output     {shot.output.dir / shot.output.pattern}")
    return 0
