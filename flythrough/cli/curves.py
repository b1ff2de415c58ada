"""``flythrough curves POINTS -o FILE``: the same key points under every curve family (the DotPlacer view).

POINTS is a spec (its position keys), a CSV of 2 or 3 columns (header optional) or a JSON list of points.
--basis plots the blending functions of every basis matrix instead (no POINTS needed).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from flythrough.cli.plots import add_output_arguments, checked_output, write_plot
from flythrough.errors import InputError


def register(subparsers: argparse._SubParsersAction, summary: str) -> None:
    parser = subparsers.add_parser("curves", help=summary,
                                   description=__doc__.split(":", 1)[1].strip(),
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("points", type=Path, nargs="?", help="a spec (.toml), CSV (.csv) or JSON (.json) of points")
    parser.add_argument("--basis", action="store_true", help="plot the blending functions of every basis matrix")
    loop = parser.add_mutually_exclusive_group()
    loop.add_argument("--closed", dest="closed", action="store_const", const=True, default=None,
                      help="treat the points as a loop (default: the spec's path.closed, else open)")
    loop.add_argument("--open", dest="closed", action="store_const", const=False, help="treat the points as open")
    add_output_arguments(parser)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from flythrough.preview import basis_figure, families_figure, load_points

    if args.basis:
        if args.points is not None or args.closed is not None:
            raise InputError("--basis plots the basis matrices alone; give it no POINTS, --closed or --open")
        output, size = checked_output(args)
        return write_plot(basis_figure(size=size), output, "the blending functions")
    if args.points is None:
        raise InputError("give POINTS (a spec, CSV or JSON file), or --basis")
    output, size = checked_output(args)
    keys = load_points(args.points)
    closed = keys.closed if args.closed is None else args.closed
    figure = families_figure(keys.points, closed=closed, size=size, spec_kind=keys.kind,
                             spec_options=keys.options, title=f"{args.points.name}: {len(keys.points)} "
                             f"{'closed ' if closed else ''}key points under every curve family")
    return write_plot(figure, output, f"{len(keys.points)} points under every family")
