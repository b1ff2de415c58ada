"""The shot file: TOML -> one validated, frozen, typed :class:`Shot`, every problem reported at once.

One TOML file describes one shot. Paths in it are relative to the file. :func:`load_spec` reports every
problem in the file in a single :class:`~flythrough.errors.SpecError`, each naming its field path
(``path.position.keys[3]``) and what was expected; unknown fields get a "did you mean".

Fields (the defaults apply when a field is left out)::

    [scene]                     what is filmed; give mesh or builtin
    mesh        str             mesh, scene or point-cloud file (.ply .obj .glb .gltf .stl .off .las .laz),
                                relative to the spec
    builtin     str             name of a built-in procedural scene instead of a mesh (e.g. "gallery")
    background  [r, g, b]       clear colour, floats in [0, 1]                        default [0.18, 0.2, 0.24]
    ambient     float           ambient light level in [0, 1]                               default 0.3
    lights      bool            add the default light rig when the scene brings none        default true
    up          [x, y, z]       world up; Z-up scenes set [0, 0, 1]                     default [0, 1, 0]
    point_size  float           point clouds: diameter of a point in output pixels          default 2
    point_size_world float      point clouds: diameter in scene units instead (not with point_size)

    [output]                    the frames
    width       int             pixels                                                      default 1280
    height      int             pixels                                                      default 720
    fps         float           frames per second                                           default 30
    duration    float           seconds; or frames (not both). Default: the last position key time
    frames      int             frame count N; duration is then N / fps
    dir         str             output folder, relative to the spec            default "renders/<spec stem>"
    pattern     str             frame file name, str.format with index     default "frame_{index:06d}.png"

    [camera]
    fov         float           vertical field of view in degrees (0, 180), unless [path.fov] default 50
    near, far   float           clip planes; left out: automatic from the scene bounds and the
                                camera's clearance per frame (near never cuts geometry open)
    clearance   float           distance to keep from every surface (scene units); closer is
                                reported like a collision                                   default 0 (off)
    shutter     float           fraction of the frame interval the shutter is open, centred on the
                                frame's time (0.5 = 180-degree shutter); 0 = no motion blur  default 0
    motion_samples int          sub-frame times per frame when shutter > 0                  default 8
    aperture    float           lens aperture diameter in scene units; 0 = pinhole           default 0
    f_stop      float           instead of aperture: focal length (from the fov and sensor_height) / f_stop,
                                the scene taken to be in metres
    sensor_height float         sensor height in mm, for f_stop                             default 24
    focus       "look_at" | float   focus distance: the look-at point's distance, or a number in scene
                                units; [path.focus] keys instead for a focus pull        default "look_at"
    lens_samples int            aperture samples per frame when the aperture is open        default 16

    [path]                      the camera's motion
    closed      bool            a loop: the path returns to its first key                   default false
    timing      str | [[t, d]]  "constant" (even speed), an easing name ("ease-in-out", ...),
                                "cubic-bezier(x1, y1, x2, y2)", or distance-time keys [[t, d], ...] with
                                t and d normalised to [0, 1]; with position times it eases each
                                key-to-key interval on its own                         default "constant"
    sync        str             "keys": every channel passes its key i when the position passes key i;
                                "independent": each channel runs over the whole shot on its own timing
                                                                                           default "keys"
    look        str             "ahead": look along the path (the default when neither look_at nor
                                target is given)
    look_ahead  float           with look = "ahead": look at the path point this distance ahead,
                                0 looks along the tangent                                   default 0
    target      [x, y, z]       a fixed point to look at (instead of look_at keys), or "object:NAME":
                                the moving origin of an [[objects]] entry
    follow      str             an [[objects]] name: the position keys are in that object's frame
                                (+z its forward, +y its up, +x = y × z its left), so the camera rides
                                with it; one position key is then a fixed offset
    follow_rotation bool        with follow: turn with the object too (false: only move with it)
                                                                                           default true
    max_turn_rate float         degrees per second the view direction may turn at most; faster
                                frames are problems judged by collisions (as the scene checks:
                                by default validate exits 2, render refuses) unless retime
    retime      bool            re-pace the shot so the view never turns faster than max_turn_rate:
                                slower there, faster elsewhere (up to 2x) to keep the duration, which
                                grows only when that cannot pay for it                  default false
    collisions  str             "error": crossing a surface or being inside a closed mesh stops
                                validate (exit 2) and render; "warn": reported; "allow": silent
                                                                                          default "error"
    sampler     str             views for a training set instead of a path: "sphere" (a
                                Fibonacci lattice around target) or "random" (uniform in box),
                                every view looking at target; no position keys then
    count       int             with sampler: how many views (one frame each)
    seed        int             with sampler: the lattice's turn, radii and box draws   default 0
    radius      float | [a, b]  sampler = "sphere": distance from target, or a range
    hemisphere  bool            sampler = "sphere": only the half above target         default false
    box         [[x, y, z], [x, y, z]]  sampler = "random": the box's min and max corners

    [path.position]             required (unless a sampler). Every channel table has these fields:
    kind        str             curve family: linear, polynomial, piecewise-cubic, bezier, bspline,
                                natural, catmull-rom, kochanek-bartels, least-squares default "catmull-rom"
    keys        list            position, look_at, up: [[x, y, z], ...]; roll, fov: [a, b, ...]
    times       [float]         seconds at which each key is passed, increasing from 0 (closed paths
                                give one more: the return to key 0); position only, unless sync is
                                "independent". With times, equal consecutive position keys are a hold:
                                the position stays put while the other channels keep moving
    timing      as [path]       this channel's own timing; only with sync = "independent"
    <option>    ...             the family's options, e.g. alpha (catmull-rom), tension, bias,
                                continuity (kochanek-bartels), degree (least-squares), ends (bspline)

    [path.look_at]              points the camera looks at (the lecture's p + z); relative_to = "NAME"
                                gives them in the frame of an [[objects]] entry
    [path.up]                   up points: the camera's up is the direction from the position to them
                                (the lecture's p + y); default: the world up of [scene]
    [path.roll]                 roll in degrees about the view direction, positive banks right
    [path.fov]                  vertical field of view keys in degrees
    [path.focus]                focus distance keys in scene units (a rack focus), like roll and fov
    [path.orientation]          instead of look_at/target/look: the camera's orientation per key
    keys        list            unit quaternions [[w, x, y, z], ...] (camera-to-world), or
                                [[yaw, pitch, roll], ...] degrees: yaw about the scene's up (positive
                                turns left), then pitch (positive looks up), then roll about the view
                                (positive banks right), from the camera looking along up × +X
                                (-Z for a +Y up, +Y for a +Z up) with the scene's up
    tension     float | [float] Kochanek-Bartels tension in [-1, 1], 0 is Catmull-Rom   default 0

    [[objects]]                 an animated scene node or added mesh file: see flythrough/spec/objects.py

With ``sync = "keys"`` a channel gives one key per position key, or a single key (held constant).
Field names follow the issue's proposal; ``look``/``look_ahead``/``target`` sit in ``[path]`` because
they choose between channels rather than configure one.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from difflib import get_close_matches
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

try:  # Python 3.11+; tomli is the same parser for 3.10
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PlainValidator,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from flythrough.curves import FAMILIES, INTERPOLATING, family_options, make_curve
from flythrough.curves.holds import held_curve
from flythrough.errors import CurveError, InputError, SpecError, TimingError, quoted
from flythrough.limits import MAX_COORDINATE, MAX_FRAMES, MAX_KEYS, MAX_SPEC_BYTES, MAX_SPEC_DEPTH
from flythrough.pattern import DEFAULT_PATTERN, check_pattern
from flythrough.safeio import check_name
from flythrough.timing import timing_curve

if TYPE_CHECKING:
    from flythrough.spec.objects import SceneObject

#: Marks where one message carries several problems, or a field path below the validator's own.
_SEPARATOR = "\x1e"
_AT = "\x1f"


def _unknown(what: str, value: str, known: Sequence[str]) -> str:
    """``unknown curve kind 'catmul-rom' (did you mean 'catmull-rom'?); expected one of: ...``."""
    hint = get_close_matches(value[:100], known, n=1)
    suggestion = f" (did you mean {hint[0]!r}?)" if hint else ""
    return f"unknown {what} {quoted(value)}{suggestion}; expected one of: {', '.join(known)}"


def _at(field: str, message: str) -> str:
    """A problem found by a model validator, ``field`` relative to the model (``keys[3]``)."""
    return f"{_AT}{field}{_AT}{message}"


def _problems(problems: list[str]) -> None:
    """Raise all problems of one validator at once (pydantic takes one error per validator)."""
    if problems:
        raise ValueError(_SEPARATOR.join(problems))


def _vector(size: int, what: str):
    def check(value: object) -> tuple[float, ...]:
        ok = isinstance(value, list | tuple) and len(value) == size
        ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        if not ok or not all(math.isfinite(v) for v in value):
            raise ValueError(f"expected {size} finite numbers {what}, got {quoted(value)}")
        if any(abs(v) > MAX_COORDINATE for v in value):
            raise ValueError(f"expected coordinates within +-{MAX_COORDINATE:g} (the documented limit), got "
                             f"{quoted(value)}")
        return tuple(float(v) for v in value)

    return BeforeValidator(check)


Vec3 = Annotated[tuple[float, float, float], _vector(3, "[x, y, z]")]
Colour = Annotated[tuple[float, float, float], _vector(3, "[r, g, b]")]
Number = Annotated[float, Field(allow_inf_nan=False)]
#: A key value or distance: finite and within the documented coordinate limit.
Coordinate = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_COORDINATE, le=MAX_COORDINATE)]


def _timing_value(value: object) -> str | list[tuple[float, float]]:
    """A timing as given: a motion curve name, or distance-time keys; checked by building its motion curve."""
    if isinstance(value, list) and all(
        isinstance(pair, list) and len(pair) == 2 and all(isinstance(v, int | float) and not isinstance(v, bool)
                                                          for v in pair) for pair in value
    ):
        value = [(float(t), float(d)) for t, d in value]
    elif not isinstance(value, str):
        raise ValueError(f"expected a motion curve name (\"constant\", \"ease-in-out\", \"cubic-bezier(...)\", "
                         f"...) or distance-time keys [[t, d], ...], got {quoted(value)}")
    try:
        timing_curve(value)
    except TimingError as error:
        message = str(error).replace("expected one of ", "expected 'constant' or one of ")
        raise ValueError(message.replace(", keys", ", or distance-time keys [[t, d], ...]")) from None
    return value


#: A motion curve: a name or ``cubic-bezier(...)``, or distance-time keys [[t, d], ...].
Timing = Annotated[str | list[tuple[float, float]], PlainValidator(_timing_value)]


class _Model(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)


def _resolve(value: object, info: ValidationInfo, what: str) -> Path:
    """A path field (a string) made absolute relative to the spec's folder."""
    if isinstance(value, Path):
        value = str(value)
    if not isinstance(value, str):
        raise ValueError(f"expected a {what} path (a string), got {quoted(value)}")
    base = (info.context or {}).get("base")
    check_name(Path(value), what)
    path = Path(value).expanduser()
    return (Path(base) / path).resolve() if base is not None else path.resolve()


