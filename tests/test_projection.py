"""Resampled projections (flythrough.render.projection): the plan's map measured against the closed forms,
without OpenGL (the rendered checks: tests/test_projection_render.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flythrough.animation.lens import Lens, face_size, focal_length, rays
from flythrough.errors import InputError
from flythrough.render.projection import MARGIN, plan

FACE_LENSES = [Lens("equirectangular"), Lens("fisheye", fisheye_fov=200.0),
               Lens("fisheye", fisheye_fov=150.0, distortion=(0.05, -0.01, 0.001, 0.0))]


def _field(directions: np.ndarray) -> np.ndarray:
    """A smooth colour over the sphere, (..., 3) in [0, 1] (what an ideal panorama of a sky would hold)."""
    d = np.asarray(directions)
    return np.stack([0.5 + 0.4 * d[..., 0], 0.5 + 0.3 * d[..., 1] * d[..., 2], 0.5 + 0.4 * np.sin(3 * d[..., 2])],
                    axis=-1)


def _views_of(field_plan) -> np.ndarray:
    """Each view's pixels filled with the field at the direction of the pixel's centre: (V * h * w, 3)."""
    w, h = field_plan.size
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    tangent = math.tan(math.radians(field_plan.fov) / 2)
    local = np.stack([(2 * u / w - 1) * tangent * field_plan.aspect, (1 - 2 * v / h) * tangent, -np.ones_like(u)],
                     axis=-1)
    local /= np.linalg.norm(local, axis=-1, keepdims=True)
    return np.concatenate([_field(local @ rotation.T).reshape(-1, 3) for rotation in field_plan.rotations])


def _pixel_directions(lens: Lens, width: int, height: int, fov: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    return rays(lens, np.stack([u, v], axis=-1), width=width, height=height, fov=fov)


# --- the plan, without OpenGL ---------------------------------------------------------------------------


@pytest.mark.parametrize("lens", FACE_LENSES, ids=["equirectangular", "fisheye-200", "fisheye-distorted"])
def test_every_pixel_is_a_convex_blend_of_the_views_and_reproduces_a_smooth_sky(lens):
    width, height = (256, 128) if lens.projection == "equirectangular" else (160, 160)
    made = plan(lens, width, height)
    directions, seen = _pixel_directions(lens, width, height)
    sums = np.asarray(made.weights.sum(axis=1)).ravel().reshape(height, width)
    # each pixel's weight is the share of its 2 x 2 points inside the image: 1 inside, a coverage at a
    # fisheye's circle (its rim anti-aliased), 0 beyond it
    offsets = np.array([0.25, 0.75])
    share = np.zeros((height, width))
    for dx in offsets:
        for dy in offsets:
            u, v = np.meshgrid(np.arange(width) + dx, np.arange(height) + dy)
            share += rays(lens, np.stack([u, v], axis=-1), width=width, height=height)[1] / 4.0
    np.testing.assert_allclose(sums, share, atol=1e-6)
    assert np.all(sums[seen] > 0) and np.all(sums[share == 1] == pytest.approx(1.0))
    assert made.weights.data.min() >= 0
    frame = (made.weights @ _views_of(made).astype(np.float32)).reshape(height, width, 3)
    error = np.abs(frame - _field(directions))[share == 1]  # the rim's pixels are blended with black
    assert error.max() < 0.01, error.max()  # bilinear of a smooth field, filtered over each pixel's area


def test_a_fisheye_renders_only_the_faces_it_sees():
    # the back face's nearest point (a cube corner) is acos(-1/sqrt 3) = 125.3 degrees off axis: beyond even a
    # 220-degree fisheye's 110; the side faces start at 45 degrees off axis
    assert plan(Lens("fisheye", fisheye_fov=80.0), 120, 120).views == 1
    assert plan(Lens("fisheye", fisheye_fov=170.0), 120, 120).views == 5
    assert plan(Lens("fisheye", fisheye_fov=220.0), 120, 120).views == 5
    assert plan(Lens("equirectangular"), 240, 120).views == 6
    assert plan(Lens("equirectangular", stereo="top-bottom", ipd=0.064), 240, 240).views == 12


def test_the_faces_are_as_fine_as_the_frame():
    assert face_size(Lens("equirectangular"), 3840, 1920) == math.ceil(3840 / math.pi)  # 1223
    lens = Lens("fisheye", fisheye_fov=180.0)
    assert face_size(lens, 1000, 1000) == math.ceil(2 * focal_length(lens, 1000))
    made = plan(Lens("equirectangular"), 240, 120)
    n = face_size(Lens("equirectangular"), 240, 120)
    assert made.size == (n + 2 * MARGIN,) * 2
    assert math.tan(math.radians(made.fov) / 2) == pytest.approx((n + 2 * MARGIN) / n)  # 90 degrees + margin


def test_a_seam_of_the_map_is_no_rougher_than_its_neighbours():
    """Across every cube edge of an equirectangular frame of the smooth sky, neighbouring pixels differ no more
    than one column further on: no seam."""
    width, height = 512, 256
    lens = Lens("equirectangular")
    made = plan(lens, width, height)
    frame = (made.weights @ _views_of(made).astype(np.float32)).reshape(height, width, 3)
    face = (made.nearest // (made.size[0] * made.size[1])).reshape(height, width)
    step = np.abs(np.diff(frame, axis=1)).max(axis=-1)  # (h, w - 1): between column j and j + 1
    seam = face[:, 1:] != face[:, :-1]
    assert seam.sum() > 4 * height // 3  # the four vertical edges at +-45 and +-135 degrees, and the caps'
    rows, cols = np.nonzero(seam[:, 1:-1])
    cols = cols + 1
    neighbour = np.maximum(step[rows, cols - 1], step[rows, cols + 1])
    assert np.all(step[rows, cols] <= neighbour + 2e-4), (step[rows, cols] - neighbour).max()


def test_a_distorted_perspective_samples_one_oversized_view():
    fov, coefficients = 60.0, (-0.1, 0.01, 0.0, 0.0)
    lens = Lens(distortion=coefficients)
    made = plan(lens, 160, 90, fov)
    assert made.views == 1
    w, h = made.size
    assert w > 160 and h > 90  # barrel distortion pulls in more than the undistorted frame holds
    directions, seen = _pixel_directions(lens, 160, 90, fov)
    assert seen.all()
    frame = (made.weights @ _views_of(made).astype(np.float32)).reshape(90, 160, 3)
    assert np.abs(frame - _field(directions)).max() < 0.01


def test_a_distortion_that_folds_inside_the_frame_is_refused():
    with pytest.raises(InputError, match="folds back inside the frame"):
        plan(Lens(distortion=(-0.5, 0.0, 0.0, 0.0)), 160, 90, 90.0)
