"""The ``[[objects]]`` section of a shot: scene nodes (or added mesh files) animated on the camera's rig.

Fields of one ``[[objects]]`` table (the defaults apply when a field is left out)::

    name          str         the object's name; also the scene node it animates unless node or mesh is given
    node          str         animate this node of the loaded scene (glTF node name), with its children
    mesh          str         or add this mesh file as a new object, relative to the spec
    closed        bool        a loop: the path returns to its first key                          default false
    timing        as [path]   its motion curve; per-key times go in [objects.position] times
    sync          str         "keys" or "independent", as in [path]                               default "keys"
    look          str         "ahead": its forward axis points along its own path (like a car)
    target        [x, y, z]   or its forward axis points at this fixed point
    forward_axis  str         which local axis is forward: "+z", "-z" (glTF cameras, lights), "+x", ...
                                                                                                  default "+z"

    [objects.position]        required; a channel table as [path.position] (kind, keys, times, options)
    [objects.forward]         points its forward axis points at (p + forward); keys only
    [objects.up]              up points (p + y); default: the world up, kept level and parallel-transported
    [objects.scale]           scale keys: numbers (uniform) or [sx, sy, sz]

Without look, target or forward keys the object keeps its rest orientation and only moves. The node's rest
orientation (its rotation and scale in the file) is kept and composed after the animation, so forward_axis
names the axis the model faces as it stands in the scene. Equal consecutive position keys with times are a hold.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import BeforeValidator, Field, ValidationInfo, field_validator, model_validator

from flythrough.curves import INTERPOLATING
from flythrough.errors import closest
from flythrough.spec.channels import Channel, PointChannel, channel_problems
from flythrough.spec.fields import StrictModel, Timing, Vec3, mesh_path
from flythrough.spec.messages import problem_at, raise_problems, split_problem

#: The local axes forward_axis can name.
AXES = ("+x", "-x", "+y", "-y", "+z", "-z")


def _scale_key(value: object) -> object:
    """A scale key as [sx, sy, sz]: a number is uniform."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return [value, value, value]
    return value


