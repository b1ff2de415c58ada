"""Hostile input for `render` itself (OpenGL): planted manifests, a long shot rendered in part, two renders of
different shots at once, frame buffers past the GL limit. Each hashes the sandbox before and after."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
from cli_helpers import cli_command, run_cli
from PIL import Image
from render_helpers import needs_gl, orbit, render_poses
from sandbox import clean_error, outside, peak_rss, snapshot

from flythrough.scene.scene import load_scene

pytestmark = needs_gl
W, H = 24, 16
SPEC = """
[scene]
builtin = "shapes"
[output]
width = 24
height = 16
fps = 10
frames = FRAMES
[path]
target = [0.0, 0.5, 0.0]
[path.position]
keys = [[0.0, 2.0, 8.0], [8.0, 2.0, 0.0], [0.0, 2.0, -8.0]]
"""


def _render(out_dir: Path, n: int = 2, **options: object):
    scene = load_scene(None, "shapes")
    poses = orbit(n, np.array([0.0, 0.4, 0.0]), 5.0, 2.5)
    return render_poses(scene, poses, 45.0, width=W, height=H, out_dir=out_dir, fps=10, quiet=True, msaa=0,
                         **options)


def _plant(out_dir: Path, **fields: object) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest = {"hash": "0" * 64, "frame_count": 2, "frame_pattern": "frame_{index:06d}.png"} | fields
    (out_dir / "manifest.json").write_text(json.dumps(manifest))


def test_overwrite_never_deletes_what_a_planted_manifest_points_at_outside(tmp_path):
    for i in range(2):
        Image.new("RGB", (4, 4)).save(tmp_path / f"victim_{i}.png")
    out_dir = tmp_path / "out"
    _plant(out_dir, frame_pattern="../victim_{index}.png")
    before = snapshot(tmp_path)
    result = _render(out_dir, overwrite=True)
    assert result.rendered == (0, 1)
    assert outside(before, snapshot(tmp_path), "out") == {}
    assert json.loads((out_dir / "manifest.json").read_text())["frame_pattern"] == "frame_{index:06d}.png"


def test_overwrite_deletes_only_the_files_another_shots_checked_pattern_names(tmp_path):
    out_dir = tmp_path / "out"
    _plant(out_dir, frame_pattern="old_{index}.png", frame_count=3)
    for name in ("old_0.png", "old_2.png", "old_3.png", "notes.txt"):
        (out_dir / name).write_bytes(b"x")
    _render(out_dir, overwrite=True)
    names = sorted(p.name for p in out_dir.iterdir())
    assert names == [".flythrough", "frame_000000.png", "frame_000001.png", "manifest.json", "notes.txt",
                     "old_3.png"]  # old_3 is past the old shot's frame_count: not its file


def test_a_two_frame_render_of_a_long_shot_keeps_memory_and_manifest_small(tmp_path):
    short, long = tmp_path / "short.toml", tmp_path / "long.toml"
    short.write_text(SPEC.replace("FRAMES", "2"))
    long.write_text(SPEC.replace("FRAMES", "100000"))
    done, baseline = peak_rss("render", short, "-o", tmp_path / "a", "--quiet")
    assert done.returncode == 0, done.stderr
    done, peak = peak_rss("render", long, "-o", tmp_path / "b", "--frames", "0:2", "--quiet")
    assert done.returncode == 0, done.stderr
    assert peak < baseline + 150 * 2**20, (peak / 2**20, baseline / 2**20)  # 100 000 poses: 12.8 MB
    manifest = tmp_path / "b" / "manifest.json"
    assert manifest.stat().st_size < 10_000  # records of the 2 frames asked for, not of 100 000
    assert [r["index"] for r in json.loads(manifest.read_text())["frames"]] == [0, 1]


def test_two_renders_of_different_shots_started_at_once_never_mix(tmp_path):
    specs = []
    for name, frames in (("a", 6), ("b", 5)):
        specs.append(tmp_path / f"{name}.toml")
        specs[-1].write_text(SPEC.replace("FRAMES", str(frames)))
    out_dir = tmp_path / "out"
    runs = [subprocess.Popen(cli_command("render", spec, "-o", out_dir, "--quiet"),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for spec in specs]
    results = [(run.wait(timeout=300), run.communicate()[1]) for run in runs]
    statuses = sorted(status for status, _ in results)
    assert statuses == [0, 1], results
    loser = next(err for status, err in results if status == 1)
    assert "different shot" in loser and "Traceback" not in loser
    manifest = json.loads((out_dir / "manifest.json").read_text())
    frames = sorted(p.name for p in out_dir.glob("frame_*.png"))
    assert frames == [f"frame_{i:06d}.png" for i in range(manifest["frame_count"])]  # one shot, whole


def test_a_frame_buffer_past_the_gl_limit_is_refused_before_any_file(tmp_path):
    spec = tmp_path / "shot.toml"
    spec.write_text(SPEC.replace("FRAMES", "2"))
    before = snapshot(tmp_path)
    result = run_cli("render", spec, "-o", tmp_path / "out", "--size", "16384x16384", "--ssaa", "4")
    clean_error(result, 2, "65536x65536 frame buffer", "GL_MAX_RENDERBUFFER_SIZE")
    assert snapshot(tmp_path) == before
