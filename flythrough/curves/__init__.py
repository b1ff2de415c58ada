"""The spline core: every curve family of the lecture as one piecewise-polynomial type.

>>> c = make_curve([[0, 0, 0], [1, 2, 0], [3, 2, 1]], kind="catmull-rom", alpha=0.5)
>>> c(0.5).shape, c.derivative([0.1, 0.2], 1).shape
((3,), (2, 3))

Each family is a constructor in :mod:`~flythrough.curves.families` computing ``geometry · basis``
coefficients; evaluation and derivatives are :class:`~flythrough.curves.curve.Curve`'s, written once.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from difflib import get_close_matches

from flythrough.curves import families
from flythrough.curves.basis import BASIS_MATRICES, blending_functions
from flythrough.curves.curve import Curve
from flythrough.curves.families import CurveWarning
from flythrough.curves.validation import as_points, require_unclosed_input
from flythrough.errors import CurveError

_CONSTRUCTORS: dict[str, Callable[..., Curve]] = {
    "linear": families.linear,
    "polynomial": families.polynomial,
    "piecewise-cubic": families.piecewise_cubic,
    "bezier": families.bezier,
    "bspline": families.bspline,
    "natural": families.natural,
    "catmull-rom": families.catmull_rom,
    "kochanek-bartels": families.kochanek_bartels,
    "least-squares": families.least_squares,
}

#: The curve family names, in the lecture's order.
FAMILIES: tuple[str, ...] = tuple(_CONSTRUCTORS)

#: Families for which ``closed=True`` makes sense (smooth across the seam with their own continuity).
CLOSABLE: frozenset[str] = frozenset({"linear", "bspline", "natural", "catmull-rom", "kochanek-bartels"})

#: Families whose curve passes through every point given.
INTERPOLATING: frozenset[str] = frozenset(
    {"linear", "polynomial", "piecewise-cubic", "natural", "catmull-rom", "kochanek-bartels"}
)


def family_options(kind: str) -> dict[str, object]:
    """The options of a family with their defaults (``closed`` excluded)."""
    parameters = inspect.signature(_constructor(kind)).parameters
    return {name: p.default for name, p in parameters.items() if p.kind is p.KEYWORD_ONLY and name != "closed"}


def make_curve(
    points: object, kind: str = "catmull-rom", *, closed: bool = False, seam_repeats: bool = False, **options: object
) -> Curve:
    """Build a curve of the given family through or near ``points`` (``(n, dim)``; a flat list is 1-D).

    Options are the family's keywords (see :func:`family_options`); unknown ones are an error, never ignored.
    seam_repeats : closed, the last point may equal the first (a channel keyed per key of a loop, whose value
        returns to where it started: its last segment stays put); otherwise that is an error.
    """
    constructor = _constructor(kind)
    known = family_options(kind)
    for name in options:
        if name not in known:
            hint = get_close_matches(name, known, n=1)
            suggestion = f" (did you mean {hint[0]!r}?)" if hint else ""
            listed = ", ".join(known) or "none"
            raise CurveError(f"{kind}: unknown option {name!r}{suggestion}; its options are: {listed}")
    if not isinstance(closed, bool):
        raise CurveError(f"{kind}: closed must be true or false, got {closed!r}")
    if closed and kind not in CLOSABLE:
        raise CurveError(f"{kind}: closed curves are not supported; closable families: {', '.join(sorted(CLOSABLE))}")
    array = as_points(points, kind)
    if closed and not seam_repeats:
        require_unclosed_input(array, kind)
    return constructor(array, closed=closed, **options)


def _constructor(kind: object) -> Callable[..., Curve]:
    if kind not in _CONSTRUCTORS:
        hint = get_close_matches(str(kind), FAMILIES, n=1)
        suggestion = f" (did you mean {hint[0]!r}?)" if hint else ""
        raise CurveError(f"unknown curve kind {kind!r}{suggestion}; expected one of: {', '.join(FAMILIES)}")
    return _CONSTRUCTORS[kind]


__all__ = [
    "BASIS_MATRICES",
    "CLOSABLE",
    "FAMILIES",
    "INTERPOLATING",
    "Curve",
    "CurveError",
    "CurveWarning",
    "blending_functions",
    "family_options",
    "make_curve",
]
