"""Motion curves (the lecture's distance-time curves): normalised time t -> normalised distance d, both in [0, 1].

Every motion curve is monotone non-decreasing with m(0) = 0 and m(1) = 1, so it only changes *when* the camera
is where, never where it goes. Build one with :func:`motion_curve`:

- ``linear``, ``smoothstep``, ``smootherstep``, ``sine-in``, ``sine-out``, ``sine-in-out``: formulas;
- ``cubic-bezier(x1, y1, x2, y2)`` with the semantics of CSS timing functions (x solved for the Bézier
  parameter, then y), and the CSS presets ``ease``, ``ease-in``, ``ease-out``, ``ease-in-out``; y1 and y2 must
  lie in [0, 1] too (CSS allows overshoot, a distance-time curve must not leave [0, 1]);
- ``keys``: monotone cubic (PCHIP, Fritsch-Carlson) through key points (t_i, d_i) from (0, 0) to (1, 1);
  two keys with equal d are a hold.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence

import numpy as np

from flythrough.errors import TimingError, closest
from flythrough.timing.solve import increasing_root

#: How far outside [0, 1] an argument may stray (rounding) before it is an error.
TOLERANCE = 1e-12
#: Accepted residual when solving a motion curve's polynomial pieces (far beyond CSS's 1e-7).
SOLVE_TOLERANCE = 1e-14

#: CSS control points (x1, y1, x2, y2) of the named timing functions.
CSS_PRESETS: dict[str, tuple[float, float, float, float]] = {
    "ease": (0.25, 0.1, 0.25, 1.0),
    "ease-in": (0.42, 0.0, 1.0, 1.0),
    "ease-out": (0.0, 0.0, 0.58, 1.0),
    "ease-in-out": (0.42, 0.0, 0.58, 1.0),
}

Array = np.ndarray


class MotionCurve:
    """A monotone map from normalised time t to normalised distance d = m(t), both in [0, 1].

    ``m(t)`` and ``m.derivative(t)`` take a float or an array and return the same shape;
    ``m.inverse(d)`` is the smallest t with m(t) = d (the start of a hold), so it is monotone too.
    """

    name: str
    #: False where m can be flat (holds): then m(t) = 1 may start before t = 1.
    _strictly_increasing = True

    def __call__(self, t: float | Array) -> Array:
        """Normalised distance at normalised times t, exact 0 at t = 0 and 1 at t = 1."""
        t = unit_interval(t, "t", f"motion curve {self.name!r}")
        d = np.clip(self._value(t), 0.0, 1.0)
        return np.where(t == 1.0, 1.0, np.where(t == 0.0, 0.0, d))[()]

    def derivative(self, t: float | Array) -> Array:
        """dm/dt at t (inf where the curve is vertical, e.g. ``cubic-bezier(0, 1, 1, 1)`` at 0)."""
        return np.maximum(self._slope(unit_interval(t, "t", f"motion curve {self.name!r}")), 0.0)[()]

    def inverse(self, d: float | Array) -> Array:
        """Smallest t with m(t) = d, for d in [0, 1]."""
        d = unit_interval(d, "d", f"motion curve {self.name!r}")
        t = np.where(d == 0.0, 0.0, np.clip(self._inverse(d), 0.0, 1.0))
        return (np.where(d == 1.0, 1.0, t) if self._strictly_increasing else t)[()]

    def __repr__(self) -> str:
        return f"motion_curve({self.name!r})"

    def _value(self, t: Array) -> Array:
        raise NotImplementedError

    def _slope(self, t: Array) -> Array:
        raise NotImplementedError

    def _inverse(self, d: Array) -> Array:
        """Generic inverse for curves that are strictly increasing (their root is unique)."""
        flat = d.ravel()

        def residual(x: Array, index: Array) -> tuple[Array, Array]:
            return self._value(x), self._slope(x)

        zeros, ones = np.zeros_like(flat), np.ones_like(flat)
        return increasing_root(residual, flat, zeros, ones, flat, ftol=SOLVE_TOLERANCE).reshape(d.shape)


class _Formula(MotionCurve):
    """A motion curve given by closed formulas for value, slope and (where known) inverse."""

    def __init__(
        self,
        name: str,
        value: Callable[[Array], Array],
        slope: Callable[[Array], Array],
        inverse: Callable[[Array], Array] | None = None,
    ) -> None:
        self.name = name
        self._value = value
        self._slope = slope
        if inverse is not None:
            self._inverse = inverse


_HALF_PI = 0.5 * np.pi

#: The formula curves. Sine curves use sin² forms, which stay accurate near their flat ends.
FORMULAS: dict[str, MotionCurve] = {
    curve.name: curve
    for curve in (
        _Formula("linear", lambda t: t.copy(), np.ones_like, lambda d: d.copy()),
        _Formula(
            "smoothstep",
            lambda t: t * t * (3.0 - 2.0 * t),
            lambda t: 6.0 * t * (1.0 - t),
            lambda d: 0.5 - np.sin(np.arcsin(1.0 - 2.0 * d) / 3.0),
        ),
        _Formula(
            "smootherstep",
            lambda t: t**3 * (t * (6.0 * t - 15.0) + 10.0),
            lambda t: 30.0 * t**2 * (1.0 - t) ** 2,
        ),
        _Formula(
            "sine-in",
            lambda t: 2.0 * np.sin(0.25 * np.pi * t) ** 2,
            lambda t: _HALF_PI * np.sin(_HALF_PI * t),
            lambda d: np.arcsin(np.sqrt(0.5 * d)) / (0.25 * np.pi),
        ),
        _Formula(
            "sine-out",
            lambda t: np.sin(_HALF_PI * t),
            lambda t: _HALF_PI * np.cos(_HALF_PI * t),
            lambda d: np.arcsin(d) / _HALF_PI,
        ),
        _Formula(
            "sine-in-out",
            lambda t: np.sin(_HALF_PI * t) ** 2,
            lambda t: _HALF_PI * np.sin(np.pi * t),
            lambda d: np.arcsin(np.sqrt(d)) / _HALF_PI,
        ),
    )
}


class CubicBezier(MotionCurve):
    """CSS ``cubic-bezier(x1, y1, x2, y2)``: the Bézier (0,0), (x1,y1), (x2,y2), (1,1) read as y over x.

    x(b) and y(b) are cubics in the Bézier parameter b; m(t) solves x(b) = t (x is monotone for x1, x2 in
    [0, 1]) and returns y(b). y1, y2 in [0, 1] make y monotone too, so the inverse solves y(b) = d.
    """

    def __init__(self, x1: float, y1: float, x2: float, y2: float, *, name: str | None = None) -> None:
        controls = {"x1": x1, "y1": y1, "x2": x2, "y2": y2}
        for field, value in controls.items():
            number = isinstance(value, int | float | np.floating | np.integer) and not isinstance(value, bool)
            if not (number and 0.0 <= value <= 1.0):
                raise TimingError(f"cubic-bezier: {field} must be a number in [0, 1], got {value!r}")
        self.controls = tuple(float(v) for v in controls.values())
        self.name = name or "cubic-bezier({:g}, {:g}, {:g}, {:g})".format(*self.controls)
        x1, y1, x2, y2 = self.controls
        self._x, self._y = (x1, x2), (y1, y2)

    def _parameter(self, target: Array, handles: tuple[float, float]) -> Array:
        """Bézier parameter b in [0, 1] with the 1-D Bézier of ``handles`` equal to target at b."""
        flat = target.ravel()

        def residual(b: Array, index: Array) -> tuple[Array, Array]:
            return _bezier(handles, b, 0), _bezier(handles, b, 1)

        zeros, ones = np.zeros_like(flat), np.ones_like(flat)
        b = increasing_root(residual, flat, zeros, ones, flat, ftol=SOLVE_TOLERANCE)
        return np.where(flat == 1.0, 1.0, np.where(flat == 0.0, 0.0, b)).reshape(target.shape)

    def _value(self, t: Array) -> Array:
        return _bezier(self._y, self._parameter(t, self._x), 0)

    def _inverse(self, d: Array) -> Array:
        return _bezier(self._x, self._parameter(d, self._y), 0)

    def _slope(self, t: Array) -> Array:
        """dy/dx = y'(b) / x'(b); where both vanish (an end with a zero-length handle), by L'Hôpital."""
        b = self._parameter(t, self._x)
        slope = np.full(b.shape, np.nan)
        for order in (1, 2, 3):
            dx, dy = _bezier(self._x, b, order), _bezier(self._y, b, order)
            decided = np.isnan(slope) & ((dx != 0.0) | (dy != 0.0))
            with np.errstate(divide="ignore", over="ignore"):
                slope[decided] = np.where(dx[decided] != 0.0, dy[decided] / dx[decided], np.inf)
        return slope


