"""Holds: equal consecutive keys as a segment that stands still, spliced into a curve through the other keys.

A family fitted through a repeated key overshoots and loops back to it (catmull-rom, natural); a hold means
the path stops there instead. So the curve is built through the keys with repeats dropped, and every repeat
becomes a constant segment (zero arc length) at its key. Segment k still covers u in [k/S, (k+1)/S], key i
sits at u = i/S, so timing by key times gives the hold its own duration (see :mod:`flythrough.timing.frames`).
"""

from __future__ import annotations

import numpy as np

from flythrough.curves import make_curve
from flythrough.curves.curve import Curve
from flythrough.curves.validation import as_points
from flythrough.errors import CurveError

#: Families whose segments run from key to key, so a constant segment can be spliced in between.
HOLDABLE = frozenset({"linear", "natural", "catmull-rom", "kochanek-bartels"})


def repeated_keys(points: object) -> np.ndarray:
    """Indices i (k,) with key i + 1 equal to key i (open order; a loop's seam is not a hold)."""
    array = np.asarray(points, dtype=np.float64)
    if array.ndim == 1:
        array = array[:, None]
    return np.flatnonzero((np.diff(array, axis=0) == 0).all(axis=1))


def held_curve(points: object, kind: str = "catmull-rom", *, closed: bool = False, **options: object) -> Curve:
    """Like :func:`~flythrough.curves.make_curve`, with equal consecutive keys held (a constant segment each);
    a single key is a curve that stays there (an object that only turns, a fixed offset from a followed one)."""
    array = as_points(points, kind)
    if len(array) == 1 and not closed:
        return Curve(array[None], kind=kind, points=array, key_parameters=np.zeros(1))
    repeats = repeated_keys(array)
    if not repeats.size:
        return make_curve(array, kind, closed=closed, **options)
    if kind not in HOLDABLE:
        raise CurveError(f"{kind}: keys {int(repeats[0])} and {int(repeats[0]) + 1} are equal (a hold), which "
                         f"needs a family with one segment per pair of keys: {', '.join(sorted(HOLDABLE))}")
    keep = np.ones(len(array), dtype=bool)
    keep[repeats + 1] = False
    if keep.sum() < 2:
        raise CurveError(f"{kind}: every key is the same point {array[0].tolist()}; a path needs two places")
    base = make_curve(array[keep], kind, closed=closed, **options)
    # Unique key j ends segment j - 1; a hold after original key i (unique index j) follows base segment j - 1.
    unique_index = np.cumsum(keep) - 1
    held = np.bincount(unique_index[repeats], minlength=len(base.points) + 1)
    shape = base.coefficients.shape[1:]
    pieces = [_constant(shape, base.points[0])] * int(held[0])
    for j in range(base.segments):
        pieces.append(base.coefficients[j])
        pieces.extend([_constant(shape, base.points[(j + 1) % len(base.points)])] * int(held[j + 1]))
    coefficients = np.stack(pieces)
    segments = len(coefficients)
    count = len(array) + (1 if closed else 0)
    return Curve(coefficients, kind=kind, points=array, closed=closed,
                 key_parameters=np.arange(count, dtype=np.float64) / segments)


def _constant(shape: tuple[int, int], point: np.ndarray) -> np.ndarray:
    """Coefficients (d + 1, dim) of a segment that stays at ``point``."""
    block = np.zeros(shape)
    block[0] = point
    return block
