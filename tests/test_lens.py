"""The lens's closed forms: where a direction lands in an equirectangular, fisheye or distorted perspective
frame (against the formulas and OpenCV's own projectPoints), their inverses, the cube faces, orthographic and
per-view thin-lens projection matrices, and the [camera] fields that choose them."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from factory import shot

from flythrough.animation.camera import ortho_heights, shot_poses
from flythrough.animation.exposure import shot_exposure
from flythrough.animation.lens import (
    CUBE_FACES,
    Lens,
    brown_conrady,
    equivalent_fov,
    fisheye_theta,
    fisheye_theta_d,
    lens_of,
    orthographic_projections,
    project,
    projections,
    rays,
    undistort,
)
from flythrough.errors import SpecError

W, H = 640, 320
RNG = np.random.default_rng(27)


def _direction(longitude: np.ndarray, latitude: np.ndarray) -> np.ndarray:
    """Camera-space unit directions (OpenGL: -z forward, +y up) at longitude (right of forward) and latitude."""
    lon, lat = np.radians(longitude), np.radians(latitude)
    return np.stack([np.cos(lat) * np.sin(lon), np.sin(lat), -np.cos(lat) * np.cos(lon)], axis=-1)


def _opencv(directions: np.ndarray) -> np.ndarray:
    """OpenGL camera coordinates -> OpenCV's (x right, y down, z forward)."""
    return directions * np.array([1.0, -1.0, -1.0])


def _camera_matrix(focal: float, width: int, height: int) -> np.ndarray:
    """OpenCV's K for our principal point (w/2, h/2 from the corner): OpenCV puts pixel centres on integers."""
    return np.array([[focal, 0.0, width / 2 - 0.5], [0.0, focal, height / 2 - 0.5], [0.0, 0.0, 1.0]])


# --- equirectangular ------------------------------------------------------------------------------------


def test_a_direction_lands_at_its_longitude_and_latitude_pixel():
    lens = Lens("equirectangular")
    longitude, latitude = RNG.uniform(-179, 179, 500), RNG.uniform(-89, 89, 500)
    uv, valid = project(lens, _direction(longitude, latitude), width=W, height=H)
    expected = np.column_stack([W * (longitude / 360 + 0.5), H * (0.5 - latitude / 180)])
    assert valid.all()
    np.testing.assert_allclose(uv, expected, atol=1e-9)  # the closed form itself: far inside 0.5 px
    forward, up, right = _direction(0, 0), _direction(0, 90), _direction(90, 0)
    assert project(lens, forward, width=W, height=H)[0] == pytest.approx([W / 2, H / 2])  # forward at the centre
    assert project(lens, up, width=W, height=H)[0][1] == pytest.approx(0.0)  # up along the top
    assert project(lens, right, width=W, height=H)[0] == pytest.approx([0.75 * W, H / 2])


def test_equirectangular_rays_invert_the_projection():
    lens = Lens("equirectangular")
    uv = RNG.uniform([0, 0], [W, H], (400, 2))
    directions, valid = rays(lens, uv, width=W, height=H)
    assert valid.all() and np.allclose(np.linalg.norm(directions, axis=1), 1.0)
    np.testing.assert_allclose(project(lens, directions, width=W, height=H)[0], uv, atol=1e-9)


# --- fisheye --------------------------------------------------------------------------------------------


