"""Shared by the render tests: camera poses made here (independent of flythrough.animation.camera), the mesh
folder, and rendering bare poses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

MESHES = Path(__file__).resolve().parents[2] / "shared" / "data" / "meshes"

needs_meshes = pytest.mark.skipif(not MESHES.is_dir(), reason=f"shared meshes folder {MESHES} is absent")


def look_at(eye: np.ndarray, target: np.ndarray, up: tuple[float, float, float] = (0.0, 1.0, 0.0)) -> np.ndarray:
    """(..., 4, 4) OpenGL camera-to-world poses at `eye` looking at `target` (both (..., 3))."""
    eye, target = np.broadcast_arrays(np.asarray(eye, dtype=float), np.asarray(target, dtype=float))
    z = eye - target
    z = z / np.linalg.norm(z, axis=-1, keepdims=True)
    x = np.cross(np.asarray(up, dtype=float), z)
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    pose = np.zeros((*eye.shape[:-1], 4, 4))
    pose[..., :3, 0], pose[..., :3, 1], pose[..., :3, 2], pose[..., :3, 3] = x, y, z, eye
    pose[..., 3, 3] = 1.0
    return pose


def orbit(n: int, centre: np.ndarray, radius: float, height: float) -> np.ndarray:
    """(n, 4, 4) poses on a horizontal circle around `centre`, `height` above it, looking at it."""
    angle = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    eye = np.asarray(centre, dtype=float) + np.stack(
        [radius * np.cos(angle), np.full(n, height), radius * np.sin(angle)], axis=1
    )
    return look_at(eye, np.broadcast_to(centre, eye.shape))


def _gl_problem() -> str | None:
    from flythrough.errors import RenderError
    from flythrough.gl.platform import select_platform

    try:
        select_platform()
    except RenderError as error:
        return str(error)
    return None


_PROBLEM = _gl_problem()
#: Marks a test that renders: skipped, with the reason, where no headless OpenGL platform is installed.
needs_gl = [pytest.mark.render, pytest.mark.skipif(_PROBLEM is not None, reason=f"no OpenGL: {_PROBLEM}")]


def with_gl(test):
    """``needs_gl`` on one test function (a decorator; ``pytestmark`` or ``pytest.param(marks=)`` elsewhere)."""
    for mark in needs_gl:
        test = mark(test)
    return test


#: Keyword arguments of :meth:`Production.of_poses` (the rest are :class:`RenderOptions`).
_PRODUCTION_FIELDS = {"fps", "ssaa", "exposure", "pattern", "objects", "clearance", "near", "far", "lens",
                      "ortho_height"}


def render_poses(scene: object, camera_to_world: np.ndarray, fov: object, *, width: int, height: int,
                 out_dir: Path, **options: object) -> object:
    """``render_frames`` of bare poses: the production's fields and the render options, split by name."""
    from flythrough.run.driver import RenderOptions, render_frames
    from flythrough.run.pipeline import Production

    fields = {name: options.pop(name) for name in list(options) if name in _PRODUCTION_FIELDS}
    production = Production.of_poses(camera_to_world, fov, width=width, height=height, **fields)
    return render_frames(scene, production, RenderOptions(out_dir=Path(out_dir), **options))
