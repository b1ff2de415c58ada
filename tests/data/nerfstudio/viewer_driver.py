"""Drives nerfstudio's real viewer render panel (``nerfstudio/viewer/render_panel.py``, not part of this project)
headless: its "Load Path" and "Generate Command" buttons, on a viser server on loopback, with its panel at its
defaults unless told otherwise. The viewer files beside this script were written with it.

Needs a separate environment (never the project's) and nerfstudio's render_panel.py, given by
``NERFSTUDIO_RENDER_PANEL``: the files here were written with a checkout at commit 50e0e3c and
``splines==0.3.0 viser==1.0.0 numpy==2.1.3 scipy``; CI runs PyPI's nerfstudio 1.1.5 (the same panel maths) on its
pinned ``viser==0.2.7`` instead, which gives them back to 1e-15::

    NERFSTUDIO_RENDER_PANEL=.../nerfstudio/viewer/render_panel.py venv-ns/bin/python viewer_driver.py

Only the panel's own imports from nerfstudio are stood in for (its console, the control panel type, the
viewer's scale ratio 10); every number the files hold comes from the panel's own code.

As a module: :func:`round_trip` loads a file with Load Path and returns what Generate Command writes.
"""

from __future__ import annotations

import importlib.util
import json
import os
import socket
import sys
import tempfile
import types
from pathlib import Path

HERE = Path(__file__).parent


def _stand_ins() -> None:
    """The three names render_panel.py imports from nerfstudio itself."""
    for name in ("nerfstudio", "nerfstudio.utils", "nerfstudio.viewer"):
        sys.modules.setdefault(name, types.ModuleType(name))
    rich = types.ModuleType("nerfstudio.utils.rich_utils")
    rich.CONSOLE = types.SimpleNamespace(print=lambda *a, **k: None, log=lambda *a, **k: None)
    control = types.ModuleType("nerfstudio.viewer.control_panel")
    control.ControlPanel = object
    viewer = types.ModuleType("nerfstudio.viewer.viewer")
    viewer.VISER_NERFSTUDIO_SCALE_RATIO = 10.0  # nerfstudio/viewer/viewer.py
    sys.modules.update({"nerfstudio.utils.rich_utils": rich, "nerfstudio.viewer.control_panel": control,
                        "nerfstudio.viewer.viewer": viewer})


