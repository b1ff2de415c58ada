"""Properties every family must have, checked with hypothesis over random point sets."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
from curve_helpers import relative_jump, tangent_angle
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial import ConvexHull, Delaunay, QhullError

from flythrough.curves import CLOSABLE, FAMILIES, INTERPOLATING, make_curve

SETTINGS = settings(max_examples=40, deadline=None)
# Multiples of 1/8 in [-10, 10]: exact, and free of subnormal noise that only tests qhull, not the curves.
coordinate = st.integers(-80, 80).map(lambda i: i / 8)


def well_spread(points: np.ndarray) -> bool:
    """Consecutive points (and the seam) far enough apart that ratios of derivatives are meaningful."""
    gaps = np.linalg.norm(np.diff(np.vstack([points, points[:1]]), axis=0), axis=1)
    return bool(gaps.min() > 0.5)


def point_sets(n_min: int = 4, n_max: int = 10, dim: int = 3) -> st.SearchStrategy[np.ndarray]:
    return st.integers(n_min, n_max).flatmap(lambda n: arrays(np.float64, (n, dim), elements=coordinate))


def usable(kind: str, points: np.ndarray) -> np.ndarray:
    """Trim a point set to a count the family accepts."""
    if kind in ("bezier", "piecewise-cubic"):
        return points[: 1 + 3 * ((len(points) - 1) // 3)]
    if kind == "polynomial":
        return points[:5]
    return points


@SETTINGS
@given(point_sets())
def test_interpolating_families_pass_through_their_keys(points: np.ndarray) -> None:
    if not well_spread(points):
        return
    scale = np.abs(points).max() + 1.0
    for kind in sorted(INTERPOLATING):
        p = usable(kind, points)
        closings = [False, True] if kind in CLOSABLE else [False]
        for closed in closings:
            curve = make_curve(p, kind=kind, closed=closed)
            expected = np.vstack([p, p[:1]]) if closed else p
            np.testing.assert_allclose(curve(curve.key_parameters), expected, atol=1e-12 * scale * 10)


@SETTINGS
@given(point_sets())
def test_measured_continuity_at_every_join(points: np.ndarray) -> None:
    if not well_spread(points):
        return
    tolerance = 1e-9
    for closed in (False, True):
        assert relative_jump(make_curve(points, kind="natural", closed=closed), 2) < tolerance
        assert relative_jump(make_curve(points, kind="bspline", closed=closed), 2) < tolerance
        assert relative_jump(make_curve(points, kind="catmull-rom", alpha=0.0, closed=closed), 1) < tolerance
        assert relative_jump(make_curve(points, kind="kochanek-bartels", tension=0.3, bias=-0.2,
                                        closed=closed), 1) < tolerance
        for alpha in (0.5, 1.0):
            assert tangent_angle(make_curve(points, kind="catmull-rom", alpha=alpha, closed=closed)) < 1e-6
        assert relative_jump(make_curve(points, kind="linear", closed=closed), 0) < tolerance
    assert relative_jump(make_curve(usable("piecewise-cubic", points), kind="piecewise-cubic"), 0) < tolerance


def test_non_zero_continuity_breaks_c1_and_piecewise_cubic_is_only_c0() -> None:
    points = np.array([[0, 0], [1, 2], [3, 1], [4, 4], [6, 3], [7, 0], [9, 1.0]])
    assert relative_jump(make_curve(points, kind="kochanek-bartels", continuity=0.5), 1) > 0.05
    assert relative_jump(make_curve(points, kind="piecewise-cubic"), 1) > 0.05
    assert relative_jump(make_curve(points, kind="catmull-rom", alpha=0.5), 1) > 1e-3  # G1, not C1


@SETTINGS
@given(point_sets(n_min=7, n_max=10, dim=2), arrays(np.float64, (2, 2), elements=st.floats(-3, 3)),
       arrays(np.float64, (2,), elements=coordinate))
def test_affine_invariance(points: np.ndarray, matrix: np.ndarray, offset: np.ndarray) -> None:
    u = np.linspace(0, 1, 33)
    for kind in FAMILIES:
        p = usable(kind, points)
        if kind == "polynomial" or (kind in ("catmull-rom",)):
            continue  # chord-dependent knots are only invariant under similarities; checked below
        original = make_curve(p, kind=kind)(u) @ matrix.T + offset
        moved = make_curve(p @ matrix.T + offset, kind=kind)(u)
        np.testing.assert_allclose(moved, original, atol=1e-8 * (1 + np.abs(original).max()))


def test_centripetal_catmull_rom_is_invariant_under_rotation_and_scale() -> None:
    rng = np.random.default_rng(3)
    points = rng.normal(size=(8, 2))
    angle = 0.7
    rotation = 2.5 * np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    u = np.linspace(0, 1, 101)
    original = make_curve(points, kind="catmull-rom")(u) @ rotation.T + [3.0, -1.0]
    np.testing.assert_allclose(make_curve(points @ rotation.T + [3.0, -1.0], kind="catmull-rom")(u), original,
                               atol=1e-12)


@SETTINGS
@given(point_sets(n_min=7, n_max=10, dim=2))
def test_convex_hull_property_of_bezier_and_bspline_segments(points: np.ndarray) -> None:
    t = np.linspace(0, 1, 41)
    cases = [("bezier", usable("bezier", points), 3, {}), ("bspline", points, 1, {})]
    for kind, control, step, options in cases:
        curve = make_curve(control, kind=kind, **options)
        for k in range(curve.segments):
            hull_points = control[step * k : step * k + 4]
            samples = curve((k + t) / curve.segments)
            try:
                ConvexHull(hull_points)
            except QhullError:  # degenerate (collinear) control points: check the bounding box instead
                assert (samples >= hull_points.min(axis=0) - 1e-9).all()
                assert (samples <= hull_points.max(axis=0) + 1e-9).all()
                continue
            inside = Delaunay(hull_points).find_simplex(samples, tol=1e-9) >= 0
            assert inside.all(), f"{kind} segment {k} leaves the hull of its control points"


@SETTINGS
@given(point_sets(n_min=5, n_max=9))
def test_derivatives_match_finite_differences(points: np.ndarray) -> None:
    if not well_spread(points):
        return
    u = np.linspace(0.05, 0.95, 19) + 1e-3  # away from joins, where one-sided limits differ
    h = 1e-6
    for kind in FAMILIES:
        curve = make_curve(usable(kind, points), kind=kind)
        for order in (1, 2, 3):
            lower = curve.derivative(u - h, order - 1) if order > 1 else curve(u - h)
            upper = curve.derivative(u + h, order - 1) if order > 1 else curve(u + h)
            numeric = (upper - lower) / (2 * h)
            analytic = curve.derivative(u, order)
            # Skip samples within h of a join (the derivative of order >= 1 may jump there).
            k = np.floor(u * curve.segments)
            safe = (np.abs((u - h) * curve.segments - k) > 1e-3) & (np.abs((u + h) * curve.segments - k - 1) > 1e-3)
            scale = np.abs(analytic).max() + 1.0
            np.testing.assert_allclose(numeric[safe], analytic[safe], atol=1e-4 * scale)


@SETTINGS
@given(point_sets(n_min=4, n_max=9))
def test_closed_curves_are_continuous_at_the_seam(points: np.ndarray) -> None:
    assume(not np.array_equal(points[0], points[-1]))  # closed input must not repeat its first point
    for kind in sorted(CLOSABLE):
        curve = make_curve(points, kind=kind, closed=True)
        np.testing.assert_allclose(curve(0.0), curve(1.0), atol=1e-12 * (1 + np.abs(points).max()))


def test_overshoot_of_the_global_polynomial_grows_with_degree() -> None:
    """The lecture's point: one polynomial through step data swings ever further past the data."""
    overshoots = []
    for n in (5, 7, 9, 11, 13, 15):
        x = np.linspace(0, 1, n)
        step = np.stack([x, (x >= 0.5).astype(float)], axis=1)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            values = make_curve(step, kind="polynomial")(np.linspace(0, 1, 2001))[:, 1]
        overshoots.append(max(values.max() - 1.0, -values.min()))
    assert all(b > a for a, b in itertools.pairwise(overshoots)), overshoots
    assert overshoots[-1] > 5 * overshoots[0]
    natural = make_curve(np.stack([np.linspace(0, 1, 15), np.linspace(0, 1, 15) >= 0.5], 1).astype(float),
                         kind="natural")(np.linspace(0, 1, 2001))[:, 1]
    assert max(natural.max() - 1.0, -natural.min()) < overshoots[-1] / 5
