"""Checks of a shot against its scene: the geometry (:mod:`.geometry`), its queries (:mod:`.collide`), the
scene checks (:mod:`.scene_checks`) and their summary (:mod:`.summary`)."""

from flythrough.checks.collide import Collider
from flythrough.checks.geometry import Geometry, geometry_of, scene_geometry

__all__ = ["Collider", "Geometry", "geometry_of", "scene_geometry"]