def _render_panel() -> types.ModuleType:
    path = os.environ.get("NERFSTUDIO_RENDER_PANEL")
    if not path or not Path(path).is_file():
        raise SystemExit("set NERFSTUDIO_RENDER_PANEL to nerfstudio's viewer/render_panel.py")
    _stand_ins()
    spec = importlib.util.spec_from_file_location("nerfstudio.viewer.render_panel", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class _Client:
    """What the panel's buttons use of the client that clicked them: its GUI (modals, markdown, buttons)."""

    def __init__(self, server) -> None:
        self.gui = server.gui
        self.client_id = 0


class Panel:
    """The render panel on a loopback viser server; ``with Panel() as panel:`` stops the server afterwards."""

    def __init__(self) -> None:
        import viser
        import viser._client_autobuild

        # viser 0.2.7's check for a client to build walks every process and dies when one ends mid-walk; no
        # browser is ever served here, so it is skipped
        viser._client_autobuild.ensure_client_is_built = lambda: None
        self._viser = viser
        self._module = _render_panel()
        self._folder = Path(tempfile.mkdtemp(prefix="viewer-driver-"))
        self.server = viser.ViserServer(host="127.0.0.1", port=_free_port(), verbose=False)
        self._module.populate_render_tab(self.server, config_path=self._folder / "config.yml",
                                         datapath=self._folder / "data")

    def __enter__(self) -> Panel:
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.stop()

    def handle(self, label: str):
        """The newest GUI input with this label."""
        gui = self.server.gui  # viser 1.0.0 (with commit 50e0e3c) or 0.2.7 (nerfstudio 1.1.5's pin)
        if hasattr(gui, "_gui_input_handle_from_uuid"):
            found = [h for h in gui._gui_input_handle_from_uuid.values() if h.label == label]
        else:
            found = [h for h in gui._gui_input_handle_from_id.values() if h._impl.label == label]
        if not found:
            raise KeyError(label)
        return found[-1]

    def click(self, label: str) -> None:
        from viser._gui_handles import GuiEvent

        button = self.handle(label)
        for callback in list(button._impl.update_cb):
            callback(GuiEvent(client=_Client(self.server), client_id=0, target=button))

    def set(self, **values: object) -> None:
        """Panel fields by label: FPS, Loop, Spline tension, Default FOV, Resolution, Transition (sec)."""
        for label, value in values.items():
            self.handle(label.replace("_", " ")).value = value

    def load(self, data: dict) -> None:
        """Load Path of a camera_path.json (as JSON data)."""
        folder = self._folder / "data" / "camera_paths"
        folder.mkdir(parents=True, exist_ok=True)
        for old in folder.glob("*.json"):
            old.unlink()
        (folder / "loaded.json").write_text(json.dumps(data))
        self.click("Load Path")
        self.click("Load")

    def generate(self) -> dict:
        """Generate Command: the camera_path.json the panel writes."""
        self.handle("Render name").value = "generated"
        target = self._folder / "data" / "camera_paths" / "generated.json"
        target.unlink(missing_ok=True)
        self.click("Generate Command")
        return json.loads(target.read_text()) if target.exists() else {}


def round_trip(data: dict, **panel: object) -> dict:
    """Load Path of ``data``, the panel set as given (default: its defaults), then Generate Command."""
    with Panel() as viewer:
        viewer.set(**panel)
        viewer.load(data)
        return viewer.generate()


# ---- the example files -------------------------------------------------------------------------------------

def _look(position, target, roll: float = 0.0):
    """Camera-to-world (OpenGL axes, +Z up world) at ``position`` looking at ``target``, banked by ``roll`` deg."""
    import numpy as np

    forward = np.subtract(target, position, dtype=float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    angle = np.radians(roll)
    right, up = np.cos(angle) * right - np.sin(angle) * up, np.sin(angle) * right + np.cos(angle) * up
    matrix = np.eye(4)
    matrix[:3, :3] = np.column_stack([right, up, -forward])
    matrix[:3, 3] = position
    return matrix


def _keyframes(keys: list[dict], *, aspect: float, default_fov: float, transition: float) -> dict:
    """A file with keyframes only, as Load Path reads them."""
    frames = [{"matrix": _look(k["position"], k["target"], k.get("roll", 0.0)).flatten().tolist(),
               "fov": k.get("fov", default_fov), "aspect": aspect,
               "override_transition_enabled": k.get("transition") is not None,
               "override_transition_sec": k.get("transition")} for k in keys]
    return {"default_fov": default_fov, "default_transition_sec": transition, "keyframes": frames}


def examples() -> dict[str, tuple[dict, dict]]:
    """name -> (keyframes file, panel settings)."""
    import numpy as np

    ring = [{"position": [3 * np.cos(a), 3 * np.sin(a), 1.0], "target": [0.0, 0.0, 0.0]}
            for a in np.linspace(0, 2 * np.pi, 6)[:-1]]
    loop = [dict(k) for k in ring]
    loop[1] |= {"fov": 40.0, "roll": 15.0}
    loop[3] |= {"roll": -10.0, "transition": 1.25}  # first and last keyframe share the default fov and no roll
    hold = [{"position": [3.0, -3.0, 1.5], "target": [0.0, 0.0, 0.5]},
            {"position": [2.0, 0.0, 1.5], "target": [0.0, 0.0, 0.5]},
            {"position": [2.0, 0.0, 1.5], "target": [0.0, 0.0, 0.5], "transition": 1.5},  # the same pose: a hold
            {"position": [0.0, 3.0, 1.0], "target": [0.0, 0.0, 0.5]}]
    pan = [{"position": [0.0, 0.0, 1.2], "target": [3 * np.cos(a), 3 * np.sin(a), 1.0]}
           for a in np.radians([0.0, 40.0, 100.0, 150.0])]
    single = [{"position": [3.0, -3.0, 1.5], "target": [0.0, 0.0, 0.5]}]
    walk = [{"position": [3.0, -3.0, 1.5], "target": [0.0, 0.0, 0.5]},
            {"position": [3.5, 0.5, 1.0], "target": [0.0, 0.0, 0.5], "fov": 60.0},
            {"position": [1.0, 3.0, 2.0], "target": [0.0, 0.0, 0.3], "transition": 1.5},
            {"position": [-2.5, 2.0, 1.2], "target": [0.0, 0.0, 0.5]}]
    square = [{"position": [3 * np.cos(a), 3 * np.sin(a), 1.0], "target": [0.0, 0.0, 0.0]}
              for a in np.linspace(0, 2 * np.pi, 5)[:-1]]
    return {
        "viewer_open.json": (_keyframes(walk, aspect=16 / 9, default_fov=75.0, transition=1.0),
                             {"Spline_tension": 0.5, "FPS": 8.0, "Resolution": (640, 360)}),
        "viewer_cycle.json": (_keyframes(square, aspect=4 / 3, default_fov=50.0, transition=0.5),
                              {"Loop": True, "Default_FOV": 50.0, "FPS": 6.0, "Resolution": (320, 240)}),
        "viewer_loop_fov_roll.json": (_keyframes(loop, aspect=16 / 9, default_fov=60.0, transition=0.8),
                                      {"Loop": True, "Spline_tension": 0.3, "Default_FOV": 60.0, "FPS": 24.0,
                                       "Resolution": (640, 360)}),
        "viewer_hold.json": (_keyframes(hold, aspect=4 / 3, default_fov=75.0, transition=1.0),
                             {"FPS": 29.97, "Resolution": (320, 240)}),
        "viewer_pan.json": (_keyframes(pan, aspect=16 / 9, default_fov=75.0, transition=1.0),
                            {"Spline_tension": 0.5, "FPS": 10.0, "Resolution": (640, 360)}),
        "viewer_single.json": (_keyframes(single, aspect=16 / 9, default_fov=75.0, transition=1.0),
                               {"FPS": 30.0, "Resolution": (640, 360)}),
    }


def main() -> None:
    for name, (data, panel) in examples().items():
        written = round_trip(data, **panel)
        if not written:
            print(f"{name}: the viewer wrote nothing")
            continue
        (HERE / name).write_text(json.dumps(written))  # as the viewer writes: no indent
        print(f"{name}: {len(written['keyframes'])} keyframes, {len(written['camera_path'])} cameras")


if __name__ == "__main__":
    main()