def _mesh_path(value: object, info: ValidationInfo) -> Path:
    """A mesh file field: made absolute relative to the spec's folder, and the file must exist."""
    path = _resolve(value, info, "file")
    if not path.is_file():
        raise ValueError(f"mesh file not found: {path} (relative paths start at the spec's folder)")
    return path


#: The built-in procedural scenes (flythrough.scene builds them; a test keeps the two lists equal).
BUILTIN_SCENES = ("gallery", "shapes", "traffic")


class Scene(_Model):
    """What is filmed: a mesh file or a built-in scene, its background, lights and up axis."""

    mesh: Path | None = None
    builtin: str | None = None
    background: Colour = (0.18, 0.2, 0.24)
    ambient: Number = Field(0.3, ge=0.0, le=1.0)
    lights: bool = True
    up: Vec3 = (0.0, 1.0, 0.0)
    point_size: Number = Field(2.0, gt=0.0, le=1000.0)
    point_size_world: Number | None = Field(None, gt=0.0)

    @field_validator("mesh", mode="before")
    @classmethod
    def _mesh_file(cls, value: object, info: ValidationInfo) -> object:
        return _mesh_path(value, info)

    @field_validator("builtin")
    @classmethod
    def _known_builtin(cls, value: str | None) -> str | None:
        if value is not None and value not in BUILTIN_SCENES:
            raise ValueError(_unknown("built-in scene", value, BUILTIN_SCENES))
        return value

    @field_validator("background")
    @classmethod
    def _unit_colour(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(0.0 <= c <= 1.0 for c in value):
            raise ValueError(f"expected colour components in [0, 1], got {list(value)}")
        return value

    @field_validator("up")
    @classmethod
    def _unit_up(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        norm = math.sqrt(sum(c * c for c in value))
        if norm == 0.0:
            raise ValueError("expected a non-zero up vector, got [0, 0, 0]")
        return tuple(c / norm for c in value)

    @model_validator(mode="after")
    def _one_source(self) -> Scene:
        if (self.mesh is None) == (self.builtin is None):
            raise ValueError("give exactly one of mesh (a file) or builtin (a procedural scene)")
        if {"point_size", "point_size_world"} <= self.model_fields_set:
            raise ValueError("give point_size (pixels) or point_size_world (scene units), not both")
        return self


class Output(_Model):
    """The frames: size, rate, count and where they go. After loading, frames and duration are both set."""

    width: int = Field(1280, ge=1, le=16384)
    height: int = Field(720, ge=1, le=16384)
    fps: Number = Field(30.0, gt=0.0, le=1000.0)
    duration: Number | None = Field(None, gt=0.0)
    frames: int | None = Field(None, ge=1, le=MAX_FRAMES)
    dir: Path | None = None
    pattern: str = DEFAULT_PATTERN

    @field_validator("dir", mode="before")
    @classmethod
    def _output_dir(cls, value: object, info: ValidationInfo) -> object:
        return _resolve(value, info, "folder")

    @field_validator("pattern")
    @classmethod
    def _frame_pattern(cls, value: str) -> str:
        return check_pattern(value)  # an InputError is a ValueError: reported under output.pattern

    @model_validator(mode="after")
    def _duration_or_frames(self) -> Output:
        if self.duration is not None and self.frames is not None:
            raise ValueError("give duration (seconds) or frames (a count), not both")
        return self


def _focus_value(value: object) -> str | float:
    if value == "look_at":
        return value
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and value > 0:
        return float(value)
    raise ValueError(f"expected \"look_at\" or a positive focus distance in scene units, got {value!r}")


class Camera(_Model):
    """Lens: vertical field of view, clip planes (None: automatic from the scene bounds), shutter, aperture."""

    fov: Number = Field(50.0, gt=0.0, lt=180.0)
    near: Number | None = Field(None, gt=0.0)
    far: Number | None = Field(None, gt=0.0)
    clearance: Number = Field(0.0, ge=0.0)
    shutter: Number = Field(0.0, ge=0.0, le=1.0)
    motion_samples: int = Field(8, ge=1, le=256)
    aperture: Number | None = Field(None, ge=0.0)
    f_stop: Number | None = Field(None, gt=0.0)
    sensor_height: Number = Field(24.0, gt=0.0)
    focus: Annotated[str | float, PlainValidator(_focus_value)] | None = None
    lens_samples: int = Field(16, ge=1, le=256)

    @model_validator(mode="after")
    def _consistent(self) -> Camera:
        problems = []
        if self.near is not None and self.far is not None and self.far <= self.near:
            problems.append(f"expected far > near, got near = {self.near}, far = {self.far}")
        if self.aperture is not None and self.f_stop is not None:
            problems.append(_at("f_stop", "give aperture (scene units) or f_stop, not both"))
        _problems(problems)
        return self

    @property
    def lens_open(self) -> bool:
        """Whether the aperture is open (depth of field) rather than a pinhole."""
        return self.f_stop is not None or bool(self.aperture)


class _Channel(_Model):
    """One keyed channel: its keys, curve family and family options, optional key times and timing."""

    model_config = ConfigDict(strict=True, extra="allow", frozen=True)

    kind: str = "catmull-rom"
    times: list[Number] | None = None
    timing: Timing | None = None

    @property
    def options(self) -> dict[str, Any]:
        """The family options given (every field that is not one of the channel's own)."""
        return dict(self.model_extra or {})

    @field_validator("kind")
    @classmethod
    def _known_kind(cls, value: str) -> str:
        if value not in FAMILIES:
            raise ValueError(_unknown("curve kind", value, FAMILIES))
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


class PointChannel(_Channel):
    """A channel of 3-D points: position, look-at or up points."""

    keys: list[Vec3] = Field(min_length=1)


class ScalarChannel(_Channel):
    """A channel of numbers: roll or fov, in degrees."""

    keys: list[Coordinate] = Field(min_length=1)


class LookAtChannel(PointChannel):
    """Look-at points, in the world or in the frame of a moving object (``relative_to``)."""

    relative_to: str | None = None


def _target_value(value: object) -> tuple[float, float, float] | str:
    """A fixed point [x, y, z] or ``"object:NAME"``, a moving object's origin."""
    if isinstance(value, str):
        if not value.startswith("object:") or not value[len("object:"):].strip():
            raise ValueError(f"expected [x, y, z] or \"object:NAME\" (an [[objects]] name), got {value!r}")
        return value
    return _vector(3, "[x, y, z] or \"object:NAME\"").func(value)


#: What the camera looks at: a fixed point or an object's moving origin.
Target = Annotated[tuple[float, float, float] | str, PlainValidator(_target_value)]
class OrientationChannel(_Model):
    """Orientation keys instead of look-at points: unit quaternions [w, x, y, z] (camera-to-world) or
    [yaw, pitch, roll] in degrees, one per position key (or one, held); see :mod:`flythrough.animation.orientation`."""

    keys: list[list[Number]] = Field(min_length=1)
    tension: Number | list[Number] = 0.0

    @field_validator("keys")
    @classmethod
    def _quaternions_or_angles(cls, value: list[list[float]]) -> list[list[float]]:
        sizes = sorted({len(key) for key in value})
        if sizes not in ([3], [4]):
            raise ValueError(f"expected every key as [w, x, y, z] (a unit quaternion) or every key as [yaw, pitch, "
                             f"roll] (degrees), got keys of {' and '.join(map(str, sizes))} numbers")
        if sizes == [4]:
            _problems([_at(f"[{i}]", f"expected a unit quaternion [w, x, y, z], got norm {norm:.9g}")
                       for i, norm in enumerate(math.sqrt(sum(c * c for c in key)) for key in value)
                       if abs(norm - 1.0) > 1e-6])
        return value

    @field_validator("tension")
    @classmethod
    def _tension(cls, value: float | list[float]) -> float | list[float]:
        if not all(-1.0 <= v <= 1.0 for v in (value if isinstance(value, list) else [value])):
            raise ValueError(f"expected a tension in [-1, 1] (or one per key), got {value!r}")
        return value


def _radius(value: object) -> tuple[float, float] | None:
    """A sampler radius: one number or a range [min, max], 0 < min <= max."""
    if value is None:
        return None
    pair = [value, value] if isinstance(value, int | float) and not isinstance(value, bool) else value
    ok = isinstance(pair, list | tuple) and len(pair) == 2
    ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in pair)
    if not ok or not 0 < pair[0] <= pair[1]:
        raise ValueError(f"expected a radius > 0 or a range [min, max] with 0 < min <= max, got {value!r}")
    return float(pair[0]), float(pair[1])


def sampler_problems(path: object) -> list[tuple[str, str]]:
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
    for name in ("position", "look_at", "up", "roll"):
        if getattr(path, name) is not None:
            problems.append((name, f"a sampler shot has no {name} keys; remove them or the sampler"))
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


class CameraPath(_Model):
    """The motion: the position channel, what the camera looks at, its up, roll and fov, and the timing."""

    closed: bool = False
    timing: Timing | None = None
    sync: Literal["keys", "independent"] = "keys"
    look: Literal["ahead"] | None = None
    look_ahead: Coordinate = Field(0.0, ge=0.0)
    target: Target | None = None
    follow: str | None = None
    follow_rotation: bool = True
    max_turn_rate: Number | None = Field(None, gt=0.0)
    retime: bool = False
    collisions: Literal["error", "warn", "allow"] = "error"
    position: PointChannel | None = None
    look_at: LookAtChannel | None = None
    up: PointChannel | None = None
    roll: ScalarChannel | None = None
    fov: ScalarChannel | None = None
    focus: ScalarChannel | None = None
    orientation: OrientationChannel | None = None
    # Viewpoint samplers instead of a path (flythrough.animation.views): views around the target.
    sampler: Literal["sphere", "random"] | None = None
    count: int | None = Field(None, ge=1)
    seed: int = 0
    radius: Annotated[tuple[float, float] | None, BeforeValidator(_radius)] = None
    hemisphere: bool = False
    box: list[Vec3] | None = Field(None, min_length=2, max_length=2)

    @property
    def channels(self) -> dict[str, _Channel]:
        """The channels given, by name."""
        names = ("position", "look_at", "up", "roll", "fov", "focus")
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
        if self.sampler is not None or self.position is None:
            moving = [_at(field, "a sampler's views look at a fixed target [x, y, z], not a moving object")
                      for field, given in (("target", self.target_object), ("follow", self.follow)) if given]
            _problems([_at(field, message) for field, message in sampler_problems(self)] + moving)
            return self
        problems = [_at(field, message) for field, message in sampler_problems(self)]
        views = [name for name, given in (("look_at", self.look_at), ("target", self.target),
                                          ("orientation", self.orientation)) if given is not None]
        if self.look is not None:
            views.append("look")
        if len(views) > 1:
            problems.append(_at(views[1], f"give one view: look_at keys, target, orientation keys or look = "
                                          f"'ahead', not {views}"))
        if self.orientation is not None:
            problems.extend(self._orientation_problems())
        if self.retime:
            if self.max_turn_rate is None:
                problems.append(_at("retime", "needs max_turn_rate (degrees per second) to re-pace under"))
            if self.position.times is not None:
                problems.append(_at("retime", "re-paces the whole shot, so it cannot keep position.times (drop "
                                              "them, or retime = false)"))
            if self.sync != "keys":
                problems.append(_at("retime", "needs sync = 'keys' (independent channels keep their own clocks)"))
        if self.look_ahead and self.view != "ahead":
            problems.append(_at("look_ahead", "only applies with look = 'ahead'"))
        keyed = [name for name, c in self.channels.items() if name != "position" and len(c.keys) > 1]
        if self.sync == "keys" and keyed and self.position.kind not in INTERPOLATING:
            problems.append(_at("position.kind", f"{self.position.kind!r} does not pass through its keys, so "
                                                 f"{', '.join(keyed)} cannot sync to them; use an interpolating "
                                                 f"kind ({', '.join(sorted(INTERPOLATING))}) or sync = "
                                                 "'independent'"))
        problems.extend(self._points_on_the_camera())
        if self.focus is not None:
            problems.extend(_at(f"focus.keys[{i}]", f"expected a positive focus distance, got {key}")
                            for i, key in enumerate(self.focus.keys) if key <= 0)
        n = len(self.position.keys)
        for name, channel in self.channels.items():
            found = _channel_problems(channel, name=name, closed=self.closed, sync=self.sync, position_keys=n,
                                      still=self.follow is not None)
            for problem in found:
                field, message = problem[1:].split(_AT, 1)
                problems.append(_at(f"{name}.{field}", message))
        _problems(problems)
        return self


    def _orientation_problems(self) -> list[str]:
        """Orientation keys: one per position key with sync = 'keys' (or one, held), no up points beside them."""
        problems, keys, n = [], self.orientation.keys, len(self.position.keys)
        if self.up is not None:
            problems.append(_at("up", "the orientation keys give the camera's up too; drop path.up"))
        if self.sync == "keys" and len(keys) not in (1, n):
            problems.append(_at("orientation.keys", f"expected 1 key (held) or {n} (one per position key) with "
                                                    f"sync = 'keys', got {len(keys)}"))
        if len(keys) > 1 and len(keys) < (3 if self.closed else 2):
            problems.append(_at("orientation.keys", "a closed path needs at least 3 orientation keys"))
        tension = self.orientation.tension
        if isinstance(tension, list) and len(tension) != len(keys):
            problems.append(_at("orientation.tension", f"expected one tension per key ({len(keys)}), got "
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
                    problems.append(_at(field, f"equals position key {i} {list(key)}: the camera would "
                                               f"{'look at' if name != 'up' else 'take its up from'} itself there"))
        return problems


def _channel_problems(
    channel: _Channel, *, name: str, closed: bool, sync: str, position_keys: int, still: bool = False
) -> list[str]:
    """Problems of one channel that need the path: its curve, key counts, times and timing per sync.
    ``still``: a single position key is a place to stay (an object, or a camera's offset from one it follows)."""
    problems = []
    keys = channel.keys
    if sync == "keys" and name != "position":
        if len(keys) not in (1, position_keys):
            problems.append(_at("keys", f"expected 1 key (held) or {position_keys} (one per position key) "
                                        f"with sync = 'keys', got {len(keys)}"))
        for field, leader in (("times", "path.position.times"), ("timing", "path.timing")):
            if getattr(channel, field) is not None:
                problems.append(_at(field, f"only with sync = 'independent'; with sync = 'keys' the channel "
                                           f"follows {leader}"))
    if name == "position" and len(keys) > 1:
        for i in range(len(keys) - 1 + closed):
            j = (i + 1) % len(keys)
            if keys[i] == keys[j] and (channel.times is None or j == 0):
                fix = ("give times (a hold stands still for its own duration)" if channel.times is None
                       else "a loop's return to key 0 cannot be a hold; drop the last key")
                problems.append(_at(f"keys[{j}]", f"keys[{i}] and keys[{j}] are equal ({list(keys[i])}): "
                                                  f"consecutive position keys must differ unless timed; {fix}"))
    needs_keys = channel.times is not None or (sync == "keys" and name != "position" and len(keys) > 1)
    if needs_keys and channel.kind not in INTERPOLATING:
        problems.append(_at("kind", f"{channel.kind!r} does not pass through its keys, so it cannot be timed by "
                                    f"keys; use one of {', '.join(sorted(INTERPOLATING))}"))
    if channel.times is not None:
        expected = len(keys) + (1 if closed else 0)
        if len(channel.times) != expected:
            extra = " (a closed path also gives the time of its return to key 0)" if closed else ""
            problems.append(_at("times", f"expected {expected} times, one per key{extra}, got {len(channel.times)}"))
    known = family_options(channel.kind)
    for option in [name for name in channel.options if name not in known]:
        hint = get_close_matches(option[:100], [*known, *type(channel).model_fields], n=1)
        suggestion = f"did you mean {hint[0]!r}? " if hint else ""
        listed = ", ".join(known) or "none"
        problems.append(
            _at(option, f"unknown field or {channel.kind} option ({suggestion}{channel.kind} options: {listed})")
        )
    if (len(keys) > 1 or name == "position") and not problems:
        try:
            build = held_curve if name == "position" and (still or len(keys) > 1) else make_curve
            build(list(keys), channel.kind, closed=closed, **channel.options)
        except (CurveError, TypeError) as error:
            problems.append(_at("kind" if "kind" in str(error) else "keys", str(error)))
    return problems


class Shot(_Model):
    """One validated shot. ``source`` is the spec file; every path in it is absolute."""

    source: Path | None = None
    scene: Scene
    output: Output = Output()
    camera: Camera = Camera()
    path: CameraPath
    objects: list[SceneObject] = []

    @field_validator("source", mode="before")
    @classmethod
    def _absolute(cls, value: object) -> object:
        return Path(value).resolve() if isinstance(value, str | Path) else value

    @model_validator(mode="after")
    def _complete(self) -> Shot:
        """Fill in the output folder, duration and frame count (spec, key times or frames)."""
        output, times = self.output, self.path.position.times if self.path.position else None
        problems = []
        end = times[-1] if times else None
        if self.path.sampler is not None:  # one frame per sampled view
            if output.frames is not None or output.duration is not None:
                problems.append(_at("output.frames", f"a sampler shot has path.count = {self.path.count} frames; "
                                                     "leave output.frames and output.duration out"))
            duration = self.path.count / output.fps
        elif output.frames is not None:
            duration = output.frames / output.fps
        elif output.duration is not None:
            duration = output.duration
        elif end is not None:
            duration = end
        else:
            duration = 0.0
            problems.append(_at("output.duration", "give output.duration (seconds), output.frames or "
                                                   "path.position.times"))
        if end is not None and duration and not math.isclose(end, duration, rel_tol=1e-9):
            problems.append(_at("path.position.times", f"expected the last key time to be the duration "
                                                       f"{duration:g} s, got {end:g}"))
        problems.extend(_focus_problems(self.camera, self.path))
        frames = output.frames or round(min(duration * output.fps, MAX_FRAMES + 1))
        if frames > MAX_FRAMES:
            problems.append(_at("output.duration", f"{duration:g} s at {output.fps:g} fps gives more than "
                                                   f"{MAX_FRAMES} frames, the most one shot may have"))
        elif duration and frames < 1:
            problems.append(_at("output.duration", f"{duration:g} s at {output.fps:g} fps gives no frame"))
        problems.extend(self._object_problems(duration))
        _problems(problems)
        folder = output.dir
        if folder is None:
            stem = self.source.stem if self.source else "shot"
            folder = (self.source.parent if self.source else Path.cwd()) / "renders" / stem
        complete = output.model_copy(update={"frames": frames, "duration": duration, "dir": folder})
        return self.model_copy(update={"output": complete})


    def _object_problems(self, duration: float) -> list[str]:
        """The objects among themselves, and every reference the camera makes to one."""
        from flythrough.spec.objects import object_problems, object_reference

        problems = object_problems(self.objects, duration=duration)
        path = self.path
        references = {"path.target": path.target_object, "path.follow": path.follow,
                      "path.look_at.relative_to": path.look_at.relative_to if path.look_at else None}
        for field, name in references.items():
            if name is not None:
                problems.extend(object_reference(name, self.objects, field))
        return problems


def _focus_problems(camera: Camera, path: CameraPath) -> list[str]:
    """Where the focus comes from: [path.focus] keys or camera.focus, and a look-at point to focus on."""
    if path.focus is not None and camera.focus is not None:
        return [_at("camera.focus", "give camera.focus or [path.focus] keys, not both")]
    seen = path.view != "ahead" or path.look_ahead > 0
    if camera.lens_open and path.focus is None and camera.focus in (None, "look_at") and not seen:
        return [_at("camera.focus", "focus = 'look_at' needs a point looked at (look_at keys, target or "
                                    "look_ahead > 0); give a focus distance or [path.focus] keys")]
    return []


def load_spec(path: str | Path) -> Shot:
    """Read and validate a spec file; raises :class:`SpecError` listing every problem found."""
    try:
        check_name(Path(path), "spec file")
        path = Path(path).resolve()
        with open(path, "rb") as handle:
            raw = handle.read(MAX_SPEC_BYTES + 1)
    except InputError as error:
        raise SpecError(quoted(str(path)), [str(error)]) from None
    except FileNotFoundError:
        raise SpecError(path, ["file not found"]) from None
    except OSError as error:
        raise SpecError(path, [f"cannot read the file: {error.strerror or error}"]) from None
    if len(raw) > MAX_SPEC_BYTES:
        raise SpecError(path, [f"larger than {MAX_SPEC_BYTES} bytes, the most a spec may have"])
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as error:
        raise SpecError(path, [f"cannot read the file: {error}"]) from None
    except tomllib.TOMLDecodeError as error:
        raise SpecError(path, [f"not valid TOML: {error}"]) from None
    except RecursionError:
        raise SpecError(path, [f"not valid TOML: nested deeper than {MAX_SPEC_DEPTH} tables or arrays"]) from None
    return parse_spec(data, source=path)


def _size_problems(data: object) -> list[str]:
    """Arrays longer than :data:`MAX_KEYS` and nesting deeper than :data:`MAX_SPEC_DEPTH`, found before any
    validation allocates per element (a walk with its own stack: no recursion to overflow)."""
    problems = []
    stack: list[tuple[object, list[str | int]]] = [(data, [])]
    while stack:
        value, loc = stack.pop()
        if len(loc) > MAX_SPEC_DEPTH:
            return [f"{_dotted(loc[:MAX_SPEC_DEPTH])}: nested deeper than {MAX_SPEC_DEPTH} tables or arrays"]
        if isinstance(value, list):
            if len(value) > MAX_KEYS + 1:
                problems.append(f"{_dotted(loc)}: {len(value)} entries; at most {MAX_KEYS} keys per channel")
                continue
            stack.extend((item, [*loc, i]) for i, item in enumerate(value))
        elif isinstance(value, dict):
            stack.extend((item, [*loc, str(key)]) for key, item in value.items())
    return problems


def parse_spec(data: dict[str, Any], *, source: Path) -> Shot:
    """Validate spec data (as TOML gives it); relative paths start at ``source``'s folder."""
    if "source" in data:
        raise SpecError(source, ["source: unknown field (the spec's own path is implied)"])
    problems = _size_problems(data)
    if problems:
        raise SpecError(source, problems)
    _resolve_objects()
    try:
        return Shot.model_validate({**data, "source": source}, context={"base": Path(source).resolve().parent})
    except ValidationError as error:
        raise SpecError(source, _messages(error)) from None


def _resolve_objects() -> None:
    """Complete :class:`Shot`'s ``objects`` field: the ``[[objects]]`` models live in :mod:`flythrough.spec.objects`,
    which builds on this module's channel models, so they are looked up when the first spec is read."""
    if not Shot.__pydantic_complete__:
        from flythrough.spec.objects import SceneObject

        Shot.model_rebuild(_types_namespace={"SceneObject": SceneObject})


def _messages(error: ValidationError) -> list[str]:
    """One message per problem: ``field.path[3]: what was expected``, unknown fields with a suggestion."""
    problems = []
    for item in error.errors(include_url=False):
        loc = [part for part in item["loc"] if not _is_union_tag(part)]
        if item["type"] == "extra_forbidden":
            known = _fields_at(loc[:-1])
            hint = get_close_matches(str(loc[-1])[:100], known, n=1)
            suggestion = f"did you mean {hint[0]!r}? " if hint else ""
            problems.append(f"{_dotted(loc)}: unknown field ({suggestion}expected one of: {', '.join(known)})")
            continue
        message = "missing (a required field)" if item["type"] == "missing" else item["msg"]
        message = message.removeprefix("Value error, ")
        message = re.sub(r"^Input should be (?=greater|less)", "expected a number ", message)
        message = message.replace("Input should be ", "expected ")
        for part in message.split(_SEPARATOR):
            where = loc
            if part.startswith(_AT):
                relative, part = part[1:].split(_AT, 1)
                where = [*loc, *_split_path(relative)]
            if item["type"] not in ("value_error", "missing") and "input" in item:
                part = f"{part}, got {quoted(item['input'])}{_literal_hint(item)}"
            problems.append(f"{_dotted(where)}: {part}" if where else part)
    return problems


def _literal_hint(item: dict) -> str:
    """" (did you mean 'error'?)" for a near miss of a fixed set of words."""
    if item["type"] != "literal_error" or not isinstance(item.get("input"), str):
        return ""
    hint = get_close_matches(item["input"], re.findall(r"'([^']*)'", str(item["ctx"]["expected"])), n=1)
    return f" (did you mean {hint[0]!r}?)" if hint else ""


def _is_union_tag(part: object) -> bool:
    """pydantic adds the member type (``str``, ``list[...]``) to the path of a union's errors."""
    return isinstance(part, str) and (part in ("str", "float", "int") or "[" in part or "function-" in part)


def _split_path(relative: str) -> list[str | int]:
    return [int(p) if p.isdigit() else p for p in re.findall(r"[^.\[\]]+", relative)]


def _dotted(loc: list[str | int]) -> str:
    text = ""
    for part in loc:
        part = part if isinstance(part, int) or len(str(part)) <= 100 else quoted(str(part), 100)
        text += f"[{part}]" if isinstance(part, int) else f".{part}" if text else str(part)
    return text


def _fields_at(loc: list[str | int]) -> list[str]:
    """Field names of the model at a field path (for "did you mean")."""
    model: type[BaseModel] = Shot
    for part in loc:
        field = model.model_fields.get(str(part))
        members = getattr(field.annotation, "__args__", (field.annotation,)) if field else ()
        nested = [t for t in members if _is_model(t)]
        if not nested:
            break
        model = nested[0]
    return [name for name in model.model_fields if name != "source"]


def _is_model(value: object) -> bool:
    return isinstance(value, type) and issubclass(value, BaseModel)

