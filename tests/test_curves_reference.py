"""The spline core against independent implementations and the lecture's closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline, CubicSpline, lagrange

from flythrough.curves import BASIS_MATRICES, blending_functions, make_curve
from flythrough.curves.basis import BEZIER, BSPLINE, INTERPOLATION

RNG = np.random.default_rng(20261212)
POINTS = RNG.normal(size=(9, 3))
U = np.linspace(0.0, 1.0, 1001)


def test_lecture_matrices_are_the_closed_forms() -> None:
    assert np.array_equal(BEZIER, [[1, -3, 3, -1], [0, 3, -6, 3], [0, 0, 3, -3], [0, 0, 0, 1]])
    assert np.array_equal(BSPLINE * 6, [[1, -3, 3, -1], [4, 0, -6, 3], [1, 3, 3, -3], [0, 0, 0, 1]])
    # M_I = A^-1 with the lecture's A for parameters 0, 1/3, 2/3, 1.
    a = np.array([[1, 1, 1, 1], [0, 1 / 3, 2 / 3, 1], [0, 1 / 9, 4 / 9, 1], [0, 1 / 27, 8 / 27, 1]])
    np.testing.assert_allclose(INTERPOLATION @ a, np.eye(4), atol=1e-12)


def test_blending_functions_are_bernstein_and_bspline_polynomials() -> None:
    t = np.linspace(0, 1, 11)
    bernstein = np.stack([(1 - t) ** 3, 3 * t * (1 - t) ** 2, 3 * t**2 * (1 - t), t**3], axis=1)
    np.testing.assert_allclose(blending_functions(BEZIER, t), bernstein, atol=1e-15)
    bspline = np.stack([(1 - t) ** 3, 4 - 6 * t**2 + 3 * t**3, 1 + 3 * t + 3 * t**2 - 3 * t**3, t**3], axis=1) / 6
    np.testing.assert_allclose(blending_functions(BSPLINE, t), bspline, atol=1e-15)


@pytest.mark.parametrize("kind", sorted(set(BASIS_MATRICES) - {"natural", "kochanek-bartels"}))
def test_blending_functions_of_point_bases_are_a_partition_of_unity(kind: str) -> None:
    t = np.linspace(0, 1, 101)
    np.testing.assert_allclose(blending_functions(BASIS_MATRICES[kind], t).sum(axis=1), 1.0, atol=1e-14)


def test_natural_spline_matches_scipy() -> None:
    curve = make_curve(POINTS, kind="natural")
    reference = CubicSpline(np.linspace(0, 1, len(POINTS)), POINTS, bc_type="natural")
    np.testing.assert_allclose(curve(U), reference(U), atol=1e-13)
    for order in (1, 2, 3):
        np.testing.assert_allclose(curve.derivative(U, order), reference(U, order), rtol=1e-10, atol=1e-9)


def test_periodic_spline_matches_scipy() -> None:
    curve = make_curve(POINTS, kind="natural", closed=True)
    closed_points = np.vstack([POINTS, POINTS[:1]])
    reference = CubicSpline(np.linspace(0, 1, len(closed_points)), closed_points, bc_type="periodic")
    np.testing.assert_allclose(curve(U), reference(U), atol=1e-13)
    np.testing.assert_allclose(curve.derivative(U, 2), reference(U, 2), rtol=1e-10, atol=1e-9)


def test_free_bspline_matches_scipy_bspline() -> None:
    curve = make_curve(POINTS, kind="bspline")
    n = len(POINTS)
    reference = BSpline(np.arange(-3.0, n + 1.0), POINTS, 3)  # uniform knots, curve on [0, n - 3]
    np.testing.assert_allclose(curve(U), reference(U * (n - 3)), atol=1e-13)
    np.testing.assert_allclose(curve.derivative(U, 1), reference.derivative(1)(U * (n - 3)) * (n - 3), atol=1e-11)


def test_clamped_bspline_has_multiplicity_three_and_hits_its_ends() -> None:
    curve = make_curve(POINTS, kind="bspline", ends="clamped")
    assert curve.segments == len(POINTS) + 1
    tripled = np.concatenate([POINTS[:1], POINTS[:1], POINTS, POINTS[-1:], POINTS[-1:]])
    m = len(tripled)
    reference = BSpline(np.arange(-3.0, m + 1.0), tripled, 3)
    np.testing.assert_allclose(curve(U), reference(U * (m - 3)), atol=1e-13)
    np.testing.assert_allclose(curve([0.0, 1.0]), POINTS[[0, -1]], atol=1e-15)
    # Zero speed at the clamped ends (the point is repeated three times).
    np.testing.assert_allclose(curve.derivative([0.0, 1.0], 1), 0.0, atol=1e-12)


def test_closed_bspline_matches_scipy_periodic_bspline() -> None:
    curve = make_curve(POINTS, kind="bspline", closed=True)
    n = len(POINTS)
    wrapped = np.concatenate([POINTS[-1:], POINTS, POINTS[:2]])  # segment i uses P_{i-1} .. P_{i+2}
    reference = BSpline(np.arange(-3.0, n + 4.0), wrapped, 3)
    np.testing.assert_allclose(curve(U), reference(U * n), atol=1e-13)


def test_bezier_is_the_bernstein_sum() -> None:
    control = POINTS[:7]
    curve = make_curve(control, kind="bezier")
    t = np.linspace(0, 1, 51)
    for k in range(2):
        p0, p1, p2, p3 = control[3 * k : 3 * k + 4]
        expected = (
            np.outer((1 - t) ** 3, p0)
            + np.outer(3 * t * (1 - t) ** 2, p1)
            + np.outer(3 * t**2 * (1 - t), p2)
            + np.outer(t**3, p3)
        )
        np.testing.assert_allclose(curve((k + t) / 2), expected, atol=1e-14)


def test_global_polynomial_matches_lagrange_interpolation() -> None:
    points = POINTS[:5]
    curve = make_curve(points, kind="polynomial")
    knots = np.linspace(0, 1, 5)
    for d in range(3):
        np.testing.assert_allclose(curve(U)[:, d], lagrange(knots, points[:, d])(U), atol=1e-10)


def test_global_polynomial_with_chord_parameters_passes_keys_at_chord_lengths() -> None:
    points = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 3.0], [2.0, 3.0]])
    curve = make_curve(points, kind="polynomial", parameters="chord")
    np.testing.assert_allclose(curve.key_parameters, [0, 0.2, 0.8, 1.0], atol=1e-15)
    np.testing.assert_allclose(curve(curve.key_parameters), points, atol=1e-13)


def test_piecewise_cubic_is_the_lecture_interpolant_per_group() -> None:
    curve = make_curve(POINTS[:7], kind="piecewise-cubic")
    for k in range(2):
        group = POINTS[3 * k : 3 * k + 4]
        for d in range(3):
            poly = lagrange(np.arange(4) / 3, group[:, d])
            t = np.linspace(0, 1, 21)
            np.testing.assert_allclose(curve((k + t) / 2)[:, d], poly(t), atol=1e-12)


def test_least_squares_matches_numpy_polyfit() -> None:
    noisy = np.cumsum(RNG.normal(size=(40, 2)), axis=0)
    uniform = np.linspace(0, 1, 40)
    for degree in (1, 2, 3, 4):
        curve = make_curve(noisy, kind="least-squares", degree=degree)
        for d in range(2):
            expected = np.polyval(np.polyfit(uniform, noisy[:, d], degree), U)
            np.testing.assert_allclose(curve(U)[:, d], expected, atol=1e-9)


def _three_js_catmull_rom(points: np.ndarray, t: float, alpha: float, closed: bool) -> np.ndarray:
    """A scalar port of three.js CatmullRomCurve3.getPoint, written independently of the package."""
    n = len(points)
    p = (n - (0 if closed else 1)) * t
    i = int(np.floor(p))
    w = p - i
    if closed:
        i += 0 if i > 0 else (abs(i) // n + 1) * n
    elif w == 0 and i == n - 1:
        i, w = n - 2, 1.0
    p0 = points[(i - 1) % n] if closed or i > 0 else 2 * points[0] - points[1]
    p1, p2 = points[i % n], points[(i + 1) % n]
    p3 = points[(i + 2) % n] if closed or i + 2 < n else 2 * points[-1] - points[-2]
    power = alpha / 2
    dt0 = np.sum((p1 - p0) ** 2) ** power
    dt1 = np.sum((p2 - p1) ** 2) ** power
    dt2 = np.sum((p3 - p2) ** 2) ** power
    if dt1 < 1e-4:
        dt1 = 1.0
    if dt0 < 1e-4:
        dt0 = dt1
    if dt2 < 1e-4:
        dt2 = dt1
    t1 = ((p1 - p0) / dt0 - (p2 - p0) / (dt0 + dt1) + (p2 - p1) / dt1) * dt1
    t2 = ((p2 - p1) / dt1 - (p3 - p1) / (dt1 + dt2) + (p3 - p2) / dt2) * dt1
    c0, c1 = p1, t1
    c2 = -3 * p1 + 3 * p2 - 2 * t1 - t2
    c3 = 2 * p1 - 2 * p2 + t1 + t2
    return c0 + c1 * w + c2 * w**2 + c3 * w**3


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("closed", [False, True])
def test_catmull_rom_matches_three_js(alpha: float, closed: bool) -> None:
    points = POINTS.copy()
    points[4] = points[3]  # a repeated key exercises the 1e-4 knot rule
    curve = make_curve(points, kind="catmull-rom", alpha=alpha, closed=closed)
    samples = np.linspace(0, 1, 97)
    expected = np.array([_three_js_catmull_rom(points, t, alpha, closed) for t in samples])
    np.testing.assert_allclose(curve(samples), expected, atol=1e-12)
    assert np.isfinite(curve.derivative(samples, 1)).all()


def test_kochanek_bartels_with_zero_shape_is_uniform_catmull_rom() -> None:
    kb = make_curve(POINTS, kind="kochanek-bartels")
    cr = make_curve(POINTS, kind="catmull-rom", alpha=0.0)
    np.testing.assert_allclose(kb(U), cr(U), atol=1e-14)


def test_kochanek_bartels_full_tension_has_zero_tangents_at_keys() -> None:
    curve = make_curve(POINTS, kind="kochanek-bartels", tension=1.0)
    np.testing.assert_allclose(curve.derivative(curve.key_parameters, 1), 0.0, atol=1e-12)


def test_kochanek_bartels_bias_tilts_the_tangent_to_the_incoming_chord() -> None:
    points = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    curve = make_curve(points, kind="kochanek-bartels", bias=[0.0, 1.0, 0.0])
    # bias = 1 at the middle key: its tangent is (1 - T)(1 + B)/2 · (P1 - P0) = P1 - P0, per segment length 1/2.
    np.testing.assert_allclose(curve.derivative(0.5, 1) / 2, [1.0, 0.0], atol=1e-14)


def test_linear_passes_straight_between_keys() -> None:
    curve = make_curve(POINTS, kind="linear", closed=True)
    np.testing.assert_allclose(curve(0.5 / 9), (POINTS[0] + POINTS[1]) / 2, atol=1e-15)
    np.testing.assert_allclose(curve(1 - 0.5 / 9), (POINTS[-1] + POINTS[0]) / 2, atol=1e-15)


def test_one_dimensional_points_give_one_dimensional_curves() -> None:
    curve = make_curve([0.0, 1.0, 4.0, 9.0], kind="natural")
    assert curve(0.5).shape == (1,)
    np.testing.assert_allclose(curve(curve.key_parameters)[:, 0], [0, 1, 4, 9], atol=1e-14)
