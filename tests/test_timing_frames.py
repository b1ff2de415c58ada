"""Frame parameters: constant speed along the path, eased speed, key times, holds, loops, bad input."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.integrate import quad

from flythrough.curves import make_curve
from flythrough.errors import TimingError
from flythrough.timing import ArcLength, frame_parameters, frame_times, motion_curve, parameters_at

POINTS = np.array([[0, 0, 0], [4, 0, 1], [5, 3, 0], [2, 6, -1], [-1, 4, 2], [-3, 1, 0]], dtype=float)


def quad_between(curve, u: np.ndarray) -> np.ndarray:
    """Arc length between consecutive parameters by QUADPACK on |c'(u)|, split at segment joints."""
    speed = lambda x: float(np.linalg.norm(curve.derivative(x, 1)))  # noqa: E731
    joints = np.arange(1, curve.segments) / curve.segments
    lengths = []
    for a, b in itertools.pairwise(u):
        cuts = np.r_[a, joints[(joints > a) & (joints < b)], b]
        lengths.append(sum(quad(speed, x, y, epsabs=0, epsrel=1e-13)[0] for x, y in itertools.pairwise(cuts)))
    return np.array(lengths)


@pytest.mark.parametrize(
    ("kind", "options"),
    [
        ("catmull-rom", {}),
        ("natural", {}),
        ("bspline", {"ends": "clamped"}),
        ("kochanek-bartels", {"tension": -0.5, "bias": 0.5}),
        ("piecewise-cubic", {}),
    ],
)
def test_frames_are_equally_spaced_along_the_curve(kind: str, options: dict) -> None:
    points = POINTS[:4] if kind == "piecewise-cubic" else POINTS  # it takes 3k + 1 points
    curve = make_curve(points, kind=kind, **options)
    steps = quad_between(curve, frame_parameters(curve, motion_curve("linear"), 61))
    assert np.ptp(steps) / steps.mean() <= 1e-6
    raw = quad_between(curve, np.linspace(0.0, 1.0, 61))
    assert np.ptp(raw) / raw.mean() > 0.1  # the raw parameter is far from even


def test_eased_frames_follow_the_motion_curve() -> None:
    curve = make_curve(POINTS, kind="catmull-rom")
    arc = ArcLength(curve)
    m = motion_curve("ease-in-out")
    u = frame_parameters(arc, m, 31)
    np.testing.assert_allclose(arc.s(u) / arc.length, m(np.linspace(0, 1, 31)), rtol=0, atol=1e-9)
    # string names work too, and give the same frames
    np.testing.assert_array_equal(frame_parameters(arc, "ease-in-out", 31), u)


def test_open_and_closed_frame_times() -> None:
    np.testing.assert_array_equal(frame_times(5, closed=False), [0, 0.25, 0.5, 0.75, 1])
    np.testing.assert_array_equal(frame_times(4, closed=True), [0, 0.25, 0.5, 0.75])
    np.testing.assert_array_equal(frame_times(1, closed=False), [0.0])
    assert frame_parameters(make_curve(POINTS, kind="natural"), "linear", 30)[[0, -1]].tolist() == [0.0, 1.0]


def test_closed_loop_has_no_seam_duplicate_and_even_steps_across_the_seam() -> None:
    curve = make_curve(POINTS, kind="catmull-rom", closed=True)
    u = frame_parameters(curve, "linear", 40)
    assert u[0] == 0.0 and u[-1] < 1.0
    steps = quad_between(curve, np.r_[u, 1.0])  # the last step returns to frame 0
    assert np.ptp(steps) / steps.mean() <= 1e-6
    # closed=False on the same curve spaces the frames as for an open path (last one on the seam)
    assert frame_parameters(curve, "linear", 40, closed=False)[-1] == 1.0


def test_key_times_pass_each_key_on_time() -> None:
    curve = make_curve(POINTS, kind="catmull-rom")
    key_times = [0.0, 1.0, 3.0, 3.5, 4.0, 6.0]  # seconds
    n = 61  # frames every 0.1 s over 6 s
    u = frame_parameters(curve, "linear", n, key_times=key_times)
    at_keys = np.round(np.array(key_times) / 0.1).astype(int)
    np.testing.assert_allclose(curve(u[at_keys]), POINTS, rtol=0, atol=1e-9)
    # linear: constant speed inside each interval, the speed of interval i being its length / duration
    arc = ArcLength(curve)
    steps = quad_between(curve, u)
    for i, (a, b) in enumerate(itertools.pairwise(at_keys)):
        inside = steps[a:b]
        assert np.ptp(inside) / inside.mean() <= 1e-6
        expected = (arc.key_lengths[i + 1] - arc.key_lengths[i]) / (key_times[i + 1] - key_times[i]) * 0.1
        assert inside.mean() == pytest.approx(expected, rel=1e-9)


