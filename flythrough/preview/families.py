"""The lecture's DotPlacer view: the same key points under every curve family, and the blending functions.

:func:`family_panels` computes what each panel shows (curve samples, control polygon, each segment's convex
hull) from the spline core itself; :func:`families_figure` and :func:`basis_figure` only draw.
"""

from __future__ import annotations

import math
import textwrap
import warnings
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from scipy.spatial import ConvexHull, QhullError

from flythrough.curves import BASIS_MATRICES, Curve, blending_functions, family_options, make_curve
from flythrough.errors import CurveError
from flythrough.preview.figure import DEFAULT_SIZE, DPI, new_figure

#: The panels of the families view: title, family, options, and the lecture's one-line summary of it.
PANELS: tuple[tuple[str, str, dict[str, object], str], ...] = (
    ("linear", "linear", {}, "C0, interpolating"),
    ("polynomial", "polynomial", {}, "one global polynomial, interpolating"),
    ("piecewise cubic", "piecewise-cubic", {}, "groups of 4 points, C0, interpolating"),
    ("Bézier", "bezier", {}, "C0, ends of segments interpolated"),
    ("B-spline, free ends", "bspline", {"ends": "free"}, "C2, approximating"),
    ("B-spline, clamped ends", "bspline", {"ends": "clamped"}, "C2, end points interpolated"),
    ("natural spline", "natural", {}, "C2, interpolating"),
    ("Catmull-Rom α = 0", "catmull-rom", {"alpha": 0.0}, "uniform, C1, interpolating"),
    ("Catmull-Rom α = 0.5", "catmull-rom", {"alpha": 0.5}, "centripetal, interpolating"),
    ("Catmull-Rom α = 1", "catmull-rom", {"alpha": 1.0}, "chordal, interpolating"),
    ("Kochanek-Bartels", "kochanek-bartels", {"tension": 0.5}, "tension 0.5, C1, interpolating"),
    ("least squares", "least-squares", {"degree": 3}, "cubic fit, approximating"),
)

#: Families whose segments lie in the convex hull of their control points, and the basis that groups them.
HULL_FAMILIES = ("bezier", "bspline")

#: Samples along a whole curve (segment joins are added, so corners of a polyline are exact).
SAMPLES = 600

#: What each geometry entry of a basis matrix weighs (lecture: ``r(t) = G · M · u(t)``), and how many of them
#: are points (the rest are tangents or second derivatives).
GEOMETRY = {
    "linear": (("P_i", "P_{i+1}"), 2, "linear"),
    "piecewise-cubic": (("P_0", "P_1", "P_2", "P_3"), 4, "piecewise cubic $M_I$"),
    "bezier": (("P_0", "P_1", "P_2", "P_3"), 4, "Bézier $M_B$ (Bernstein)"),
    "bspline": (("P_i", "P_{i+1}", "P_{i+2}", "P_{i+3}"), 4, "uniform B-spline $M_S$"),
    "natural": (("P_i", "P_{i+1}", "M_i", "M_{i+1}"), 2, "natural spline"),
    "catmull-rom": (("P_{i-1}", "P_i", "P_{i+1}", "P_{i+2}"), 4, "Catmull-Rom (uniform)"),
    "kochanek-bartels": (("P_i", "P_{i+1}", "T_i", "T_{i+1}"), 2, "Hermite (Kochanek-Bartels)"),
}
#: What the non-point geometry entries of each basis are.
NON_POINT = {"natural": "second derivative", "kochanek-bartels": "tangent"}

_CURVE_COLOUR = "#1f5fa8"
_HULL_COLOURS = ("#f28e2b", "#59a14f")
_AXES = "xyz"
#: Pixels of a panel's height taken by its title, summary and tick labels.
_PANEL_OVERHEAD = 70


@dataclass(frozen=True)
class Panel:
    """One family's panel: its curve, or why the family cannot take the points.

    samples : (m, dim) float, the curve at increasing u from 0 to 1 (None when the family refused the points)
    control_points : (S, 4, dim) float, each segment's control points for hull families, else None
    message : why the family cannot take these points (None when it can)
    notes : warnings the family gave (e.g. Runge oscillation)
    """

    title: str
    kind: str
    options: dict[str, object]
    summary: str
    curve: Curve | None = None
    samples: np.ndarray | None = None
    control_points: np.ndarray | None = None
    message: str | None = None
    notes: tuple[str, ...] = ()
    highlight: bool = False


