"""``flythrough video DIR -o OUT``: encode a rendered frame directory into an mp4 (H.264), webm (VP9) or GIF.

The format follows OUT's extension. The video keeps the frames' exact size (odd sizes padded to even on the
right and bottom) unless --scale or --width shrinks it, and the render's frame rate unless --fps is given (30
without a manifest); another --fps keeps the shot's duration by skipping frames (--fps 10 of a 30 fps render:
every third frame), which with --scale makes a GIF small enough to share.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from flythrough.cli.arguments import integer_at_least, positive_float


def register(subparsers: argparse._SubParsersAction, summary: str) -> None:
    parser = subparsers.add_parser(
        "video", help=summary, description=__doc__.split(":", 1)[1].strip()
    )
    parser.add_argument("frames_dir", type=Path, metavar="DIR", help="directory of frame_<digits>.png files")
    parser.add_argument(
        "-o", "--output", type=Path, required=True, metavar="OUT", help="video file: .mp4, .webm or .gif"
    )
    parser.add_argument("--fps", type=positive_float, metavar="N",
                        help="frames per second, the shot's duration kept by skipping frames (default: the render's)")
    size = parser.add_mutually_exclusive_group()
    size.add_argument("--scale", type=positive_float, metavar="F", help="scale the video by F (0.5: half width)")
    size.add_argument("--width", type=integer_at_least(2), metavar="W", help="scale the video to W pixels wide")
    parser.add_argument("--crf", type=integer_at_least(0), default=18,
                        help="quality, lower is better: 0-51 for mp4, 0-63 for webm (default 18; GIF: unused)")
    parser.add_argument("--repeat", type=integer_at_least(1), default=1, metavar="N", help="play the sequence N times")
    parser.add_argument("--allow-gaps", action="store_true", help="encode the frames present when some are missing")
    parser.add_argument("--overwrite", action="store_true", help="replace OUT if it exists")
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from flythrough.output.video import encode_video, find_frames

    video = encode_video(
        args.frames_dir, args.output, fps=args.fps, crf=args.crf, repeat=args.repeat,
        overwrite=args.overwrite, allow_gaps=args.allow_gaps, progress=not args.quiet and sys.stderr.isatty(),
        scale=args.scale, width=args.width,
    )  # fmt: skip
    if video.suffix.lower() != ".mp4" and find_frames(args.frames_dir, allow_gaps=True).sphere is not None:
        print(f"warning: {args.frames_dir}'s frames are 360° panoramas, but only an .mp4 gets the spherical-video "
              f"metadata players need: {video} plays as a flat picture", file=sys.stderr)
    if not args.quiet:
        print(f"video: {video} ({file_size(video.stat().st_size)})")
    return 0


def file_size(size: int) -> str:
    """'20.3 MB' for a byte count (decimal units, as file managers show them)."""
    for unit in ("bytes", "kB", "MB"):
        if size < 1000:
            return f"{size} {unit}" if unit == "bytes" else f"{size:.1f} {unit}"
        size /= 1000
    return f"{size:.1f} GB"
