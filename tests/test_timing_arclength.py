"""Arc length: lengths against closed forms and scipy.quad, the inverse to 1e-9 L, zero speed, bad input."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from flythrough.curves import make_curve
from flythrough.errors import TimingError
from flythrough.timing import ArcLength

RNG = np.random.default_rng(7)
POINTS = RNG.normal(size=(7, 3)) * [3.0, 2.0, 1.0]


def quad_length(curve, u0: float = 0.0, u1: float = 1.0) -> float:
    """Independent arc length: adaptive QUADPACK on |c'(u)| from the curve's own derivative, per segment."""
    speed = lambda u: float(np.linalg.norm(curve.derivative(u, 1)))  # noqa: E731
    cuts = np.unique(np.clip(np.r_[u0, np.arange(1, curve.segments) / curve.segments, u1], u0, u1))
    return sum(quad(speed, a, b, epsabs=0.0, epsrel=1e-13, limit=400)[0] for a, b in itertools.pairwise(cuts))


CURVES = {
    "linear": make_curve(POINTS, kind="linear"),
    "catmull-rom": make_curve(POINTS, kind="catmull-rom"),
    "catmull-rom closed": make_curve(POINTS, kind="catmull-rom", closed=True),
    "natural": make_curve(POINTS, kind="natural"),
    "bspline clamped": make_curve(POINTS, kind="bspline", ends="clamped"),
    "bezier": make_curve(POINTS, kind="bezier"),
    "kochanek-bartels": make_curve(POINTS, kind="kochanek-bartels", tension=0.3, bias=-0.4, continuity=0.5),
    "polynomial": make_curve(POINTS[:5], kind="polynomial"),
}


@pytest.mark.parametrize("name", sorted(CURVES))
def test_length_and_s_match_quad(name: str) -> None:
    curve = CURVES[name]
    arc = ArcLength(curve)
    assert arc.length == pytest.approx(quad_length(curve), rel=1e-11)
    for u in (0.013, 0.37, 0.5, 0.81234):
        assert arc.s(u) == pytest.approx(quad_length(curve, 0.0, u), rel=1e-11, abs=1e-13)


@pytest.mark.parametrize("name", sorted(CURVES))
def test_inverse_hits_the_distance_to_1e_9_of_the_length(name: str) -> None:
    curve = CURVES[name]
    arc = ArcLength(curve)
    s = np.linspace(0.0, arc.length, 2001)
    u = arc.u(s)
    assert np.all(np.diff(u) >= 0.0)
    assert np.max(np.abs(arc.s(u) - s)) <= 1e-9 * arc.length
    # and against the independent integral at a few of them
    for k in (1, 400, 999, 1600, 1999):
        assert abs(quad_length(curve, 0.0, float(u[k])) - s[k]) <= 1e-9 * arc.length


def test_ends_are_exact() -> None:
    arc = ArcLength(CURVES["catmull-rom"])
    assert arc.s(0.0) == 0.0 and arc.s(1.0) == arc.length
    assert arc.u(0.0) == 0.0 and arc.u(arc.length) == 1.0
    u, s = arc.table
    assert u[0] == 0.0 and u[-1] == 1.0 and s[0] == 0.0 and s[-1] == arc.length
    assert np.all(np.diff(u) > 0) and np.all(np.diff(s) >= 0)


def test_straight_lines() -> None:
    points = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [3.0, 4.0, 12.0], [0.0, 0.0, 0.0]])
    arc = ArcLength(make_curve(points, kind="linear"))
    assert arc.length == pytest.approx(5.0 + 12.0 + 13.0, rel=1e-15)
    np.testing.assert_allclose(arc.key_lengths, [0.0, 5.0, 17.0, 30.0], rtol=1e-15)
    # Catmull-Rom through equally spaced collinear points runs along the line at its chord length.
    line = np.linspace([0.0, 0.0, 0.0], [2.0, -1.0, 2.0], 6)
    assert ArcLength(make_curve(line, kind="catmull-rom")).length == pytest.approx(3.0, rel=1e-13)
    # A straight line at constant speed: s(u) is exactly linear, u(s) too.
    segment = ArcLength(make_curve([[0.0, 0.0], [2.0, 0.0]], kind="linear"))
    np.testing.assert_allclose(segment.u([0.5, 1.0, 1.5]), [0.25, 0.5, 0.75], rtol=0, atol=1e-15)


def test_bezier_quarter_circle_within_its_known_radial_error() -> None:
    # The classic four-point Bézier quarter circle (k = 4/3 (sqrt 2 - 1)) stays between radius 1 and
    # 1 + 2.7e-4, so its length lies between pi/2 and pi/2 (1 + 2.7e-4); quad pins it tighter.
    k = 4.0 / 3.0 * (np.sqrt(2.0) - 1.0)
    curve = make_curve([[1.0, 0.0], [1.0, k], [k, 1.0], [0.0, 1.0]], kind="bezier")
    length = ArcLength(curve).length
    assert np.pi / 2 < length < np.pi / 2 * (1 + 2.73e-4)
    assert length == pytest.approx(quad_length(curve), rel=1e-12)


def test_helix_by_natural_spline_converges_to_its_true_length() -> None:
    pitch, turns = 0.3, 2.0
    true = 2 * np.pi * turns * np.hypot(1.0, pitch)
    errors = []
    for n in (9, 17, 33, 65, 129):
        theta = np.linspace(0.0, 2 * np.pi * turns, n)
        helix = np.column_stack([np.cos(theta), np.sin(theta), pitch * theta])
        errors.append(abs(ArcLength(make_curve(helix, kind="natural")).length - true) / true)
    # Uniform knots and natural ends: third order, each halving of the spacing gains a factor near 8.
    assert all(later < earlier / 6 for earlier, later in itertools.pairwise(errors))
    assert errors[-1] < 3e-6


def test_zero_speed_ends_of_a_clamped_bspline() -> None:
    curve = make_curve([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 1.0]], kind="bspline",
                       ends="clamped")
    arc = ArcLength(curve)
    assert arc.speed(0.0) == pytest.approx(0.0, abs=1e-14) and arc.speed(1.0) == pytest.approx(0.0, abs=1e-14)
    s = np.r_[0.0, np.geomspace(1e-14, 1e-3, 12) * arc.length, arc.length * (1 - np.geomspace(1e-3, 1e-14, 12)),
              arc.length]
    u = arc.u(s)
    assert np.all(np.isfinite(u)) and np.all(np.diff(u) >= 0)
    assert np.max(np.abs(arc.s(u) - s)) <= 1e-9 * arc.length
    assert arc.length == pytest.approx(quad_length(curve), rel=1e-11)


def test_repeated_keys_give_a_zero_length_segment_without_nan() -> None:
    points = [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0]]
    arc = ArcLength(make_curve(points, kind="linear"))
    assert arc.length == pytest.approx(2.0)
    np.testing.assert_allclose(arc.key_lengths, [0.0, 1.0, 1.0, 2.0], rtol=0, atol=1e-15)
    u = arc.u(np.linspace(0.0, 2.0, 101))
    assert np.all(np.isfinite(u))
    assert arc.u(1.0) == pytest.approx(1.0 / 3.0)  # the smallest u at that distance: the start of the hold
    assert arc.u(1.0 + 1e-9) > 2.0 / 3.0


def test_cusp_from_a_coincident_bezier_handle() -> None:
    # Control points 1 and 2 on top of each other and collinear with the ends: speed 0 inside the segment.
    curve = make_curve([[0.0, 0.0], [1.0, 1.0], [1.0, 1.0], [0.0, 2.0]], kind="bezier")
    arc = ArcLength(curve)
    u = arc.u(np.linspace(0.0, arc.length, 1001))
    assert np.all(np.isfinite(u)) and np.all(np.diff(u) >= 0)
    assert np.max(np.abs(arc.s(u) - np.linspace(0.0, arc.length, 1001))) <= 1e-9 * arc.length
    assert arc.length == pytest.approx(quad_length(curve), rel=1e-10)


def test_a_curve_of_one_repeated_point_has_length_zero() -> None:
    arc = ArcLength(make_curve([[1.0, 2.0, 3.0]] * 4, kind="catmull-rom"))
    assert arc.length == 0.0
    assert arc.u(0.0) == 0.0 and np.all(arc.u(np.zeros(3)) == 0.0)
    assert arc.s(0.7) == 0.0


@settings(max_examples=25, deadline=None)
@given(
    st.lists(st.tuples(*[st.floats(-10, 10)] * 3), min_size=4, max_size=9),
    st.sampled_from(["catmull-rom", "natural", "linear", "bspline"]),
)
def test_inverse_is_monotone_and_exact_for_random_curves(points, kind: str) -> None:
    arc = ArcLength(make_curve(np.array(points), kind=kind))
    s = np.linspace(0.0, arc.length, 301)
    u = arc.u(s)
    assert np.all(np.isfinite(u)) and np.all(np.diff(u) >= 0.0)
    assert np.max(np.abs(arc.s(u) - s)) <= 1e-9 * max(arc.length, 1e-300)


def test_shapes_follow_the_input() -> None:
    arc = ArcLength(CURVES["natural"])
    assert np.ndim(arc.s(0.5)) == 0 and np.ndim(arc.u(1.0)) == 0
    assert arc.s(np.zeros((2, 3))).shape == (2, 3)
    assert arc.u(np.zeros((4, 1))).shape == (4, 1)
    assert arc.speed([0.1, 0.2]).shape == (2,)
    assert ArcLength(CURVES["bezier"]).key_lengths is None


def test_bad_arguments_are_refused() -> None:
    arc = ArcLength(CURVES["linear"])
    with pytest.raises(TimingError, match=r"s must lie in \[0, .*got -1.0"):
        arc.u(-1.0)
    with pytest.raises(TimingError, match="s must lie"):
        arc.u(arc.length * 1.01)
    with pytest.raises(TimingError, match=r"u must lie in \[0, 1\], got 1.5"):
        arc.s([0.5, 1.5])
    with pytest.raises(TimingError, match="got nan"):
        arc.s(np.nan)
    with pytest.raises(TimingError, match="ArcLength needs a flythrough curve"):
        ArcLength([[0, 0], [1, 1]])
    with pytest.raises(TimingError, match="rtol"):
        ArcLength(CURVES["linear"], rtol=0.5)
    assert arc.u(arc.length * (1 + 1e-13)) == 1.0  # rounding is clipped, not refused
