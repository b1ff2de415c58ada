"""Hostile input for `render` itself (OpenGL): planted manifests, a long shot rendered in part, two renders of
different shots at once, frame buffers past the GL limit. Each hashes the sandbox before and after."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import cli_command, run_cli
from PIL import Image
from render_helpers import needs_gl, orbit, render_poses
from sandbox import outside, peak_rss, snapshot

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


def test_a_frame_buffer_past_the_gl_limit_is_refused_before_any_file(tmp_path, monkeypatch, capsys):
    from flythrough.cli import main
    from flythrough.gl import framebuffer

    monkeypatch.setattr(framebuffer, "framebuffer_limit", lambda platform=None: (4096, 2048, False))
    spec = tmp_path / "shot.toml"
    spec.write_text(SPEC.replace("FRAMES", "2"))
    before = snapshot(tmp_path)
    assert main(["render", str(spec), "-o", str(tmp_path / "out"), "--size", "8192x32"]) == 2
    error = capsys.readouterr().err
    assert "frames of 8192x32 need a frame buffer that large" in error and "takes at most 4096x2048" in error
    assert "use --size 4096x16 or smaller" in error
    assert snapshot(tmp_path) == before


def test_software_frame_buffers_past_the_memory_available_are_refused(monkeypatch):
    from flythrough.errors import InputError
    from flythrough.gl import framebuffer

    monkeypatch.setattr(framebuffer, "framebuffer_limit", lambda platform=None: (16384, 16384, True))
    monkeypatch.setattr(framebuffer, "_available_memory", lambda: 2**30)
    framebuffer.check_frame_buffer(4096, 4096, msaa=0)  # 4096² x (8 x 2 + 16) bytes = 0.5 GiB
    with pytest.raises(InputError, match=r"8192x4096 \(msaa 4\) need about 1.8 GiB .* only 1.0 GiB"):
        framebuffer.check_frame_buffer(8192, 4096, msaa=4)  # 8192 x 4096 x (8 x 5 + 16) bytes = 1.75 GiB


def test_supersampling_renders_at_the_frames_size_so_a_wide_frame_is_not_refused(tmp_path):
    """--ssaa averages jittered frames: a 4200-wide frame at --ssaa 4 needs a 4200-wide buffer, not 16800."""
    spec = tmp_path / "shot.toml"
    spec.write_text(SPEC.replace("FRAMES", "1"))
    result = run_cli("render", spec, "-o", tmp_path / "out", "--size", "4200x32", "--ssaa", "4", "--quiet")
    assert result.returncode == 0, result.stderr
    assert Image.open(tmp_path / "out" / "frame_000000.png").size == (4200, 32)
