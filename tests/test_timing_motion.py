"""Motion curves: CSS semantics against their definition, monotonicity, keyed curves, holds, bad input."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from flythrough.errors import TimingError
from flythrough.timing import CSS_PRESETS, MOTION_CURVES, MotionCurve, motion_curve

NAMED = [name for name in MOTION_CURVES if "(" not in name and name != "keys"]
TIMES = np.linspace(0.0, 1.0, 41)


def css_reference(x1: float, y1: float, x2: float, y2: float, t: float) -> float:
    """CSS cubic-bezier from its definition: solve the Bernstein x(b) = t by Brent, return y(b)."""

    def bernstein(p1: float, p2: float, b: float) -> float:
        return 3 * (1 - b) ** 2 * b * p1 + 3 * (1 - b) * b**2 * p2 + b**3

    b = brentq(lambda b: bernstein(x1, x2, b) - t, 0.0, 1.0, xtol=1e-16) if 0 < t < 1 else t
    return bernstein(y1, y2, b)


@pytest.mark.parametrize("name", sorted(CSS_PRESETS))
def test_css_presets_match_their_definition(name: str) -> None:
    m = motion_curve(name)
    expected = [css_reference(*CSS_PRESETS[name], t) for t in TIMES]
    np.testing.assert_allclose(m(TIMES), expected, rtol=0, atol=1e-12)


def test_css_control_points_are_the_standard_ones() -> None:
    assert CSS_PRESETS == {
        "ease": (0.25, 0.1, 0.25, 1.0),
        "ease-in": (0.42, 0.0, 1.0, 1.0),
        "ease-out": (0.0, 0.0, 0.58, 1.0),
        "ease-in-out": (0.42, 0.0, 0.58, 1.0),
    }


def test_ease_golden_value() -> None:
    # ease(0.5) by exact rational bisection of x(b) = 1/2 (70 halvings), then y(b).
    assert motion_curve("ease")(0.5) == pytest.approx(0.802403387584857, abs=2e-16)


@pytest.mark.parametrize(
    ("spec", "controls"),
    [
        ("cubic-bezier(0.25, 0, 0.75, 1)", (0.25, 0.0, 0.75, 1.0)),
        ("cubic-bezier(1,0,0,1)", (1.0, 0.0, 0.0, 1.0)),
        ("Cubic-Bezier( 0 , 1 , 1 , 0 )", (0.0, 1.0, 1.0, 0.0)),
        ("cubic-bezier(0.1, 0.9, 0.2, 1)", (0.1, 0.9, 0.2, 1.0)),
    ],
)
def test_cubic_bezier_matches_definition(spec: str, controls: tuple[float, ...]) -> None:
    m = motion_curve(spec)
    expected = [css_reference(*controls, t) for t in TIMES]
    np.testing.assert_allclose(m(TIMES), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("name", "formula"),
    [
        ("linear", lambda t: t),
        ("smoothstep", lambda t: 3 * t**2 - 2 * t**3),
        ("smootherstep", lambda t: 6 * t**5 - 15 * t**4 + 10 * t**3),
        ("sine-in", lambda t: 1 - np.cos(np.pi * t / 2)),
        ("sine-out", lambda t: np.sin(np.pi * t / 2)),
        ("sine-in-out", lambda t: (1 - np.cos(np.pi * t)) / 2),
    ],
)
def test_formula_curves_and_their_derivatives(name: str, formula) -> None:
    m = motion_curve(name)
    np.testing.assert_allclose(m(TIMES), formula(TIMES), rtol=0, atol=4e-15)
    inner = TIMES[1:-1]
    h = 1e-6
    numeric = (formula(inner + h) - formula(inner - h)) / (2 * h)
    np.testing.assert_allclose(m.derivative(inner), numeric, rtol=0, atol=1e-8)


@pytest.mark.parametrize("name", [*NAMED, "cubic-bezier(0, 0, 1, 1)", "cubic-bezier(1, 0, 0, 1)"])
def test_inverse_undoes_the_curve_and_ends_are_exact(name: str) -> None:
    m = motion_curve(name)
    d = np.linspace(0.0, 1.0, 101)
    np.testing.assert_allclose(m(m.inverse(d)), d, rtol=0, atol=1e-12)
    assert m(0.0) == 0.0 and m(1.0) == 1.0
    assert m.inverse(0.0) == 0.0 and m.inverse(1.0) == 1.0
    assert isinstance(m, MotionCurve) and m.name


def test_bezier_derivative_against_finite_difference_and_at_degenerate_ends() -> None:
    m = motion_curve("ease-in-out")
    t = np.linspace(0.05, 0.95, 19)
    h = 1e-6
    numeric = (m(t + h) - m(t - h)) / (2 * h)
    np.testing.assert_allclose(m.derivative(t), numeric, rtol=0, atol=1e-7)
    # ease-in ends with a zero-length handle (x2 = y2 = 1): the slope there is y''/x'' = 1 / 0.58.
    assert motion_curve("ease-in").derivative(1.0) == pytest.approx(1 / 0.58, rel=1e-12)
    # cubic-bezier(0, 0, 1, 1) is the identity although both handles have zero length.
    np.testing.assert_allclose(motion_curve("cubic-bezier(0, 0, 1, 1)").derivative(TIMES), 1.0, atol=1e-9)
    assert not np.isnan(motion_curve("cubic-bezier(0, 1, 1, 0)").derivative(TIMES)).any()


def test_shapes_follow_the_input() -> None:
    m = motion_curve("ease")
    assert np.ndim(m(0.3)) == 0
    assert m(np.zeros((2, 3))).shape == (2, 3)
    assert m.inverse(np.zeros((4,))).shape == (4,)
    assert m.derivative([0.1, 0.2]).shape == (2,)


unit = st.floats(0.0, 1.0)


@st.composite
def any_motion(draw) -> MotionCurve:
    kind = draw(st.sampled_from(["named", "bezier", "keys"]))
    if kind == "named":
        return motion_curve(draw(st.sampled_from(NAMED)))
    if kind == "bezier":
        x1, y1, x2, y2 = (draw(unit) for _ in range(4))
        return motion_curve(f"cubic-bezier({x1!r}, {y1!r}, {x2!r}, {y2!r})")
    times = sorted(set(draw(st.lists(st.floats(0.01, 0.99), min_size=0, max_size=5))))
    distances = sorted(draw(st.lists(unit, min_size=len(times), max_size=len(times))))
    return motion_curve("keys", points=[(0, 0), *zip(times, distances, strict=True), (1, 1)])


@settings(max_examples=60, deadline=None)
@given(any_motion())
def test_every_motion_curve_is_monotone_within_unit_square(m: MotionCurve) -> None:
    t = np.linspace(0.0, 1.0, 2001)
    d = m(t)
    # Monotone up to one rounding unit: a cubic piece rising by less than an ulp may wiggle by one.
    assert np.all(np.diff(d) >= -np.spacing(1.0))
    assert d[0] == 0.0 and d[-1] == 1.0
    assert np.all((d >= 0.0) & (d <= 1.0))
    assert np.all(m.derivative(t) >= 0.0)
    inverse = m.inverse(np.linspace(0.0, 1.0, 201))
    assert np.all(np.diff(inverse) >= -1e-12)
    assert not np.isnan(inverse).any()


def test_keyed_curve_passes_its_keys_without_overshoot() -> None:
    keys = np.array([(0, 0), (0.2, 0.5), (0.5, 0.55), (0.8, 0.9), (1, 1)])
    m = motion_curve("keys", points=keys)
    np.testing.assert_allclose(m(keys[:, 0]), keys[:, 1], rtol=0, atol=1e-15)
    for (t0, d0), (t1, d1) in itertools.pairwise(keys):
        inside = m(np.linspace(t0, t1, 101))
        assert inside.min() >= d0 - 1e-15 and inside.max() <= d1 + 1e-15


def test_hold_keeps_distance_and_inverse_returns_its_start() -> None:
    m = motion_curve("keys", points=[(0, 0), (0.3, 0.4), (0.6, 0.4), (1, 1)])
    held = m(np.linspace(0.3, 0.6, 31))
    assert np.all(held == held[0])
    assert held[0] == pytest.approx(0.4, abs=1e-15)
    assert m.derivative(0.45) == 0.0
    assert m.inverse(0.4) == 0.3
    assert m.inverse(0.2) < 0.3 < m.inverse(0.41)


def test_start_hold_inverse_is_zero() -> None:
    m = motion_curve("keys", points=[(0, 0), (0.25, 0), (1, 1)])
    assert m.inverse(0.0) == 0.0
    assert np.all(m(np.linspace(0, 0.25, 11)) == 0.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"name": "bounce"}, "unknown motion curve 'bounce'"),
        ({"name": 3}, "must be a string"),
        ({"name": "cubic-bezier(0.1, 0.2, 0.3)"}, "four numbers"),
        ({"name": "cubic-bezier(a, b, c, d)"}, "four numbers"),
        ({"name": "cubic-bezier(1.2, 0, 0.5, 1)"}, r"x1 must be a number in \[0, 1\], got 1.2"),
        ({"name": "cubic-bezier(0.2, -0.5, 0.5, 1)"}, r"y1 must be a number in \[0, 1\], got -0.5"),
        ({"name": "cubic-bezier(0.2, 0, 0.5, 1.5)"}, r"y2 must .* got 1.5"),
        ({"name": "keys"}, "needs points"),
        ({"name": "linear", "points": [(0, 0), (1, 1)]}, "takes no points"),
        ({"name": "keys", "points": [(0, 0), (0.5, 0.6), (0.7, 0.5), (1, 1)]}, "key 2 has distance 0.5 < 0.6"),
        ({"name": "keys", "points": [(0, 0), (0.5, 0.2), (0.4, 0.5), (1, 1)]}, "key 2 has time 0.4, not after"),
        ({"name": "keys", "points": [(0, 0), (0.5, 0.5), (0.5, 0.6), (1, 1)]}, "key 2 has time 0.5"),
        ({"name": "keys", "points": [(0, 0), (1.5, 0.5), (1, 1)]}, r"key 1 = \(1.5, 0.5\) lies outside"),
        ({"name": "keys", "points": [(0, 0), (0.5, np.nan), (1, 1)]}, "key 1"),
        ({"name": "keys", "points": [(0, 0.1), (1, 1)]}, r"from \(0, 0\) to \(1, 1\)"),
        ({"name": "keys", "points": [(0, 0)]}, "at least two pairs"),
        ({"name": "keys", "points": [(0, 0, 0), (1, 1, 1)]}, "at least two pairs"),
        ({"name": "keys", "points": "abc"}, "pairs"),
    ],
)
def test_bad_motion_curves_are_refused_with_the_offending_value(kwargs: dict, match: str) -> None:
    with pytest.raises(TimingError, match=match):
        motion_curve(**kwargs)


def test_times_outside_unit_interval_are_refused() -> None:
    m = motion_curve("smoothstep")
    with pytest.raises(TimingError, match=r"'smoothstep': t must lie in \[0, 1\], got 1.5"):
        m(np.array([0.2, 1.5]))
    with pytest.raises(TimingError, match="d must lie"):
        m.inverse(-0.1)
    with pytest.raises(TimingError, match="got nan"):
        m(np.nan)
    assert m(1.0 + 1e-14) == 1.0  # rounding is clipped, not refused
    assert issubclass(TimingError, ValueError)
