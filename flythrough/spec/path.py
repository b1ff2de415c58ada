"""The ``[path]`` section: the camera's motion (its channels, what it looks at, orientation keys, pacing and
collision policy), or instead of a path a viewpoint sampler (``sampler = "sphere" | "random"``).

Every check that needs only ``[path]`` lives here; references to ``[[objects]]`` names are checked by
:class:`flythrough.spec.shot.Shot`, which sees the objects too.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BeforeValidator, Field, PlainValidator, field_validator, model_validator

from flythrough.curves import INTERPOLATING
from flythrough.limits import MAX_DISTANCE, MAX_FRAMES, MIN_FOV, MIN_NEAR
from flythrough.spec.channels import Channel, LookAtChannel, PointChannel, ScalarChannel, channel_problems
from flythrough.spec.fields import Coordinate, Number, StrictModel, Timing, Vec3, finite_vector
from flythrough.spec.messages import problem_at, raise_problems, split_problem


def _target_value(value: object) -> tuple[float, float, float] | str:
    """A fixed point [x, y, z] or ``"object:NAME"``, a moving object's origin."""
    if isinstance(value, str):
        if not value.startswith("object:") or not value[len("object:"):].strip():
            raise ValueError(f"expected [x, y, z] or \"object:NAME\" (an [[objects]] name), got {value!r}")
        return value
    return finite_vector(value, 3, "[x, y, z] or \"object:NAME\"")


#: What the camera looks at: a fixed point or an object's moving origin.
Target = Annotated[tuple[float, float, float] | str, PlainValidator(_target_value)]


class OrientationChannel(StrictModel):
    """Orientation keys instead of look-at points: unit quaternions [w, x, y, z] (camera-to-world) or
    [yaw, pitch, roll] in degrees, one per position key (or one, held); see :mod:`flythrough.animation.orientation`."""

    keys: list[list[Number]] = Field(min_length=1)
    """Unit quaternions [[w, x, y, z], ...] (camera-to-world) or [[yaw, pitch, roll], ...] in degrees."""
    tension: Number | list[Number] = 0.0
    """Kochanek-Bartels tension in [-1, 1] (or one per key); 0 is Catmull-Rom."""
    form: Literal["cumulative", "slerp"] = "cumulative"
    """The spline: "cumulative" (the C1 cumulative Bézier form, body-frame tangents) or "slerp" (De Casteljau slerps,
    global-frame tangents, natural open ends: the splines package's, nerfstudio's viewer's)."""

    @field_validator("keys")
    @classmethod
    def _quaternions_or_angles(cls, value: list[list[float]]) -> list[list[float]]:
        sizes = sorted({len(key) for key in value})
        if sizes not in ([3], [4]):
            raise ValueError(f"expected every key as [w, x, y, z] (a unit quaternion) or every key as [yaw, pitch, "
                             f"roll] (degrees), got keys of {' and '.join(map(str, sizes))} numbers")
        if sizes == [4]:
            raise_problems([problem_at(f"[{i}]", f"expected a unit quaternion [w, x, y, z], got norm {norm:.9g}")
                            for i, norm in enumerate(math.sqrt(sum(c * c for c in key)) for key in value)
                            if abs(norm - 1.0) > 1e-6])
        return value

    @field_validator("tension")
    @classmethod
    def _tension(cls, value: float | list[float]) -> float | list[float]:
        if not all(-1.0 <= v <= 1.0 for v in (value if isinstance(value, list) else [value])):
            raise ValueError(f"expected a tension in [-1, 1] (or one per key), got {value!r}")
        return value

    @model_validator(mode="after")
    def _one_tension_for_slerp(self) -> OrientationChannel:
        if self.form == "slerp" and isinstance(self.tension, list):
            raise ValueError("tension: form = 'slerp' takes one tension for every key, not a list")
        return self


def _radius(value: object) -> tuple[float, float] | None:
    """A sampler radius: one number or a range [min, max], 0 < min <= max."""
    if value is None:
        return None
    pair = [value, value] if isinstance(value, int | float) and not isinstance(value, bool) else value
    ok = isinstance(pair, list | tuple) and len(pair) == 2
    ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in pair)
    if not ok or not 0 < pair[0] <= pair[1] <= MAX_DISTANCE:
        raise ValueError(f"expected a radius > 0 or a range [min, max] with 0 < min <= max, at most "
                         f"{MAX_DISTANCE:g}, got {value!r}")
    return float(pair[0]), float(pair[1])


