"""Open3D's ``PinholeCameraTrajectory`` JSON (``o3d.io.read_pinhole_camera_trajectory``), one entry per frame.

``extrinsic`` is world-to-camera in Open3D's (OpenCV's) camera axes, +X right, +Y down, looking along +Z: the
inverse of flythrough's camera-to-world with its Y and Z axes negated. Matrices are stored column-major (Eigen's
order): 16 values for the extrinsic, 9 for the intrinsic [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], with pixel
centres at integer coordinates as Open3D expects (cx = width / 2 - 0.5, cy = height / 2 - 0.5).
"""

from __future__ import annotations

import math

import numpy as np

from flythrough.animation.camera import Poses

#: flythrough (OpenGL) camera axes -> OpenCV camera axes: Y and Z negated.
OPENGL_TO_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])


def open3d_trajectory(poses: Poses, *, width: int, height: int) -> dict:
    """The trajectory as JSON data."""
    entries = []
    for matrix, fov in zip(poses.camera_to_world, poses.fov, strict=True):
        focal = 0.5 * height / math.tan(math.radians(fov) / 2)
        intrinsic = np.array([[focal, 0.0, width / 2 - 0.5], [0.0, focal, height / 2 - 0.5], [0.0, 0.0, 1.0]])
        extrinsic = np.linalg.inv(matrix @ OPENGL_TO_OPENCV)
        entries.append({
            "class_name": "PinholeCameraParameters",
            "extrinsic": extrinsic.reshape(-1, order="F").tolist(),
            "intrinsic": {"width": int(width), "height": int(height),
                          "intrinsic_matrix": intrinsic.reshape(-1, order="F").tolist()},
            "version_major": 1,
            "version_minor": 0,
        })
    return {"class_name": "PinholeCameraTrajectory", "parameters": entries, "version_major": 1, "version_minor": 0}
