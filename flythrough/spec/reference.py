"""The spec reference (``docs/spec.md``) written from the spec's own models, so it cannot drift from them.

Every field's name, type, default and doc (its attribute docstring) come from the pydantic models of the
sections; the curve families' options from :mod:`flythrough.curves`, the motion curves from :mod:`flythrough.timing`.
``make docs`` writes the file; a test fails when the file on disk differs from what this module writes.
"""

from __future__ import annotations

import json
import sys
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, get_args, get_origin, get_type_hints

from pydantic import BaseModel
from pydantic._internal._docs_extraction import extract_docstrings_from_cls
from pydantic_core import PydanticUndefined

from flythrough.curves import FAMILIES, INTERPOLATING, family_options
from flythrough.spec.camera import Camera
from flythrough.spec.channels import LookAtChannel, PointChannel, ScalarChannel
from flythrough.spec.fields import Colour, Coordinate, Number, Timing, Vec3
from flythrough.spec.look import Look
from flythrough.spec.objects import ScaleChannel, SceneObject
from flythrough.spec.output import Output
from flythrough.spec.path import CameraPath, OrientationChannel, Target
from flythrough.spec.scene import Scene
from flythrough.timing.motion import CSS_PRESETS, FORMULAS

#: How the shared field types read in the reference.
_ALIASES: dict[object, str] = {
    Vec3: "[x, y, z]", Colour: "[r, g, b]", Number: "number", Coordinate: "number",
    Timing: "string \\| [[t, d], ...]", Target: '[x, y, z] \\| "object:NAME"',
}
#: Types whose validator accepts more than the annotation says.
_OVERRIDES = {("CameraPath", "radius"): "number \\| [min, max]", ("Camera", "focus"): '"look_at" \\| number',
              ("ScaleChannel", "keys"): "[number \\| [sx, sy, sz], ...]"}
_PLAIN = {bool: "true \\| false", int: "integer", float: "number", str: "string", Path: "path"}

#: The sections in the order a spec is written: (table header, model, the fields a table lists, a note).
_TABLES: tuple[tuple[str, type[BaseModel], str], ...] = (
    ("[scene]", Scene, "What is filmed. Give `mesh` or `builtin`."),
    ("[output]", Output, "The frames."),
    ("[camera]", Camera, "The lens."),
    ("[path]", CameraPath, "The camera's motion, or a viewpoint sampler instead of a path."),
    ("[path.position]", PointChannel, "Every channel table has `kind`, `keys`, `times`, `timing` and the "
                                      "family's options (below)."),
    ("[path.look_at]", LookAtChannel, "As [path.position], plus `relative_to`."),
    ("[path.up]", PointChannel, "As [path.position]."),
    ("[path.roll], [path.fov], [path.focus], [path.ortho_height]", ScalarChannel, "Channels of numbers."),
    ("[path.orientation]", OrientationChannel, "Rotation keys instead of look-at points."),
    ("[[objects]]", SceneObject, "One animated scene node or added mesh file, on the camera's rig."),
    ("[objects.scale]", ScaleChannel, "[objects.position], [objects.forward] and [objects.up] are channel "
                                      "tables as [path.position]."),
    ("[look]", Look, "How the frames are finished; left out, they render as they always have. The fields "
                     "left out come from `preset`; `render --look NAME` replaces the preset."),
)


def _field_docs(model: type[BaseModel]) -> dict[str, str]:
    """Each field's attribute docstring, the nearest class's that defines it. Read here, not by pydantic when
    the models are defined (``use_attribute_docstrings``): parsing the sources took 0.1 s of every command's
    start."""
    docs: dict[str, str] = {}
    for cls in reversed(model.__mro__):
        if issubclass(cls, BaseModel) and cls is not BaseModel:
            docs.update(extract_docstrings_from_cls(cls, use_inspect=True))
    return docs


