"""The one place a test gets a shot from: spec data with overrides, a parsed :class:`Shot`, a spec file.

The default shot films the built-in 'shapes' scene for 4 s at 30 fps past four keys, looking at four points. A
test says only what it changes: ``path`` (the first argument: most tests vary it) and every other keyword replace
a whole section (``output={"fps": 10.0}``, ``camera={...}``, ``objects=[...]``), and ``up`` sets the scene's up
axis. A module whose shots share more than that keeps a small builder of its own that calls :func:`shot` with its
constants; a CLI test writes its spec file with :func:`write_spec`, or has ``flythrough init`` write one
(:func:`init_spec`).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from cli_helpers import run_cli

from flythrough.export.spec_text import to_toml
from flythrough.spec import Shot, parse_spec

#: Where an in-memory shot says it was read from (relative paths and the default output folder start there).
SOURCE = Path("/tmp/flythrough-test/shot.toml")
#: A path round the origin, looking at a point above it while zooming (the camera exports' shot).
AROUND = {"target": [0, 0.5, 0], "position": {"keys": [[4, 1.6, 0], [0, 2, 4], [-4, 1.6, 0], [0, 3, -4]]},
          "fov": {"kind": "linear", "keys": [50, 40, 45, 60]}}

_DEFAULT = {
    "scene": {"builtin": "shapes"},
    "output": {"duration": 4.0, "fps": 30.0},
    "path": {"position": {"keys": [[0.0, 1.6, 8.0], [4.0, 1.6, 4.0], [6.0, 2.5, -2.0], [2.0, 3.0, -6.0]]},
             "look_at": {"keys": [[0.0, 1.0, 0.0], [2.0, 1.0, 0.0], [4.0, 1.5, -4.0], [0.0, 0.5, -8.0]]}},
}


def spec_dict(path: dict | None = None, *, up: tuple | list | None = None, **sections: Any) -> dict:
    """Spec data as TOML gives it: the default shot with ``path`` and each section given replaced (a fresh copy,
    safe to change)."""
    data = {**_DEFAULT, **({} if path is None else {"path": path}), **sections}
    if up is not None:
        data["scene"] = {**data["scene"], "up": list(up)}
    return copy.deepcopy(data)


def shot(path: dict | None = None, *, source: Path = SOURCE, up: tuple | list | None = None, **sections: Any) -> Shot:
    """The validated shot of :func:`spec_dict`'s data, read as if from ``source``."""
    return parse_spec(spec_dict(path, up=up, **sections), source=source)


def write_spec(folder: Path, spec: str | dict | None = None, *, name: str = "shot.toml",
               replace: Mapping[str, str] | None = None) -> Path:
    """A spec file ``folder/name``: TOML text as given, or spec data written as TOML (default: :func:`spec_dict`),
    with each ``{old: new}`` of ``replace`` substituted in the text first."""
    if not isinstance(spec, str):
        spec = to_toml(spec_dict() if spec is None else spec)
    for old, new in (replace or {}).items():
        spec = spec.replace(old, new)
    path = Path(folder) / name
    path.write_text(spec, encoding="utf-8")
    return path


#: What ``flythrough init SCENE`` wrote, by scene: (the spec's path, its text), once per test process.
_INITS: dict[str, tuple[Path, str]] = {}


def init_spec(folder: Path, scene: str = "shapes") -> Path:
    """A spec of the automatic orbit of a built-in scene, written by ``flythrough init`` (a real user's start).

    The command runs once per test process and scene (its output depends on nothing else); later specs are its
    text with the spec's path (in its comments) changed, which saves the suite a process start per spec."""
    spec = Path(folder) / "shot.toml"
    if scene not in _INITS:
        made = run_cli("init", scene, "-o", spec)
        assert made.returncode == 0, made.stderr
        _INITS[scene] = spec, spec.read_text(encoding="utf-8")
        return spec
    first, text = _INITS[scene]
    spec.write_text(text.replace(str(first), str(spec)), encoding="utf-8")
    return spec