class KeyedMotion(MotionCurve):
    """Monotone cubic (PCHIP) through key points (t_i, d_i); equal d on consecutive keys is a hold.

    points : (k, 2) float, from (0, 0) to (1, 1), t strictly increasing, d non-decreasing
    """

    name = "keys"
    _strictly_increasing = False

    def __init__(self, points: Sequence[Sequence[float]] | Array) -> None:
        from scipy.interpolate import PchipInterpolator  # here, not at the top: 0.5 s every spec check would pay

        self.points = _check_keys(points)
        with np.errstate(over="ignore", divide="ignore"):  # scipy's harmonic mean of subnormal slopes -> 0
            self._pchip = PchipInterpolator(self.points[:, 0], self.points[:, 1])
        self._pchip_slope = self._pchip.derivative()

    def __repr__(self) -> str:
        return f"motion_curve('keys', points={self.points.tolist()})"

    def _value(self, t: Array) -> Array:
        """PCHIP, clipped to each piece's key range: no ulp-sized overshoot next to a (near-)flat key."""
        times, distances = self.points[:, 0], self.points[:, 1]
        piece = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
        return np.clip(self._pchip(t), distances[piece], distances[piece + 1])

    def _slope(self, t: Array) -> Array:
        return self._pchip_slope(t)

    def _inverse(self, d: Array) -> Array:
        """Solve inside the first key interval whose d-range holds d, so a hold returns its start."""
        times, distances = self.points[:, 0], self.points[:, 1]
        flat = d.ravel()
        piece = np.clip(np.searchsorted(distances, flat, side="left") - 1, 0, len(times) - 2)

        def residual(x: Array, index: Array) -> tuple[Array, Array]:
            return self._value(x), self._pchip_slope(x)

        lo, hi = times[piece], times[piece + 1]
        t = increasing_root(residual, flat, lo, hi, lo + (hi - lo) * 0.5, ftol=SOLVE_TOLERANCE)
        t = np.where(flat == distances[piece + 1], hi, t)  # a key's own distance: exactly its time
        return np.where(flat == 0.0, 0.0, t).reshape(d.shape)


