"""Scene checks on analytic scenes whose answers are known in closed form (flythrough.checks.geometry,
flythrough.checks.collide, flythrough.checks.scene_checks)."""

from __future__ import annotations

import json
from pathlib import Path

import factory
import numpy as np
import pytest
import trimesh
from render_helpers import MESHES

from flythrough.animation.camera import shot_times
from flythrough.checks.collide import Collider
from flythrough.checks.geometry import geometry_of, scene_geometry
from flythrough.checks.sampling import CHORD_FRACTION
from flythrough.checks.scene_checks import check_shot
from flythrough.cli import main
from flythrough.spec import load_spec, parse_spec

REPO = Path(__file__).resolve().parents[1]
EYE = np.eye(4)
MESH_FILES = ("Duck.glb", "BoxTextured.glb", "fuze.obj", "bunny.ply", "suzanne.ply")


def _box(size=(2.0, 2.0, 2.0), at=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    box = trimesh.creation.box(size)
    box.apply_translation(at)
    return box


def _wall(x: float, half: float = 2.0) -> trimesh.Trimesh:
    """One quad (two triangles) in the plane x = const: an open surface with no inside."""
    v = [[x, -half, -half], [x, half, -half], [x, half, half], [x, -half, half]]
    return trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False)


def _shot(keys, *, duration=2.0, fps=30.0, kind="linear", **path):
    """The shapes scene filmed along ``keys`` (linear by default) for ``duration`` seconds."""
    return factory.shot({"position": {"kind": kind, "keys": keys}, **path}, output={"duration": duration, "fps": fps})


def test_clearance_along_a_box_face_is_the_distance_to_it():
    d = 0.37
    geometry = geometry_of([("box", _box(), EYE)])
    shot = _shot([[-0.8, 1.0 + d, -0.5], [0.8, 1.0 + d, 0.6]])  # above the face y = 1, inside its outline
    check = check_shot(shot, geometry)
    np.testing.assert_allclose(check.frame_clearance, d, rtol=1e-6)
    assert check.min_clearance == pytest.approx(d, rel=1e-6)
    assert check.min_mesh == "box"
    assert not check.collisions and not check.errors


def test_a_straight_path_through_a_box_crosses_it_at_the_analytic_entry_and_exit():
    geometry = geometry_of([("Body", _box(), EYE)])
    shot = _shot([[-4.0, 0.1, 0.2], [4.0, 0.1, 0.2]], duration=2.0)  # 4 units/s: x = -4 + 4t
    check = check_shot(shot, geometry)
    step = np.diff(shot_times(shot)).max() / check.substeps
    kinds = [c.kind for c in check.collisions]
    assert kinds == ["crossing", "inside", "crossing"]
    entry, inside, leave = check.collisions
    assert entry.start_time == pytest.approx(0.75, abs=step)  # x = -1
    assert leave.start_time == pytest.approx(1.25, abs=step)  # x = +1
    assert inside.start_time == pytest.approx(0.75, abs=step) and inside.end_time == pytest.approx(1.25, abs=step)
    assert inside.mesh == "Body" and abs(inside.start_frame - 0.75 * 59 / 2) <= 1  # frames 2/59 s apart
    assert check.errors and "camera inside mesh 'Body'" in check.errors[1]


def test_a_path_starting_inside_a_sphere_is_inside_from_its_first_frame():
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    geometry = geometry_of([("ball", sphere, EYE)])
    shot = _shot([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]], duration=3.0)  # 1 unit/s, leaves near t = 1
    check = check_shot(shot, geometry)
    inside = [c for c in check.collisions if c.kind == "inside"]
    assert len(inside) == 1 and inside[0].start_time == 0.0 and inside[0].start_frame == 0
    assert inside[0].end_time == pytest.approx(1.0, abs=0.05)  # the polyhedron's radius is slightly below 1
    crossing = [c for c in check.collisions if c.kind == "crossing"]
    assert len(crossing) == 1 and crossing[0].start_time == pytest.approx(1.0, abs=0.05)


def test_a_thin_wall_crossed_between_two_frames_is_found():
    geometry = geometry_of([("wall", _wall(0.05), EYE)])
    shot = _shot([[-3.0, 0.0, 0.0], [3.0, 0.0, 0.0]], duration=1.0, fps=4.0)  # frames at x = -3, -1, 1, 3 ...
    check = check_shot(shot, geometry)
    assert [c.kind for c in check.collisions] == ["crossing"]  # an open wall has no inside
    crossing = check.collisions[0]
    assert crossing.start_time == pytest.approx((0.05 + 3.0) / 6.0, abs=1e-5)  # exact on the chord
    assert crossing.mesh == "wall"
    assert check.min_clearance > 0.9  # no frame is near the wall: only the segment test sees it


