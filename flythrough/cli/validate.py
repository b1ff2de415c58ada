"""``flythrough validate SPEC``: check a spec file and summarise its shot (exit 0 only if it is valid)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from flythrough.camera import motion_summary, shot_poses
from flythrough.spec import load_spec


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("validate", help="check a spec file and summarise its shot",
                                   description=__doc__.split(":", 1)[1].strip())
    parser.add_argument("spec", type=Path, help="the shot's TOML file")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    shot = load_spec(args.spec)
    poses = shot_poses(shot)  # a rig that cannot give every frame a pose (look-at on the camera) is not valid
    if shot.path.sampler is not None:
        return _sampled(shot, poses)
    summary = motion_summary(shot)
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
    print(f"  output     {shot.output.dir / shot.output.pattern}")
    return 0


def _sampled(shot: object, poses: object) -> int:
    """The summary of a sampler shot: its views and their distances from the target."""
    path = shot.path
    distance = np.linalg.norm(poses.position - np.asarray(path.target), axis=1)
    print(f"{shot.source}: valid")
    print(f"  scene      {shot.scene.mesh or f'builtin {shot.scene.builtin!r}'}")
    print(f"  views      {path.count} from sampler {path.sampler!r} (seed {path.seed}), looking at {list(path.target)}")
    print(f"  distance   {distance.min():.6g} .. {distance.max():.6g} from the target")
    print(f"  frames     {shot.output.frames} of {shot.output.width}x{shot.output.height}")
    print(f"  output     {shot.output.dir / shot.output.pattern}")
    return 0
