"""The `render` subcommand in-process: MESH with the automatic orbit, options, exit codes and messages."""

from __future__ import annotations

import json

import numpy as np
import pytest
from factory import spec_dict, write_spec
from PIL import Image
from render_helpers import MESHES, needs_gl, needs_meshes

from flythrough.cli import main

pytestmark = needs_gl


def test_render_mesh_without_output_writes_to_renders_mesh_name(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    from flythrough.scene.load import scene_bounds

    mesh = tmp_path / "ball.stl"
    import trimesh

    trimesh.creation.icosphere(radius=2.0).export(mesh)
    assert main(["render", str(mesh), "--frames", "0:180:60", "--size", "64x36"]) == 0
    out_dir = tmp_path / "renders" / "ball" / "64x36"  # a quick look at another size has its own folder
    assert sorted(p.name for p in out_dir.glob("*.png")) == [f"frame_{i:06d}.png" for i in (0, 60, 120)]
    manifest = json.loads((out_dir / "manifest.json").read_text())
    assert (manifest["width"], manifest["height"], manifest["fps"], manifest["frame_count"]) == (64, 36, 30, 180)
    # the automatic orbit keeps the mesh in view: its centre pixel is the ball, not the background
    image = np.asarray(Image.open(out_dir / "frame_000060.png")).astype(int)
    assert np.abs(image[18, 32] - image[0, 0]).sum() > 30
    assert np.allclose(scene_bounds(mesh), [[-2, -2, -2], [2, 2, 2]], atol=1e-6)
    assert ("3 frame(s) rendered, 0 already complete: "
            f"{out_dir / 'frame_000000.png'} ... frame_000120.png") in capsys.readouterr().out
    assert main(["render", str(mesh), "--frames", "149", "--size", "64x36"]) == 0
    assert capsys.readouterr().out.endswith(f"already complete: {out_dir / 'frame_000149.png'}\n")


def test_a_quick_look_has_its_own_folder_and_never_blocks_the_real_render(tmp_path, capsys):
    spec = write_spec(tmp_path, spec_dict(output={"duration": 1.0, "fps": 4.0, "width": 48, "height": 32}))
    assert main(["render", str(spec), "--size", "24x16", "--draft", "--quiet"]) == 0
    assert main(["render", str(spec), "--scale", "0.5", "--quiet"]) == 0
    assert main(["render", str(spec), "--quiet"]) == 0  # the shot as its spec says, beside the quick looks
    shot_dir = tmp_path / "renders" / "shot"
    for folder, size in ((shot_dir / "24x16-draft", (24, 16)), (shot_dir / "24x16", (24, 16)), (shot_dir, (48, 32))):
        assert Image.open(folder / "frame_000003.png").size == size
    # with -o the user chose the folder: a mismatch is refused and says what differs, not two hashes
    assert main(["render", str(spec), "--size", "24x16", "-o", str(shot_dir), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "of a different shot (this shot vs theirs: size 24x16 vs 48x32)" in err and "hash" not in err


@needs_meshes
def test_render_builtin_name_with_scale_and_quiet(tmp_path, capsys):
    assert main(["render", "shapes", "-o", str(tmp_path), "--frames", "0:2", "--scale", "0.05", "--quiet"]) == 0
    assert Image.open(tmp_path / "frame_000001.png").size == (64, 36)  # 1280x720 * 0.05
    assert capsys.readouterr().out == ""


def test_depth_png_alpha_and_ssaa_options(tmp_path):
    arguments = ["render", "shapes", "-o", str(tmp_path), "--frames", "5", "--size", "48x32", "--quiet"]
    assert main([*arguments, "--depth", "png", "--alpha", "--ssaa", "2"]) == 0
    assert Image.open(tmp_path / "frame_000005.png").mode == "RGBA"
    depth = np.asarray(Image.open(tmp_path / "depth" / "frame_000005.png"))
    assert depth.dtype == np.uint16 and depth.shape == (32, 48) and depth.max() > 0
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["ssaa"] == 2 and manifest["depth"]["format"] == "png" and manifest["depth"]["scale"] > 0


def test_video_waits_for_every_frame_then_encodes(tmp_path, capsys):
    pytest.importorskip("flythrough.output.video")
    arguments = ["render", "shapes", "-o", str(tmp_path), "--size", "32x18", "--video"]
    assert main([*arguments, "--frames", "0:10"]) == 0
    assert "no video yet: 170 of 180 frames are missing" in capsys.readouterr().err
    assert not (tmp_path / "shapes.mp4").exists()
    assert main(arguments) == 0
    assert (tmp_path / "shapes.mp4").stat().st_size > 0


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--size", "12x"], "expected WIDTHxHEIGHT"),
        (["--scale", "-1"], "expected a positive number"),
        (["--ssaa", "0"], "expected an integer >= 1"),
        (["--depth", "exr"], "invalid choice"),
    ],
)
def test_bad_options_exit_2_from_argparse(tmp_path, capsys, arguments, message):
    with pytest.raises(SystemExit) as exit_info:
        main(["render", "shapes", "-o", str(tmp_path), *arguments])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("arguments", "status", "message"),
    [
        (["nothing-here.glb"], 2, "'nothing-here.glb': no such file, and not a built-in scene"),
        (["shapes", "--frames", "9:x"], 2, "--frames '9:x'"),
        (["shapes", "--frames", "500:600"], 2, "--frames '500:600' selects no frame: the shot's frames are 0:"),
        (["shapes", "--frames", "10:5"], 2, "--frames '10:5' selects no frame"),
        (["shapes", "--shard", "3/3"], 2, "--shard '3/3'"),
        (["shapes", "--ssaa", "9"], 2, "ssaa=9"),
    ],
)
def test_bad_input_exits_2_with_the_option_quoted(tmp_path, monkeypatch, capsys, arguments, status, message):
    monkeypatch.chdir(tmp_path)
    assert main(["render", *arguments]) == status
    err = capsys.readouterr().err
    assert message in err and err.startswith("flythrough render: error:")
    assert list(tmp_path.iterdir()) == []  # refused before any output: no folder, no manifest


def test_unreadable_mesh_exits_2(tmp_path, capsys):
    broken = tmp_path / "broken.glb"
    broken.write_bytes(b"glTF\x02\x00\x00\x00 cut short")
    assert main(["render", str(broken), "-o", str(tmp_path / "out")]) == 2
    assert "broken.glb" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_another_shot_in_the_output_directory_exits_1(tmp_path, capsys):
    arguments = ["render", "shapes", "-o", str(tmp_path), "--frames", "0:2", "--quiet"]
    assert main([*arguments, "--size", "32x18"]) == 0
    assert main([*arguments, "--size", "48x27"]) == 1
    assert "different shot" in capsys.readouterr().err
    assert main([*arguments, "--size", "48x27", "--overwrite"]) == 0


@needs_meshes
def test_real_mesh_through_the_cli(tmp_path):
    assert main(["render", str(MESHES / "Duck.glb"), "-o", str(tmp_path), "--frames", "0:1", "--size", "64x48",
                 "--quiet"]) == 0
    image = np.asarray(Image.open(tmp_path / "frame_000000.png")).astype(int)
    assert (image[..., 0] + image[..., 1] - 2 * image[..., 2] > 150).mean() > 0.05  # a yellow duck is in view
