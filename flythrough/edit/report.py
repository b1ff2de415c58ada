"""The editor's Checks panel: the scene-aware checks of ``flythrough validate``
(:mod:`flythrough.checks.scene_checks`), on the shot as it is being edited, as Markdown. The scene's geometry is
built once; each edit re-measures."""

from __future__ import annotations

from pathlib import Path

from flythrough.animation.camera import Poses
from flythrough.spec import Shot


class SceneChecks:
    """Clearance, crossings, occlusion and near-plane cuts of edited shots against one scene."""

    def __init__(self, source: Path | str) -> None:
        from flythrough.checks.geometry import scene_geometry
        from flythrough.scene.load import scene_meshes

        self.geometry = scene_geometry(scene_meshes(source))

    def report(self, shot: Shot, poses: Poses) -> str:
        """Markdown: the closest approach, then the errors and warnings as ``validate`` words them."""
        from flythrough.checks.scene_checks import check_shot

        check = check_shot(shot, self.geometry, poses=poses)
        lines = []
        if check.min_clearance == float("inf"):
            lines.append("Clearance: no geometry to measure.")
        else:
            mesh = f" to {check.min_mesh!r}" if check.min_mesh else ""
            wanted = f" (camera.clearance = {shot.camera.clearance:g})" if shot.camera.clearance > 0 else ""
            lines.append(f"Closest approach {check.min_clearance:.4g}{mesh} at {check.min_time:.2f} s "
                         f"(frame {check.min_frame}, near key {check.min_key}){wanted}.")
        lines += [f"- **error:** {text}" for text in check.errors]
        lines += [f"- warning: {text}" for text in check.warnings]
        if not check.errors and not check.warnings:
            lines.append("No collisions, occlusions or near-plane cuts.")
        return "\n".join(lines)
