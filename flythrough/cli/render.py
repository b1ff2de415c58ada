"""``flythrough render SPEC|MESH``: render every frame of a shot, headless, to numbered PNGs (resumable).

SPEC is a .toml shot file; MESH any mesh file (or a built-in scene's name), filmed with the automatic orbit
and written to renders/<mesh name>/ unless -o says otherwise. A rerun skips the frames already complete.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from flythrough.cli.arguments import frame_size, integer_at_least, positive_float
from flythrough.cli.dataset_options import add_arguments as add_dataset_arguments
from flythrough.cli.dataset_options import dataset_options
from flythrough.errors import InputError
from flythrough.safeio import check_name

DRAFT_TRIANGLES = 500_000


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "render", help="render a shot's frames to PNG files", description=__doc__.split(":", 1)[1].strip()
    )
    parser.add_argument("target", help="a spec (.toml), a mesh file, or a built-in scene name")
    parser.add_argument(
        "-o", "--output", type=Path, help="output directory (default: the spec's output.dir, or renders/<name>/)"
    )
    parser.add_argument("--frames", metavar="START:STOP[:STEP]", help="render a subset (Python slice, end exclusive)")
    parser.add_argument(
        "--shard", metavar="I/N",
        help="render share I (0-based) of N, after --frames; e.g. $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT",
    )
    parser.add_argument(
        "--shard-from-env", action="store_true",
        help="take the shard from FLYTHROUGH_SHARD=I/N, a Slurm job array (SLURM_ARRAY_TASK_ID/COUNT/MIN) or a "
             "Kubernetes Indexed Job (JOB_COMPLETION_INDEX with --shard-count)",
    )
    parser.add_argument("--shard-count", type=integer_at_least(1), metavar="N",
                        help="with --shard-from-env: the number of shards (a Kubernetes Indexed Job's completions)")
    parser.add_argument(
        "--claim", action="store_true",
        help="claim frames one by one through lock files in the output directory, so processes sharing it "
             "(on any machines) split the work dynamically and finish together",
    )
    parser.add_argument("--executor", choices=("local", "ray"), default="local",
                        help="render here (default) or on Ray actors (pip install 'flythrough[ray]')")
    parser.add_argument("--address", default="auto",
                        help="with --executor ray: 'auto' (a running cluster, else a local instance) or "
                             "ray://HOST:10001")
    parser.add_argument("--workers", type=integer_at_least(1), help="with --executor ray: actors (default: CPUs)")
    parser.add_argument("--gpus-per-worker", type=float, default=0.0, metavar="F",
                        help="with --executor ray: GPUs each actor reserves (default 0)")
    parser.add_argument(
        "--overwrite", action="store_true", help="re-render frames already complete; replace another shot's frames"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    parser.add_argument("--size", type=frame_size, metavar="WxH", help="frame size in pixels, e.g. 1280x720")
    parser.add_argument("--scale", type=positive_float, default=1.0, help="scale the frame size, e.g. 0.5")
    parser.add_argument(
        "--ssaa", type=integer_at_least(1), default=1,
        help="supersampling: N x N sub-pixel samples per pixel (1-4), averaged in linear light with the spec's "
             "motion-blur and lens samples",
    )
    parser.add_argument(
        "--draft", action="store_true",
        help="a quick preview: one sample per frame (no motion blur, depth of field or supersampling); meshes above "
             "--max-triangles simplified (cached in the output's .flythrough/)",
    )
    parser.add_argument("--alpha", action="store_true", help="RGBA frames with a transparent background")
    parser.add_argument(
        "--depth", nargs="?", const="npy", choices=("npy", "png"),
        help="also write depth maps under depth/: float32 .npy in scene units (default) or 16-bit PNG",
    )
    parser.add_argument("--video", action="store_true", help="encode an mp4 once every frame is there")
    parser.add_argument(
        "--max-triangles", type=integer_at_least(1), metavar="N",
        help=f"with --draft: triangle budget of the whole scene (default {DRAFT_TRIANGLES})",
    )
    add_dataset_arguments(parser)
    parser.set_defaults(run=run)


def _say(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _load(fields: dict, args: argparse.Namespace, out_dir: Path, *, objects: tuple = ()) -> object:
    """The scene of a spec's [scene] fields (a progress line on stderr while a large one loads), drafted, with
    the shot's animated objects under nodes of their own."""
    from flythrough.output.manifest import STATE_DIR
    from flythrough.scene.load import load_scene

    if args.max_triangles is not None and not args.draft:
        raise InputError(f"--max-triangles {args.max_triangles}: only used with --draft; add --draft")
    draft = {"max_triangles": args.max_triangles or DRAFT_TRIANGLES, "cache_dir": out_dir / STATE_DIR}
    return load_scene(
        fields["mesh"], fields["builtin"], background=fields["background"], ambient=fields["ambient"],
        lights=fields["lights"], up=fields["up"], point_size=fields["point_size"],
        point_size_world=fields["point_size_world"], report=None if args.quiet else _say, objects=objects,
        **(draft if args.draft else {}),
    )  # fmt: skip


