"""EditSession: key and option edits on the TOML document, validated like every spec, no browser involved."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from factory import write_spec

from flythrough.animation.camera import poses_at, shot_poses
from flythrough.edit import EditSession
from flythrough.errors import InputError, SpecError
from flythrough.spec import load_spec

ROOT = Path(__file__).resolve().parents[1]
SPEC = """\
# the street shot: keep this comment
[scene]
builtin = "gallery"  # the built-in street

[output]
fps = 10
width = 320
height = 180

[path]
timing = "ease-in-out"

# where the camera goes
[path.position]
keys = [[-8, 1.6, 0], [-2, 1.8, 0.5], [4, 1.6, 0]]  # three keys
times = [0, 2, 4]

[path.look_at]
keys = [[0, 1, 0], [2, 1, 0], [8, 1.5, 0]]

[path.roll]
keys = [0, 5, 0]
"""


@pytest.fixture
def spec(tmp_path: Path) -> Path:
    return write_spec(tmp_path, SPEC)


def assert_same_poses(session: EditSession, path: Path) -> None:
    saved, ours = shot_poses(load_spec(path)), session.poses()
    np.testing.assert_array_equal(saved.camera_to_world, ours.camera_to_world)
    np.testing.assert_array_equal(saved.time, ours.time)


def test_add_append_inserts_a_whole_camera_key_and_extends_the_times(spec: Path) -> None:
    session = EditSession.from_spec(spec)
    assert session.add_key([9, 1.6, 1], [12, 1, 0]) == 3
    assert session.keys("position")[3] == [9.0, 1.6, 1.0]
    assert session.keys("look_at")[3] == [12.0, 1.0, 0.0]
    assert session.keys("roll") == [0, 5, 0, 0]  # the neighbour's roll
    # one more interval of 2 s after the last key: the shot gets longer by it
    assert session.keys("position") and session.data()["path"]["position"]["times"] == [0, 2, 4, 6]
    assert session.shot().output.duration == 6.0
    assert session.problems() == []


def test_add_in_the_middle_takes_the_midpoint_time_and_passes_its_key_then(spec: Path) -> None:
    session = EditSession.from_spec(spec)
    session.add_key([1, 2.5, 0.5], [5, 1, 0], index=2)
    assert session.data()["path"]["position"]["times"] == [0, 2, 3, 4]
    np.testing.assert_allclose(poses_at(session.shot(), np.array([3.0])).position[0], [1, 2.5, 0.5], atol=1e-9)
    np.testing.assert_allclose(session.key_times(), [0, 2, 3, 4], atol=1e-12)


def test_add_before_the_first_key_shifts_every_time(spec: Path) -> None:
    session = EditSession.from_spec(spec)
    session.add_key([-10, 1.6, 0], [-5, 1, 0], index=0)
    assert session.data()["path"]["position"]["times"] == [0, 2, 4, 6]
    np.testing.assert_allclose(session.poses().position[0], [-10, 1.6, 0])


def test_move_then_save_validates_and_gives_the_sessions_poses(spec: Path, tmp_path: Path) -> None:
    session = EditSession.from_spec(spec)
    session.move_key("position", 1, [-1.5, 2.0, 0.25])
    session.move_key("roll", 1, 10)
    assert session.modified
    session.save()
    assert not session.modified
    shot = load_spec(spec)
    assert shot.path.position.keys[1] == (-1.5, 2.0, 0.25)
    assert shot.path.roll.keys == [0.0, 10.0, 0.0]
    assert_same_poses(session, spec)


def test_comments_and_field_order_survive_a_save(spec: Path) -> None:
    session = EditSession.from_spec(spec)
    session.add_key([9, 1.6, 1], [12, 1, 0])
    session.delete_key("position", 0)
    session.set_option("path.position.kind", "kochanek-bartels")
    session.save()
    text = spec.read_text(encoding="utf-8")
    for comment in ("# the street shot: keep this comment", "# the built-in street", "# where the camera goes",
                    "# three keys"):
        assert comment in text
    order = [text.index(word) for word in ("[scene]", "[output]", "[path]", "[path.position]", "[path.look_at]",
                                          "[path.roll]")]
    assert order == sorted(order)
    assert_same_poses(session, spec)


def test_deleting_a_position_key_removes_the_whole_camera_key(spec: Path) -> None:
    session = EditSession.from_spec(spec)
    session.delete_key("position", 1)
    assert session.keys("position") == [[-8, 1.6, 0], [4, 1.6, 0]]
    assert session.keys("look_at") == [[0, 1, 0], [8, 1.5, 0]]
    assert session.keys("roll") == [0, 0]
    assert session.data()["path"]["position"]["times"] == [0, 4]
    assert session.problems() == []
    session.delete_key("position", 0)  # the first: times start at 0 again
    assert session.data()["path"]["position"]["times"] == [0]


def test_a_save_that_would_be_invalid_still_writes_and_says_why(spec: Path, tmp_path: Path) -> None:
    session = EditSession.from_spec(spec)
    session.move_key("look_at", 1, [-2, 1.8, 0.5])  # on position key 1 (equal position keys with times are a hold)
    assert any("path.look_at.keys[1]: equals position key 1" in p for p in session.refusals())
    session.save()  # work is never lost
    assert "[-2.0, 1.8, 0.5]" in spec.read_text(encoding="utf-8") and not session.modified
    with pytest.raises(SpecError, match=r"path\.look_at\.keys\[1\]: equals position key 1"):
        load_spec(spec)  # what validate and render will say of it
    other = tmp_path / "other.toml"
    session.set_option("path.timing", "wobbly")
    assert any("path.timing" in p for p in session.refusals())
    session.save(other)
    assert "wobbly" in other.read_text(encoding="utf-8")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other.toml", "shot.toml"]  # no temporary file left


def test_delete_of_a_look_at_key_alone_is_reported_with_the_count(spec: Path) -> None:
    session = EditSession.from_spec(spec)
    session.delete_key("look_at", 0)
    assert any("expected 1 key (held) or 3" in p for p in session.problems())
    assert session.refusals() == session.problems()


def test_set_option_drops_the_old_familys_options_and_none_removes(spec: Path) -> None:
    session = EditSession.from_spec(spec)
    session.set_option("path.position.alpha", 0.0)
    session.set_option("path.position.kind", "linear")
    assert "alpha" not in session.data()["path"]["position"]
    session.set_option("path.timing", None)
    assert "timing" not in session.data()["path"]
    assert session.problems() == []
    with pytest.raises(InputError, match="dotted field path"):
        session.set_option("timing", "constant")


def test_bad_indices_and_channels_are_input_errors(spec: Path) -> None:
    session = EditSession.from_spec(spec)
    with pytest.raises(InputError, match=r"path.position.keys\[7\] does not exist: expected 0..2"):
        session.move_key("position", 7, [0, 0, 0])
    with pytest.raises(InputError, match="unknown channel 'zoom'"):
        session.delete_key("zoom", 0)
    with pytest.raises(InputError, match="3 finite numbers"):
        session.add_key([0, 0], [1, 1, 1])
    with pytest.raises(InputError, match="give the point the new key looks at"):
        session.add_key([0, 0, 3], None)


def test_from_mesh_writes_the_stem_toml_beside_it_and_never_overwrites_without_asking(tmp_path: Path) -> None:
    import trimesh

    mesh = tmp_path / "box.ply"
    trimesh.creation.box((2, 1, 1)).export(mesh)
    session = EditSession.from_mesh(mesh)
    assert session.path == tmp_path / "box.toml" and not session.modified and not session.on_disk
    assert not (tmp_path / "box.toml").exists()  # nothing until Save
    session.add_key([0, 4, 4], None, index=1)  # looks at the orbit's target
    assert session.save() == tmp_path / "box.toml"
    shot = load_spec(tmp_path / "box.toml")
    assert shot.scene.mesh == mesh and len(shot.path.position.keys) == 9
    again = EditSession.from_mesh(mesh)
    with pytest.raises(InputError, match=r"box\.toml exists"):
        again.save()
    again.save(overwrite=True)


def test_a_look_at_for_a_target_view_turns_it_into_look_at_keys(tmp_path: Path) -> None:
    path = tmp_path / "target.toml"
    path.write_text(SPEC.replace("[path.look_at]\nkeys = [[0, 1, 0], [2, 1, 0], [8, 1.5, 0]]",
                                 "").replace('timing = "ease-in-out"', 'timing = "ease-in-out"\ntarget = [0, 1, 3]'))
    session = EditSession.from_spec(path)
    session.add_key([9, 1.6, 1], [12, 1, 0])
    assert session.keys("look_at") == [[0, 1, 3]] * 3 + [[12, 1, 0]]
    assert "target" not in session.data()["path"]
    session.save()
    assert_same_poses(session, path)


def test_saving_elsewhere_keeps_the_mesh_path_right(tmp_path: Path) -> None:
    import trimesh

    (tmp_path / "models").mkdir()
    mesh = tmp_path / "models" / "box.ply"
    trimesh.creation.box((2, 1, 1)).export(mesh)
    session = EditSession.from_mesh(mesh)
    target = tmp_path / "shots" / "box.toml"
    session.save(target)
    assert load_spec(target).scene.mesh == mesh


def test_set_time_moves_a_key_in_time_and_the_last_one_sets_the_duration(spec: Path) -> None:
    session = EditSession.from_spec(spec)
    session.set_time(1, 1.5)
    assert session.times() == [0, 1.5, 4]
    np.testing.assert_allclose(poses_at(session.shot(), np.array([1.5])).position[0], [-2, 1.8, 0.5], atol=1e-9)
    session.set_time(2, 6)
    assert session.shot().output.duration == 6.0 and session.times() == [0, 1.5, 6]
    for index, seconds, message in ((1, 6, "between its neighbours"), (1, 0, "between its neighbours"),
                                    (0, 1, "first key is at 0 s"), (3, 9, "out of range")):
        with pytest.raises(InputError, match=message):
            session.set_time(index, seconds)
    assert session.times() == [0, 1.5, 6]  # a refused edit changes nothing


def test_set_time_on_a_spec_without_times_keys_them_where_the_camera_passes(tmp_path: Path) -> None:
    path = write_spec(tmp_path, SPEC.replace("times = [0, 2, 4]\n", "").replace("fps = 10", "fps = 10\nduration = 4"))
    session = EditSession.from_spec(path)
    passes = session.key_times()
    session.set_time(1, 1.0)
    assert session.times()[0] == 0 and session.times()[1] == 1.0
    assert session.times()[2] == pytest.approx(passes[2], abs=1e-6)
    assert session.problems() == []


def test_set_value_keys_a_fixed_fov_and_focus_one_key_per_position_key(spec: Path) -> None:
    session = EditSession.from_spec(spec)
    session.set_value("fov", 1, 30)
    assert session.keys("fov") == [50.0, 30.0, 50.0]  # the camera's fov (the default 50) at the other keys
    np.testing.assert_allclose(poses_at(session.shot(), session.key_times()).fov, [50.0, 30.0, 50.0], atol=1e-9)
    session.set_value("focus", 0, 4.5)
    assert session.keys("focus")[0] == 4.5 and len(session.keys("focus")) == 3
    session.set_value("roll", 2, -10)
    assert session.keys("roll") == [0, 5, -10]
    with pytest.raises(InputError, match="out of range"):
        session.set_value("fov", 3, 40)
    assert session.problems() == []
    session.add_key([9, 1.6, 1], [12, 1, 0])  # a new key copies its neighbour's fov and focus
    assert session.keys("fov")[-1] == 50.0 and session.keys("focus")[-1] == session.keys("focus")[-2]


def test_set_duration_stretches_the_key_times(spec: Path) -> None:
    session = EditSession.from_spec(spec)
    session.set_duration(8)
    assert session.times() == [0, 4, 8] and session.shot().output.duration == 8.0
    with pytest.raises(InputError, match="positive duration"):
        session.set_duration(0)


def test_undo_and_redo_every_verb_back_to_the_same_text(spec: Path) -> None:
    session = EditSession.from_spec(spec)
    texts = [session.document.as_string()]
    edits = [lambda: session.add_key([9, 1.6, 1], [12, 1, 0]),
             lambda: session.move_key("position", 0, [-7, 1, 0]),
             lambda: session.set_value("fov", 1, 35),
             lambda: session.set_time(1, 2.5),
             lambda: session.set_duration(10),
             lambda: session.set_option("path.timing", "ease-in"),
             lambda: session.delete_key("position", 1)]
    for edit in edits:
        edit()
        session._last_step = (None, 0.0)  # each a separate step, however fast the test runs
        texts.append(session.document.as_string())
    assert session.can_undo and not session.can_redo
    for text in reversed(texts[:-1]):
        assert session.undo()
        assert session.document.as_string() == text
    assert not session.undo() and not session.modified
    for text in texts[1:]:
        assert session.redo()
        assert session.document.as_string() == text
    assert not session.redo()
    session.undo()
    session.move_key("roll", 0, 3)  # a new edit: what was undone can no longer be redone
    assert not session.can_redo


def test_one_field_edited_again_and_again_is_one_undo_step(spec: Path) -> None:
    session = EditSession.from_spec(spec)
    original = session.document.as_string()
    for value in (4, 40, 41):  # typed digit by digit, or a gizmo's drag
        session.set_value("fov", 1, value)
    session.move_key("position", 1, [0, 2, 0])
    assert session.keys("fov")[1] == 41.0
    session.undo()
    assert session.keys("fov")[1] == 41.0 and session.keys("position")[1] == [-2, 1.8, 0.5]
    session.undo()
    assert session.document.as_string() == original


def test_object_keys_add_move_time_and_delete_like_the_cameras(tmp_path: Path) -> None:
    text = (ROOT / "scenes" / "chase" / "chase.toml").read_text(encoding="utf-8")
    path = tmp_path / "chase.toml"
    path.write_text(text.replace('dir = "../../renders/chase"', 'dir = "renders"'), encoding="utf-8")
    session = EditSession.from_spec(path)
    assert session.keys("position", owner="car")[1] == [1.0, 0.0, -0.4]
    session.move_key("position", 3, [9.0, 0.0, 0.6], owner="car")
    assert session.add_object_key("car", [12.0, 0.0, 0.6]) == 4
    # one more interval of 3 s after the last key, then every time stretched to end with the 8 s shot
    np.testing.assert_allclose(session.times(owner="car"), np.array([0, 3.5, 5, 8, 11]) * 8 / 11, rtol=1e-6)
    session.set_time(1, 3.0, owner="car")
    with pytest.raises(InputError, match="last key is at the shot's end"):
        session.set_time(4, 7.0, owner="car")
    before = session.times(owner="car")
    session.delete_key("position", 0, owner="car")
    expected = (np.array(before[1:]) - before[1]) * 8 / (before[-1] - before[1])
    np.testing.assert_allclose(session.times(owner="car"), expected, rtol=1e-6)
    assert session.shot().output.duration == 8.0  # an object's times never change the shot's length
    assert session.problems() == []
    car = session.production().objects["car"]
    np.testing.assert_allclose(car[0, :3, 3], [1.0, 0.0, -0.4], atol=1e-9)  # the old key 1 is its start now
    np.testing.assert_allclose(car[-1, :3, 3], [12.0, 0.0, 0.6], atol=1e-9)  # and the added key its end
    with pytest.raises(InputError, match="no object 'bus'"):
        session.move_key("position", 0, [0, 0, 0], owner="bus")
    with pytest.raises(InputError, match="unknown channel 'fov'"):
        session.move_key("fov", 0, 30, owner="car")
    session.save()
    saved = load_spec(path)
    assert saved.objects[0].position.times == session.times(owner="car")


def test_the_saved_spec_films_the_sessions_poses(spec: Path) -> None:
    from flythrough.run.targets import Sampling, load_target

    session = EditSession.from_spec(spec)
    session.set_value("fov", 1, 35)
    session.set_time(1, 2.5)
    session.save()
    ours = session.production()
    theirs = load_target(str(spec), output=None, sampling=Sampling()).production
    np.testing.assert_allclose(theirs.camera_to_world, ours.camera_to_world, atol=1e-12, rtol=0)
    np.testing.assert_allclose(theirs.fov, ours.fov, atol=1e-12, rtol=0)


def test_render_frame_is_the_renders_own_frame(spec: Path, tmp_path: Path) -> None:
    from PIL import Image

    from flythrough.run.driver import RenderOptions, render_frames
    from flythrough.run.targets import Sampling, load_target

    session = EditSession.from_spec(spec)
    image = session.render_frame(20, size=(160, 90))
    assert image.shape == (90, 160, 3) and image.std() > 10  # not a blank frame
    session.save()
    target = load_target(str(spec), output=tmp_path / "out", sampling=Sampling(size=(160, 90)))
    render_frames(target.scene, target.production, RenderOptions(out_dir=tmp_path / "out", frames="20:21",
                                                                  quiet=True))
    rendered = np.asarray(Image.open(tmp_path / "out" / target.production.pattern.format(index=20)).convert("RGB"))
    np.testing.assert_array_equal(image, rendered)
    with pytest.raises(InputError, match="frame 40 does not exist"):
        session.render_frame(40, size=(160, 90))


def test_a_longer_shot_stretches_the_objects_times_with_it(tmp_path: Path) -> None:
    text = (ROOT / "scenes" / "chase" / "chase.toml").read_text(encoding="utf-8")
    path = tmp_path / "chase.toml"
    path.write_text(text.replace('dir = "../../renders/chase"', 'dir = "renders"'), encoding="utf-8")
    session = EditSession.from_spec(path)
    session.add_key([0.4, 2.6, -4.0], [0.0, 0.6, 1.5])  # one more camera interval: the shot is 10.5 s now
    assert session.times() == [0, 3, 5.5, 8, 10.5]
    np.testing.assert_allclose(session.times(owner="car"), np.array([0, 3.5, 5, 8]) * 10.5 / 8, rtol=1e-6)
    session.set_duration(5.25)
    np.testing.assert_allclose(session.times(owner="car"), np.array([0, 3.5, 5, 8]) * 5.25 / 8, rtol=1e-6)
    assert session.problems() == []


def test_a_click_ray_meets_the_mesh_where_the_box_face_is(tmp_path: Path) -> None:
    import trimesh

    box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))  # faces at x, y, z = +-1
    box.export(tmp_path / "box.ply")
    session = EditSession.from_mesh(tmp_path / "box.ply")
    hit = session.surface_point([5, 0.3, -0.2], [-2, 0, 0])
    np.testing.assert_allclose(hit, [1, 0.3, -0.2], atol=1e-5)  # the ray query works in float32
    hit = session.surface_point([0.5, 6, 0.5], [0, -1, 0.05])  # slanted: meets y = 1 five units down
    np.testing.assert_allclose(hit, [0.5, 1.0, 0.75], atol=1e-5)
    assert session.surface_point([5, 0, 0], [1, 0, 0]) is None  # looking away from the box
    assert session.surface_point([5, 0, 0], [0, 0, 0]) is None  # no direction: no ray


def test_the_draft_video_has_every_frame_at_the_size_and_rate_of_the_shot(spec: Path) -> None:
    import imageio.v2 as imageio

    session = EditSession.from_spec(spec)
    session.set_duration(1.5)  # 15 frames at 10 fps
    done: list[tuple[int, int]] = []
    video = session.draft_video(size=(96, 54), progress=lambda n, total: done.append((n, total)))
    assert video == spec.parent / "renders" / "shot" / "draft.mp4"
    with imageio.get_reader(video, "ffmpeg") as reader:
        frames, fps = [np.asarray(f) for f in reader], reader.get_meta_data()["fps"]
    assert len(frames) == 15 and frames[0].shape == (54, 96, 3) and fps == 10
    assert done == [(12, 15), (15, 15)]
    first = session.render_frame(0, size=(96, 54)).astype(np.float64)  # the shot has no blur: the same picture
    mse = np.mean((frames[0].astype(np.float64) - first) ** 2)
    assert 10 * np.log10(255**2 / mse) > 30  # PSNR in dB, after the video's lossy encoding


def test_set_time_on_a_closed_orbit_keeps_the_return_to_the_first_key(tmp_path: Path) -> None:
    session = EditSession.from_mesh(ROOT / "scenes" / "orbit" / "suzanne.ply", tmp_path / "orbit.toml")
    assert session.shot().path.closed and session.times() is None  # 8 keys, 6 s, passed every 0.75 s
    session.set_time(1, 1.0)
    assert session.times() == [0, 1.0, 1.5, 2.25, 3, 3.75, 4.5, 5.25, 6]  # nine: the last is the return to key 0
    assert session.problems() == []
    session.set_time(7, 5.5)
    assert session.times()[-2:] == [5.5, 6] and session.shot().output.duration == 6
