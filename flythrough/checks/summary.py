"""The summary of a shot that ``flythrough validate`` prints (and ``--json`` emits): one builder, one key a line.

Times in seconds, frames as indices into the shot, distances in scene units; a clearance is None where there
is no geometry to measure. A new entry is one more line in :func:`shot_summary`.
"""

from __future__ import annotations

from typing import Any

from flythrough.animation.camera import MotionSummary
from flythrough.animation.exposure import exposure_summary
from flythrough.animation.turning import TurnReport
from flythrough.checks.scene_checks import SceneCheck, finite
from flythrough.spec import Shot


def shot_summary(shot: Shot, motion: MotionSummary, check: SceneCheck, turns: TurnReport) -> dict[str, Any]:
    """The summary as plain JSON data, keys in the order they are printed."""
    return {
        "frames": shot.output.frames,
        "duration": shot.output.duration,
        "length": motion.length,
        "speed": {"min": motion.min_speed, "max": motion.max_speed},
        "turn_rate": {"max": turns.rate.max, "time": turns.rate.time, "frame": turns.rate.frame},
        "exposure": exposure_summary(shot),
        "clearance": {"min": finite(check.min_clearance), "time": check.min_time, "frame": check.min_frame,
                      "key": check.min_key, "mesh": check.min_mesh, "object": check.min_object,
                      "required": shot.camera.clearance},
        "collisions": [interval.as_dict() for interval in check.collisions],
        "intersections": [interval.as_dict() for interval in check.intersections],
        "occlusions": [interval.as_dict() for interval in check.occlusions],
        "near_cuts": [interval.as_dict() for interval in check.near_cuts],
        "warnings": [*check.warnings, *turns.warnings],
        "errors": [*check.errors, *turns.errors],
    }