def test_a_look_at_point_behind_a_wall_is_occluded_only_while_the_wall_is_between():
    geometry = geometry_of([("wall", _wall(0.0, half=1.0), EYE)])
    # the camera moves along z at x = -2, looking at (2, 0, 0): the wall spans |z| <= 1
    shot = _shot([[-2.0, 0.0, -6.0], [-2.0, 0.0, 6.0]], duration=2.0, target=[2.0, 0.0, 0.0])
    check = check_shot(shot, geometry)
    assert len(check.occlusions) == 1
    hidden = check.occlusions[0]
    # the line of sight meets x = 0 at z_cam / 2, inside the wall while |z_cam| <= 2: z = -6 + 6t
    assert hidden.start_time == pytest.approx(4 / 6, abs=1 / 29) and hidden.end_time == pytest.approx(8 / 6, abs=1 / 29)
    assert hidden.mesh == "wall" and not check.collisions
    assert any("look-at point is hidden behind mesh 'wall'" in w for w in check.warnings)


def _model_scene() -> trimesh.Scene:
    """A glTF-like scene: a 'truck' node whose two unnamed wheel nodes (trimesh names them '0_1', '0_2') sit at
    z = +-1.5, and a top-level wall node left unnamed ('3') in the plane z = 4 beside it, at x = 3."""
    scene = trimesh.Scene()
    scene.graph.update(frame_to="truck", frame_from=scene.graph.base_frame)
    for name, z in (("0_1", 1.5), ("0_2", -1.5)):
        scene.add_geometry(_box((1.0, 1.0, 0.5)), node_name=name, geom_name=name, parent_node_name="truck",
                           transform=trimesh.transformations.translation_matrix([0.0, 0.0, z]))
    wall = trimesh.Trimesh([[2.0, -1.0, 4.0], [4.0, -1.0, 4.0], [4.0, 1.0, 4.0], [2.0, 1.0, 4.0]],
                           [[0, 1, 2], [0, 2, 3]], process=False)
    scene.add_geometry(wall, node_name="3", geom_name="wall")
    return scene


def test_a_point_inside_a_models_bounds_is_hidden_by_none_of_its_parts():
    geometry = scene_geometry(_model_scene(), file="truck.glb")
    assert geometry.models == ("truck",) * 2 + ("truck.glb/3",)
    assert geometry.names == ("truck.glb/0_1", "truck.glb/0_2", "truck.glb/3")  # the file's names, not trimesh's
    collider = Collider(geometry)
    # the truck's centre between its wheels, seen through the front wheel (z = 1.5): the truck's own
    hidden, _ = collider.blocked([[0.0, 0.0, 6.0]], [[0.0, 0.0, 0.0]])
    assert not hidden.any()
    # a point beside the front wheel at x = 3 is in no model's box but within the scene's: the scene's own
    hidden, _ = collider.blocked([[3.0, 0.0, 6.0]], [[3.0, 0.0, 1.5]])
    assert not hidden.any()
    # a point past the scene's bounds behind the wall is hidden by it, named after the file and its index
    hidden, blocker = collider.blocked([[3.0, 0.0, 6.0]], [[3.0, 0.0, -3.0]])
    assert hidden.tolist() == [True] and geometry.names[blocker[0]] == "truck.glb/3"


def test_an_orbit_of_a_scene_of_pieces_sees_its_centre():
    """Two boxes at x = +-2 and a camera circling the origin at radius 6: the centre is in neither box but is
    the scene's own (what an orbit of the whole scene looks at), so no box hides it."""
    geometry = geometry_of([("left", _box(at=(-2.0, 0.0, 0.0)), EYE), ("right", _box(at=(2.0, 0.0, 0.0)), EYE)])
    angles = np.linspace(0.0, 2 * np.pi, 64)
    eyes = np.stack([6 * np.cos(angles), np.zeros_like(angles), 6 * np.sin(angles)], axis=1)
    hidden, _ = Collider(geometry).blocked(eyes, np.zeros_like(eyes))
    assert not hidden.any()
    # the same look-at point on the right box: the left box hides it while the camera is behind it (x < -2)
    hidden, blocker = Collider(geometry).blocked(eyes, np.tile([2.0, 0.0, 0.0], (len(eyes), 1)))
    behind = np.abs(eyes[:, 2]) < 0.99 * 6 * 1.0 / np.hypot(4.0, 1.0)  # lines through the left box's face
    assert hidden[eyes[:, 0] > 0].sum() == 0 and hidden[(eyes[:, 0] < 0) & behind].all()
    assert {geometry.names[b] for b in blocker[hidden]} == {"left"}