def spec_reference() -> str:
    """The Markdown text of ``docs/spec.md``."""
    lines = ["# The spec file: every field", "",
             "<!-- written by `make docs` (flythrough/spec/reference.py) from the spec's models; do not edit -->", "",
             "One TOML file per shot; paths in it are relative to the file. A field left out takes its default; "
             "an unknown field is an error with a \"did you mean\".", ""]
    for header, model, note in _TABLES:
        lines += [f"## {header}", "", note, "", "| field | type | default | what it does |", "|---|---|---|---|"]
        channel_fields = _channel_fields(model)
        docs = _field_docs(model)
        for name, field in model.model_fields.items():
            if name == "source" or name in channel_fields:
                continue
            doc = " ".join((field.description or docs.get(name, "")).split()).replace("|", "\\|")
            lines.append(f"| `{name}` | {_type_name(model, name)} | {_default(field)} | {doc} |")
        if channel_fields:
            lines += ["", "Tables: " + ", ".join(f"`{header.strip('[]')}.{name}`" for name in channel_fields) + "."]
        lines.append("")
    lines += ["## Curve families and their options", "",
              "`kind` of a channel; the options sit beside `kind` in the channel's table.", "",
              "| kind | passes through its keys | options (default) |", "|---|---|---|"]
    for kind in FAMILIES:
        options = ", ".join(f"`{name}` ({_toml(default)})" for name, default in family_options(kind).items())
        lines.append(f"| `{kind}` | {'yes' if kind in INTERPOLATING else 'no'} | {options or '—'} |")
    lines += ["", "## Motion curves (`timing`)", "",
              "`\"constant\"` (even speed), a named easing: " + ", ".join(f"`{n}`" for n in (*FORMULAS, *CSS_PRESETS))
              + "; `\"cubic-bezier(x1, y1, x2, y2)\"`; distance-time keys `[[t, d], ...]` normalised to [0, 1]; or "
              "`\"parametric\"`: uniform in the spline's parameter, key i at its key time (nerfstudio's viewer's "
              "pacing, three.js `getPoint`).", ""]
    return "\n".join(lines)


def _channel_fields(model: type[BaseModel]) -> list[str]:
    """The fields of ``model`` that are tables of their own (listed by name, documented in their section)."""
    hints = get_type_hints(model)
    return [name for name in model.model_fields if any(
        isinstance(arg, type) and issubclass(arg, BaseModel) for arg in (hints[name], *get_args(hints[name])))
        and name != "objects"]


def _type_name(model: type[BaseModel], name: str) -> str:
    if (model.__name__, name) in _OVERRIDES:
        return _OVERRIDES[(model.__name__, name)]
    return _readable(get_type_hints(model, include_extras=True)[name])


def _readable(hint: Any) -> str:
    """A type as a spec author reads it: ``[x, y, z]``, ``"keys" | "independent"``, ``[number, ...]``."""
    if any(hint == alias for alias in _ALIASES):
        return next(text for alias, text in _ALIASES.items() if hint == alias)
    origin, args = get_origin(hint), get_args(hint)
    if origin is Annotated:
        return _readable(args[0])
    if origin in (typing.Union, types.UnionType):
        return " \\| ".join(dict.fromkeys(_readable(a) for a in args if a is not type(None)))
    if origin is Literal:
        return " \\| ".join(json.dumps(a) for a in args)
    if origin is list:
        return f"[{_readable(args[0])}, ...]"
    if origin is tuple:
        return "[" + ", ".join(_readable(a) for a in args) + "]"
    if isinstance(hint, type) and issubclass(hint, BaseModel):
        return "table"
    return _PLAIN.get(hint, getattr(hint, "__name__", str(hint)))


def _default(field: Any) -> str:
    if field.default_factory is not None:
        return _toml(field.default_factory())
    if field.default is PydanticUndefined:
        return "required"
    return "—" if field.default is None else _toml(field.default)


def _toml(value: Any) -> str:
    """A default as written in TOML."""
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, tuple | list):
        return f"`[{', '.join(_toml(v).strip('`') for v in value)}]`"
    if isinstance(value, str):
        return f"`{json.dumps(value)}`"
    if value is None:
        return "—"
    return f"`{value:g}`" if isinstance(value, float) else f"`{value}`"


if __name__ == "__main__":
    sys.stdout.write(spec_reference())
