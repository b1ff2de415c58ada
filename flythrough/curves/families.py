"""The curve families: each is one small constructor that groups the points and picks a basis matrix.

Every constructor takes ``(points, *, closed, **options)`` with points already checked by
:func:`~flythrough.curves.validation.as_points`, and returns a :class:`~flythrough.curves.curve.Curve`.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.linalg import solve_banded, solve_circulant

from flythrough.curves import basis as B
from flythrough.curves import validation as check
from flythrough.curves.curve import Curve, from_geometry
from flythrough.errors import CurveError


class CurveWarning(UserWarning):
    """A curve that is valid but probably not what the user wants (e.g. an oscillating high-degree polynomial)."""


#: Degree from which a global interpolating polynomial is warned about (Runge oscillation).
OSCILLATION_DEGREE = 6
#: Condition number of the interpolation system above which it is refused as numerically singular.
SINGULAR_CONDITION = 1e12
#: Knot intervals below this take their neighbour's, as three.js does, so repeated points give no NaN.
MIN_KNOT_INTERVAL = 1e-4


def _segment_keys(segments: int) -> np.ndarray:
    """Key parameters of a curve passing key i at the start of segment i (and the last key at u = 1)."""
    return np.arange(segments + 1) / segments


def _windows(points: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """Geometry ``(S, width, dim)``: consecutive points from each start, wrapping around the end."""
    return points[(starts[:, None] + np.arange(width)) % len(points)]


def _reflected_ends(points: np.ndarray) -> np.ndarray:
    """Points with the phantom neighbours 2·P0 − P1 and 2·Pn − Pn−1 added at the ends (three.js convention)."""
    return np.concatenate([2 * points[:1] - points[1:2], points, 2 * points[-1:] - points[-2:-1]])


def _neighbourhoods(points: np.ndarray, closed: bool) -> np.ndarray:
    """Geometry (P_{i-1}, P_i, P_{i+1}, P_{i+2}) of each segment P_i -> P_{i+1}, ``(S, 4, dim)``."""
    if closed:
        return _windows(points, np.arange(len(points)) - 1, 4)
    extended = _reflected_ends(points)
    return _windows(extended, np.arange(len(points) - 1), 4)


def _chord_parameters(points: np.ndarray, kind: str) -> np.ndarray:
    """Cumulative chord lengths scaled to [0, 1]; refuses repeated points, which make the system singular."""
    chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if (chords == 0).any():
        index = int(np.flatnonzero(chords == 0)[0])
        raise CurveError(
            f"{kind}: parameters='chord' needs distinct consecutive points; points {index} and {index + 1} are equal"
        )
    cumulative = np.concatenate([[0.0], np.cumsum(chords)])
    return cumulative / cumulative[-1]


def _hermite_spline(
    kind: str, points: np.ndarray, closed: bool, geometry: np.ndarray, leaving: np.ndarray, arriving: np.ndarray
) -> Curve:
    """Hermite segments P_i -> P_{i+1} whose end tangents are combinations of their geometry P_{i-1}..P_{i+2}.

    leaving, arriving : (S, 4) float, weights of the 4 geometry points in the tangent at P_i and at P_{i+1}
    """
    to_hermite = np.zeros((len(geometry), 4, 4))
    to_hermite[:, 1, 0] = 1.0
    to_hermite[:, 2, 1] = 1.0
    to_hermite[:, :, 2] = leaving
    to_hermite[:, :, 3] = arriving
    return Curve(
        from_geometry(geometry, to_hermite @ B.HERMITE),
        kind=kind,
        points=points,
        closed=closed,
        key_parameters=_segment_keys(len(geometry)),
    )


def linear(points: np.ndarray, *, closed: bool = False) -> Curve:
    """Polyline through the points, C0."""
    check.require_count(points, "linear", 3 if closed else 2, closed)
    segments = len(points) if closed else len(points) - 1
    geometry = _windows(points, np.arange(segments), 2)
    return Curve(
        from_geometry(geometry, B.LINEAR),
        kind="linear",
        points=points,
        closed=closed,
        key_parameters=_segment_keys(segments),
    )


def polynomial(points: np.ndarray, *, closed: bool = False, parameters: str = "uniform") -> Curve:
    """One global interpolating polynomial of degree n - 1 (lecture: ``r(t) = P · M_I · u``, M_I = A⁻¹)."""
    kind = "polynomial"
    parameters = check.choice(parameters, "parameters", ("uniform", "chord"), kind)
    check.require_count(points, kind, 2)
    n = len(points)
    knots = np.linspace(0.0, 1.0, n) if parameters == "uniform" else _chord_parameters(points, kind)
    system = B.vandermonde(knots, n - 1)
    condition = np.linalg.cond(system)
    if not condition < SINGULAR_CONDITION:
        raise CurveError(
            f"{kind}: the interpolation system for {n} points is numerically singular (condition number "
            f"{condition:.3g} >= {SINGULAR_CONDITION:g}); use fewer points or a piecewise family such as 'natural'"
        )
    if n - 1 >= OSCILLATION_DEGREE:
        warnings.warn(
            f"{kind}: degree {n - 1} interpolation oscillates between the keys (Runge); "
            "a piecewise family such as 'natural' or 'catmull-rom' will not",
            CurveWarning,
            stacklevel=3,
        )
    basis = B.interpolation_basis(knots)
    return Curve(from_geometry(points[None], basis), kind=kind, points=points, key_parameters=knots)


def piecewise_cubic(points: np.ndarray, *, closed: bool = False, parameters: str = "uniform") -> Curve:
    """Local cubic interpolation of groups of 4 points sharing end points (lecture, alternative 2), C0."""
    kind = "piecewise-cubic"
    parameters = check.choice(parameters, "parameters", ("uniform", "chord"), kind)
    check.require_groups_of_three(points, kind)
    segments = (len(points) - 1) // 3
    geometry = _windows(points, 3 * np.arange(segments), 4)
    if parameters == "uniform":
        local = np.broadcast_to(np.array([0.0, 1.0, 2.0, 3.0]) / 3.0, (segments, 4))
        basis: np.ndarray = B.INTERPOLATION
    else:
        local = np.array([_chord_parameters(group, kind) for group in geometry])
        basis = np.linalg.inv(np.transpose(B.vandermonde(local.ravel(), 3).reshape(segments, 4, 4), (0, 2, 1)))
    keys = (np.arange(segments)[:, None] + local[:, :3]).ravel() / segments
    return Curve(
        from_geometry(geometry, basis),
        kind=kind,
        points=points,
        key_parameters=np.append(keys, 1.0),
    )


def bezier(points: np.ndarray, *, closed: bool = False) -> Curve:
    """Piecewise cubic Bézier on control points P0..P3k (Bernstein basis M_B); approximating."""
    check.require_groups_of_three(points, "bezier")
    segments = (len(points) - 1) // 3
    geometry = _windows(points, 3 * np.arange(segments), 4)
    return Curve(from_geometry(geometry, B.BEZIER), kind="bezier", points=points)


def bspline(points: np.ndarray, *, closed: bool = False, ends: str = "free") -> Curve:
    """Uniform cubic B-spline (M_S), C2 and approximating.

    ``ends="clamped"`` repeats each end point twice more (multiplicity 3, the lecture's trick) so the curve
    starts and ends on them: n points give n + 1 segments. Closed: n segments, the i-th near P_i -> P_{i+1}.
    """
    kind = "bspline"
    ends = check.choice(ends, "ends", ("free", "clamped"), kind)
    if closed:
        check.require_count(points, kind, 3, closed)
        geometry = _windows(points, np.arange(len(points)) - 1, 4)
    else:
        if ends == "clamped":
            check.require_count(points, kind, 2)
            points_used = np.concatenate([points[:1], points[:1], points, points[-1:], points[-1:]])
        else:
            check.require_count(points, kind, 4)
            points_used = points
        geometry = _windows(points_used, np.arange(len(points_used) - 3), 4)
    return Curve(from_geometry(geometry, B.BSPLINE), kind=kind, points=points, closed=closed)


def natural(points: np.ndarray, *, closed: bool = False) -> Curve:
    """C2 interpolating cubic spline, uniform knots (key i at u = i/(n-1)), natural or periodic ends.

    Solves for the second derivatives m_i (per unit of local parameter): m_{i-1} + 4 m_i + m_{i+1} =
    6 (P_{i+1} - 2 P_i + P_{i-1}), with m = 0 at open ends; the periodic system is circulant.
    """
    kind = "natural"
    n = len(points)
    if closed:
        check.require_count(points, kind, 3, closed)
        curvature = 6.0 * (np.roll(points, -1, axis=0) - 2.0 * points + np.roll(points, 1, axis=0))
        column = np.zeros(n)
        column[[0, 1, -1]] = [4.0, 1.0, 1.0]
        moments = solve_circulant(column, curvature)
        starts = np.arange(n)
    else:
        check.require_count(points, kind, 2)
        moments = np.zeros_like(points)
        if n > 2:
            bands = np.zeros((3, n - 2))
            bands[0, 1:], bands[1], bands[2, :-1] = 1.0, 4.0, 1.0
            curvature = 6.0 * (points[2:] - 2.0 * points[1:-1] + points[:-2])
            moments[1:-1] = solve_banded((1, 1), bands, curvature)
        starts = np.arange(n - 1)
    following = (starts + 1) % n
    geometry = np.stack([points[starts], points[following], moments[starts], moments[following]], axis=1)
    return Curve(
        from_geometry(geometry, B.NATURAL),
        kind=kind,
        points=points,
        closed=closed,
        key_parameters=_segment_keys(len(starts)),
    )


def catmull_rom(points: np.ndarray, *, closed: bool = False, alpha: float = 0.5) -> Curve:
    """Catmull-Rom spline, three.js ``CatmullRomCurve3`` conventions.

    alpha 0 uniform (C1), 0.5 centripetal, 1 chordal (G1 in the global parameter, which spreads evenly
    over segments). Knot intervals ``|P_{i+1} - P_i|^alpha`` below 1e-4 take their neighbour's.
    """
    kind = "catmull-rom"
    alpha = check.number_in(alpha, "alpha", 0.0, 1.0, kind)
    check.require_count(points, kind, 3 if closed else 2, closed)
    geometry = _neighbourhoods(points, closed)
    dt = np.linalg.norm(np.diff(geometry, axis=1), axis=2) ** alpha  # (S, 3) knot intervals
    dt[:, 1] = np.where(dt[:, 1] < MIN_KNOT_INTERVAL, 1.0, dt[:, 1])
    dt[:, 0] = np.where(dt[:, 0] < MIN_KNOT_INTERVAL, dt[:, 1], dt[:, 0])
    dt[:, 2] = np.where(dt[:, 2] < MIN_KNOT_INTERVAL, dt[:, 1], dt[:, 2])
    d0, d1, d2 = dt.T
    # Tangents at P1 and P2 (Barry-Goldman / three.js initNonuniformCatmullRom), scaled to the segment by d1.
    tangent_1 = np.stack(
        [-d1 / d0 + d1 / (d0 + d1), d1 / d0 - 1.0, 1.0 - d1 / (d0 + d1), np.zeros_like(d0)], axis=1
    )
    tangent_2 = np.stack(
        [np.zeros_like(d0), -1.0 + d1 / (d1 + d2), 1.0 - d1 / d2, d1 / d2 - d1 / (d1 + d2)], axis=1
    )
    return _hermite_spline(kind, points, closed, geometry, tangent_1, tangent_2)


def kochanek_bartels(
    points: np.ndarray,
    *,
    closed: bool = False,
    tension: float | list[float] = 0.0,
    continuity: float | list[float] = 0.0,
    bias: float | list[float] = 0.0,
    ends: str = "reflected",
) -> Curve:
    """Kochanek-Bartels (TCB) spline: Hermite segments whose tangents are shaped per key.

    tension, continuity, bias : a scalar or one value per key, each in [-1, 1]; all zero is uniform
    Catmull-Rom. C1 where continuity is 0.
    ends : an open curve's end tangents: "reflected" (the phantom points 2·P0 − P1, like Catmull-Rom) or
        "natural" (zero second derivative at the ends: t0 = 3/2 (P1 − P0) − t1/2, as the ``splines`` package and
        nerfstudio's viewer; two keys are a straight line)
    """
    kind = "kochanek-bartels"
    ends = check.choice(ends, "ends", ("reflected", "natural"), kind)
    check.require_count(points, kind, 3 if closed else 2, closed)
    n = len(points)
    shape = {}
    for name, value in (("tension", tension), ("continuity", continuity), ("bias", bias)):
        array = check.per_key(value, name, n, kind)
        if (np.abs(array) > 1.0).any():
            raise CurveError(f"{kind}: {name} must lie in [-1, 1], got {value!r}")
        shape[name] = array
    T, C, Bi = shape["tension"], shape["continuity"], shape["bias"]
    # Weights of the incoming chord (P_i - P_{i-1}) and outgoing chord (P_{i+1} - P_i) in each tangent.
    out_in, out_out = (1 - T) * (1 + Bi) * (1 - C) / 2, (1 - T) * (1 - Bi) * (1 + C) / 2
    in_in, in_out = (1 - T) * (1 + Bi) * (1 + C) / 2, (1 - T) * (1 - Bi) * (1 - C) / 2
    geometry = _neighbourhoods(points, closed)
    start = np.arange(len(geometry))
    end = (start + 1) % n
    zero = np.zeros(len(geometry))
    # Tangent leaving P_i = out_in (P_i - P_{i-1}) + out_out (P_{i+1} - P_i), in the geometry (P_{i-1}..P_{i+2}).
    leaving = np.stack([-out_in[start], out_in[start] - out_out[start], out_out[start], zero], axis=1)
    # Tangent arriving at P_{i+1} = in_in (P_{i+1} - P_i) + in_out (P_{i+2} - P_{i+1}).
    arriving = np.stack([zero, -in_in[end], in_in[end] - in_out[end], in_out[end]], axis=1)
    if ends == "natural" and not closed:
        if n == 2:  # a straight line: both tangents the chord
            leaving[0], arriving[0] = [0.0, -1.0, 1.0, 0.0], [0.0, -1.0, 1.0, 0.0]
        else:  # t0 = 3/2 (P1 - P0) - (tangent arriving at P1) / 2, and mirrored at the last key
            leaving[0] = 1.5 * np.array([0.0, -1.0, 1.0, 0.0]) - 0.5 * arriving[0]
            arriving[-1] = 1.5 * np.array([0.0, -1.0, 1.0, 0.0]) - 0.5 * leaving[-1]
    return _hermite_spline(kind, points, closed, geometry, leaving, arriving)


def least_squares(points: np.ndarray, *, closed: bool = False, degree: int = 3) -> Curve:
    """Parametric polynomial of the given degree (1..4) fitted to the points at uniform parameters.

    The lecture's DotPlacer fits; for smoothing recorded, noisy paths. Approximating: one segment.
    """
    kind = "least-squares"
    degree = check.integer_in(degree, "degree", 1, 4, kind)
    check.require_count(points, kind, degree + 1)
    system = B.vandermonde(np.linspace(0.0, 1.0, len(points)), degree)
    basis = np.linalg.pinv(system).T  # (n, degree + 1): least-squares weights of each point
    return Curve(from_geometry(points[None], basis), kind=kind, points=points)