def test_one_stretch_behind_several_meshes_is_one_warning_with_its_frame_count():
    """Two walls side by side (z in [-1, 0] and [0, 1]) between a camera moving along z and its target: the
    point is hidden for one stretch, behind 'a' then 'b': one warning naming both, with the frames counted."""
    a = trimesh.Trimesh([[0, -1, -1], [0, 1, -1], [0, 1, 0], [0, -1, 0]], [[0, 1, 2], [0, 2, 3]], process=False)
    b = trimesh.Trimesh([[0, -1, 0], [0, 1, 0], [0, 1, 1], [0, -1, 1]], [[0, 1, 2], [0, 2, 3]], process=False)
    geometry = geometry_of([("a", a, EYE), ("b", b, EYE)])
    shot = _shot([[-2.0, 0.0, -6.0], [-2.0, 0.0, 6.0]], duration=2.0, target=[2.0, 0.0, 0.0])
    check = check_shot(shot, geometry)
    assert [o.mesh for o in check.occlusions] == ["a", "b"]  # --json keeps each mesh's interval
    hidden = [w for w in check.warnings if "hidden" in w]
    assert len(hidden) == 1 and "behind meshes 'a', 'b' from t = 0.6" in hidden[0]
    frames = check.occlusions[-1].end_frame - check.occlusions[0].start_frame + 1
    assert hidden[0].endswith(f": {frames} frames") and 19 <= frames <= 21  # |z_cam| <= 2 for 2/3 s, 59 frames/2 s


def test_an_open_mesh_gives_clearance_and_crossings_but_never_inside():
    box = _box()
    open_box = trimesh.Trimesh(box.vertices, box.faces[2:], process=False)  # one face of the cube missing
    geometry = geometry_of([("open", open_box, EYE), ("closed", _box(at=(5.0, 0.0, 0.0)), EYE)])
    assert geometry.closed.tolist() == [False, True]
    collider = Collider(geometry)
    assert collider.inside([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]]).tolist() == [-1, 1]
    distance, nearest = collider.clearance([[0.0, 0.0, 0.0], [0.0, 3.0, 0.0]])
    assert nearest.tolist() == [0, 0]
    np.testing.assert_allclose(distance, [1.0, 2.0], rtol=1e-12)


def test_flat_shaded_closed_meshes_are_closed_and_inside_out_ones_are_turned():
    box = _box()
    box.unmerge_vertices()  # every face its own vertices, as the built-in scenes draw them
    inverted = _box(at=(5.0, 0.0, 0.0))
    inverted.invert()
    geometry = geometry_of([("flat", box, EYE), ("inverted", inverted, EYE)])
    assert geometry.closed.all()
    assert Collider(geometry).inside([[0.1, 0.2, 0.3], [5.1, 0.0, 0.0], [2.5, 0, 0]]).tolist() == [0, 1, -1]


def test_transforms_place_parts_in_the_world():
    moved = np.eye(4)
    moved[:3, 3] = [10.0, 0.0, 0.0]
    collider = Collider(geometry_of([("box", _box(), moved)]))
    assert collider.clearance([[10.0, 3.0, 0.0]])[0][0] == pytest.approx(2.0)


def test_the_sampling_rule_keeps_chords_within_the_stated_fraction():
    shot = _shot([[0, 0, 0], [4, 0, 3], [8, 0, 0], [4, 0, -3]], kind="catmull-rom", duration=1.0, fps=6.0,
                 closed=True)
    from flythrough.animation.rig import Rig
    from flythrough.checks.sampling import sample_times

    rig = Rig(shot.path, duration=1.0)
    times, m = sample_times(shot, rig)
    assert m > 1  # 6 frames on a loop: the frame chords cut corners
    points = rig.evaluate("position", times)
    middle = rig.evaluate("position", 0.5 * (times[1:] + times[:-1]))
    deviation = np.linalg.norm(middle - 0.5 * (points[1:] + points[:-1]), axis=1)
    frames = rig.evaluate("position", np.append(shot_times(shot), 1.0))
    step = np.repeat(np.linalg.norm(np.diff(frames, axis=0), axis=1), m)
    assert (deviation <= CHORD_FRACTION * step + 1e-12).all()


