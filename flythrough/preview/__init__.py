"""Preview plots: see the path, its pacing and the curve families before rendering a frame.

Every figure is a :class:`matplotlib.figure.Figure` on an Agg canvas (no pyplot, no display); the data drawn
comes from the same functions the renderer uses. :func:`save_figure` writes PNG or SVG by extension.
"""

from flythrough.preview.families import basis_figure, families_figure, family_panels
from flythrough.preview.figure import DEFAULT_SIZE, new_figure, output_format, parse_size, save_figure
from flythrough.preview.paths import PathData, path_data, path_figure, scene_box
from flythrough.preview.points import KeyPoints, load_points
from flythrough.preview.timing import TimingData, timing_data, timing_figure

__all__ = [
    "DEFAULT_SIZE",
    "KeyPoints",
    "PathData",
    "TimingData",
    "basis_figure",
    "families_figure",
    "family_panels",
    "load_points",
    "new_figure",
    "output_format",
    "parse_size",
    "path_data",
    "path_figure",
    "save_figure",
    "scene_box",
    "timing_data",
    "timing_figure",
]
