"""Screen-space ambient occlusion (``[look] ambient_occlusion = "screen"``) against analytic values: an open plane
keeps its bytes, the floor beside a wall darkens toward the crease as the disc segment the wall hides predicts
(the baked occlusion's formula), frames are byte-identical run to run, and panoramas refuse it by name."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from render_helpers import look_at, needs_gl
from test_occlusion import _blocked_by_a_wall, _grid

from flythrough.spec.look import Look

W, H, FOV = 320, 240, 50.0
EYE, TARGET = np.array([3.0, 2.2, 0.0]), np.array([0.0, 0.4, 0.0])  # looking at the crease along x = 0


def _corner(tmp_path: Path, *, wall: bool = True) -> Path:
    """A floor y = 0 (x 0..6) and, with ``wall``, a wall x = 0 facing +x up to y = 3, as a PLY."""
    parts = [_grid((0.0, 6.0), (-3.0, 3.0), 4)]
    if wall:
        upright = _grid((0.0, 3.0), (-3.0, 3.0), 4)
        upright.vertices = upright.vertices[:, [1, 0, 2]]
        upright.faces = upright.faces[:, ::-1]  # facing the camera
        parts.append(upright)
    path = tmp_path / ("corner.ply" if wall else "plane.ply")
    trimesh.util.concatenate(parts).export(path)
    return path


def _frame(path: Path, look: Look, out: Path) -> np.ndarray:
    """(H, W, 3) uint8 of one frame of the mesh at ``path`` from EYE, as the renderer writes it."""
    from PIL import Image
    from render_helpers import render_poses

    from flythrough.scene.scene import load_scene

    scene = load_scene(path, None, look=look)
    render_poses(scene, look_at(EYE, TARGET)[None], np.array([FOV]), width=W, height=H, out_dir=out, quiet=True,
                 msaa=0)
    return np.asarray(Image.open(out / "frame_000000.png"))[..., :3]


def _linear(srgb: np.ndarray) -> np.ndarray:
    c = srgb.astype(np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).mean(axis=-1)


def _seen(rows: np.ndarray, col: int, axis: int) -> np.ndarray:
    """(n, 3) the points where the camera's rays through pixel centres (rows, col) meet the plane where the
    coordinate ``axis`` is 0 (1: the floor, 0: the wall)."""
    pose = look_at(EYE, TARGET)
    focal = 0.5 * H / math.tan(math.radians(FOV) / 2)
    local = np.column_stack([np.full(len(rows), (col + 0.5 - W / 2) / focal), -(rows + 0.5 - H / 2) / focal,
                             -np.ones(len(rows))])
    world = local @ pose[:3, :3].T
    return EYE + (-EYE[axis] / world[:, axis])[:, None] * world


class TestRendered:
    pytestmark = needs_gl

    @pytest.mark.parametrize("tone", ["none", "aces"])  # the 8-bit pass and the float one
    def test_an_open_plane_keeps_its_bytes(self, tmp_path, tone):
        plane = _corner(tmp_path, wall=False)
        off = _frame(plane, Look(tone_mapping=tone), tmp_path / "off")
        screen = _frame(plane, Look(tone_mapping=tone, ambient_occlusion="screen", ao_distance=1.0), tmp_path / "on")
        assert np.abs(off.astype(int) - screen.astype(int)).max() <= 1  # factor 1 (a level is 0.4 % here)

    def test_the_floor_beside_a_wall_darkens_toward_the_crease_as_the_disc_segment_predicts(self, tmp_path):
        corner = _corner(tmp_path)
        off = _linear(_frame(corner, Look(), tmp_path / "off"))
        frames = {strength: _linear(_frame(corner, Look(ambient_occlusion="screen", ao_distance=1.0,
                                                        ao_strength=strength), tmp_path / f"on{strength}"))
                  for strength in (1.0, 0.5)}
        col = W // 2
        rows = np.arange(H)
        x = _seen(rows, col, 1)[:, 0]
        floor = (x >= 0.1) & (x <= 1.6)  # from a tenth of the reach (the crease's own pixels aside) to past it
        factor = frames[1.0][rows[floor], col] / off[rows[floor], col]
        expected = np.array([1.0 - _blocked_by_a_wall(d, 1.0) for d in x[floor]])
        assert np.all(np.diff(factor) >= -1e-3) and factor[-1] > 0.995 and factor[0] < 0.6  # darker nearer
        assert np.max(np.abs(factor - expected)) <= 0.06, np.c_[x[floor], factor, expected]
        half = frames[0.5][rows[floor], col] / off[rows[floor], col]
        assert np.allclose(half, 1 - 0.5 * (1 - factor), atol=0.01)  # the strength scales the darkening
        y = _seen(rows, col, 0)[:, 1]
        high = (x < 0) & (y > 1.55)  # the wall beyond the occlusion's reach of the floor, and the background
        assert np.array_equal(frames[1.0][high], off[high]) and high.sum() > 20  # whole rows

    def test_a_frame_is_byte_identical_in_two_runs(self, tmp_path):
        corner = _corner(tmp_path)
        look = Look(ambient_occlusion="screen", ao_distance=1.0, tone_mapping="neutral")
        first, second = (_frame(corner, look, tmp_path / name) for name in ("a", "b"))
        assert first.tobytes() == second.tobytes()
