"""The whole shot file: :class:`Shot` (every section, and the checks that need more than one), read from TOML.

:func:`load_spec` reads the file within the size limits of :mod:`flythrough.limits`; :func:`parse_spec`
validates data as TOML gives it. Both report every problem of the file at once in one
:class:`~flythrough.errors.SpecError`. The fields are documented in :mod:`flythrough.spec`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

try:  # Python 3.11+; tomli is the same parser for 3.10
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

from pydantic import Field, ValidationError, field_validator, model_validator

from flythrough.errors import InputError, SpecError, quoted
from flythrough.limits import MAX_FRAMES, MAX_KEYS, MAX_SPEC_BYTES, MAX_SPEC_DEPTH
from flythrough.safeio import check_name
from flythrough.spec.camera import Camera
from flythrough.spec.fields import StrictModel
from flythrough.spec.look import Look
from flythrough.spec.messages import dotted, problem_at, raise_problems, validation_messages
from flythrough.spec.objects import SceneObject, object_problems, object_reference
from flythrough.spec.output import Output
from flythrough.spec.path import CameraPath
from flythrough.spec.scene import Scene


class Shot(StrictModel):
    """One validated shot. ``source`` is the spec file; every path in it is absolute."""

    source: Path | None = None
    scene: Scene
    output: Output = Output()
    camera: Camera = Camera()
    path: CameraPath
    objects: list[SceneObject] = Field(default_factory=list)
    look: Look | None = None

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
                problems.append(problem_at("output.frames", f"a sampler shot has path.count = {self.path.count} "
                                                            "frames; leave output.frames and output.duration out"))
            duration = self.path.count / output.fps
            problems.extend(self._sampler_problems())
        elif output.frames is not None:
            duration = output.frames / output.fps
        elif output.duration is not None:
            duration = output.duration
        elif end is not None:
            duration = end
        else:
            duration = 0.0
            problems.append(problem_at("output.duration", "give output.duration (seconds), output.frames or "
                                                          "path.position.times"))
        if end is not None and duration and not math.isclose(end, duration, rel_tol=1e-9):
            problems.append(problem_at("path.position.times", f"expected the last key time to be the duration "
                                                              f"{duration:g} s, got {end:g}"))
        problems.extend(_focus_problems(self.camera, self.path))
        problems.extend(_projection_problems(self.camera, self.path, output))
        if self.look is not None and self.look.eye_dome and self.camera.projection in ("equirectangular", "fisheye"):
            problems.append(problem_at("look.eye_dome", f"eye-dome lighting works on one view's depth buffer; a "
                                                        f"{self.camera.projection} frame is assembled from several "
                                                        "views: leave eye_dome out or film a perspective or "
                                                        "orthographic shot"))
        if self.look is not None and self.look.ambient_occlusion == "screen" and (
                self.camera.projection in ("equirectangular", "fisheye") or any(self.camera.distortion or ())):
            problems.append(problem_at("look.ambient_occlusion", "\"screen\" works on one pinhole view's depth "
                                                                 "buffer; a panoramic or distorted frame is "
                                                                 "assembled from several: use \"baked\" or film a "
                                                                 "perspective or orthographic shot"))
        if self.look is not None and self.look.background == "environment" and (
                self.camera.projection in ("equirectangular", "fisheye") or any(self.camera.distortion or ())):
            problems.append(problem_at("look.background", "the environment is drawn behind one pinhole view; a "
                                                          "panoramic or distorted frame is assembled from several: "
                                                          "leave background out (the environment still lights the "
                                                          "scene) or film a perspective or orthographic shot"))
        frames = output.frames or round(min(duration * output.fps, MAX_FRAMES + 1))
        if frames > MAX_FRAMES:
            problems.append(problem_at("output.duration", f"{duration:g} s at {output.fps:g} fps gives more than "
                                                          f"{MAX_FRAMES} frames, the most one shot may have"))
        elif duration and frames < 1:
            problems.append(problem_at("output.duration", f"{duration:g} s at {output.fps:g} fps gives no frame"))
        problems.extend(self._object_problems(duration))
        raise_problems(problems)
        folder = output.dir
        if folder is None:
            stem = self.source.stem if self.source else "shot"
            folder = (self.source.parent if self.source else Path.cwd()) / "renders" / stem
        complete = output.model_copy(update={"frames": frames, "duration": duration, "dir": folder})
        return self.model_copy(update={"output": complete})

    def _sampler_problems(self) -> list[str]:
        """What a sampler shot cannot have: its views are stills, each on its own, not moments of one motion."""
        problems = []
        if self.camera.shutter > 0:
            problems.append(problem_at("camera.shutter", "a sampler's views are stills, each on its own, with no "
                                                         "motion between them to blur; leave shutter out (0) or "
                                                         "film a path"))
        for i, item in enumerate(self.objects):
            keyed = [name for name, channel in item.channels.items() if len(channel.keys) > 1]
            if keyed:
                problems.append(problem_at(f"objects[{i}].{keyed[0]}.keys",
                                           f"{item.name!r} moves, but a sampler's views are stills of one scene, "
                                           "not moments of a shot: give it one key per channel (it stands where "
                                           "it is) or film it along a path"))
        return problems

    def _object_problems(self, duration: float) -> list[str]:
        """The objects among themselves, and every reference the camera makes to one."""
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
        return [problem_at("camera.focus", "give camera.focus or [path.focus] keys, not both")]
    seen = path.view != "ahead" or path.look_ahead > 0
    if camera.lens_open and path.focus is None and camera.focus in (None, "look_at") and not seen:
        return [problem_at("camera.focus", "focus = 'look_at' needs a point looked at (look_at keys, target or "
                                           "look_ahead > 0); give a focus distance or [path.focus] keys")]
    return []


def _projection_problems(camera: Camera, path: CameraPath, output: object) -> list[str]:
    """What a projection needs from the path and the frame: an orthographic camera its height (a number or
    keys), an equirectangular one a 2:1 frame (1:1 for top-bottom stereo); keyed fields of other projections."""
    problems, projection = [], camera.projection
    if path.fov is not None and projection != "perspective":
        problems.append(problem_at("path.fov", f"applies to perspective cameras, not {projection} ones"))
    if path.ortho_height is not None and projection != "orthographic":
        problems.append(problem_at("path.ortho_height", "only applies with camera.projection = 'orthographic'"))
    if projection == "orthographic":
        given = (camera.ortho_height is not None) + (path.ortho_height is not None)
        if given != 1:
            problems.append(problem_at("camera.ortho_height", "an orthographic camera needs the height its frame "
                                                              "spans in scene units: camera.ortho_height or "
                                                              "[path.ortho_height] keys" +
                                                              (", not both" if given else "")))
    if projection == "equirectangular":
        ratio = 1 if camera.stereo else 2
        if output.width != ratio * output.height:
            shape = "1:1 (two 2:1 panoramas, one above the other" if camera.stereo else "2:1 (the full sphere"
            problems.append(problem_at("output.width", f"an equirectangular frame is {shape}, e.g. "
                                                       f"{ratio * 1920}x1920); got {output.width}x{output.height}"))
    return problems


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
            return [f"{dotted(loc[:MAX_SPEC_DEPTH])}: nested deeper than {MAX_SPEC_DEPTH} tables or arrays"]
        if isinstance(value, list):
            if len(value) > MAX_KEYS + 1:
                problems.append(f"{dotted(loc)}: {len(value)} entries; at most {MAX_KEYS} keys per channel")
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
    try:
        return Shot.model_validate({**data, "source": source}, context={"base": Path(source).resolve().parent})
    except ValidationError as error:
        raise SpecError(source, validation_messages(error, Shot)) from None
