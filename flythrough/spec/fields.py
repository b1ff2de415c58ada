"""Field types every section of the spec shares: vectors, colours, finite numbers, timings and file paths.

Each is checked once here, with the limits of :mod:`flythrough.limits`, so a ``[x, y, z]`` means the same in
``[scene]``, ``[path]`` and ``[[objects]]``. :class:`StrictModel` is the base of every section: strict types,
no unknown fields, frozen.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, PlainValidator, ValidationInfo

from flythrough.errors import TimingError, quoted
from flythrough.limits import MAX_COORDINATE
from flythrough.safeio import check_name
from flythrough.timing import timing_curve


class StrictModel(BaseModel):
    """A spec section: strict types (no "3" for 3), unknown fields rejected, frozen once validated."""

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)  # field docs: read by spec.reference


def finite_vector(value: object, size: int, what: str) -> tuple[float, ...]:
    """``value`` as ``size`` finite floats within the coordinate limit; ``what`` says the form (``[x, y, z]``)."""
    ok = isinstance(value, list | tuple) and len(value) == size
    ok = ok and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    if not ok or not all(math.isfinite(v) for v in value):
        raise ValueError(f"expected {size} finite numbers {what}, got {quoted(value)}")
    if any(abs(v) > MAX_COORDINATE for v in value):
        raise ValueError(f"expected coordinates within +-{MAX_COORDINATE:g} (the documented limit), got "
                         f"{quoted(value)}")
    return tuple(float(v) for v in value)


def _vector(size: int, what: str) -> BeforeValidator:
    return BeforeValidator(lambda value: finite_vector(value, size, what))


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


def resolve_path(value: object, info: ValidationInfo, what: str) -> Path:
    """A path field (a string) made absolute relative to the spec's folder (``info.context["base"]``)."""
    if isinstance(value, Path):
        value = str(value)
    if not isinstance(value, str):
        raise ValueError(f"expected a {what} path (a string), got {quoted(value)}")
    base = (info.context or {}).get("base")
    check_name(Path(value), what)
    path = Path(value).expanduser()
    return (Path(base) / path).resolve() if base is not None else path.resolve()


def mesh_path(value: object, info: ValidationInfo) -> Path:
    """A mesh file field: made absolute relative to the spec's folder, and the file must exist."""
    path = resolve_path(value, info, "file")
    if not path.is_file():
        raise ValueError(f"mesh file not found: {path} (relative paths start at the spec's folder)")
    return path
