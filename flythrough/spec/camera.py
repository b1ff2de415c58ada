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

from flythrough.limits import MAX_DISTANCE, MIN_FOV, MIN_NEAR
from flythrough.spec.fields import Number, StrictModel, finite_vector
from flythrough.spec.messages import problem_at, raise_problems

#: Interpupillary distance of a stereo pair when the spec gives none (scene units, taken as metres).
DEFAULT_IPD = 0.064


def _focus_value(value: object) -> str | float:
    if value == "look_at":
        return value
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) \
            and 0 < value <= MAX_DISTANCE:
        return float(value)
    raise ValueError(f"expected \"look_at\" or a positive focus distance in scene units (at most {MAX_DISTANCE:g}), "
                     f"got {value!r}")


def _distortion_value(value: object) -> tuple[float, float, float, float] | None:
    return None if value is None else finite_vector(value, 4, "[k1, k2, p1, p2] or [k1, k2, k3, k4]")


#: Projections that take a field of view of their own rather than ``fov``: the field that takes its place.
_OWN_FIELD = {"orthographic": "ortho_height", "equirectangular": None, "fisheye": "fisheye_fov"}


class Camera(StrictModel):
    """Lens: projection, vertical field of view, clip planes (None: automatic from the scene bounds), shutter,
    aperture; distortion and stereo."""

    projection: Literal["perspective", "orthographic", "equirectangular", "fisheye"] = "perspective"
    """"perspective" (a pinhole), "orthographic" (parallel rays, ortho_height tall), "equirectangular" (the full
    sphere, 360°, 2:1 frames) or "fisheye" (equidistant, fisheye_fov across the frame's height)."""
    fov: Number = Field(50.0, ge=MIN_FOV, lt=180.0)
    """Vertical field of view in degrees, in [0.01, 180), of a perspective camera; keyed zooms go in [path.fov]."""
    ortho_height: Number | None = Field(None, ge=MIN_NEAR, le=MAX_DISTANCE)
    """Orthographic: the height in scene units the frame spans; [path.ortho_height] keys instead to animate it."""
    fisheye_fov: Number | None = Field(None, gt=0.0, le=220.0)
    """Fisheye: the field of view in degrees across the frame's height, up to 220; left out: 180."""
    distortion: Annotated[tuple[float, float, float, float] | None, PlainValidator(_distortion_value)] = None
    """OpenCV lens distortion: [k1, k2, p1, p2] (Brown-Conrady) for a perspective camera, [k1, k2, k3, k4] for a
    fisheye; left out: none."""
    stereo: Literal["top-bottom"] | None = None
    """Equirectangular: "top-bottom" renders omni-directional stereo, the left eye's panorama above the right's (1:1
    frames)."""
    ipd: Number | None = Field(None, gt=0.0, le=MAX_DISTANCE)
    """With stereo: the distance between the eyes in scene units; left out: 0.064 (metres)."""
    near: Number | None = Field(None, ge=MIN_NEAR, le=MAX_DISTANCE)
    """Near clip plane (scene units); left out: from the scene bounds and the per-frame clearance, so it never cuts
    geometry open."""
    far: Number | None = Field(None, gt=MIN_NEAR, le=MAX_DISTANCE)
    """Far clip plane (scene units); left out: from the scene bounds."""
    clearance: Number = Field(0.0, ge=0.0, le=MAX_DISTANCE)
    """Distance to keep from every surface (scene units); closer is reported like a collision; 0: off."""
    shutter: Number = Field(0.0, ge=0.0, le=1.0)
    """Fraction of the frame interval the shutter is open, centred on the frame's time (0.5: a 180-degree shutter); 0:
    no motion blur."""
    motion_samples: int = Field(8, ge=1, le=256)
    """Sub-frame times per frame when shutter > 0."""
    aperture: Number | None = Field(None, ge=0.0, le=MAX_DISTANCE)
    """Lens aperture diameter in scene units (depth of field); 0 or left out: a pinhole."""
    #: f/0.01 to f/10 000: a wider f-stop gives an aperture past any scene (a focal length over 1e-300 is 1e300).
    f_stop: Number | None = Field(None, ge=0.01, le=10_000.0)
    """Instead of aperture: the focal length (from fov and sensor_height) over f_stop; the scene is taken in metres."""
    sensor_height: Number = Field(24.0, ge=0.01, le=10_000.0)
    """Sensor height in millimetres, for f_stop."""
    focus: Annotated[str | float, PlainValidator(_focus_value)] | None = None
    """Focus distance: "look_at" (the look-at point's distance; the default) or a number in scene units; [path.focus]
    keys rack it."""
    lens_samples: int = Field(16, ge=1, le=256)
    """Aperture samples per frame when the aperture is open."""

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
