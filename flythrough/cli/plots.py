"""Arguments and file handling shared by the plotting subcommands (preview, curves)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from flythrough.safeio import check_output

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: The figure size when --size is not given (the preview's DEFAULT_SIZE; a test keeps the two equal).
DEFAULT_PLOT_SIZE = "1600x1000"


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    """``-o FILE``, ``--size WxH`` and ``--overwrite``."""
    parser.add_argument("-o", "--output", type=Path, required=True,
                        help="the plot to write: .png or .svg (by extension)")
    parser.add_argument("--size", default=DEFAULT_PLOT_SIZE, metavar="WxH",
                        help="figure size in pixels (default: %(default)s)")
    parser.add_argument("--overwrite", action="store_true", help="replace the file if it exists")


def checked_output(args: argparse.Namespace) -> tuple[Path, tuple[int, int]]:
    """The output path and size, checked before any plotting: known format, size, no file in the way."""
    from flythrough.preview import output_format, parse_size

    output_format(args.output)
    size = parse_size(args.size)
    check_output(args.output, overwrite=args.overwrite)
    return args.output, size


def write_plot(figure: Figure, path: Path, what: str) -> int:
    """Save the figure and say so."""
    from flythrough.preview import save_figure

    save_figure(figure, path)
    print(f"wrote {what} to {path}")
    return 0
