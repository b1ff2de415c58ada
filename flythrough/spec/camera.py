"""The ``[camera]`` section: the lens (field of view, clip planes, clearance, shutter, aperture and focus).

Keyed lens values (``[path.fov]``, ``[path.focus]``) are channels of the path; whether the focus has a point
to focus on needs both sections and is checked by :class:`flythrough.spec.shot.Shot`.
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field, PlainValidator, model_validator

from flythrough.limits import MAX_DISTANCE, MIN_FOV, MIN_NEAR
from flythrough.spec.fields import Number, StrictModel
from flythrough.spec.messages import problem_at, raise_problems


def _focus_value(value: object) -> str | float:
    if value == "look_at":
        return value
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) \
            and 0 < value <= MAX_DISTANCE:
        return float(value)
    raise ValueError(f"expected \"look_at\" or a positive focus distance in scene units (at most {MAX_DISTANCE:g}), "
                     f"got {value!r}")


class Camera(StrictModel):
    """Lens: vertical field of view, clip planes (None: automatic from the scene bounds), shutter, aperture."""

    fov: Number = Field(50.0, ge=MIN_FOV, lt=180.0)
    """Vertical field of view in degrees, in [0.01, 180); keyed zooms go in [path.fov]."""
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
        raise_problems(problems)
        return self

    @property
    def lens_open(self) -> bool:
        """Whether the aperture is open (depth of field) rather than a pinhole."""
        return self.f_stop is not None or bool(self.aperture)
