"""What ``render TARGET`` films: a spec, or a mesh file / built-in scene under the automatic orbit.

Loads the spec (paced), the renderer's scene once (drafted when asked) and hands both to
:func:`~flythrough.run.pipeline.produce`, which reuses the scene's geometry for the checks. The refusals a render
makes before its first frame (a turn above the cap, a collision under ``path.collisions = "error"``) are here,
so every interface that films refuses the same shots with the same words.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flythrough.animation.orbit import framed_orbit, is_framed, object_points, orbit_distance
from flythrough.animation.turning import paced
from flythrough.errors import InputError
from flythrough.limits import DRAFT_TRIANGLES, MAX_FRAME_SIDE
from flythrough.output import cache
from flythrough.output.manifest import STATE_DIR
from flythrough.run.pipeline import Production, produce
from flythrough.safeio import check_name
from flythrough.scene.scene import Scene, load_scene
from flythrough.spec import BUILTIN_SCENES, Shot, load_spec
from flythrough.spec import Scene as SceneSpec
from flythrough.spec.look import Look
from flythrough.spec.scene import shading_crease

_FRAMING_VERSION = 1  # of object_points' sampling: bump when it changes, so older cached points are not used


@dataclass(frozen=True)
class Sampling:
    """How a render samples its frames: ``size`` (width, height) before ``scale``; ``ssaa`` x ``ssaa`` sub-pixel
    samples; ``draft``: one sample a frame and meshes simplified to ``max_triangles``."""

    size: tuple[int, int] | None = None
    scale: float = 1.0
    ssaa: int = 1
    draft: bool = False
    max_triangles: int | None = None

    def frame_size(self, shot: Shot) -> tuple[int, int]:
        """The frame's pixels after ``scale``; InputError past the side limit (1e308 overflows an int)."""
        width, height = self.size or (shot.output.width, shot.output.height)
        scaled = width * self.scale, height * self.scale
        if max(scaled) > MAX_FRAME_SIDE:
            raise InputError(f"--scale {self.scale:g} makes frames of {width}x{height} more than {MAX_FRAME_SIDE} "
                             "pixels a side")
        return max(1, round(scaled[0])), max(1, round(scaled[1]))

    def variant(self, shot: Shot) -> str | None:
        """The folder name of a quick look (``320x240``, ``640x360-draft``, ``1280x720-ssaa2``), so that it never
        blocks or mixes with the full render in the shot's folder; None for the shot as its spec says."""
        if self.size is None and self.scale == 1.0 and self.ssaa == 1 and not self.draft:
            return None
        width, height = self.frame_size(shot)
        return f"{width}x{height}" + (f"-ssaa{self.ssaa}" if self.ssaa != 1 else "") + ("-draft" if self.draft else "")


@dataclass(frozen=True)
class Target:
    """A render target ready to film: its production, the renderer's scene, its directory and its name."""

    production: Production
    scene: Scene
    out_dir: Path
    name: str


def load_target(
    target: str, *, output: Path | None, sampling: Sampling, report: Callable[[str], None] | None = None,
    look: str | None = None, spec: Shot | None = None,
) -> Target:
    """The production of ``target`` (a .toml spec, a mesh file or a built-in scene's name), refused as a render
    refuses it; ``output`` overrides the directory (default: the spec's, or renders/<name>/ for a mesh; a quick
    look with another size, scale, ssaa or --draft goes to a subfolder named after it, see Sampling.variant);
    ``look`` a look preset that replaces the spec's (its explicit [look] fields still apply); ``spec`` the
    target's spec when the caller has read it already."""
    if sampling.max_triangles is not None and not sampling.draft:
        raise InputError(f"--max-triangles {sampling.max_triangles}: only used with --draft; add --draft")
    if sampling.draft and sampling.ssaa != 1:
        raise InputError(f"--draft renders one sample per frame; leave out --ssaa {sampling.ssaa}")
    path = Path(target)
    check_name(path, "render target")
    written = None
    if path.suffix.lower() == ".toml":
        written = spec if spec is not None else load_spec(path)
        shot = paced(written)
        out_dir = output or shot.output.dir
        scene = spec_scene(shot, sampling, out_dir, report=report, look=look)
        name = path.stem
    else:
        if path.is_file():
            source, name = {"mesh": path.resolve()}, path.stem
        elif target in BUILTIN_SCENES:
            source, name = {"builtin": target}, target
        else:
            raise InputError(f"{target!r}: no such file, and not a built-in scene ({', '.join(BUILTIN_SCENES)})")
        # the orbit's scene has the spec's defaults: load it once, with them, and frame what it holds
        defaults = {key: field.default for key, field in SceneSpec.model_fields.items()}
        out_dir = output or Path.cwd() / "renders" / name
        scene = _scene(defaults | source, sampling, out_dir, report=report, look=_look(None, look))
        shot = _framed_shot(scene, source, Path.cwd() / f"{name}.toml", sampling.size)
    variant = None if output is not None else sampling.variant(shot)
    out_dir = Path(out_dir) if variant is None else Path(out_dir) / variant
    production = produce(shot, written=written, meshes=scene.meshes, rests=scene.rests, moving=scene.moving,
                         content=scene.content, size=sampling.frame_size(shot), ssaa=sampling.ssaa,
                         draft=sampling.draft)
    refuse_unfilmable(production, target)
    return Target(production=production, scene=scene, out_dir=Path(out_dir), name=name)