def test_the_near_plane_never_cuts_and_a_fixed_near_that_cuts_is_reported():
    geometry = geometry_of([("box", _box(), EYE)])
    path = {"target": [0.0, 0.0, 0.0]}
    auto = check_shot(_shot([[-3.0, 1.05, 0.0], [3.0, 1.05, 0.0]], **path), geometry)
    assert (auto.near < auto.frame_clearance).all() and not auto.near_cuts
    data = {"scene": {"builtin": "shapes"}, "output": {"duration": 2.0}, "camera": {"near": 0.2},
            "path": {"position": {"kind": "linear", "keys": [[-3.0, 1.05, 0.0], [3.0, 1.05, 0.0]]}, **path}}
    fixed = check_shot(parse_spec(data, source=Path("/tmp/x.toml")), geometry)
    assert len(fixed.near_cuts) == 1 and "near plane cuts" in fixed.warnings[-1]
    cut = fixed.near_cuts[0]
    # the distance to the box's top edge at x = -1 falls below 0.2 at x = -1 - sqrt(0.2² - 0.05²); x = -3 + 3t
    assert cut.start_time == pytest.approx((2.0 - np.sqrt(0.2**2 - 0.05**2)) / 3.0, abs=1 / 59)


def test_clearance_violations_and_the_policies():
    geometry = geometry_of([("box", _box(), EYE)])
    keys = [[-3.0, 1.1, 0.0], [3.0, 1.1, 0.0]]
    data = {"scene": {"builtin": "shapes"}, "output": {"duration": 2.0}, "camera": {"clearance": 0.25},
            "path": {"position": {"kind": "linear", "keys": keys}, "collisions": "warn"}}
    check = check_shot(parse_spec(data, source=Path("/tmp/x.toml")), geometry)
    assert [c.kind for c in check.collisions] == ["clearance"] and not check.errors
    # clearance < 0.25 where the distance to the box's edge region is below it: |x| <= 1 + sqrt(0.25² - 0.1²)
    edge = 1.0 + np.sqrt(0.25**2 - 0.1**2)
    assert check.collisions[0].start_time == pytest.approx((3.0 - edge) / 3.0, abs=1 / 29)
    assert "camera.clearance = 0.25" in check.warnings[0]
    data["path"]["collisions"] = "allow"
    allowed = check_shot(parse_spec(data, source=Path("/tmp/x.toml")), geometry)
    assert allowed.collisions and not allowed.warnings and not allowed.errors