def _shot(args: argparse.Namespace) -> tuple[object, Path, str, object]:
    """The shot to render, its output directory, the name of its video and its loaded scene."""
    from flythrough.animation.orbit import framed_orbit, object_points
    from flythrough.animation.turning import paced
    from flythrough.scene.load import BUILTIN_SCENES
    from flythrough.spec import Scene, load_spec

    target = Path(args.target)
    check_name(target, "render target")
    if target.suffix.lower() == ".toml":
        shot = paced(load_spec(target))
        out_dir = args.output or shot.output.dir
        return shot, out_dir, target.stem, _load(shot.scene.model_dump(), args, out_dir, objects=shot.objects)
    if target.is_file():
        source, name = {"mesh": target.resolve()}, target.stem
    elif args.target in BUILTIN_SCENES:
        source, name = {"builtin": args.target}, args.target
    else:
        raise InputError(f"{args.target!r}: no such file, and not a built-in scene ({', '.join(BUILTIN_SCENES)})")
    # the orbit's scene has the spec's defaults: load it once, with them, and frame what it holds
    defaults = {key: field.default for key, field in Scene.model_fields.items()}
    out_dir = args.output or Path.cwd() / "renders" / name
    scene = _load(defaults | source, args, out_dir)
    extra = {} if args.size is None else {"size": args.size}
    shot = framed_orbit(object_points(scene.meshes), source=Path.cwd() / f"{name}.toml", scene=source, **extra)
    return shot, out_dir, name, scene


def _distribution(args: argparse.Namespace) -> tuple[str | tuple[int, int] | None, object]:
    """The shard (from --shard or the environment) and the executor (None: local), checked together."""
    import os

    shard = args.shard
    if args.shard_from_env:
        from flythrough.run.shards import shard_from_env

        if args.shard is not None:
            raise InputError("give --shard I/N or --shard-from-env, not both")
        found = shard_from_env(os.environ, shard_count=args.shard_count)
        print(f"render: {found.describe()}", file=sys.stderr)
        shard = found.shard
    elif args.shard_count is not None:
        raise InputError("--shard-count only applies with --shard-from-env")
    ray_flags = [f for f, given in (("--workers", args.workers is not None), ("--gpus-per-worker",
                 args.gpus_per_worker != 0.0), ("--address", args.address != "auto")) if given]
    if args.executor != "ray":
        if ray_flags:
            raise InputError(f"{', '.join(ray_flags)} only apply with --executor ray")
        return shard, None
    if args.claim:
        raise InputError("--claim and --executor ray: Ray's driver already hands frames out one by one; give one")
    from flythrough.run.ray import RayExecutor, RayOptions, import_ray

    import_ray()
    options = RayOptions(address=args.address, workers=args.workers, gpus_per_worker=args.gpus_per_worker)
    return shard, RayExecutor(options, quiet=args.quiet)