def _framing_points(scene: Scene) -> np.ndarray:
    """The hull points the automatic orbit frames (:func:`object_points`), kept in the user's cache by the scene's
    content; a stored set is used only when it is finite points within the scene's bounds."""
    key = hashlib.sha256(json.dumps([_FRAMING_VERSION, scene.content]).encode()).hexdigest()[:40]
    stored = (cache.load("framing", key) or {}).get("points")
    if stored is not None and stored.dtype == np.float64 and stored.ndim == 2 and stored.shape[1:] == (3,):
        slack = 1e-9 * max(float(np.ptp(scene.bounds, axis=0).max()), 1.0)
        inside = (stored >= scene.bounds[0] - slack).all() and (stored <= scene.bounds[1] + slack).all()
        if len(stored) and np.isfinite(stored).all() and inside:
            return stored
    points = object_points(scene.meshes)
    cache.store("framing", key, {"points": points})
    return points


def _framed_shot(scene: Scene, source: dict, spec: Path, size: tuple[int, int] | None) -> Shot:
    """The automatic orbit around the scene, its distance kept in the user's cache beside its framing points
    (the bisection projects them into every frame some 17 times); a stored distance is used only when the
    bisection could have ended there (:func:`~flythrough.animation.orbit.is_framed`)."""
    points = _framing_points(scene)
    options = {"source": spec, "scene": source, **({} if size is None else {"size": size})}
    key = hashlib.sha256(json.dumps([_FRAMING_VERSION, scene.content, size]).encode()).hexdigest()[:40]
    stored = (cache.load("orbit", key) or {}).get("distance")
    if stored is not None and stored.dtype == np.float64 and stored.shape == () and \
            is_framed(points, float(stored), **options):
        return framed_orbit(points, distance=float(stored), **options)
    distance = orbit_distance(points, **options)
    if distance is not None:
        cache.store("orbit", key, {"distance": np.float64(distance)})
    return framed_orbit(points, distance=distance, **options)


def refuse_unfilmable(production: Production, target: str) -> None:
    """Refuse, before the first frame, a shot whose spec says its turn rate or collisions are errors."""
    turns = production.turns if production.shot.path.max_turn_rate is not None else None
    if turns is not None and turns.errors:
        raise InputError(f"{target}: not rendered, the view turns faster than path.max_turn_rate "
                         f"(path.collisions = 'error'; 'warn' renders anyway, retime = true re-paces):\n"
                         + "\n".join(f"  - {e}" for e in turns.errors))
    if production.check.errors:
        raise InputError(f"{target}: not rendered, the camera collides with the scene (path.collisions = "
                         f"'error'; 'warn' renders anyway):\n" + "\n".join(f"  - {e}" for e in production.check.errors))


def render_warnings(production: Production) -> list[str]:
    """What a render warns of: the scene checks' warnings, then the turn rate's (when the spec caps it)."""
    turns = production.turns if production.shot.path.max_turn_rate is not None else None
    return [*production.check.warnings, *(turns.warnings if turns else ())]


def _look(written: Look | None, preset: str | None) -> Look | None:
    """The spec's look with ``preset`` (``render --look``) in place of its own, its explicit fields kept."""
    if preset is None:
        return written
    explicit = written.model_dump(include=written.model_fields_set - {"preset"}) if written is not None else {}
    return Look.model_validate({**explicit, "preset": preset})


def spec_scene(shot: Shot, sampling: Sampling, out_dir: Path, *, report: Callable[[str], None] | None = None,
               look: str | None = None) -> Scene:
    """The renderer's scene of a spec's shot, as ``render`` loads it: its [scene], animated objects and [look]
    (``look`` a preset in place of the spec's). The editor renders its frames through it too."""
    return _scene(shot.scene.model_dump(), sampling, out_dir, objects=shot.objects, report=report,
                  look=_look(shot.look, look))


def _scene(fields: dict, sampling: Sampling, out_dir: Path, *, objects: Sequence = (),
           report: Callable[[str], None] | None, look: Look | None) -> Scene:
    """The renderer's scene of a spec's [scene] fields, drafted, with the shot's animated objects under nodes of
    their own (a progress line through ``report`` while a large file loads)."""
    draft = {"max_triangles": sampling.max_triangles or DRAFT_TRIANGLES, "cache_dir": out_dir / STATE_DIR}
    return load_scene(
        fields["mesh"], fields["builtin"], background=fields["background"], ambient=fields["ambient"],
        lights=fields["lights"], up=fields["up"], point_size=fields["point_size"],
        point_size_world=fields["point_size_world"], report=report, objects=objects, look=look,
        crease_angle=shading_crease(fields["crease_angle"], fields["flat_shading"]),
        **(draft if sampling.draft else {}),
    )  # fmt: skip