class ScaleChannel(Channel):
    """Scale keys, each a number (uniform) or [sx, sy, sz]; every factor positive."""

    keys: list[Annotated[Vec3, BeforeValidator(_scale_key)]] = Field(min_length=1)
    """Scale factors: a number (uniform) or [sx, sy, sz] per key, every factor positive."""

    @field_validator("keys")
    @classmethod
    def _positive(cls, value: list[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
        bad = [i for i, key in enumerate(value) if min(key) <= 0]
        if bad:
            raise ValueError(f"expected positive scale factors; keys[{bad[0]}] = {list(value[bad[0]])}")
        return value


class SceneObject(StrictModel):
    """One animated object: which node (or file), its channels and how it is oriented."""

    name: str = Field(min_length=1)
    """The object's name; also the scene node it animates unless node or mesh is given."""
    node: str | None = None
    """Animate this node of the loaded scene (glTF node name), with everything below it."""
    mesh: Path | None = None
    """Or add this mesh file as a new object, relative to the spec."""
    closed: bool = False
    """A loop: its path returns to its first key."""
    timing: Timing | None = None
    """Its motion curve, as [path] timing; per-key times go in [objects.position] times."""
    sync: Literal["keys", "independent"] = "keys"
    """"keys" or "independent", as in [path]."""
    look: Literal["ahead"] | None = None
    """"ahead": its forward axis points along its own path (like a car)."""
    target: Vec3 | None = None
    """Or its forward axis points at this fixed point [x, y, z]."""
    forward_axis: Literal[AXES] = "+z"  # type: ignore[valid-type]
    """Which local axis is forward: "+z", "-z" (glTF cameras, lights), "+x", ..."""
    position: PointChannel
    """Required: a channel table as [path.position] (kind, keys, times, options)."""
    forward: PointChannel | None = None
    """Points its forward axis points at, one per position key (p + forward)."""
    up: PointChannel | None = None
    """Up points (p + y); default: the world up, kept level and parallel-transported."""
    scale: ScaleChannel | None = None
    """Scale keys: numbers (uniform) or [sx, sy, sz]."""

    @field_validator("mesh", mode="before")
    @classmethod
    def _mesh_file(cls, value: object, info: ValidationInfo) -> object:
        return mesh_path(value, info)

    @property
    def node_name(self) -> str | None:
        """The scene node animated (None for an added mesh file)."""
        return None if self.mesh is not None else self.node or self.name

    @property
    def channels(self) -> dict[str, Channel]:
        """The channels given, by name."""
        names = ("position", "forward", "up", "scale")
        return {name: getattr(self, name) for name in names if getattr(self, name) is not None}

    @property
    def view(self) -> Literal["look_at", "target", "ahead"] | None:
        """How the forward axis is aimed (None: the rest orientation is kept)."""
        if self.forward is not None:
            return "look_at"
        return "target" if self.target is not None else "ahead" if self.look is not None else None

    @model_validator(mode="after")
    def _consistent(self) -> SceneObject:
        problems = []
        if self.node is not None and self.mesh is not None:
            problems.append(problem_at("mesh", "give node (a node of the scene) or mesh (a new object), not both"))
        views = [name for name in ("forward", "target", "look") if getattr(self, name) is not None]
        if len(views) > 1:
            problems.append(problem_at(views[1], f"give one orientation: forward keys, target or look = 'ahead', "
                                                 f"not {views}"))
        keyed = [name for name, c in self.channels.items() if name != "position" and len(c.keys) > 1]
        if self.sync == "keys" and keyed and self.position.kind not in INTERPOLATING:
            problems.append(problem_at("position.kind", f"{self.position.kind!r} does not pass through its keys, so "
                                                        f"{', '.join(keyed)} cannot sync to them; use an interpolating "
                                                        "kind or sync = 'independent'"))
        n = len(self.position.keys)
        for name, channel in self.channels.items():
            for problem in channel_problems(channel, name=name, closed=self.closed, sync=self.sync,
                                            position_keys=n, still=True):
                field, message = split_problem(problem)
                problems.append(problem_at(f"{name}.{field}", message.replace("path.", "objects.")))
        raise_problems(problems)
        return self


def object_problems(objects: list[SceneObject], *, duration: float) -> list[str]:
    """Problems across the objects (relative to the shot): repeated names or nodes, key times past the shot."""
    problems = []
    names: dict[str, int] = {}
    nodes: dict[str, int] = {}
    for i, item in enumerate(objects):
        if item.name in names:
            problems.append(problem_at(f"objects[{i}].name",
                                       f"{item.name!r} already names objects[{names[item.name]}]"))
        names.setdefault(item.name, i)
        node = item.node_name
        if node is not None and node in nodes:
            problems.append(problem_at(f"objects[{i}].node",
                                       f"node {node!r} is already animated by objects[{nodes[node]}] "
                                       f"({objects[nodes[node]].name!r}); one object per node"))
        if node is not None:
            nodes.setdefault(node, i)
        for name, channel in item.channels.items():
            times = channel.times
            if times and abs(times[-1] - duration) > 1e-9 * max(duration, 1.0):
                problems.append(problem_at(f"objects[{i}].{name}.times",
                                           f"expected the last key time to be the shot's duration {duration:g} s, "
                                           f"got {times[-1]:g}"))
    return problems


def object_reference(value: str, objects: list[SceneObject], field: str) -> list[str]:
    """A problem when ``value`` names no object of the shot (with a did-you-mean)."""
    names = [item.name for item in objects]
    if value in names:
        return []
    hint = closest(value, names)
    suggestion = f" (did you mean {hint!r}?)" if hint else ""
    listed = ", ".join(repr(n) for n in names) or "none ([[objects]] tables define them)"
    return [problem_at(field, f"no object named {value!r}{suggestion}; the shot's objects: {listed}")]


__all__ = ["AXES", "ScaleChannel", "SceneObject", "object_problems", "object_reference"]
