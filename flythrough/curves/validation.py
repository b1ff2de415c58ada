"""Checks on the input of every family, done once at the boundary with messages that quote the input."""

from __future__ import annotations

import numbers
from collections.abc import Sequence

import numpy as np

from flythrough.errors import CurveError


def as_points(points: object, kind: str) -> np.ndarray:
    """Points as a finite ``(n, dim)`` float64 array; a flat sequence is n points of dimension 1."""
    try:
        array = np.array(points, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise CurveError(f"{kind}: points must be an (n, dim) array of numbers ({error})") from None
    if array.ndim == 1:
        array = array[:, None]
    if array.ndim != 2 or array.shape[1] == 0:
        raise CurveError(f"{kind}: points must be an (n, dim) array of numbers, got shape {array.shape}")
    bad = ~np.isfinite(array).all(axis=1)
    if bad.any():
        index = int(np.flatnonzero(bad)[0])
        raise CurveError(f"{kind}: point {index} is not finite: {array[index].tolist()}")
    return array


def require_count(points: np.ndarray, kind: str, minimum: int, closed: bool = False) -> None:
    """At least ``minimum`` points."""
    if len(points) < minimum:
        shape = "a closed " if closed else ""
        raise CurveError(f"{kind}: {shape}curve needs at least {minimum} points, got {len(points)}")


def require_groups_of_three(points: np.ndarray, kind: str) -> None:
    """3k + 1 points (k >= 1): segments of 4 points sharing their end points."""
    if len(points) < 4 or (len(points) - 1) % 3:
        raise CurveError(
            f"{kind}: needs 3k + 1 points (4, 7, 10, ...) so that segments share end points, got {len(points)}"
        )


def require_unclosed_input(points: np.ndarray, kind: str) -> None:
    """Closed input must not repeat its first point at the end: the closing segment is implied."""
    if len(points) > 1 and np.array_equal(points[0], points[-1]):
        raise CurveError(
            f"{kind}: closed curves take the points without repeating the first one at the end; "
            f"drop the last point {points[-1].tolist()}"
        )


def choice(value: object, name: str, allowed: Sequence[str], kind: str) -> str:
    """One of the allowed strings."""
    if value not in allowed:
        raise CurveError(f"{kind}: {name} must be one of {', '.join(map(repr, allowed))}, got {value!r}")
    return str(value)


def number_in(value: object, name: str, low: float, high: float, kind: str) -> float:
    """A real number in [low, high]."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not low <= float(value) <= high:
        raise CurveError(f"{kind}: {name} must be a number in [{low:g}, {high:g}], got {value!r}")
    return float(value)


def integer_in(value: object, name: str, low: int, high: int, kind: str) -> int:
    """An integer in [low, high]."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not low <= int(value) <= high:
        raise CurveError(f"{kind}: {name} must be an integer from {low} to {high}, got {value!r}")
    return int(value)


def per_key(value: object, name: str, n: int, kind: str) -> np.ndarray:
    """A scalar or one finite value per key, as an ``(n,)`` array."""
    try:
        array = np.broadcast_to(np.asarray(value, dtype=np.float64), (n,))
    except (TypeError, ValueError):
        raise CurveError(
            f"{kind}: {name} must be a number or a list of {n} numbers (one per key), got {value!r}"
        ) from None
    if not np.isfinite(array).all():
        raise CurveError(f"{kind}: {name} must be finite, got {value!r}")
    return array
