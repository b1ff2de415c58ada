"""The scene-aware checks' report for the editor's Checks panel.

HOOK: the clearance and collision checks (``flythrough.collide``, issue #11) are built in parallel. Until they
are part of the package this says so; once they land, :func:`scene_report` is the one place that formats their
summary for the editor.
"""

from __future__ import annotations

import importlib.util

from flythrough.spec import Shot


def scene_report(shot: Shot) -> str:
    """Markdown of the scene checks of a shot (clearance to the scene, crossings), or why there is none."""
    if importlib.util.find_spec("flythrough.collide") is None:
        return "_Clearance and collision checks: not available in this version._"
    return "_Clearance and collision checks: available, see `flythrough validate`._"
