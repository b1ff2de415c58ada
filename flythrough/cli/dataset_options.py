"""The dataset options of ``flythrough render`` (``--dataset`` and the passes it can hold), and the step that
writes the set once the colour frames are rendered."""

from __future__ import annotations

import argparse

from flythrough.cli.arguments import integer_at_least
from flythrough.errors import InputError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from flythrough.export.choices import DATASETS, NORMAL_FORMATS, parse_split
    from flythrough.pattern import DEPTH_KINDS

    def split(text: str) -> tuple[float, float, float]:
        try:
            return parse_split(text)
        except InputError as error:
            raise argparse.ArgumentTypeError(str(error).removeprefix(f"--split {text!r}: ")) from None

    group = parser.add_argument_group("training datasets")
    group.add_argument("--dataset", choices=DATASETS,
                       help="also write transforms.json (and the passes asked for) for nerfstudio or instant-ngp; "
                            "with it --depth writes under depths/: for nerfstudio float32 .npy in millimetres "
                            "(its default scale reads them at every range) or --depth png, for instant-ngp 16-bit "
                            "PNG")
    group.add_argument("--depth-kind", choices=DEPTH_KINDS,
                       help="with --dataset --depth: z-depth along the view axis (default) or distance along the ray")
    group.add_argument("--normals", nargs="?", const="png", choices=NORMAL_FORMATS,
                       help="with --dataset: world-space normals under normals/, 8-bit PNG (default) or float32 .npy")
    group.add_argument("--masks", action="store_true",
                       help="with --dataset: instance ids per pixel under masks/ (0: background; masks/legend.json)")
    group.add_argument("--points", nargs="?", const=100_000, type=integer_at_least(1), metavar="N",
                       help="with --dataset nerfstudio: N seed points on the surfaces (default 100000) in "
                            "sparse_pc.ply, its ply_file_path (splatfacto starts from them)")
    group.add_argument("--split", type=split, metavar="TRAIN,VAL,TEST",
                       help="with --dataset: train/val/test file lists, e.g. 0.8,0.1,0.1 (deterministic)")


def dataset_options(args: argparse.Namespace) -> object | None:
    """The DatasetOptions asked for, or None; InputError for dataset flags without --dataset."""
    from flythrough.run.dataset import DatasetOptions

    loose = [flag for flag, given in (("--depth-kind", args.depth_kind), ("--normals", args.normals),
                                      ("--masks", args.masks), ("--split", args.split),
                                      ("--points", args.points)) if given]
    if args.dataset is None:
        if loose:
            raise InputError(f"{', '.join(loose)} only apply with --dataset nerfstudio|instant-ngp")
        return None
    if args.depth_kind and args.depth is None:
        raise InputError("--depth-kind applies to the dataset's depth: add --depth")
    if args.points and args.dataset != "nerfstudio":
        raise InputError("--points writes nerfstudio's ply_file_path; instant-ngp has no use for it")
    return DatasetOptions(kind=args.dataset, depth=_depth(args.dataset, args.depth),
                          depth_kind=args.depth_kind or "z", normals=args.normals, masks=args.masks,
                          split=args.split, points=args.points)


def _depth(dataset: str, asked: str | None) -> str | None:
    """The depth files' format: nerfstudio's default float32 .npy (in millimetres, which its default
    depth_unit_scale_factor 1e-3 reads right at any range), instant-ngp's 16-bit PNG (the only one it reads)."""
    if asked is None:
        return None
    if dataset == "instant-ngp":
        if asked == "npy":
            raise InputError("--depth npy: instant-ngp reads depth only as 16-bit PNG (integer_depth_scale); use "
                             "--depth png or --depth")
        return "png"
    return asked or "npy"
