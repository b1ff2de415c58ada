"""argparse types shared by the subcommands: they reject bad values with a message that quotes them."""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable

_SIZE = re.compile(r"^\s*(\d{1,9})\s*[xX×]\s*(\d{1,9})\s*$")


def frame_size(text: str) -> tuple[int, int]:
    """``"1280x720"`` -> (1280, 720): width and height in pixels, both at least 1."""
    match = _SIZE.match(text)
    if match is None or min(int(match[1]), int(match[2])) < 1:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, e.g. 1280x720, got {text!r}")
    return int(match[1]), int(match[2])


def positive_float(text: str) -> float:
    """A finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def integer_at_least(minimum: int) -> Callable[[str], int]:
    """An argparse type: an integer >= ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = minimum - 1
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {text!r}")
        return value

    return parse


def depth_format(text: str) -> str:
    """``--depth [npy|png]``: the format asked for, or "" for a bare ``--depth`` (the output's own default: a
    render's .npy, a dataset's the format its tool reads best)."""
    if text not in ("", "npy", "png"):
        raise argparse.ArgumentTypeError(f"invalid choice: {text!r} (choose from 'npy', 'png')")
    return text
