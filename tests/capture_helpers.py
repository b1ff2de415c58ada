"""A synthetic capture written the way each tool writes it: an arc of noisy, jittered cameras around a point.

The arc: radius R about the vertical axis through CENTRE, at height CENTRE_y + RISE, from 0 to SWEEP radians,
walked at an uneven speed (the capture speeds up and slows down). Positions get Gaussian noise SIGMA, views a
random tilt of about JITTER degrees away from the centre, and the up a little roll. Matrices are built here
from first principles, quaternions by scipy, independent of flythrough's readers.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

R, RISE, SWEEP = 5.0, 1.0, math.radians(150.0)
CENTRE = np.array([0.0, 1.0, 0.0])
SIGMA, JITTER = 0.05, 1.0
WIDTH, HEIGHT, FOCAL = 640, 480, 500.0


def true_arc(angle: np.ndarray) -> np.ndarray:
    """Points (N, 3) of the noise-free arc at the given angles."""
    return CENTRE + np.column_stack([R * np.cos(angle), np.full_like(angle, RISE), R * np.sin(angle)])


def distance_to_arc(points: np.ndarray) -> np.ndarray:
    """Distance (N,) of points to the arc's circle (the fit stays within the arc's angles)."""
    offset = points - CENTRE
    radial = np.hypot(offset[:, 0], offset[:, 2])
    return np.hypot(radial - R, offset[:, 1] - RISE)


def capture(count: int = 300, seed: int = 7) -> np.ndarray:
    """Camera-to-world matrices (count, 4, 4), OpenGL axes, of the noisy capture."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, count)
    angle = SWEEP * (t + 0.12 * np.sin(2 * np.pi * t))  # uneven speed, still monotone
    position = true_arc(angle) + rng.normal(0.0, SIGMA, (count, 3))
    matrices = np.zeros((count, 4, 4))
    for i in range(count):
        forward = CENTRE - position[i]
        forward /= np.linalg.norm(forward)
        tilt = Rotation.from_rotvec(np.radians(JITTER) * rng.normal(size=3) / math.sqrt(3))
        forward = tilt.apply(forward)
        right = np.cross(forward, [0.0, 1.0, 0.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        matrices[i, :3, :3] = np.column_stack([right, up, -forward])
        matrices[i, :3, 3] = position[i]
        matrices[i, 3, 3] = 1.0
    return matrices


def fov_degrees() -> float:
    return math.degrees(2 * math.atan(HEIGHT / (2 * FOCAL)))


def write_camera_path(path: Path, matrices: np.ndarray, **extra: object) -> Path:
    """As nerfstudio's viewer writes camera_path.json (flattened row-major matrices, fov in degrees)."""
    cameras = [{"camera_to_world": m.reshape(16).tolist(), "fov": fov_degrees(), "aspect": WIDTH / HEIGHT}
               for m in matrices]
    data = {"camera_type": "perspective", "render_width": WIDTH, "render_height": HEIGHT, "fps": 30.0,
            "seconds": len(matrices) / 30.0, "is_cycle": False, "smoothness_value": 0.0, "camera_path": cameras,
            **extra}
    path.write_text(json.dumps(data))
    return path


def write_transforms(path: Path, matrices: np.ndarray) -> Path:
    """As ns-process-data writes transforms.json (OPENCV intrinsics, per-frame transform_matrix as 4x4)."""
    frames = [{"file_path": f"images/frame_{i:05d}.png", "transform_matrix": m.tolist()}
              for i, m in enumerate(matrices)]
    data = {"camera_model": "OPENCV", "fl_x": FOCAL, "fl_y": FOCAL, "cx": WIDTH / 2, "cy": HEIGHT / 2,
            "w": WIDTH, "h": HEIGHT, "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0, "frames": frames}
    path.write_text(json.dumps(data, indent=2))
    return path


def write_colmap(folder: Path, matrices: np.ndarray, *, shuffle: bool = True) -> Path:
    """images.txt and cameras.txt: world-to-camera quaternions (OpenCV axes), image ids not in capture order."""
    folder.mkdir(parents=True, exist_ok=True)
    lines = ["# Image list with two lines of data per image:", "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, "
             "CAMERA_ID, NAME", "#   POINTS2D[] as (X, Y, POINT3D_ID)"]
    order = np.random.default_rng(1).permutation(len(matrices)) if shuffle else np.arange(len(matrices))
    for image_id, i in enumerate(order, start=1):
        opencv = matrices[i, :3, :3] @ np.diag([1.0, -1.0, -1.0])
        world_to_camera = opencv.T
        x, y, z, w = Rotation.from_matrix(world_to_camera).as_quat()
        t = -world_to_camera @ matrices[i, :3, 3]
        values = " ".join(repr(float(v)) for v in (w, x, y, z, *t))
        lines += [f"{image_id} {values} 1 frame_{i:05d}.png", "" if i % 2 else "100.5 200.25 -1"]
    (folder / "images.txt").write_text("\n".join(lines) + "\n")
    (folder / "cameras.txt").write_text(
        f"# Camera list\n1 PINHOLE {WIDTH} {HEIGHT} {FOCAL!r} {FOCAL!r} {WIDTH / 2} {HEIGHT / 2}\n")
    return folder / "images.txt"
