"""The ``[camera]`` section: the lens (projection, field of view, clip planes, clearance, shutter, aperture and
focus, distortion, stereo).

Keyed lens values (``[path.fov]``, ``[path.focus]``, ``[path.ortho_height]``) are channels of the path; whether
the focus has a point to focus on, an orthographic camera its height and a panorama its 2:1 frame needs more than
this section and is checked by :class:`flythrough.spec.shot.Shot`.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, PlainValidator, model_validator

from flythrough.spec.fields import Number, StrictModel, finite_vector
from flythrough.spec.messages import problem_at, raise_problems

#: Interpupillary distance of a stereo pair when the spec gives none (scene units, taken as metres).
DEFAULT_IPD = 0.064


def _focus_value(value: object) -> str | float:
    if value == "look_at":
        return value
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and value > 0:
        return float(value)
    raise ValueError(f"expected \"look_at\" or a positive focus distance in scene units, got {value!r}")


def _distortion_value(value: object) -> tuple[float, float, float, float] | None:
    return None if value is None else finite_vector(value, 4, "[k1, k2, p1, p2] or [k1, k2, k3, k4]")


#: Projections that take a field of view of their own rather than ``fov``: the field that takes its place.
_OWN_FIELD = {"orthographic": "ortho_height", "equirectangular": None, "fisheye": "fisheye_fov"}


class Camera(StrictModel):
    """Lens: projection, vertical field of view, clip planes (None: automatic from the scene bounds), shutter,
    aperture; distortion and stereo."""

    projection: Literal["perspective", "orthographic", "equirectangular", "fisheye"] = "perspective"
    fov: Number = Field(50.0, gt=0.0, lt=180.0)
    ortho_height: Number | None = Field(None, gt=0.0)
    fisheye_fov: Number | None = Field(None, gt=0.0, le=220.0)
    distortion: Annotated[tuple[float, float, float, float] | None, PlainValidator(_distortion_value)] = None
    stereo: Literal["top-bottom"] | None = None
    ipd: Number | None = Field(None, gt=0.0)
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
            problems.append(problem_at("f_stop", "give aperture (scene units) or f_stop, not both"))
        problems.extend(self._projection_problems())
        raise_problems(problems)
        return self

    def _projection_problems(self) -> list[str]:
        """Fields that belong to another projection than the one given."""
        problems, projection = [], self.projection
        if projection in _OWN_FIELD and "fov" in self.model_fields_set:
            own = _OWN_FIELD[projection]
            instead = f"; give {own}" if own else " (it sees the whole sphere)"
            problems.append(problem_at("fov", f"applies to perspective cameras, not {projection} ones{instead}"))
        for name, owner in (("ortho_height", "orthographic"), ("fisheye_fov", "fisheye"),
                            ("stereo", "equirectangular")):
            if getattr(self, name) is not None and projection != owner:
                problems.append(problem_at(name, f"only applies with projection = {owner!r}"))
        if self.distortion is not None and projection not in ("perspective", "fisheye"):
            problems.append(problem_at("distortion", "only applies to perspective ([k1, k2, p1, p2]) and fisheye "
                                                     "([k1, k2, k3, k4]) cameras"))
        if self.ipd is not None and self.stereo is None:
            problems.append(problem_at("ipd", "only applies with stereo = 'top-bottom'"))
        if self.lens_open and projection in ("orthographic", "equirectangular"):
            field = "aperture" if self.aperture is not None else "f_stop"
            problems.append(problem_at(field, f"depth of field needs a perspective or fisheye camera, not an "
                                              f"{projection} one"))
        return problems

    @property
    def interpupillary(self) -> float:
        """The stereo pair's eye distance in scene units (6.4 cm when the scene is in metres), 0 for mono."""
        return 0.0 if self.stereo is None else float(self.ipd or DEFAULT_IPD)

    @property
    def lens_open(self) -> bool:
        """Whether the aperture is open (depth of field) rather than a pinhole."""
        return self.f_stop is not None or bool(self.aperture)