def run(args: argparse.Namespace) -> int:
    from flythrough.animation.camera import shot_poses
    from flythrough.animation.exposure import shot_exposure
    from flythrough.animation.objects import exposure_objects, object_transforms
    from flythrough.animation.turning import turn_report
    from flythrough.checks.scene_checks import shot_check
    from flythrough.run.driver import render_frames

    if args.draft and args.ssaa != 1:
        raise InputError(f"--draft renders one sample per frame; leave out --ssaa {args.ssaa}")
    dataset = dataset_options(args)
    shot, out_dir, name, scene = _shot(args)
    turns = turn_report(shot) if shot.path.max_turn_rate is not None and shot.path.sampler is None else None
    if turns is not None and turns.errors:
        raise InputError(f"{args.target}: not rendered, the view turns faster than path.max_turn_rate "
                         f"(path.collisions = 'error'; 'warn' renders anyway, retime = true re-paces):\n"
                         + "\n".join(f"  - {e}" for e in turns.errors))
    width, height = args.size or (shot.output.width, shot.output.height)
    width, height = max(1, round(width * args.scale)), max(1, round(height * args.scale))
    spec = shot.scene
    poses = shot_poses(shot)
    objects = object_transforms(shot, poses.time, rest=scene.rests)
    exposure = shot_exposure(shot, ssaa=args.ssaa, draft=args.draft)
    if objects:  # moving objects are drawn where they are at each sample's time
        exposure = dataclasses.replace(exposure, objects=exposure_objects(shot, exposure.time, poses.time,
                                                                          rest=scene.rests))
    check = shot_check(shot, meshes=scene.meshes, poses=poses, aspect=width / height)
    if check.errors:  # path.collisions = "error": refuse before the first frame
        raise InputError(f"{args.target}: not rendered, the camera collides with the scene (path.collisions = "
                         f"'error'; 'warn' renders anyway):\n" + "\n".join(f"  - {e}" for e in check.errors))
    shard, executor = _distribution(args)
    result = render_frames(
        scene, poses.camera_to_world, poses.fov,
        width=width, height=height, out_dir=out_dir, pattern=shot.output.pattern, fps=shot.output.fps,
        frames=args.frames, shard=shard, overwrite=args.overwrite, alpha=args.alpha,
        exposure=exposure,
        depth=None if dataset else args.depth, near=shot.camera.near, far=shot.camera.far,
        clearance=check.frame_clearance, quiet=args.quiet, claim=args.claim, executor=executor, objects=objects,
    )  # fmt: skip
    for warning in [*check.warnings, *(turns.warnings if turns else ())] if not args.quiet else ():
        print(f"warning: {warning}", file=sys.stderr)
    if not args.quiet:
        print(
            f"{len(result.rendered)} frame(s) rendered, {len(result.skipped)} already complete: "
            f"{result.out_dir / shot.output.pattern.format(index=0)} ..."
        )
    if dataset is not None:
        from flythrough.run.dataset import write_dataset

        written = write_dataset(
            scene, poses.camera_to_world, poses.fov, options=dataset, out_dir=result.out_dir, width=width,
            height=height, pattern=shot.output.pattern, indices=sorted(result.rendered + result.skipped),
            up=spec.up, near=shot.camera.near, far=shot.camera.far, clearance=check.frame_clearance,
            overwrite=args.overwrite, scene_source=spec.builtin or spec.mesh,
        )
        if not args.quiet:
            print(f"{written.path}: {written.listed} of {written.total} frames ({dataset.kind})")
            if dataset.depth and written.unit != 1e-3:
                print(f"depth in counts of {written.unit:g} scene units (the shot sees beyond 65.5): pass "
                      f"--depth-unit-scale-factor {written.unit:g} to nerfstudio", file=sys.stderr)
    if args.video:
        missing = [i for i in range(len(poses)) if not (result.out_dir / shot.output.pattern.format(index=i)).is_file()]
        if missing:
            print(f"no video yet: {len(missing)} of {len(poses)} frames are missing (other shards?)", file=sys.stderr)
            return 0
        from flythrough.output.video import encode_video

        video = encode_video(result.out_dir, result.out_dir / f"{name}.mp4", fps=shot.output.fps, overwrite=True)
        if not args.quiet:
            print(f"video: {video}")
    return 0