def family_panels(
    points: np.ndarray,
    *,
    closed: bool = False,
    spec_kind: str | None = None,
    spec_options: dict[str, object] | None = None,
) -> list[Panel]:
    """Every panel of the families view for these points.

    points : (n, dim) float
    spec_kind, spec_options : a spec's own family; its panel is highlighted, or added when none matches
    """
    panels = [_panel(points, title, kind, options, summary, closed=closed) for title, kind, options, summary in PANELS]
    if spec_kind is not None:
        wanted = {**family_options(spec_kind), **(spec_options or {})}
        matches = [
            i for i, p in enumerate(panels) if p.kind == spec_kind and {**family_options(p.kind), **p.options} == wanted
        ]
        if matches:
            i = matches[0]
            panels[i] = _panel(points, panels[i].title, spec_kind, panels[i].options, panels[i].summary,
                               closed=closed, highlight=True)
        else:
            listed = ", ".join(f"{k} {v}" for k, v in (spec_options or {}).items())
            panels.append(_panel(points, f"the spec: {spec_kind}", spec_kind, dict(spec_options or {}),
                                 listed or "default options", closed=closed, highlight=True))
    return panels


def _panel(
    points: np.ndarray,
    title: str,
    kind: str,
    options: dict[str, object],
    summary: str,
    *,
    closed: bool,
    highlight: bool = False,
) -> Panel:
    """Build one family's curve; a family that refuses the points gives a panel saying why."""
    if closed and kind == "bspline" and options.get("ends") == "clamped":
        return Panel(title, kind, options, summary, message="a closed loop has no ends to clamp", highlight=highlight)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            curve = make_curve(points, kind, closed=closed, **options)
        except CurveError as error:
            return Panel(title, kind, options, summary, message=str(error).removeprefix(f"{kind}: "),
                         highlight=highlight)
    return Panel(
        title,
        kind,
        options,
        summary,
        curve=curve,
        samples=curve(curve_parameters(curve)),
        control_points=segment_control_points(curve) if kind in HULL_FAMILIES else None,
        notes=tuple(str(w.message).removeprefix(f"{kind}: ") for w in caught),
        highlight=highlight,
    )


def curve_parameters(curve: Curve, samples: int = SAMPLES) -> np.ndarray:
    """Increasing u in [0, 1] for drawing: evenly spaced plus every segment join and key, ``(m,)``.

    Joins make a polyline's corners exact; keys make the drawn curve pass exactly through the points it
    interpolates (a polynomial's keys are not at joins).
    """
    joins = np.arange(curve.segments + 1) / curve.segments
    keys = curve.key_parameters if curve.key_parameters is not None else np.empty(0)
    return np.unique(np.concatenate([np.linspace(0.0, 1.0, samples), joins, keys]))


