"""World-axis conversions for formats with a fixed up axis (glTF +Y, Blender and nerfstudio +Z)."""

from __future__ import annotations

import numpy as np


def rotation_to(up: np.ndarray | tuple[float, float, float], axis: tuple[float, float, float]) -> np.ndarray:
    """(4, 4) the smallest rotation taking the unit direction ``up`` to ``axis`` (identity when they agree).

    Opposite directions turn half a turn about the x axis (or z, when x is the axis itself), so an upside-down
    world becomes upright with its x axis kept.
    """
    from scipy.spatial.transform import Rotation  # scipy: only when a dataset or export is written

    a = np.asarray(up, dtype=np.float64)
    a = a / np.linalg.norm(a)
    b = np.asarray(axis, dtype=np.float64)
    matrix = np.eye(4)
    cross, cosine = np.cross(a, b), float(a @ b)
    if np.linalg.norm(cross) < 1e-12:
        if cosine < 0:
            about = np.array([1.0, 0.0, 0.0]) if abs(b[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
            matrix[:3, :3] = Rotation.from_rotvec(np.pi * about).as_matrix()
        return matrix
    angle = np.arctan2(np.linalg.norm(cross), cosine)
    matrix[:3, :3] = Rotation.from_rotvec(cross / np.linalg.norm(cross) * angle).as_matrix()
    rounded = np.round(matrix)
    exact = np.abs(matrix - rounded) < 1e-15  # quarter turns between axes: exact zeros and ones
    return np.where(exact, rounded, matrix)


def continuous_quaternions(rotations: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (x, y, z, w) of (N, 3, 3) rotations, signs chosen so consecutive ones have a
    positive dot product: interpolation between frames then turns the short way, never the long way round."""
    from scipy.spatial.transform import Rotation  # scipy: only when a dataset or export is written

    quats = Rotation.from_matrix(rotations).as_quat()
    signs = np.ones(len(quats))
    if len(quats) > 1:
        flips = np.einsum("ij,ij->i", quats[1:], quats[:-1]) < 0
        signs[1:] = np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)
    return quats * signs[:, None]