def test_a_fisheye_pixel_is_f_theta_from_the_centre():
    lens = Lens("fisheye", fisheye_fov=200.0)
    side = 400
    focal = (side / 2) / math.radians(100.0)  # the 200-degree circle fills the frame's height
    theta, azimuth = RNG.uniform(0, 99.9, 300), RNG.uniform(-180, 180, 300)
    t, a = np.radians(theta), np.radians(azimuth)
    directions = np.stack([np.sin(t) * np.cos(a), np.sin(t) * np.sin(a), -np.cos(t)], axis=1)
    uv, valid = project(lens, directions, width=side, height=side)
    assert valid.all()
    offset = uv - side / 2
    np.testing.assert_allclose(np.hypot(*offset.T), focal * t, atol=1e-9)  # r = f theta
    np.testing.assert_allclose(np.arctan2(-offset[:, 1], offset[:, 0]), a, atol=1e-9)  # its azimuth (y up)
    beyond = np.stack([np.sin(np.radians(105)), 0.0, -np.cos(np.radians(105))])
    assert not project(lens, beyond, width=side, height=side)[1]  # outside the 200-degree circle


@pytest.mark.parametrize("coefficients", [None, (0.05, -0.01, 0.002, -0.0004), (-0.02, 0.003, 0.0, 0.0)])
def test_the_fisheye_matches_opencv_fisheye_project_points(coefficients):
    lens = Lens("fisheye", distortion=coefficients, fisheye_fov=170.0)
    focal = (H / 2) / math.radians(85.0)
    theta, azimuth = np.radians(RNG.uniform(0, 85, 300)), np.radians(RNG.uniform(-180, 180, 300))
    directions = np.stack([np.sin(theta) * np.cos(azimuth), np.sin(theta) * np.sin(azimuth), -np.cos(theta)], axis=1)
    ours, valid = project(lens, directions, width=W, height=H)
    theirs, _ = cv2.fisheye.projectPoints(_opencv(directions)[None], np.zeros(3), np.zeros(3),
                                          _camera_matrix(focal, W, H), np.array(coefficients or (0, 0, 0, 0), float))
    assert valid.all()
    assert np.abs(ours - (theirs[0] + 0.5)).max() < 0.1  # to 0.1 px (in fact 1e-9)
    back, seen = rays(lens, ours, width=W, height=H)
    assert seen.all()
    np.testing.assert_allclose(back, directions, atol=1e-9)


def test_fisheye_distortion_inverts_by_newton():
    coefficients = (0.08, -0.02, 0.004, -0.0003)
    theta = np.linspace(0.0, math.radians(110), 200)
    back, valid = fisheye_theta(fisheye_theta_d(theta, coefficients), coefficients)
    assert valid.all()
    np.testing.assert_allclose(back, theta, atol=1e-12)


# --- perspective with distortion ------------------------------------------------------------------------


@pytest.mark.parametrize("coefficients", [(-0.12, 0.02, 0.001, -0.002), (0.08, 0.01, 0.0, 0.003)])
def test_the_distorted_perspective_matches_opencv_project_points(coefficients):
    fov = 60.0
    lens = Lens("perspective", distortion=coefficients)
    focal = (H / 2) / math.tan(math.radians(fov / 2))
    points = np.column_stack([RNG.uniform(-1.6, 1.6, 400), RNG.uniform(-0.8, 0.8, 400), np.full(400, -2.0)])
    ours, valid = project(lens, points, width=W, height=H, fov=fov)
    theirs, _ = cv2.projectPoints(_opencv(points), np.zeros(3), np.zeros(3), _camera_matrix(focal, W, H),
                                  np.array(coefficients, float))
    assert valid.all()
    assert np.abs(ours - (theirs[:, 0] + 0.5)).max() < 0.1
    back, seen = rays(lens, ours, width=W, height=H, fov=fov)
    assert seen.all()
    np.testing.assert_allclose(back, points / np.linalg.norm(points, axis=1, keepdims=True), atol=1e-9)


