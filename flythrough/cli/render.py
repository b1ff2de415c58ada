"""``flythrough render SPEC|MESH``: render every frame of a shot, headless, to numbered PNGs (resumable).

SPEC is a .toml shot file; MESH any mesh file (or a built-in scene's name), filmed with the automatic orbit
and written to renders/<mesh name>/ unless -o says otherwise. A rerun skips the frames already complete.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from flythrough.cli.arguments import depth_format, frame_size, integer_at_least, positive_float
from flythrough.cli.dataset_options import add_arguments as add_dataset_arguments
from flythrough.cli.dataset_options import dataset_options
from flythrough.errors import InputError
from flythrough.limits import DRAFT_TRIANGLES

#: The look presets of flythrough.spec.look (named here so parsing loads no pydantic; a test keeps them equal).
LOOK_PRESETS = ("plain", "studio", "outdoor")


def register(subparsers: argparse._SubParsersAction, summary: str) -> None:
    parser = subparsers.add_parser(
        "render", help=summary, description=__doc__.split(":", 1)[1].strip()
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
                        help="with --executor ray: 'auto' (RAY_ADDRESS or the last `ray start` here, else a local "
                             "instance), HOST:6379 or ray://HOST:10001")
    parser.add_argument("--workers", type=integer_at_least(1),
                        help="with --executor ray: actors (default: the cluster's free CPUs)")
    parser.add_argument("--gpus-per-worker", type=float, default=0.0, metavar="F",
                        help="with --executor ray: GPUs each actor reserves (default 0)")
    parser.add_argument(
        "--overwrite", action="store_true", help="re-render frames already complete; replace another shot's frames"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    parser.add_argument("--verbose", action="store_true", help="with --executor ray: Ray's own log lines too")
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
        "--look", choices=LOOK_PRESETS,
        help="finish the frames with a look preset: studio (PBR Neutral tone mapping, soft shadows), outdoor (ACES, "
             "sun-sharp shadows) or plain; replaces the spec's [look] preset, keeps its explicit fields",
    )
    parser.add_argument(
        "--depth", nargs="?", const="", type=depth_format, metavar="{npy,png}",
        help="also write depth maps under depth/: float32 .npy in scene units (default) or 16-bit PNG; with "
             "--dataset under depths/: nerfstudio float32 .npy in millimetres (default) or 16-bit PNG, instant-ngp "
             "16-bit PNG",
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
                 args.gpus_per_worker != 0.0), ("--address", args.address != "auto"), ("--verbose", args.verbose))
                 if given]
    if args.executor != "ray":
        if ray_flags:
            raise InputError(f"{', '.join(ray_flags)} only apply with --executor ray")
        return shard, None
    if args.claim:
        raise InputError("--claim and --executor ray: Ray's driver already hands frames out one by one; give one")
    from flythrough.run.ray import RayExecutor, RayOptions
    from flythrough.run.ray_cluster import import_ray

    import_ray()
    options = RayOptions(address=args.address, workers=args.workers, gpus_per_worker=args.gpus_per_worker)
    return shard, RayExecutor(options, quiet=args.quiet, verbose=args.verbose)


def run(args: argparse.Namespace) -> int:
    from flythrough.spec import load_spec

    # a spec is read (and refused) before the renderer is imported: 1.8 s a bad spec would wait for
    spec = load_spec(Path(args.target)) if Path(args.target).suffix.lower() == ".toml" else None
    from flythrough.run.driver import RenderOptions, render_frames
    from flythrough.run.targets import Sampling, load_target, render_warnings

    sampling = Sampling(size=args.size, scale=args.scale, ssaa=args.ssaa, draft=args.draft,
                        max_triangles=args.max_triangles)
    dataset = dataset_options(args)
    target = load_target(args.target, output=args.output, sampling=sampling, report=None if args.quiet else _say,
                         look=args.look, spec=spec)
    production, shot = target.production, target.production.shot
    if dataset is not None:  # before any frame: the set could not describe them
        from flythrough.run.dataset import check_dataset_lens

        check_dataset_lens(production.lens)
    shard, executor = _distribution(args)
    options = RenderOptions(out_dir=target.out_dir, frames=args.frames, shard=shard, overwrite=args.overwrite,
                            alpha=args.alpha, depth=None if dataset or args.depth is None else args.depth or "npy",
                            quiet=args.quiet,
                            claim=args.claim, executor=executor)
    result = render_frames(target.scene, production, options)
    for warning in render_warnings(production) if not args.quiet else ():
        print(f"warning: {warning}", file=sys.stderr)
    if not args.quiet:
        print(f"{len(result.rendered)} frame(s) rendered, {len(result.skipped)} already complete: "
              f"{_frame_span(result.out_dir, shot.output.pattern, result.rendered + result.skipped)}")
    if dataset is not None:
        from flythrough.run.dataset import write_dataset

        written = write_dataset(target.scene, production, options=dataset, out_dir=result.out_dir,
                                indices=sorted(result.rendered + result.skipped), overwrite=args.overwrite,
                                executor=executor, claim=args.claim)
        if not args.quiet:
            print(f"{written.path}: {written.listed} of {written.total} frames ({dataset.kind})")
            if dataset.depth == "png" and dataset.kind == "nerfstudio" and written.unit != 1e-3:
                print(f"depth in 16-bit counts of {written.unit:g} scene units (the shot sees beyond 65.5): train "
                      f"with `ns-train ... nerfstudio-data --depth-unit-scale-factor {written.unit:g}` (nerfstudio "
                      "reads it only from its command line), or write --depth npy", file=sys.stderr)
    if args.video:
        count = len(production)
        missing = [i for i in range(count) if not (result.out_dir / shot.output.pattern.format(index=i)).is_file()]
        if missing:
            print(f"no video yet: {len(missing)} of {count} frames are missing (other shards?)", file=sys.stderr)
            return 0
        from flythrough.output.video import encode_video

        video = encode_video(result.out_dir, result.out_dir / f"{target.name}.mp4", fps=shot.output.fps,
                             overwrite=True)
        if not args.quiet:
            print(f"video: {video}")
    return 0


def _frame_span(out_dir: Path, pattern: str, indices: list[int]) -> str:
    """``renders/x/frame_000149.png`` for one frame, ``renders/x/frame_000010.png ... frame_000019.png`` for more."""
    if not indices:  # a shard the selection left nothing to
        return str(out_dir)
    first, last = min(indices), max(indices)
    span = out_dir / pattern.format(index=first)
    return str(span) if first == last else f"{span} ... {pattern.format(index=last)}"
