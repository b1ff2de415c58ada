"""Framing of the automatic orbit, measured on what is rendered: the object's mask in every frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image
from render_helpers import with_gl

from flythrough.animation.orbit import FILL, REACH, framed_orbit, object_points, view_extent
from flythrough.cli import main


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


@with_gl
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


def test_a_dense_scan_is_framed_from_a_thousand_support_points(monkeypatch):
    """A hull of ~3 700 vertices (over a lowered limit) is thinned to at most 1024 support points; the orbit they
    frame is the one all the hull's vertices frame, within 1 % (a 5 M-triangle scan took 10 minutes to frame)."""
    from flythrough.animation import orbit as framing

    monkeypatch.setattr(framing, "_MAX_POINTS", 2000)
    sphere = trimesh.creation.icosphere(subdivisions=6)
    rng = np.random.default_rng(5)
    scan = trimesh.Trimesh(sphere.vertices * [2.0, 1.0, 0.7] * rng.uniform(0.98, 1.0, (len(sphere.vertices), 1)),
                           sphere.faces)
    points = object_points(trimesh.Scene([scan]))
    assert len(points) <= framing._DIRECTIONS
    every = np.asarray(scan.convex_hull.vertices)
    assert len(every) > framing._MAX_POINTS
    fill, reach = view_extent(framed_orbit(points, source=Path("/tmp/s.toml"), scene={"builtin": "shapes"}), every)
    exact = framed_orbit(every, source=Path("/tmp/s.toml"), scene={"builtin": "shapes"})
    exact_fill, exact_reach = view_extent(exact, every)
    assert fill == pytest.approx(exact_fill, rel=0.01)
    assert reach == pytest.approx(exact_reach, rel=0.01)
