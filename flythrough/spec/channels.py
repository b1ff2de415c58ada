"""Keyed channels: the tables that give a curve's keys, family and options (``[path.position]``, ``[path.roll]``,
``[objects.position]``, ...), and the checks a channel needs from its owner (closed, sync, position key count).

The camera's path and every animated object build on the same channel models and the same
:func:`channel_problems`, so a channel is written, and its problems reported, the same way in both.
"""

from __future__ import annotations

from typing import Any

from pydantic import ConfigDict, Field, field_validator

from flythrough.curves import FAMILIES, INTERPOLATING, family_options, make_curve
from flythrough.curves.holds import held_curve
from flythrough.errors import CurveError, closest
from flythrough.spec.fields import Coordinate, Number, StrictModel, Timing, Vec3
from flythrough.spec.messages import problem_at, unknown_name


class Channel(StrictModel):
    """One keyed channel: its keys, curve family and family options, optional key times and timing."""

    model_config = ConfigDict(strict=True, extra="allow", frozen=True)  # field docs: read by spec.reference

    kind: str = "catmull-rom"
    """Curve family: linear, polynomial, piecewise-cubic, bezier, bspline, natural, catmull-rom, kochanek-bartels,
    least-squares; its options (alpha, tension, bias, continuity, degree, ends) sit beside it."""
    times: list[Number] | None = None
    """Seconds at which each key is passed, increasing from 0 (a closed path gives one more: its return to key 0). Equal
    consecutive position keys with times are a hold."""
    timing: Timing | None = None
    """This channel's own motion curve, as [path] timing; only with sync = "independent"."""

    @property
    def options(self) -> dict[str, Any]:
        """The family options given (every field that is not one of the channel's own)."""
        return dict(self.model_extra or {})

    @field_validator("kind")
    @classmethod
    def _known_kind(cls, value: str) -> str:
        if value not in FAMILIES:
            raise ValueError(unknown_name("curve kind", value, FAMILIES))
        return value

    @field_validator("times")
    @classmethod
    def _increasing(cls, value: list[float] | None) -> list[float] | None:
        if value is not None:
            if value[:1] != [0.0]:
                raise ValueError(f"expected key times in seconds starting at 0, got {value}")
            bad = [i for i in range(1, len(value)) if value[i] <= value[i - 1]]
            if bad:
                i = bad[0]
                raise ValueError(
                    f"expected strictly increasing key times; times[{i}] = {value[i]} follows {value[i - 1]}"
                )
        return value


class PointChannel(Channel):
    """A channel of 3-D points: position, look-at or up points."""

    keys: list[Vec3] = Field(min_length=1)
    """The points [[x, y, z], ...]: one per position key with sync = "keys" (or one, held)."""


class ScalarChannel(Channel):
    """A channel of numbers: roll or fov, in degrees."""

    keys: list[Coordinate] = Field(min_length=1)
    """The values [a, b, ...] (degrees for roll and fov, scene units for focus)."""


class LookAtChannel(PointChannel):
    """Look-at points, in the world or in the frame of a moving object (``relative_to``)."""

    relative_to: str | None = None
    """An [[objects]] name: the look-at keys are in that object's frame and move with it."""


def channel_problems(
    channel: Channel, *, name: str, closed: bool, sync: str, position_keys: int, still: bool = False,
    parametric: bool = False,
) -> list[str]:
    """Problems of one channel that need the path: its curve, key counts, times and timing per sync.
    ``still``: a single position key is a place to stay (a still camera, an object, a camera's offset from one
    it follows); the other channels then run over the shot on their own clocks, as with sync = "independent".
    ``parametric``: the path's timing is "parametric", whose position curve passes equal keys like any other.
    Each problem is a :func:`~flythrough.spec.messages.problem_at` relative to the channel."""
    problems = []
    keys = channel.keys
    if position_keys == 1:
        sync = "independent"
        if name == "position" and closed:
            problems.append(problem_at("keys", "one position key is a still camera, which cannot be a loop; set "
                                               "closed = false (or give the loop's keys)"))
            return problems
    if sync == "keys" and name != "position":
        if len(keys) not in (1, position_keys):
            problems.append(problem_at("keys", f"expected 1 key (held) or {position_keys} (one per position key) "
                                               f"with sync = 'keys', got {len(keys)}"))
        for field, leader in (("times", "path.position.times"), ("timing", "path.timing")):
            if getattr(channel, field) is not None:
                problems.append(problem_at(field, f"only with sync = 'independent'; with sync = 'keys' the "
                                                  f"channel follows {leader}"))
    if name == "position" and len(keys) > 1 and not parametric:
        for i in range(len(keys) - 1 + closed):
            j = (i + 1) % len(keys)
            if keys[i] == keys[j] and (channel.times is None or j == 0):
                why = ("a closed path returns to keys[0] by itself after its last key (the closed form: a repeated "
                       "key 0 would be a hold at the seam); drop the last key" if j == 0 else
                       "consecutive position keys must differ unless timed; give times (a hold stands still for its "
                       "own duration)")
                problems.append(problem_at(f"keys[{j}]", f"keys[{i}] and keys[{j}] are equal ({list(keys[i])}): {why}"))
    needs_keys = channel.times is not None or (sync == "keys" and name != "position" and len(keys) > 1)
    if needs_keys and channel.kind not in INTERPOLATING:
        problems.append(problem_at("kind", f"{channel.kind!r} does not pass through its keys, so it cannot be timed "
                                           f"by keys; use one of {', '.join(sorted(INTERPOLATING))}"))
    if channel.times is not None:
        expected = len(keys) + (1 if closed else 0)
        if len(channel.times) != expected:
            extra = " (a closed path also gives the time of its return to key 0)" if closed else ""
            problems.append(problem_at("times", f"expected {expected} times, one per key{extra}, got "
                                                f"{len(channel.times)}"))
    known = family_options(channel.kind)
    for option in [name for name in channel.options if name not in known]:
        hint = closest(option, [*known, *type(channel).model_fields])
        suggestion = f"did you mean {hint!r}? " if hint else ""
        listed = ", ".join(known) or "none"
        problems.append(problem_at(option, f"unknown field or {channel.kind} option ({suggestion}{channel.kind} "
                                           f"options: {listed})"))
    if (len(keys) > 1 or name == "position") and not problems:
        try:
            if name == "position" and (still or len(keys) > 1) and not (parametric and len(keys) > 1):
                held_curve(list(keys), channel.kind, closed=closed, **channel.options)
            else:
                make_curve(list(keys), channel.kind, closed=closed, seam_repeats=name != "position" or parametric,
                           **channel.options)
        except (CurveError, TypeError) as error:
            problems.append(problem_at("kind" if "kind" in str(error) else "keys", str(error)))
    return problems