#: Every name :func:`motion_curve` accepts (``cubic-bezier(...)`` takes its four numbers in the name).
MOTION_CURVES: tuple[str, ...] = (*FORMULAS, *CSS_PRESETS, "cubic-bezier(x1, y1, x2, y2)", "keys")

_BEZIER_PATTERN = re.compile(r"cubic-bezier\s*\((?P<args>[^()]*)\)")


def motion_curve(name: str, *, points: Sequence[Sequence[float]] | Array | None = None) -> MotionCurve:
    """The motion curve called ``name`` (see :data:`MOTION_CURVES`); ``points`` only for ``"keys"``."""
    if not isinstance(name, str):
        raise TimingError(f"motion curve name must be a string, got {name!r}")
    key = name.strip().lower()
    if (key == "keys") != (points is not None):
        raise TimingError(
            "motion curve 'keys' needs points=[(t, d), ...]"
            if key == "keys"
            else f"motion curve {name!r} takes no points (only 'keys' does)"
        )
    if key == "keys":
        return KeyedMotion(points)
    if key in FORMULAS:
        return FORMULAS[key]
    if key in CSS_PRESETS:
        return CubicBezier(*CSS_PRESETS[key], name=key)
    match = _BEZIER_PATTERN.fullmatch(key)
    if match:
        parts = [part.strip() for part in match["args"].split(",")]
        try:
            numbers = [float(part) for part in parts]
        except ValueError:
            numbers = []
        if len(numbers) != 4 or not all(np.isfinite(numbers)):
            raise TimingError(f"motion curve {name!r}: cubic-bezier needs four numbers x1, y1, x2, y2")
        return CubicBezier(*numbers)
    hint = closest(key, [*FORMULAS, *CSS_PRESETS, "cubic-bezier(x1, y1, x2, y2)"])
    suggestion = f" (did you mean {hint!r}?)" if hint else ""
    raise TimingError(f"unknown motion curve {name!r}{suggestion}; expected one of {', '.join(MOTION_CURVES)}")