def test_a_straight_line_stays_straight_without_distortion_and_bends_by_the_model_with_it():
    fov, coefficients = 70.0, (-0.15, 0.02, 0.0, 0.0)
    line = np.column_stack([np.linspace(-2.5, 2.5, 101), np.full(101, 0.9), np.full(101, -2.0)])
    straight, _ = project(Lens(), line, width=W, height=H, fov=fov)
    bent, _ = project(Lens(distortion=coefficients), line, width=W, height=H, fov=fov)
    assert np.ptp(straight[:, 1]) < 1e-9  # one row: a straight line
    focal = (H / 2) / math.tan(math.radians(fov / 2))
    tangent = (straight - [W / 2, H / 2]) / focal
    np.testing.assert_allclose(bent, [W / 2, H / 2] + focal * brown_conrady(tangent, coefficients), atol=1e-9)
    assert np.ptp(bent[:, 1]) > 10  # barrel distortion bows it towards the centre at its ends


def test_undistort_reports_where_the_model_folds():
    coefficients = (-0.6, 0.0, 0.0, 0.0)  # r (1 - 0.6 r^2) turns back at r = 0.745, at a radius of 0.497
    inside = np.array([[0.3, 0.1]])
    found, valid = undistort(np.vstack([brown_conrady(inside, coefficients), [[0.6, 0.0]]]), coefficients)
    assert valid.tolist() == [True, False]  # no undistorted point reaches a distorted radius of 0.6
    np.testing.assert_allclose(found[0], inside[0], atol=1e-12)


# --- cube faces and projection matrices -----------------------------------------------------------------


def test_the_cube_faces_are_rotations_looking_along_the_six_axes():
    for rotation in CUBE_FACES:
        np.testing.assert_allclose(rotation.T @ rotation, np.eye(3))
        assert np.linalg.det(rotation) == pytest.approx(1.0)
    views = -CUBE_FACES[:, :, 2]
    assert sorted(map(tuple, views.round().astype(int))) == sorted(
        [(0, 0, -1), (1, 0, 0), (0, 0, 1), (-1, 0, 0), (0, 1, 0), (0, -1, 0)])


def test_an_orthographic_frame_spans_ortho_height_whatever_the_depth():
    height_units = 4.0
    matrix = orthographic_projections(np.array([height_units]), width=W, height=H, near=0.5, far=50.0)[0]
    for depth in (1.0, 10.0, 40.0):
        corner = matrix @ [height_units * W / H / 2, height_units / 2, -depth, 1.0]
        assert corner[:2] / corner[3] == pytest.approx([1.0, 1.0])  # the frame's corner at every depth
    near = matrix @ [0, 0, -0.5, 1]
    far = matrix @ [0, 0, -50.0, 1]
    assert near[2] / near[3] == pytest.approx(-1.0) and far[2] / far[3] == pytest.approx(1.0)
    shifted = orthographic_projections(np.array([height_units]), width=W, height=H, near=0.5, far=50.0,
                                       jitter=np.array([[0.5, 0.25]]))[0]
    point = np.array([0.3, 0.2, -5.0, 1.0])
    moved = (shifted @ point - matrix @ point)[:2] * [W / 2, -H / 2]  # NDC -> pixels (right, down)
    assert moved == pytest.approx([-0.5, -0.25])  # the scene moves left/up: the pixel samples it right/down


def test_a_views_own_focus_plane_stays_put_for_an_offset_along_its_axis():
    fov, focus = 90.0, 3.0
    offset = np.array([[0.02, -0.01, 0.015]])
    plain = projections(np.array([fov]), width=100, height=100, near=0.1, far=50.0)[0]
    moved = projections(np.array([fov]), width=100, height=100, near=0.1, far=50.0, lens=offset,
                        focus=np.array([focus]))[0]
    for x, y in [(0.4, 0.2), (-1.1, 0.7), (2.0, -2.5)]:
        point = np.array([x, y, -focus])
        a = plain @ [*point, 1.0]
        b = moved @ [*(point - offset[0]), 1.0]  # seen from the moved camera
        assert b[:2] / b[3] == pytest.approx(a[:2] / a[3], abs=1e-12)


