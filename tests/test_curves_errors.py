"""Bad input to the spline core: a CurveError (a ValueError) that names the problem and what was expected."""

from __future__ import annotations

import numpy as np
import pytest

from flythrough.curves import CurveWarning, make_curve
from flythrough.errors import CurveError

SQUARE = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]


@pytest.mark.parametrize(
    ("points", "kind", "options", "message"),
    [
        (SQUARE, "spline", {}, r"unknown curve kind 'spline'.*expected one of"),
        (SQUARE, "catmul-rom", {}, r"did you mean 'catmull-rom'"),
        (SQUARE, "catmull-rom", {"alpa": 0.5}, r"unknown option 'alpa' \(did you mean 'alpha'\?\)"),
        (SQUARE, "catmull-rom", {"alpha": 1.5}, r"alpha must be a number in \[0, 1\], got 1.5"),
        (SQUARE, "catmull-rom", {"alpha": "x"}, r"alpha must be a number"),
        (SQUARE, "least-squares", {"degree": 5}, r"degree must be an integer from 1 to 4, got 5"),
        (SQUARE, "least-squares", {"degree": 2.0}, r"degree must be an integer"),
        (SQUARE[:2], "least-squares", {"degree": 3}, r"at least 4 points, got 2"),
        (SQUARE, "bspline", {"ends": "open"}, r"ends must be one of 'free', 'clamped', got 'open'"),
        (SQUARE[:3], "bspline", {}, r"at least 4 points, got 3"),
        (SQUARE[:1], "linear", {}, r"at least 2 points, got 1"),
        (SQUARE[:3], "bezier", {}, r"3k \+ 1 points \(4, 7, 10, \.\.\.\).*got 3"),
        (SQUARE + SQUARE[:1], "piecewise-cubic", {}, r"3k \+ 1 points.*got 5"),
        (SQUARE, "polynomial", {"parameters": "centripetal"}, r"parameters must be one of 'uniform', 'chord'"),
        ([[0, 0], [0, 0], [1, 1]], "polynomial", {"parameters": "chord"}, r"points 0 and 1 are equal"),
        (SQUARE, "kochanek-bartels", {"tension": [0, 0]}, r"tension must be a number or a list of 4 numbers"),
        (SQUARE, "kochanek-bartels", {"bias": 2}, r"bias must lie in \[-1, 1\]"),
        ([[0, 0], [1, np.nan]], "linear", {}, r"point 1 is not finite"),
        ([[0, 0], [1, np.inf]], "natural", {}, r"point 1 is not finite"),
        ([[[0.0]]], "linear", {}, r"\(n, dim\) array.*shape \(1, 1, 1\)"),
        ([[0, 0], [1]], "linear", {}, r"\(n, dim\) array of numbers"),
        ("abc", "linear", {}, r"\(n, dim\) array of numbers"),
    ],
)
def test_bad_input_is_a_curve_error_naming_the_problem(points, kind, options, message) -> None:
    with pytest.raises(CurveError, match=message):
        make_curve(points, kind=kind, **options)


def test_curve_errors_are_value_errors() -> None:
    with pytest.raises(ValueError, match="alpha"):
        make_curve(SQUARE, kind="catmull-rom", alpha=-1)


@pytest.mark.parametrize("kind", ["polynomial", "piecewise-cubic", "bezier", "least-squares"])
def test_closed_is_refused_where_it_makes_no_sense(kind: str) -> None:
    with pytest.raises(CurveError, match=rf"{kind}: closed curves are not supported"):
        make_curve(SQUARE, kind=kind, closed=True)


def test_closed_input_must_not_repeat_the_first_point() -> None:
    with pytest.raises(CurveError, match="without repeating the first one"):
        make_curve([*SQUARE, SQUARE[0]], kind="catmull-rom", closed=True)


def test_closed_curve_needs_three_points() -> None:
    with pytest.raises(CurveError, match="a closed curve needs at least 3 points, got 2"):
        make_curve(SQUARE[:2], kind="natural", closed=True)


@pytest.mark.parametrize("u", [-1e-9, 1.0 + 1e-9, np.nan])
def test_parameters_outside_the_unit_interval_are_refused(u: float) -> None:
    curve = make_curve(SQUARE, kind="natural")
    with pytest.raises(CurveError, match=r"u must lie in \[0, 1\]"):
        curve([0.5, u])


def test_parameters_within_rounding_of_the_ends_are_accepted() -> None:
    curve = make_curve(SQUARE, kind="natural")
    np.testing.assert_allclose(curve([-1e-13, 1 + 1e-13]), [SQUARE[0], SQUARE[-1]], atol=1e-12)


@pytest.mark.parametrize("order", [0, 4, 1.0, True])
def test_derivative_order_must_be_one_to_three(order) -> None:
    with pytest.raises(CurveError, match="order must be 1, 2 or 3"):
        make_curve(SQUARE, kind="natural").derivative(0.5, order)


def test_high_degree_polynomial_warns_and_singular_one_is_refused() -> None:
    x = np.linspace(0, 1, 8)
    with pytest.warns(CurveWarning, match="degree 7 interpolation oscillates"):
        make_curve(np.stack([x, x**2], 1), kind="polynomial")
    x = np.linspace(0, 1, 40)
    with pytest.raises(CurveError, match="numerically singular"):
        make_curve(np.stack([x, x**2], 1), kind="polynomial")


def test_curves_are_immutable() -> None:
    curve = make_curve(SQUARE, kind="natural")
    with pytest.raises(ValueError, match="read-only"):
        curve.coefficients[0, 0, 0] = 1.0