def test_key_times_with_easing_stop_at_every_key() -> None:
    arc = ArcLength(make_curve(POINTS, kind="natural"))
    key_times = np.arange(len(POINTS), dtype=float) * 2.0
    t = key_times / key_times[-1]
    nudged = np.clip(t + 1e-4, 0, 1)
    moved = {
        name: arc.s(parameters_at(arc, name, nudged, key_times=key_times)) - arc.key_lengths
        for name in ("linear", "ease-in-out")
    }
    # 1e-4 of the shot after each key: eased moves quadratically less than linear, and never back
    assert np.all(moved["ease-in-out"][:-1] >= 0)
    assert np.all(moved["ease-in-out"][:-1] < 1e-3 * moved["linear"][:-1])


def test_closed_loop_key_times_include_the_return() -> None:
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    curve = make_curve(square, kind="catmull-rom", closed=True)
    times = [0.0, 1.0, 2.0, 3.0, 8.0]  # the return to key 0 takes five seconds
    u = parameters_at(curve, "linear", np.array(times) / 8.0, key_times=times)
    np.testing.assert_allclose(curve(u), np.vstack([square, square[:1]]), atol=1e-9)
    with pytest.raises(TimingError, match="5 for this curve"):
        frame_parameters(curve, "linear", 10, key_times=times[:4])


def test_position_hold_keeps_the_camera_still_while_u_moves_on() -> None:
    points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 2.0, 0.0]]
    curve = make_curve(points, kind="linear")
    key_times = [0.0, 1.0, 3.0, 4.0]
    u = frame_parameters(curve, "linear", 41, key_times=key_times)  # every 0.1 s
    held = curve(u[10:31])
    assert np.all(held == held[0])
    np.testing.assert_allclose(held[0], [1.0, 0.0, 0.0], atol=1e-12)
    assert np.all(np.diff(u[10:31]) > 0)  # channels sharing u still move during the hold
    assert np.all(np.diff(u) >= 0) and np.all(np.isfinite(u))


def test_motion_hold_keeps_the_camera_still() -> None:
    curve = make_curve(POINTS, kind="catmull-rom")
    m = motion_curve("keys", points=[(0, 0), (0.4, 0.5), (0.6, 0.5), (1, 1)])
    u = frame_parameters(curve, m, 51)  # frames 20..30 inside the hold
    positions = curve(u[20:31])
    assert np.all(positions == positions[0])
    assert ArcLength(curve).s(u[25]) == pytest.approx(ArcLength(curve).length / 2, rel=1e-9)


def test_parameters_at_keeps_the_shape() -> None:
    curve = make_curve(POINTS, kind="natural")
    assert np.ndim(parameters_at(curve, "linear", 0.5)) == 0
    assert parameters_at(curve, "linear", np.zeros((2, 3))).shape == (2, 3)
    assert parameters_at(curve, "linear", np.zeros((2, 3)), key_times=range(len(POINTS))).shape == (2, 3)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_frames": 0}, "n_frames must be a positive integer, got 0"),
        ({"n_frames": 2.5}, "got 2.5"),
        ({"n_frames": True}, "got True"),
        ({"key_times": [0, 1, 2]}, r"one time per key, 6 for this curve .* got shape \(3,\)"),
        ({"key_times": [0, 1, 2, 2, 4, 5]}, r"key_times\[3\] = 2 s must come after key_times\[2\] = 2 s"),
        ({"key_times": [0, 1, 3, 2, 4, 5]}, r"key_times\[3\] = 2 s must come after"),
        ({"key_times": [0, 1, np.inf, 3, 4, 5]}, r"key_times\[2\] must be a finite number"),
        ({"key_times": ["a"] * 6}, "key_times must be numbers"),
        ({"m": "wobble"}, "unknown motion curve 'wobble'"),
    ],
)
def test_bad_frame_arguments_are_refused(kwargs: dict, match: str) -> None:
    arguments = {"m": "linear", "n_frames": 10, **kwargs}
    with pytest.raises(TimingError, match=match):
        frame_parameters(make_curve(POINTS, kind="catmull-rom"), **arguments)


def test_key_times_need_an_interpolating_curve() -> None:
    curve = make_curve(POINTS, kind="bspline")
    with pytest.raises(TimingError, match=r"key_times need an interpolating curve.*'bspline'"):
        frame_parameters(curve, "linear", 10, key_times=range(len(POINTS)))
    with pytest.raises(TimingError, match=r"parameters_at: t must lie in \[0, 1\], got 2.0"):
        parameters_at(curve, "linear", [0.5, 2.0])
