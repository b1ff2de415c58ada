"""What nerfstudio's viewer (render_panel.py, commit 50e0e3c) does with a camera_path.json, for tests that cannot run
the viewer itself: "Load Path" then "Generate Command" with the panel's settings (its defaults unless given).

Written from the panel's code, step for step, with the same packages it uses (``splines``, scipy's PCHIP);
tests/data/nerfstudio/viewer_driver.py runs the real panel (in CI: PyPI's nerfstudio 1.1.5, whose panel does the
same sums), and its files are what this emulation is checked against. Rotations are interpolated as the panel
does (its extra 180 degree turn about x, applied on load and undone on generate, commutes with the spline:
relative rotations are taken in the global frame).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import splines
import splines.quaternion
from scipy import interpolate
from scipy.spatial.transform import Rotation

#: The folder of viewer_driver.py, which drives the real panel.
DRIVER = Path(__file__).parent / "data" / "nerfstudio"
#: The panel's defaults: FPS, Loop, Spline tension, Default FOV (degrees), Resolution.
DEFAULTS = {"fps": 30.0, "loop": False, "tension": 0.0, "fov": 75.0, "resolution": (1920, 1080)}


def load_and_generate(data: dict, **panel: object) -> dict:
    """The file Generate Command writes after Load Path of ``data`` (only what ns-render reads of it)."""
    settings = {**DEFAULTS, **panel}
    fps, loop, tension = float(settings["fps"]), bool(settings["loop"]), float(settings["tension"])
    default_fov = np.radians(settings["fov"])
    transition = data.get("default_transition_sec", 0.5)
    frames = data["keyframes"]
    fovs = [np.radians(frame["fov"]) if abs(frame["fov"] - data.get("default_fov", 0.0)) > 1e-3 else default_fov
            for frame in frames]
    steps = [frame["override_transition_sec"] if frame.get("override_transition_enabled")
             and frame.get("override_transition_sec") is not None else transition for frame in frames]
    duration, cumsum = 0.0, [0.0]
    for i, step in enumerate(steps):  # compute_duration / compute_transition_times_cumsum, in floats
        if i == 0:
            continue
        duration += step
        cumsum.append(duration)
    if loop:
        duration += steps[0]
        cumsum.append(duration)
    cumsum = np.array(cumsum)
    num_frames = int(fps * duration)
    matrices = [np.reshape(frame["matrix"], (4, 4)) for frame in frames]
    ends = "closed" if loop else "natural"
    quaternions = [splines.quaternion.UnitQuaternion.from_unit_xyzw(Rotation.from_matrix(m[:3, :3]).as_quat())
                   for m in matrices]
    orientation = splines.quaternion.KochanekBartels(quaternions, tcb=(tension, 0.0, 0.0), endconditions=ends)
    position = splines.KochanekBartels([m[:3, 3] for m in matrices], tcb=(tension, 0.0, 0.0), endconditions=ends)
    fov = splines.KochanekBartels(fovs, tcb=(tension, 0.0, 0.0), endconditions=ends)
    index = np.arange(len(cumsum))
    if loop:
        to_index = interpolate.PchipInterpolator(
            np.concatenate([[-(cumsum[-1] - cumsum[-2])], cumsum, cumsum[-1:] + cumsum[1:2]]),
            np.concatenate([[-1], index, [index[-1] + 1]]))
    else:
        to_index = interpolate.PchipInterpolator(cumsum, index)
    cameras = []
    for i in range(num_frames):
        t = float(np.clip(to_index(duration * (i / num_frames)), 0, index[-1]))
        q = orientation.evaluate(t)
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_quat([*q.vector, q.scalar]).as_matrix()
        pose[:3, 3] = position.evaluate(t)
        cameras.append({"camera_to_world": pose.reshape(16).tolist(), "fov": float(np.degrees(fov.evaluate(t)))})
    width, height = settings["resolution"]
    return {"camera_path": cameras, "fps": fps, "seconds": duration, "is_cycle": loop, "smoothness_value": tension,
            "render_width": width, "render_height": height}


#: Where .ci/run installs nerfstudio from PyPI (without its dependencies) beside the viewer's packages.
NERFSTUDIO_VENV = Path(__file__).parents[1] / ".venv" / "nerfstudio"


def nerfstudio_file(variable: str, relative: str, venv: Path = NERFSTUDIO_VENV) -> str | None:
    """One of nerfstudio's own files: the one ``variable`` names, else ``relative`` in ``venv``'s nerfstudio; None
    where neither is there."""
    given = os.environ.get(variable)
    found = [Path(given)] if given else sorted(venv.glob(f"lib/python3*/site-packages/nerfstudio/{relative}"))
    return str(found[0]) if found and found[0].is_file() else None


def nerfstudio_python(venv: Path = NERFSTUDIO_VENV) -> str | None:
    """NERFSTUDIO_PYTHON, else ``venv``'s Python; None where it is not there."""
    python = os.environ.get("NERFSTUDIO_PYTHON") or str(venv / "bin" / "python")
    return python if shutil.which(python) else None


def real_viewer() -> tuple[str, str] | None:
    """(render_panel.py, python) of nerfstudio's real viewer: NERFSTUDIO_RENDER_PANEL and NERFSTUDIO_PYTHON, else
    .venv/nerfstudio's (what .ci/run builds); None where they are not there (the tests that need them skip)."""
    panel, python = nerfstudio_file("NERFSTUDIO_RENDER_PANEL", "viewer/render_panel.py"), nerfstudio_python()
    return (panel, python) if panel and python else None


#: Marks a test that runs the real viewer's panel (tests/data/nerfstudio/viewer_driver.py).
needs_real_viewer = pytest.mark.skipif(
    real_viewer() is None, reason="nerfstudio's viewer is not here: .ci/run builds .venv/nerfstudio (nerfstudio "
    "from PyPI without its dependencies, splines==0.3.0 viser==0.2.7 numpy==2.1.3 scipy), or set "
    "NERFSTUDIO_RENDER_PANEL to its viewer/render_panel.py and NERFSTUDIO_PYTHON to a Python with those packages "
    "(never the project's environment)")


def real_load_and_generate(data: dict, folder: Path, **panel: object) -> dict:
    """What the real panel's Generate Command writes after Load Path of ``data``, the panel set by label
    (``FPS``, ``Loop``, ``Spline_tension``, ...), run in NERFSTUDIO_PYTHON through viewer_driver.round_trip."""
    render_panel, python = real_viewer()
    source, target = folder / "to-viewer.json", folder / "from-viewer.json"
    source.write_text(json.dumps(data))
    script = (f"import json, sys; sys.path.insert(0, {str(DRIVER)!r}); from viewer_driver import round_trip; "
              f"open({str(target)!r}, 'w').write(json.dumps(round_trip(json.load(open({str(source)!r})), "
              f"**{panel!r})))")
    subprocess.run([python, "-c", script], check=True, timeout=300, capture_output=True,
                   env={**os.environ, "NERFSTUDIO_RENDER_PANEL": render_panel})
    return json.loads(target.read_text())