def test_a_fisheye_takes_the_focal_length_of_its_equidistant_lens_for_an_f_stop():
    lens = Lens("fisheye", fisheye_fov=180.0)
    fov = equivalent_fov(lens, np.array([50.0]))
    # the pinhole of the same focal length: (h/2) / tan(fov/2) = (h/2) / (pi/2)
    assert math.tan(math.radians(fov[0]) / 2) == pytest.approx(math.pi / 2)


# --- the [camera] fields ---------------------------------------------------------------------------------


def _camera(**fields):
    return shot(camera=fields)


def test_the_camera_fields_make_the_lens():
    assert lens_of(_camera().camera).pinhole
    fisheye = lens_of(_camera(projection="fisheye", fisheye_fov=200, distortion=[0.1, 0, 0, 0]).camera)
    assert (fisheye.projection, fisheye.fisheye_fov, fisheye.distortion) == ("fisheye", 200.0, (0.1, 0.0, 0.0, 0.0))
    pano = shot(camera={"projection": "equirectangular", "stereo": "top-bottom"},
                output={"duration": 4.0, "width": 640, "height": 640})
    assert lens_of(pano.camera) == Lens("equirectangular", stereo="top-bottom", ipd=0.064)


@pytest.mark.parametrize(("fields", "output", "message"), [
    ({"projection": "equirectangular", "fov": 60}, None, "camera.fov: applies to perspective cameras"),
    ({"projection": "fisheye", "ortho_height": 3}, None, "ortho_height: only applies with projection = 'orthographic'"),
    ({"projection": "orthographic"}, None, "an orthographic camera needs the height"),
    ({"projection": "perspective", "stereo": "top-bottom"}, None, "stereo: only applies with projection"),
    ({"projection": "equirectangular"}, {"width": 640, "height": 360}, "an equirectangular frame is 2:1"),
    ({"projection": "equirectangular", "stereo": "top-bottom"}, {"width": 640, "height": 320},
     "an equirectangular frame is 1:1"),
    ({"projection": "equirectangular", "aperture": 0.02}, None, "depth of field needs a perspective or fisheye"),
    ({"projection": "orthographic", "ortho_height": 3, "distortion": [0.1, 0, 0, 0]}, None,
     "distortion: only applies to perspective"),
    ({"fisheye_fov": 230, "projection": "fisheye"}, None, "fisheye_fov"),
    ({"distortion": [0.1, 0.2]}, None, "expected 4 finite numbers"),
    ({"ipd": 0.06}, None, "ipd: only applies with stereo"),
])
def test_projection_fields_that_do_not_fit_are_refused(fields, output, message):
    with pytest.raises(SpecError, match=message):
        shot(camera=fields, output={"duration": 4.0, **(output or {"width": 640, "height": 320})})


def test_ortho_height_is_keyed_like_fov():
    path = {"position": {"keys": [[0, 1.6, 8], [4, 1.6, 4], [6, 2.5, -2], [2, 3, -6]]}, "target": [0, 1, 0],
            "ortho_height": {"kind": "linear", "keys": [2.0, 4.0, 6.0, 8.0]}}
    keyed = shot(path, camera={"projection": "orthographic"})
    heights = ortho_heights(keyed, shot_poses(keyed).time)
    assert heights[0] == pytest.approx(2.0) and heights[-1] == pytest.approx(8.0)
    assert np.all(np.diff(heights) > 0)
    exposure = shot_exposure(keyed)
    np.testing.assert_allclose(exposure.ortho_height[:, 0], heights)
    with pytest.raises(SpecError, match=r"path\.ortho_height: only applies"):
        shot({**path}, camera={"projection": "perspective"})
    with pytest.raises(SpecError, match="positive height"):
        shot({**path, "ortho_height": {"keys": [2.0, -1.0, 6.0, 8.0]}}, camera={"projection": "orthographic"})


def test_a_panoramas_poses_carry_the_cube_faces_fov():
    pano = shot(camera={"projection": "equirectangular"}, output={"duration": 4.0, "width": 640, "height": 320})
    assert np.all(shot_poses(pano).fov == 90.0)