def test_the_demo_spec_is_collision_free(capsys):
    assert main(["validate", str(REPO / "scenes/demo/demo.toml"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["collisions"] == [] and summary["errors"] == []
    assert summary["clearance"]["min"] == pytest.approx(0.6386, abs=1e-3)  # stated in the README
    assert set(summary) >= {"frames", "duration", "length", "speed", "clearance", "collisions", "occlusions",
                            "warnings", "errors"}


@pytest.mark.parametrize("spec", sorted(p.relative_to(REPO).as_posix() for p in REPO.glob("scenes/*/*.toml")))
def test_every_example_scene_validates_without_a_warning(spec, capsys):
    assert main(["validate", str(REPO / spec), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["warnings"] == [] and summary["errors"] == []


@pytest.mark.parametrize("scene", ["gallery", "shapes", "traffic", *(f"mesh:{m}" for m in MESH_FILES)])
def test_an_init_orbit_validates_without_a_warning(scene, tmp_path, capsys):
    """The orbit ``init`` writes looks at the scene's centre, inside it by design: nothing there is an obstacle."""
    source = scene.removeprefix("mesh:")
    if scene.startswith("mesh:"):
        if not (MESHES / source).is_file():
            pytest.skip(f"shared mesh {MESHES / source} is absent")
        source = str(MESHES / source)
    assert main(["init", source, "-o", str(tmp_path / "orbit.toml")]) == 0
    capsys.readouterr()
    assert main(["validate", str(tmp_path / "orbit.toml"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["warnings"] == [] and summary["errors"] == []


def test_validate_json_lists_collisions_and_exits_2(tmp_path, capsys):
    spec = tmp_path / "through.toml"
    spec.write_text('[scene]\nbuiltin = "shapes"\n[output]\nduration = 2.0\n[path]\ntarget = [0, 0.5, 0]\n'
                    '[path.position]\nkind = "linear"\nkeys = [[-4, 0.5, 0.3], [4, 0.5, 0.3]]\n')
    assert main(["validate", str(spec), "--json"]) == 2
    summary = json.loads(capsys.readouterr().out)
    inside = [c for c in summary["collisions"] if c["kind"] == "inside"]
    assert [c["mesh"] for c in inside] == ["red cube", "blue cylinder"]
    cube = inside[0]  # the red cube spans x in [-2, -1]; the camera runs x = -4 + 4t
    assert cube["start_time"] == pytest.approx(0.5, abs=1 / 59) and cube["end_time"] == pytest.approx(0.75, abs=1 / 59)
    assert set(cube) == {"kind", "start_time", "end_time", "start_frame", "end_frame", "mesh", "object"}
    assert cube["object"] is None  # the static scene
    assert summary["errors"]
    assert main(["render", str(spec), "-o", str(tmp_path / "out")]) == 2  # refused before any frame
    assert "not rendered" in capsys.readouterr().err and not (tmp_path / "out").exists()


def test_validate_reports_a_mesh_file_that_is_not_a_mesh(tmp_path, capsys):
    (tmp_path / "model.ply").write_text("this is not a mesh\n")
    spec = tmp_path / "shot.toml"
    spec.write_text('[scene]\nmesh = "model.ply"\n[output]\nduration = 1.0\n'
                    '[path.position]\nkeys = [[0, 0, 5], [1, 0, 5]]\n')
    assert main(["validate", str(spec)]) == 2
    err = capsys.readouterr().err
    assert "model.ply" in err and "not a readable ply file" in err and "Traceback" not in err


def test_poses_carry_the_clearance(tmp_path):
    out = tmp_path / "poses.json"
    assert main(["poses", str(REPO / "scenes/demo/demo.toml"), "-o", str(out)]) == 0
    frames = json.loads(out.read_text())["frames"]
    shot = load_spec(REPO / "scenes/demo/demo.toml")
    assert len(frames) == shot.output.frames and min(f["clearance"] for f in frames) >= 0.6386 - 1e-3
    csv = tmp_path / "poses.csv"
    assert main(["poses", str(REPO / "scenes/demo/demo.toml"), "-o", str(csv)]) == 0
    header, first = csv.read_text().splitlines()[:2]
    assert header.endswith(",clearance") and float(first.split(",")[-1]) == pytest.approx(frames[0]["clearance"])


def test_clearance_on_a_big_mesh_equals_the_unculled_answer():
    """Over 20 000 triangles clearance looks only at the triangles near each run of path samples: same answer."""
    sphere = trimesh.creation.icosphere(subdivisions=6)  # 81 920 triangles
    n = sphere.vertices
    bumpy = trimesh.Trimesh(n * (1 + 0.08 * np.sin(9 * n[:, :1]) * np.cos(4 * n[:, 1:2])), sphere.faces)
    wall = _wall(3.0, half=0.5)  # two large triangles far from the rest: always candidates
    collider = Collider(geometry_of([("ball", bumpy, EYE), ("wall", wall, EYE)]))
    angle = np.linspace(0.0, 3.0 * np.pi, 700)
    path = np.column_stack([1.6 * np.cos(angle), 0.5 * np.sin(3 * angle), 1.6 * np.sin(angle)])
    path[::97] = [2.9, 0.0, 0.0]  # some samples next to the wall
    distance, nearest = collider.clearance(path)
    collider._candidates = lambda points: None  # the whole mesh
    everything, which = collider.clearance(path)
    np.testing.assert_array_equal(distance, everything)
    np.testing.assert_array_equal(nearest, which)
    unit = path[1:30] / np.linalg.norm(path[1:30], axis=1)[:, None]
    start, end = 0.85 * unit, 1.2 * unit  # short radial chords through the bumpy surface, all on one side
    fraction, component = collider.first_hit(start, end)
    assert len(collider._within(start.min(axis=0), end.max(axis=0))) < len(collider.geometry.faces) // 2
    collider._within = lambda low, high, exclude=None: np.arange(len(collider.geometry.faces))
    np.testing.assert_array_equal((fraction, component), collider.first_hit(start, end))
    assert np.isfinite(fraction).all() and (component == 0).all()
    reference = trimesh.proximity.closest_point(bumpy, path[1:6])[1]  # samples far from the wall
    np.testing.assert_allclose(distance[1:6], reference, rtol=1e-9)
    assert distance[0] == pytest.approx(0.1) and nearest[0] == collider.geometry.names.index("wall")


def test_inside_matches_closed_forms_near_edges_corners_and_saddles():
    """Nearest points on edges and vertices (a cube's corners, a torus's saddles) decide by pseudo-normals."""
    rng = np.random.default_rng(7)
    # a regular tetrahedron: its face normals are 109.5 degrees apart, so one face's side misjudges points
    # whose nearest point is on an edge or corner
    corners = np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])
    tetrahedron = trimesh.Trimesh(corners, [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    points = rng.uniform(-1.8, 1.8, size=(4000, 3))
    # the face opposite corner i lies in the plane x . (-corner_i) = 1, outward normal -corner_i (length sqrt 3)
    margin = (points @ -corners.T - 1.0) / np.sqrt(3.0)  # signed distance to each face's plane
    points, margin = points[np.abs(margin).min(axis=1) > 1e-3], margin[np.abs(margin).min(axis=1) > 1e-3]
    collider = Collider(geometry_of([("tetrahedron", tetrahedron, EYE)]))
    np.testing.assert_array_equal(collider.inside(points), np.where((margin < 0).all(axis=1), 0, -1))

    torus = trimesh.creation.torus(major_radius=1.0, minor_radius=0.4, major_sections=96, minor_sections=48)
    points = rng.uniform(-1.6, 1.6, size=(3000, 3)) * [1, 1, 0.4]
    tube = (np.hypot(points[:, 0], points[:, 1]) - 1.0) ** 2 + points[:, 2] ** 2
    points = points[np.abs(np.sqrt(tube) - 0.4) > 0.01]  # clear of the polygonal approximation's error
    inside = Collider(geometry_of([("ring", torus, EYE)])).inside(points)
    ring = (np.hypot(points[:, 0], points[:, 1]) - 1.0) ** 2 + points[:, 2] ** 2 < 0.4**2
    np.testing.assert_array_equal(inside, np.where(ring, 0, -1))


def test_the_timing_preview_plots_the_clearance_and_its_threshold():
    from flythrough.preview.timing import ClearanceData, timing_figure
    from flythrough.run.pipeline import produce

    keys = [[-3.0, 1.5, 0.0], [3.0, 1.5, 0.0]]
    data = {"scene": {"builtin": "shapes"}, "output": {"duration": 2.0}, "camera": {"clearance": 0.4},
            "path": {"position": {"kind": "linear", "keys": keys}, "collisions": "warn"}}
    shot = parse_spec(data, source=Path("/tmp/x.toml"))
    check = produce(shot).check
    figure = timing_figure(shot, clearance=ClearanceData(time=shot_times(shot), clearance=check.frame_clearance,
                                                         near=check.near, threshold=0.4))
    panel = next(ax for ax in figure.axes if ax.get_title() == "clearance")
    line = next(a for a in panel.get_children() if a.get_gid() == "clearance")
    np.testing.assert_allclose(line.get_ydata(), check.frame_clearance)
    threshold = next(a for a in panel.get_children() if a.get_gid() == "threshold")
    assert threshold.get_ydata()[0] == 0.4
    assert check.frame_clearance.min() == pytest.approx(0.3, abs=1e-9)  # over the blue cylinder's top, y = 1.2


@pytest.mark.parametrize(("field", "value", "message"), [
    ("camera.clearance", -1, "camera.clearance: expected a number greater than or equal to 0, got -1"),
    ("camera.clearance", "abc", "camera.clearance: expected a valid number, got 'abc'"),
    ("camera.clearance", float("nan"), "camera.clearance: expected a finite number"),
    ("path.collisions", "eror", "path.collisions: expected 'error', 'warn' or 'allow', got 'eror' "
                                "(did you mean 'error'?)"),
])
def test_bad_policy_fields_name_the_field(field, value, message):
    from flythrough.errors import SpecError

    table, key = field.split(".")
    data = {"scene": {"builtin": "shapes"}, "output": {"duration": 1.0}, "camera": {},
            "path": {"position": {"keys": [[0, 0, 5], [1, 0, 5]]}}}
    data[table][key] = value
    with pytest.raises(SpecError) as error:
        parse_spec(data, source=Path("/tmp/x.toml"))
    assert any(problem.startswith(message) for problem in error.value.problems), error.value.problems