def segment_control_points(curve: Curve) -> np.ndarray:
    """The 4 control points of each segment of a Bézier or B-spline, ``(S, 4, dim)``.

    Recovered from the curve's own coefficients (``C = Mᵀ · G``), so the hulls drawn are those of the geometry
    the curve was built from, whatever grouping (clamped, closed) its constructor used.
    """
    basis = BASIS_MATRICES[curve.kind]
    return np.linalg.solve(basis.T[None], curve.coefficients)


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Corners of the convex hull of 2-D points in counter-clockwise order, ``(k, 2)``.

    Collinear or coincident points (a clamped B-spline's repeated ends) have a segment or a point as hull.
    """
    points = np.asarray(points, dtype=np.float64)
    try:
        return points[ConvexHull(points).vertices]
    except (QhullError, ValueError):
        centred = points - points.mean(axis=0)
        direction = np.linalg.svd(centred, full_matrices=False)[2][0]
        along = centred @ direction
        return points[[int(np.argmin(along)), int(np.argmax(along))]]


def best_projection(points: np.ndarray) -> tuple[int, int]:
    """The two axes that show 3-D points best: drop the axis along which they spread least (2-D: (0, 1))."""
    points = np.asarray(points, dtype=np.float64)
    if points.shape[1] <= 2:
        return (0, 1)
    dropped = int(np.argmin(np.ptp(points, axis=0)))
    kept = [axis for axis in range(3) if axis != dropped]
    return (kept[0], kept[1])


def families_figure(
    points: np.ndarray,
    *,
    closed: bool = False,
    size: tuple[int, int] = DEFAULT_SIZE,
    title: str | None = None,
    spec_kind: str | None = None,
    spec_options: dict[str, object] | None = None,
) -> Figure:
    """The DotPlacer figure: one small panel per family, all with the same view of the same points.

    points : (n, 2) or (n, 3) float; 3-D points are drawn in their best axis-aligned projection
    """
    points = np.asarray(points, dtype=np.float64)
    panels = family_panels(points, closed=closed, spec_kind=spec_kind, spec_options=spec_options)
    axes_pair = best_projection(points)
    limits = _shared_limits(points, panels, axes_pair)
    figure = new_figure(size)
    width, height = limits[1] - limits[0]
    columns, rows = _grid(len(panels), _nominal(figure), width / height)
    axes = figure.subplots(rows, columns, squeeze=False).ravel()
    for index, (ax, panel) in enumerate(zip(axes, panels, strict=False)):
        _draw_panel(ax, panel, points, axes_pair, closed=closed, limits=limits)
        if index % columns == 0:
            ax.set_ylabel(_AXES[axes_pair[1]], fontsize=9, labelpad=1)
        if index + columns >= len(panels):
            ax.set_xlabel(_AXES[axes_pair[0]], fontsize=9, labelpad=1)
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    plane = f"{_AXES[axes_pair[0]]}{_AXES[axes_pair[1]]}-projection of 3-D points" if points.shape[1] == 3 else ""
    heading = title or f"{len(points)} {'closed ' if closed else ''}key points under every curve family"
    figure.suptitle(f"{heading}{'   ·   ' + plane if plane else ''}", fontsize=13, fontweight="bold")
    return figure


def _nominal(figure: Figure) -> tuple[float, float]:
    """The figure's size in pixels at the default scale, in which the layout constants are given."""
    width, height = figure.get_size_inches() * DPI
    return float(width), float(height)


def _grid(count: int, size: tuple[float, float], aspect: float = 1.0) -> tuple[int, int]:
    """Columns and rows for ``count`` panels of width/height ``aspect`` that make them largest in ``size``."""
    width, height = size
    best = max(
        range(1, count + 1),
        key=lambda c: min(width / c / aspect, height / math.ceil(count / c) - _PANEL_OVERHEAD),
    )
    return best, math.ceil(count / best)


def _shared_limits(points: np.ndarray, panels: list[Panel], axes_pair: tuple[int, int]) -> np.ndarray:
    """One view for every panel, ``(2, 2)`` (min, max) by axis: the points, and curves unless they fly far off."""
    i, j = axes_pair
    keys = points[:, [i, j]]
    low, high = keys.min(axis=0), keys.max(axis=0)
    extent = np.maximum(high - low, 1e-9)
    extent = np.maximum(extent, 0.25 * extent.max())
    drawn = [p.samples[:, [i, j]] for p in panels if p.samples is not None]
    if drawn:
        everything = np.concatenate(drawn)
        low = np.maximum(np.minimum(low, everything.min(axis=0)), low - 0.35 * extent)
        high = np.minimum(np.maximum(high, everything.max(axis=0)), high + 0.35 * extent)
    pad = 0.08 * np.maximum(high - low, extent)
    return np.stack([low - pad, high + pad])


def _draw_panel(
    ax: Axes, panel: Panel, points: np.ndarray, axes_pair: tuple[int, int], *, closed: bool, limits: np.ndarray
) -> None:
    i, j = axes_pair
    keys = points[:, [i, j]]
    polygon = np.concatenate([keys, keys[:1]]) if closed else keys
    ax.plot(*polygon.T, color="0.55", lw=1.0, ls=(0, (4, 3)), zorder=2, gid="control-polygon")
    if panel.control_points is not None:
        for k, group in enumerate(panel.control_points):
            hull = convex_hull_2d(group[:, [i, j]])
            colour = _HULL_COLOURS[k % 2]
            ax.add_patch(Polygon(hull, closed=True, facecolor=colour, edgecolor=colour, alpha=0.16, lw=1.0,
                                 zorder=1, gid=f"hull-{k}"))
    if panel.samples is not None:
        ax.plot(*panel.samples[:, [i, j]].T, color=_CURVE_COLOUR, lw=2.0, zorder=3, gid="curve")
        joins = panel.curve(np.arange(panel.curve.segments + 1) / panel.curve.segments)[:, [i, j]]
        ax.plot(*joins.T, ls="none", marker="o", ms=3.5, mfc="white", mec=_CURVE_COLOUR, mew=1.0, zorder=4,
                gid="joins")
    ax.plot(*keys.T, ls="none", marker="o", ms=4.5, color="black", zorder=5, gid="keys")
    for number, (x, y) in enumerate(keys):
        ax.annotate(str(number), (x, y), xytext=(4, 4), textcoords="offset points", fontsize=7, color="0.2",
                    zorder=6)
    ax.set_xlim(limits[:, 0])
    ax.set_ylim(limits[:, 1])
    ax.set_aspect("equal", adjustable="box")
    ax.tick_params(labelsize=7, length=2)
    ax.grid(True, color="0.92", lw=0.6)
    ax.set_axisbelow(True)
    colour = "#b03030" if panel.message else "black"
    note = panel.notes[0].split(";")[0] if panel.notes else None
    ax.set_title(panel.title + "\n" * (2 if note else 1), fontsize=10, fontweight="bold", color=colour, pad=2)
    summary = f"the spec's family · {panel.summary}" if panel.highlight else panel.summary
    ax.annotate(summary, (0.5, 1.0), xycoords="axes fraction", xytext=(0, 11 if note else 2),
                textcoords="offset points", ha="center", va="bottom", fontsize=7.5,
                color=_CURVE_COLOUR if panel.highlight else "0.4")
    if note:
        ax.annotate(f"⚠ {note}", (0.5, 1.0), xycoords="axes fraction", xytext=(0, 2), textcoords="offset points",
                    ha="center", va="bottom", fontsize=7.5, color="#a66300", gid="notes")
    for spine in ax.spines.values():
        spine.set_color("#1f5fa8" if panel.highlight else "0.75")
        spine.set_linewidth(2.2 if panel.highlight else 0.8)
    if panel.message:
        ax.text(0.5, 0.5, "\n".join(textwrap.wrap(f"cannot draw: {panel.message}", 34)), transform=ax.transAxes,
                ha="center", va="center", fontsize=7.5, color="#8a1c1c", zorder=7, gid="message",
                bbox={"boxstyle": "round,pad=0.5", "facecolor": "#fdecea", "edgecolor": "#e0a0a0"})


def basis_figure(*, size: tuple[int, int] = DEFAULT_SIZE) -> Figure:
    """The blending functions ``b(t) = M · u(t)`` of every basis matrix, one panel each, and the B-spline basis.

    The dotted line is the sum of the point weights: 1 everywhere (partition of unity) where the curve is a
    barycentric combination of its points, which is what gives Bézier and B-spline the convex-hull property.
    The last panel assembles the lecture's B-spline basis function B_i from the four blending functions.
    """
    figure = new_figure(size)
    names = list(BASIS_MATRICES)
    columns, rows = _grid(len(names) + 1, _nominal(figure))
    grid = figure.add_gridspec(rows, columns)
    t = np.linspace(0.0, 1.0, 201)
    for index, name in enumerate(names):
        ax = figure.add_subplot(grid[divmod(index, columns)])
        weights = blending_functions(BASIS_MATRICES[name], t)
        labels, point_entries, title = GEOMETRY.get(name, (tuple(f"g_{k}" for k in range(weights.shape[1])),
                                                           weights.shape[1], name))
        for k in range(weights.shape[1]):
            point = k < point_entries
            label = f"${labels[k]}$" + ("" if point else f" ({NON_POINT.get(name, 'derivative')})")
            ax.plot(t, weights[:, k], lw=2.0, ls="-" if point else (0, (5, 2)), label=label, gid=f"blend-{k}")
        ax.plot(t, weights[:, :point_entries].sum(axis=1), color="0.35", lw=1.2, ls=":", label="Σ point weights",
                gid="sum")
        _finish_basis(ax, title, "local parameter t", (0.0, 1.0))
    row, column = divmod(len(names), columns)
    _bspline_basis(figure.add_subplot(grid[row, column:]))
    figure.suptitle("Blending functions of each basis matrix:  r(t) = G · M · u(t),  b(t) = M · u(t)",
                    fontsize=13, fontweight="bold")
    return figure


def bspline_basis_function(x: np.ndarray) -> np.ndarray:
    """The lecture's B-spline basis function B(x) on [0, 4]: b_3, b_2, b_1, b_0 on its four unit intervals."""
    x = np.asarray(x, dtype=np.float64)
    piece = np.clip(np.floor(x), 0, 3).astype(np.intp)
    weights = blending_functions(BASIS_MATRICES["bspline"], x - piece)
    inside = (x >= 0.0) & (x <= 4.0)
    return np.where(inside, np.take_along_axis(weights, (3 - piece)[..., None], axis=-1)[..., 0], 0.0)


def _bspline_basis(ax: Axes) -> None:
    """Shifted copies B_i(x) = B(x - i + 3) and their sum, 1 wherever four of them overlap."""
    x = np.linspace(0.0, 8.0, 801)
    copies = np.stack([bspline_basis_function(x - shift) for shift in range(5)])
    for shift, values in enumerate(copies):
        ax.plot(x, values, lw=2.0, label=f"$B_{{{shift + 3}}}$", gid=f"basis-function-{shift}")
    ax.plot(x, copies.sum(axis=0), color="0.35", lw=1.2, ls=":", label="Σ", gid="basis-sum")
    _finish_basis(ax, "B-spline basis functions $B_i$", "global parameter (segments)",
                  (0.0, 8.0))


def _finish_basis(ax: Axes, title: str, xlabel: str, xlim: tuple[float, float]) -> None:
    ax.axhline(0.0, color="0.6", lw=0.8, zorder=0)
    ax.set_title(title, fontsize=10, fontweight="bold")
    ax.set_xlim(*xlim)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel("weight", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, color="0.92", lw=0.6)
    ax.legend(fontsize=7.5, loc="best", framealpha=0.85)
