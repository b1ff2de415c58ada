"""The golden flight: every pose of the demo shot, as ``flythrough poses scenes/demo/demo.toml --format json``
writes them, matches tests/golden/demo_poses.json within 1e-9, so any change in the curve, timing or camera
maths shows up, with the first frame and field that differ."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import golden
import pytest
from golden import POSE_TOLERANCE, check_poses, read_poses

from flythrough.cli import main

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

DEMO = Path(__file__).resolve().parents[1] / "scenes" / "demo" / "demo.toml"


def _export(spec: Path, out_dir: Path) -> dict:
    """The pose table `flythrough poses SPEC -o FILE --format json` writes, without the per-frame clearance: this
    golden pins the curve, timing and camera maths; clearance is geometry, pinned by analytic scenes in
    tests/test_collide.py."""
    out = out_dir / "poses.json"
    assert main(["poses", str(spec), "-o", str(out), "--format", "json"]) == 0
    table = json.loads(out.read_text(encoding="utf-8"))
    for frame in table["frames"]:
        frame.pop("clearance", None)
    return table


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> dict:
    return _export(DEMO, tmp_path_factory.mktemp("poses"))


def test_demo_flight_matches_its_golden_poses(demo, update_golden):
    check_poses("demo_poses", demo, update=update_golden)


def test_golden_flight_is_the_demo_shot():
    # the committed table is what the spec says: 8 s at 30 fps, ends at the first and last keys
    spec = tomllib.loads(DEMO.read_text(encoding="utf-8"))
    table = read_poses("demo_poses")
    frames = table["frames"]
    output, path = spec["output"], spec["path"]
    assert (table["width"], table["height"], table["fps"]) == (output["width"], output["height"], output["fps"])
    assert len(frames) == round(output["duration"] * output["fps"])
    assert [f["index"] for f in frames] == list(range(len(frames)))
    assert frames[0]["time"] == 0.0 and frames[-1]["time"] == pytest.approx(output["duration"], abs=1e-12)
    for frame, key in ((frames[0], 0), (frames[-1], -1)):
        assert frame["position"] == pytest.approx(path["position"]["keys"][key], abs=1e-12)
        assert frame["look_at"] == pytest.approx(path["look_at"]["keys"][key], abs=1e-12)
        assert [row[3] for row in frame["camera_to_world"][:3]] == pytest.approx(frame["position"], abs=0)
    assert {f["fov"] for f in frames} == {spec["camera"]["fov"]}


def _changed(table: dict, frame: int, field: str, delta: float) -> dict:
    changed = copy.deepcopy(table)
    entry = changed["frames"][frame]
    if field == "camera_to_world":
        entry[field][0][3] += delta
    else:
        entry[field] += delta
    return changed


@pytest.mark.parametrize(
    ("field", "where"),
    [("camera_to_world", r"frames\[17\]\.camera_to_world\[0\]\[3\]"), ("fov", r"frames\[17\]\.fov"),
     ("time", r"frames\[17\]\.time")],
)
def test_a_change_beyond_the_tolerance_fails_naming_the_first_frame_and_field(demo, field, where, monkeypatch,
                                                                            tmp_path):
    monkeypatch.setattr(golden, "GOLDEN", tmp_path)
    check_poses("flight", demo, update=True)
    check_poses("flight", _changed(demo, 17, field, 0.5 * POSE_TOLERANCE), update=False)  # within: passes
    twice = _changed(_changed(demo, 17, field, 2 * POSE_TOLERANCE), 30, "fov", 1.0)
    with pytest.raises(pytest.fail.Exception, match=rf"first at {where}: .* \(2 of 240 frames differ\)"):
        check_poses("flight", twice, update=False)


def test_a_missing_frame_or_golden_file_fails(demo, monkeypatch, tmp_path):
    monkeypatch.setattr(golden, "GOLDEN", tmp_path)
    with pytest.raises(pytest.fail.Exception, match=r"demo_poses.json is missing: create it with .*--update-golden"):
        check_poses("demo_poses", demo, update=False)
    check_poses("demo_poses", demo, update=True)
    shorter = copy.deepcopy(demo)
    del shorter["frames"][-1]
    with pytest.raises(pytest.fail.Exception, match=r"first at frames: 239 entries instead of 240"):
        check_poses("demo_poses", shorter, update=False)


@pytest.mark.parametrize(
    ("old", "new"),
    [
        ('timing = "ease-in-out"', 'timing = "constant"'),  # the timing model
        ("alpha = 0.5 ", "alpha = 0.49"),  # the curve family's parameter
        ("fov = 55.0", "fov = 55.000001"),  # a millionth of a degree
    ],
    ids=["timing", "curve", "fov"],
)
def test_golden_flight_catches_a_changed_shot(old, new, tmp_path):
    text = DEMO.read_text(encoding="utf-8")
    assert old in text
    spec = tmp_path / "demo.toml"
    spec.write_text(text.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(pytest.fail.Exception, match=r"poses differ from .*demo_poses\.json"):
        check_poses("demo_poses", _export(spec, tmp_path), update=False)
