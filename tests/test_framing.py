"""Framing of the automatic orbit, measured on what is rendered: the object's mask in every frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image
from render_helpers import needs_gl

from flythrough.cli import main
from flythrough.framing import FILL, REACH, framed_orbit, object_points, view_extent


def _plank(tmp_path: Path, size=(4.0, 0.3, 1.0)) -> Path:
    path = tmp_path / "plank.ply"
    trimesh.creation.box(size).export(path)
    return path


@pytest.mark.parametrize("size", [(4.0, 0.3, 1.0), (1.0, 1.0, 1.0), (0.2, 3.0, 0.2)])
def test_the_orbit_distance_meets_the_fill_or_the_edge_limit(size):
    points = object_points(trimesh.Scene([trimesh.creation.box(size)]))
    shot = framed_orbit(points, source=Path("/tmp/plank.toml"), scene={"builtin": "shapes"})
    fill, reach = view_extent(shot, points)
    assert fill <= FILL * 1.001 and reach <= REACH * 1.001
    assert fill >= 0.70  # within the 70-85 % asked for, not a third of the frame
    assert fill == pytest.approx(FILL, rel=1e-3) or reach == pytest.approx(REACH, rel=1e-3)


def _with_gl(test):
    for mark in needs_gl:
        test = mark(test)
    return test


@_with_gl
def test_a_long_flat_object_fills_the_rendered_frame_without_touching_its_edge(tmp_path, capsys):
    mesh = _plank(tmp_path)
    out = tmp_path / "frames"
    assert main(["render", str(mesh), "-o", str(out), "--size", "192x108", "--alpha", "--quiet"]) == 0
    fills, touching = [], 0
    for frame in sorted(out.glob("frame_*.png")):
        mask = np.asarray(Image.open(frame))[..., 3] > 0
        rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
        fills.append(max((rows[-1] - rows[0] + 1) / mask.shape[0], (cols[-1] - cols[0] + 1) / mask.shape[1]))
        touching += bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
    assert len(fills) == 180 and touching == 0
    assert 0.70 <= max(fills) <= 0.85, max(fills)
