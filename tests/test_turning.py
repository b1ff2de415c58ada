"""Turn rate of the view: measured against a closed form, capped, and re-paced under the cap."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from factory import spec_dict, write_spec

from flythrough.animation.camera import shot_poses, shot_times
from flythrough.animation.rig import Rig
from flythrough.animation.turning import frame_turn_rates, paced, violations
from flythrough.cli import main
from flythrough.errors import SpecError
from flythrough.spec import parse_spec

HALF, DEPTH, DURATION = 4.0, 1.5, 4.0
HEIGHT = 6.0  # above every object of the built-in 'shapes' scene: the scene checks pass
SOURCE = Path("/tmp/flythrough-test/turn.toml")


def _pass_by(**path: object) -> dict:
    """A straight constant-speed pass from x = -HALF to +HALF, looking at a point DEPTH off the line."""
    return spec_dict({"target": [0.0, HEIGHT, -DEPTH], "timing": "constant",
                      "position": {"kind": "linear", "keys": [[-HALF, HEIGHT, 0.0], [HALF, HEIGHT, 0.0]]}, **path},
                     output={"fps": 25.25, "frames": 101, "width": 64, "height": 48})


def _analytic(time: np.ndarray, duration: float) -> np.ndarray:
    """d(angle)/dt of the view from (x(t), h, 0) to (0, h, -DEPTH): v DEPTH / (DEPTH^2 + x^2), in deg/s."""
    speed = 2 * HALF / duration
    x = -HALF + speed * time
    return np.degrees(speed * DEPTH / (DEPTH**2 + x**2))


def test_a_pan_past_a_target_turns_as_the_closed_form_says():
    shot = parse_spec(_pass_by(), source=SOURCE)
    turning = frame_turn_rates(shot)
    expected = _analytic(shot_times(shot), shot.output.duration)
    np.testing.assert_allclose(turning.rate, expected, rtol=1e-6)
    assert turning.frame == 50 and turning.time == pytest.approx(shot.output.duration / 2)
    assert turning.max == pytest.approx(math.degrees(2 * HALF / shot.output.duration / DEPTH), rel=1e-6)


def test_validate_reports_the_turn_rate_in_text_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    spec = write_spec(tmp_path, _pass_by(), name="pan.toml")
    assert main(["validate", str(spec)]) == 0
    assert "turn rate  max 76.39 deg/s at 2.000 s (frame 50)" in capsys.readouterr().out
    assert main(["validate", str(spec), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["turn_rate"]["frame"] == 50 and report["turn_rate"]["time"] == pytest.approx(2.0)
    assert report["turn_rate"]["max"] == pytest.approx(math.degrees(2 * HALF / DURATION / DEPTH), rel=1e-6)
    assert report["errors"] == [] and report["frames"] == 101


def test_a_cap_below_the_peak_is_an_error_naming_the_frames(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    shot = parse_spec(_pass_by(max_turn_rate=40.0), source=SOURCE)
    problems = violations(shot, frame_turn_rates(shot))
    # 40 deg/s = v DEPTH / (DEPTH^2 + x^2) at |x| = sqrt(v DEPTH / rad(40) - DEPTH^2).
    x = math.sqrt(2 * HALF / DURATION * DEPTH / math.radians(40.0) - DEPTH**2)
    first, last = math.ceil((HALF - x) / (2 * HALF) * 100), math.floor((HALF + x) / (2 * HALF) * 100)
    assert len(problems) == 1 and f"(frames {first}-{last})" in problems[0]
    assert problems[0].startswith("path.max_turn_rate: the view turns at up to 76.39 deg/s, above the cap of 40")
    spec = write_spec(tmp_path, _pass_by(max_turn_rate=40.0), name="capped.toml")
    assert main(["validate", str(spec)]) == 2
    assert "path.max_turn_rate" in capsys.readouterr().err
    assert main(["validate", str(spec), "--json"]) == 2
    assert json.loads(capsys.readouterr().out)["errors"] == problems


@pytest.mark.parametrize("cap", [60.0, 20.0])
def test_retime_keeps_every_frame_under_the_cap(cap: float):
    written = parse_spec(_pass_by(max_turn_rate=cap, retime=True), source=SOURCE)
    shot = paced(written)
    turning = frame_turn_rates(shot)
    assert turning.max <= cap and violations(shot, turning) == []
    # The view sweeps 2 atan(HALF / DEPTH) = 139 degrees: at 60 deg/s that takes 2.3 s of the 4 (the rest at up
    # to twice the speed: kept); at 20 deg/s it takes 7 s: the shot grows.
    minimum = 2 * math.degrees(math.atan(HALF / DEPTH)) / cap
    if cap == 60.0:
        assert shot.output.duration == DURATION and shot.output.frames == 101
    else:
        assert shot.output.duration > max(DURATION, minimum) and shot.output.frames > 101
    # The distance-time curve stays monotone and C1: position along x rises, its speed has no jumps.
    time = np.linspace(0.0, shot.output.duration, 4001)
    speed = Rig(shot.path, duration=shot.output.duration).speed(time)
    assert (speed > 0).all() and np.abs(np.diff(speed)).max() < 0.01 * speed.max()
    x = shot_poses(shot).position[:, 0]
    assert (np.diff(x) > 0).all() and x[0] == -HALF and x[-1] == pytest.approx(HALF, abs=1e-9)


def test_retime_needs_a_cap_and_no_key_times():
    with pytest.raises(SpecError, match=r"path\.retime: needs max_turn_rate"):
        parse_spec(_pass_by(retime=True), source=SOURCE)
    timed = _pass_by(retime=True, max_turn_rate=10.0)
    timed["path"]["position"]["times"] = [0.0, 4.0]
    timed["output"] = {"fps": 25.25, "width": 64, "height": 48}
    with pytest.raises(SpecError, match=r"path\.retime: re-paces the whole shot, so it cannot keep position\.times"):
        parse_spec(timed, source=SOURCE)


def test_render_refuses_a_shot_above_the_cap_before_rendering(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    spec = write_spec(tmp_path, _pass_by(max_turn_rate=40.0), name="capped.toml")
    assert main(["render", str(spec), "--quiet"]) == 2
    assert "path.max_turn_rate: the view turns at up to 76.39 deg/s" in capsys.readouterr().err
    assert not (tmp_path / "renders").exists()


def test_the_collisions_policy_judges_turns_too(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    for policy, status in (("warn", 0), ("allow", 0), ("error", 2)):
        spec = write_spec(tmp_path, _pass_by(max_turn_rate=40.0, collisions=policy), name=f"{policy}.toml")
        assert main(["validate", str(spec), "--json"]) == status
        report = json.loads(capsys.readouterr().out)
        turning = [m for m in report["warnings"] + report["errors"] if m.startswith("path.max_turn_rate")]
        assert len(turning) == (0 if policy == "allow" else 1)
        assert (turning[0] in report["warnings"]) == (policy == "warn") if turning else True


def test_validate_says_when_retime_kept_or_grew_the_duration(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    for cap, said in ((60.0, "the duration is kept (4 s)"), (20.0, "the duration grew from 4 s to")):
        spec = write_spec(tmp_path, _pass_by(max_turn_rate=cap, retime=True), name=f"retime{cap:g}.toml")
        assert main(["validate", str(spec)]) == 0
        assert said in capsys.readouterr().out


def test_the_timing_preview_draws_the_turn_rate_and_its_cap():
    from flythrough.preview.timing import TurnData, timing_figure

    shot = parse_spec(_pass_by(max_turn_rate=40.0), source=SOURCE)
    turning = frame_turn_rates(shot)
    figure = timing_figure(shot, size=(800, 600), turning=TurnData(time=shot_times(shot), rate=turning.rate,
                                                                   cap=40.0))
    lines = {line.get_gid(): line for ax in figure.axes for line in ax.get_lines() if line.get_gid()}
    np.testing.assert_array_equal(lines["turn-rate"].get_ydata(), turning.rate)
    assert list(lines["turn-cap"].get_ydata()) == [40.0, 40.0]