def sampler_problems(path: CameraPath) -> list[tuple[str, str]]:
    """(field, message) for a [path] whose sampler fields do not fit together (fields relative to [path])."""
    problems = []
    if path.sampler is None:
        if path.position is None:
            problems.append(("position", "missing (a required field; or give a sampler)"))
        for name in ("count", "radius", "box"):
            if getattr(path, name) is not None:
                problems.append((name, "only applies with sampler = 'sphere' or 'random'"))
        if path.hemisphere:
            problems.append(("hemisphere", "only applies with sampler = 'sphere'"))
        return problems
    for name in ("position", "look_at", "up", "roll", "orientation"):
        if getattr(path, name) is not None:
            problems.append((name, f"a sampler shot has no {name} keys; remove them or the sampler"))
    if path.focus is not None:
        problems.append(("focus", "a sampler shot has no focus keys; set camera.focus (a distance, or 'look_at': "
                                  "the target)"))
    for name, given in (("look", path.look is not None), ("look_ahead", path.look_ahead > 0)):
        if given:
            problems.append((name, "a sampler's views look at the target; remove it or the sampler"))
    if path.target is None:
        problems.append(("target", f"sampler = {path.sampler!r} needs the target [x, y, z] every view looks at"))
    if path.count is None:
        problems.append(("count", "missing: how many views to sample"))
    if path.fov is not None and len(path.fov.keys) != 1:
        problems.append(("fov.keys", "a sampler shot takes one fov key (or set camera.fov)"))
    if path.sampler == "sphere":
        if path.radius is None:
            problems.append(("radius", "missing: the distance from the target, or a range [min, max]"))
        if path.box is not None:
            problems.append(("box", "only applies with sampler = 'random'"))
    else:
        if path.box is None:
            problems.append(("box", "missing: [[x0, y0, z0], [x1, y1, z1]], the box views are drawn in"))
        elif any(low >= high for low, high in zip(*path.box, strict=True)):
            problems.append(("box", f"expected min < max on every axis, got {[list(c) for c in path.box]}"))
        for name, given in (("radius", path.radius is not None), ("hemisphere", path.hemisphere)):
            if given:
                problems.append((name, "only applies with sampler = 'sphere'"))
    return problems