def _check_keys(points: Sequence[Sequence[float]] | Array) -> Array:
    """The key points as a (k, 2) array, or a TimingError naming the first offending key."""
    try:
        keys = np.array(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise TimingError(f"motion curve 'keys': points must be pairs (t, d) of numbers, got {points!r}") from None
    if keys.ndim != 2 or keys.shape[1] != 2 or len(keys) < 2:
        raise TimingError(
            f"motion curve 'keys': points must be at least two pairs (t, d), got shape {keys.shape}"
        )
    for i, (t, d) in enumerate(keys):
        if not (np.isfinite(t) and np.isfinite(d) and 0.0 <= t <= 1.0 and 0.0 <= d <= 1.0):
            raise TimingError(f"motion curve 'keys': key {i} = ({t:g}, {d:g}) lies outside [0, 1] x [0, 1]")
    if tuple(keys[0]) != (0.0, 0.0) or tuple(keys[-1]) != (1.0, 1.0):
        raise TimingError(
            f"motion curve 'keys': keys must run from (0, 0) to (1, 1), got ({keys[0, 0]:g}, {keys[0, 1]:g})"
            f" ... ({keys[-1, 0]:g}, {keys[-1, 1]:g})"
        )
    for i in range(1, len(keys)):
        if keys[i, 0] <= keys[i - 1, 0]:
            raise TimingError(
                f"motion curve 'keys': key {i} has time {keys[i, 0]:g}, not after key {i - 1} at "
                f"{keys[i - 1, 0]:g} (times must increase)"
            )
        if keys[i, 1] < keys[i - 1, 1]:
            raise TimingError(
                f"motion curve 'keys': key {i} has distance {keys[i, 1]:g} < {keys[i - 1, 1]:g} of key {i - 1}"
                " (distance must not decrease)"
            )
    keys.setflags(write=False)
    return keys


def unit_interval(values: float | Array, name: str, context: str) -> Array:
    """values as a float64 array clipped to [0, 1]; a TimingError if one is outside (beyond rounding)."""
    values = np.asarray(values, dtype=np.float64)
    bad = ~((values >= -TOLERANCE) & (values <= 1.0 + TOLERANCE))
    if bad.any():
        raise TimingError(f"{context}: {name} must lie in [0, 1], got {float(values[bad].ravel()[0])!r}")
    return np.clip(values, 0.0, 1.0)


def _bezier(handles: tuple[float, float], b: Array, order: int) -> Array:
    """Derivative ``order`` (0..3) of the 1-D cubic Bézier 0, p1, p2, 1 at b, in Bernstein form.

    The Bernstein form is exact at the ends (x'(1) = 3 (1 - p2) with no cancellation), which the
    L'Hôpital test in :meth:`CubicBezier._slope` relies on.
    """
    p1, p2 = handles
    c = 1.0 - b
    if order == 0:
        return 3.0 * c * b * (c * p1 + b * p2) + b**3
    if order == 1:
        return 3.0 * (c * c * p1 + 2.0 * c * b * (p2 - p1) + b * b * (1.0 - p2))
    if order == 2:
        return 6.0 * (c * (p2 - 2.0 * p1) + b * (1.0 - 2.0 * p2 + p1))
    return np.full(np.shape(b), 6.0 * (1.0 - 3.0 * p2 + 3.0 * p1))


#: The timing that moves uniformly in the curve parameter (see :mod:`flythrough.timing.parametric`).
PARAMETRIC = "parametric"


class Parametric(_Formula):
    """``timing = "parametric"`` as a motion curve: linear, d = t; :mod:`flythrough.timing.parametric` maps
    time to the curve parameter (no arc length in between)."""

    parametric = True

    def __init__(self) -> None:
        super().__init__(PARAMETRIC, lambda t: t.copy(), np.ones_like, lambda d: d.copy())


def timing_curve(timing: str | list[tuple[float, float]]) -> MotionCurve:
    """The motion curve a spec's ``timing`` names: ``"constant"`` is linear time, a list is distance-time keys,
    ``"parametric"`` uniform in the curve parameter (see :mod:`flythrough.timing.parametric`)."""
    if isinstance(timing, list):
        return motion_curve("keys", points=timing)
    if timing.strip().lower() == PARAMETRIC:
        return Parametric()
    return motion_curve("linear" if timing.strip().lower() == "constant" else timing)
