"""The one place preview figures are made and written: pixel sizes, Agg canvas, PNG or SVG by extension.

No pyplot: every figure is a :class:`matplotlib.figure.Figure` on its own Agg canvas, so plotting from a
library call or a test never touches matplotlib's global state or needs a display.
"""

from __future__ import annotations

import io
import re
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from flythrough.errors import FlythroughError, InputError
from flythrough.safeio import write_atomic

#: Figure size in pixels when none is asked for.
DEFAULT_SIZE = (1600, 1000)
#: Pixels per inch at the default size; other sizes scale it, so a figure looks the same at any size (fonts,
#: line widths and margins are in points and grow with the image).
DPI = 100
#: Smallest and largest figure side in pixels.
SIZE_RANGE = (200, 10000)
#: Output formats by file extension.
FORMATS = {".png": "png", ".svg": "svg"}


def parse_size(text: str) -> tuple[int, int]:
    """``"1600x1000"`` -> (1600, 1000): width and height in pixels."""
    match = re.fullmatch(r"\s*(\d{1,9})\s*[xX×]\s*(\d{1,9})\s*", str(text))
    low, high = SIZE_RANGE
    if not match:
        raise InputError(f"--size must be WIDTHxHEIGHT in pixels such as 1600x1000, got {text!r}")
    width, height = int(match[1]), int(match[2])
    if not (low <= width <= high and low <= height <= high):
        raise InputError(f"--size must have both sides from {low} to {high} pixels, got {text!r}")
    return width, height


def output_format(path: str | Path) -> str:
    """The format a file name asks for (``png`` or ``svg``), checked before any plotting starts."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise InputError(f"output {str(path)!r} must end in {' or '.join(FORMATS)}, got {suffix or 'no extension'!r}")
    return FORMATS[suffix]


def new_figure(size: tuple[int, int] = DEFAULT_SIZE) -> Figure:
    """An empty figure of ``size`` (width, height) pixels with constrained layout, on an Agg canvas."""
    width, height = size
    dpi = DPI * min(width / DEFAULT_SIZE[0], height / DEFAULT_SIZE[1])
    figure = Figure(figsize=(width / dpi, height / dpi), dpi=dpi, layout="constrained", facecolor="white")
    FigureCanvasAgg(figure)
    return figure


def save_figure(figure: Figure, path: str | Path) -> Path:
    """Write the figure as PNG or SVG (by extension) at its own pixel size; returns the path written.

    An SVG's width and height are given in pixels (matplotlib writes points at 72 per inch), so it displays at
    the requested size with the same layout as the PNG.
    """
    path = Path(path)
    fmt = output_format(path)
    buffer = io.BytesIO()
    figure.savefig(buffer, format=fmt, dpi=figure.dpi, facecolor=figure.get_facecolor())
    data = buffer.getvalue()
    if fmt == "svg":
        width, height = (round(v * figure.dpi) for v in figure.get_size_inches())
        size = f'width="{width}px" height="{height}px"'
        data = re.sub(rb'width="[\d.]+pt" height="[\d.]+pt"', size.encode(), data, count=1)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise FlythroughError(f"cannot write {path}: {error.strerror or error}") from None
    write_atomic(path, data)
    return path