class CameraPath(StrictModel):
    """The motion: the position channel, what the camera looks at, its up, roll and fov, and the timing."""

    closed: bool = False
    """A loop: the path returns to its first key (and plays seamlessly as a looping video)."""
    timing: Timing | None = None
    """"constant" (even speed), an easing ("ease-in-out", "smoothstep", ...), "cubic-bezier(x1, y1, x2, y2)", or
    distance-time keys [[t, d], ...] normalised to [0, 1]; with position times it eases each key-to-key interval.
    "parametric": uniform in the spline's parameter (nerfstudio's viewer's pacing, three.js getPoint)."""
    sync: Literal["keys", "independent"] = "keys"
    """"keys": every channel passes its key i when the position passes key i; "independent": each channel runs over the
    whole shot on its own timing."""
    look: Literal["ahead"] | None = None
    """"ahead": look along the path (the default when neither look_at keys, target nor orientation keys are given)."""
    look_ahead: Coordinate = Field(0.0, ge=0.0)
    """With look = "ahead": look at the path point this distance ahead; 0 looks along the tangent."""
    target: Target | None = None
    """A fixed point [x, y, z] to look at instead of look_at keys, or "object:NAME": the moving origin of an [[objects]]
    entry."""
    follow: str | None = None
    """An [[objects]] name: the position keys are in that object's frame (+z its forward, +y its up), so the camera
    rides with it."""
    follow_rotation: bool = True
    """With follow: turn with the object too (false: only move with it)."""
    max_turn_rate: Number | None = Field(None, gt=0.0)
    """Degrees per second the view may turn at most; faster frames are judged by collisions, unless retime."""
    retime: bool = False
    """Re-pace the shot so the view never turns faster than max_turn_rate (slower there, up to 2x faster elsewhere to
    keep the duration)."""
    collisions: Literal["error", "warn", "allow"] = "error"
    """"error": crossing a surface or being inside a closed mesh stops validate (exit 2) and render; "warn": reported;
    "allow": silent."""
    position: PointChannel | None = None
    """The camera positions: a channel table (kind, keys, times, family options); required unless a sampler."""
    look_at: LookAtChannel | None = None
    """Points the camera looks at (p + forward), one per position key."""
    up: PointChannel | None = None
    """Up points: the camera's up is the direction from the position to them (p + y); default: the world up."""
    roll: ScalarChannel | None = None
    """Roll in degrees about the view direction; positive banks right."""
    fov: ScalarChannel | None = None
    """Vertical field of view keys in degrees (a zoom); instead of camera.fov."""
    focus: ScalarChannel | None = None
    """Focus distance keys in scene units (a rack focus); with an open aperture."""
    ortho_height: ScalarChannel | None = None
    """Orthographic frame height keys in scene units (a zoom); instead of camera.ortho_height."""
    orientation: OrientationChannel | None = None
    """Instead of look_at, target or look (and up): the camera's rotation per key."""
    # Viewpoint samplers instead of a path (flythrough.animation.views): views around the target.
    sampler: Literal["sphere", "random"] | None = None
    """Views for a training set instead of a path: "sphere" (a Fibonacci lattice around target) or "random" (uniform in
    box), every view looking at target."""
    count: int | None = Field(None, ge=1, le=MAX_FRAMES)  # a view is a frame
    """With sampler: how many views (one frame each)."""
    seed: int = Field(0, ge=0, le=2**64 - 1)  # what numpy's generator takes
    """With sampler: the lattice's turn and the random draws."""
    radius: Annotated[tuple[float, float] | None, BeforeValidator(_radius)] = None
    """With sampler = "sphere": the distance from target, or a range [min, max]."""
    hemisphere: bool = False
    """With sampler = "sphere": only the half above target."""
    box: list[Vec3] | None = Field(None, min_length=2, max_length=2)
    """With sampler = "random": the box's min and max corners [[x, y, z], [x, y, z]]."""

    @property
    def channels(self) -> dict[str, Channel]:
        """The channels given, by name."""
        names = ("position", "look_at", "up", "roll", "fov", "focus", "ortho_height")
        return {name: getattr(self, name) for name in names if getattr(self, name) is not None}

    @property
    def target_object(self) -> str | None:
        """The object whose origin ``target = "object:NAME"`` looks at, or None."""
        return self.target[len("object:"):].strip() if isinstance(self.target, str) else None

    @property
    def view(self) -> Literal["look_at", "target", "ahead", "orientation"]:
        """How the view direction is given."""
        if self.orientation is not None:
            return "orientation"
        return "look_at" if self.look_at is not None else "target" if self.target is not None else "ahead"

    @model_validator(mode="after")
    def _consistent(self) -> CameraPath:
        fovs = [problem_at(f"fov.keys[{i}]", f"expected a field of view in [{MIN_FOV:g}, 180) degrees, got {key}")
                for i, key in enumerate(self.fov.keys if self.fov is not None else []) if not MIN_FOV <= key < 180.0]
        if self.sampler is not None or self.position is None:
            moving = [problem_at(field, "a sampler's views look at a fixed target [x, y, z], not a moving object")
                      for field, given in (("target", self.target_object), ("follow", self.follow)) if given]
            raise_problems([problem_at(field, message) for field, message in sampler_problems(self)] + moving + fovs)
            return self
        problems = [problem_at(field, message) for field, message in sampler_problems(self)] + fovs
        views = [name for name, given in (("look_at", self.look_at), ("target", self.target),
                                          ("orientation", self.orientation)) if given is not None]
        if self.look is not None:
            views.append("look")
        if len(views) > 1:
            problems.append(problem_at(views[1], f"give one view: look_at keys, target, orientation keys or look = "
                                                 f"'ahead', not {views}"))
        if self.orientation is not None:
            problems.extend(self._orientation_problems())
        if self.retime:
            if self.max_turn_rate is None:
                problems.append(problem_at("retime", "needs max_turn_rate (degrees per second) to re-pace under"))
            if self.position.times is not None:
                problems.append(problem_at("retime", "re-paces the whole shot, so it cannot keep position.times (drop "
                                                     "them, or retime = false)"))
            if self.sync != "keys":
                problems.append(problem_at("retime", "needs sync = 'keys' (independent channels keep their own "
                                                     "clocks)"))
        if self.look_ahead and self.view != "ahead":
            problems.append(problem_at("look_ahead", "only applies with look = 'ahead'"))
        keyed = [name for name, c in self.channels.items() if name != "position" and len(c.keys) > 1]
        if self.sync == "keys" and keyed and self.position.kind not in INTERPOLATING:
            problems.append(problem_at("position.kind", f"{self.position.kind!r} does not pass through its keys, so "
                                                        f"{', '.join(keyed)} cannot sync to them; use an "
                                                        f"interpolating kind ({', '.join(sorted(INTERPOLATING))}) "
                                                        "or sync = 'independent'"))
        problems.extend(self._points_on_the_camera())
        for name, what, low in (("focus", "focus distance", 0.0), ("ortho_height", "height in scene units", MIN_NEAR)):
            channel = getattr(self, name)  # bounded like camera.focus and camera.ortho_height
            bounds = f"in ({low:g}, {MAX_DISTANCE:g}]" if low == 0 else f"in [{low:g}, {MAX_DISTANCE:g}]"
            problems.extend(problem_at(f"{name}.keys[{i}]", f"expected a positive {what} {bounds}, got {key}")
                            for i, key in enumerate(channel.keys if channel else ())
                            if not (key > 0 and low <= key <= MAX_DISTANCE))
        n = len(self.position.keys)
        parametric = isinstance(self.timing, str) and self.timing.strip().lower() == "parametric"
        if n == 1 and self.view == "ahead" and self.follow is None:
            problems.append(problem_at("look", "one position key is a still camera, with no path to look along; "
                                               "give look_at keys, a target or orientation keys"))
        for name, channel in self.channels.items():
            found = channel_problems(channel, name=name, closed=self.closed, sync=self.sync, position_keys=n,
                                     still=True, parametric=parametric)
            for problem in found:
                field, message = split_problem(problem)
                problems.append(problem_at(f"{name}.{field}", message))
        raise_problems(problems)
        return self

    def _orientation_problems(self) -> list[str]:
        """Orientation keys: one per position key with sync = 'keys' (or one, held), no up points beside them."""
        problems, keys, n = [], self.orientation.keys, len(self.position.keys)
        if self.up is not None:
            problems.append(problem_at("up", "the orientation keys give the camera's up too; drop path.up"))
        if self.sync == "keys" and n > 1 and len(keys) not in (1, n):
            problems.append(problem_at("orientation.keys", f"expected 1 key (held) or {n} (one per position key) with "
                                                           f"sync = 'keys', got {len(keys)}"))
        if len(keys) > 1 and len(keys) < (3 if self.closed else 2):
            problems.append(problem_at("orientation.keys", "a closed path needs at least 3 orientation keys"))
        tension = self.orientation.tension
        if isinstance(tension, list) and len(tension) != len(keys):
            problems.append(problem_at("orientation.tension", f"expected one tension per key ({len(keys)}), got "
                                                              f"{len(tension)}"))
        return problems

    def _points_on_the_camera(self) -> list[str]:
        """A look-at or up point that the camera passes through at a key: no view (or up) direction there.

        With sync = 'keys' look-at key i is looked at from position key i; a held key or a target is looked at
        from every key. (Between keys the rig checks every frame.)
        """
        problems = []
        if self.follow is not None:
            return []  # the position keys are in the followed object's frame
        relative = self.look_at is not None and self.look_at.relative_to is not None
        given = {"look_at": self.look_at.keys if self.look_at and not relative else None,
                 "up": self.up.keys if self.up else None,
                 "target": [self.target] if isinstance(self.target, tuple) else None}
        for name, points in given.items():
            if points is None or (self.sync != "keys" and name != "target"):
                continue
            for i, key in enumerate(self.position.keys):
                j = i if len(points) > 1 else 0
                if j < len(points) and tuple(points[j]) == tuple(key):
                    field = name if name == "target" else f"{name}.keys[{j}]"
                    seen = "look at" if name != "up" else "take its up from"
                    problems.append(problem_at(field, f"equals position key {i} {list(key)}: the camera would "
                                                      f"{seen} itself there"))
        return problems
