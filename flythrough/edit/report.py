"""The editor's Checks panel: the scene checks of ``flythrough validate`` on the shot as it is being edited, read
from the pipeline's production (:attr:`~flythrough.run.pipeline.Production.check`, moving objects included),
as Markdown, with what ``validate`` and ``render`` would refuse."""

from __future__ import annotations

from flythrough.checks.scene_checks import SceneCheck
from flythrough.spec import Shot


def check_report(shot: Shot, check: SceneCheck) -> str:
    """Markdown: the closest approach, then the errors and warnings as ``validate`` words them."""
    lines = []
    if check.min_clearance == float("inf"):
        lines.append("Clearance: no geometry to measure.")
    else:
        to = check.min_object or check.min_mesh
        mesh = f" to {to!r}" if to else ""
        wanted = f" (camera.clearance = {shot.camera.clearance:g})" if shot.camera.clearance > 0 else ""
        lines.append(f"Closest approach {check.min_clearance:.4g}{mesh} at {check.min_time:.2f} s "
                     f"(frame {check.min_frame}, near key {check.min_key}){wanted}.")
    lines += [f"- **error:** {text}" for text in check.errors]
    lines += [f"- warning: {text}" for text in check.warnings]
    if not check.errors and not check.warnings:
        lines.append("No collisions, occlusions or near-plane cuts.")
    return "\n".join(lines)


def refusal_text(refusals: list[str]) -> str:
    """Markdown saying plainly that ``validate`` and ``render`` will refuse the spec, and why."""
    return ("**`validate` and `render` will refuse this spec:**\n\n" + "\n".join(f"- {r}" for r in refusals)
            if refusals else "")
