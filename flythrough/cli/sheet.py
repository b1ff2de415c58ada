"""``flythrough sheet DIR -o SHEET.png``: a contact sheet, a grid of numbered thumbnails of a shot's frames.

Without --every or --count it shows 16 frames evenly spaced from the first to the last.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from flythrough.cli.arguments import integer_at_least


def register(subparsers: argparse._SubParsersAction, summary: str) -> None:
    parser = subparsers.add_parser(
        "sheet", help=summary, description=__doc__.split(":", 1)[1].strip()
    )
    parser.add_argument("frames_dir", type=Path, metavar="DIR", help="directory of frame_<digits>.png files")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="SHEET", help="image file: .png or .jpg")
    pick = parser.add_mutually_exclusive_group()
    pick.add_argument("--every", type=integer_at_least(1), metavar="K", help="every K-th frame")
    pick.add_argument(
        "--count", type=integer_at_least(1), metavar="N", help="N frames evenly spaced, first and last included"
    )
    parser.add_argument(
        "--thumb", type=integer_at_least(16), default=256, metavar="PX", help="thumbnail width in pixels (default 256)"
    )
    parser.add_argument("--overwrite", action="store_true", help="replace the sheet if it exists")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from flythrough.output.video import contact_sheet

    sheet = contact_sheet(
        args.frames_dir, args.output, every=args.every, count=args.count, thumb=args.thumb, overwrite=args.overwrite
    )
    print(f"contact sheet: {sheet}")
    return 0
