"""``flythrough edit``: the browser keyframe editor, a viser server in front of an :class:`EditSession`.

viser (the library behind nerfstudio's viewer) serves a three.js client with transform gizmos and GUI panels;
this module only wires its events to the session and draws what :mod:`flythrough.edit.drawing` computes, so the
editor shows exactly what ``render`` renders. viser is imported here only, inside functions
(``pip install 'flythrough[edit]'``).
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
import webbrowser
from collections.abc import Callable

import numpy as np

from flythrough.animation.rig import unit_perpendicular
from flythrough.curves import FAMILIES
from flythrough.edit.display import TRIANGLE_BUDGET, display_meshes
from flythrough.edit.drawing import Drawing, drawing, opencv_rotation, segments
from flythrough.edit.guard import serve
from flythrough.edit.report import SceneChecks
from flythrough.edit.session import EditSession
from flythrough.errors import FlythroughError, InputError, SpecError
from flythrough.timing.motion import CSS_PRESETS, FORMULAS

LOOPBACK = ("127.0.0.1", "localhost", "::1")
#: Timings the dropdown offers (any other, e.g. distance-time keys, stays as the spec gives it).
TIMINGS = ("constant", *(name for name in FORMULAS if name != "linear"), *CSS_PRESETS)
_PATH = (31, 95, 168)
_LOOK = (209, 73, 91)
_KEY_FRUSTUM = (40, 40, 40)
_NOW = (250, 160, 20)


def _import_viser():
    try:
        import viser
    except ImportError:
        raise FlythroughError("the editor needs viser: pip install 'flythrough[edit]'") from None
    return viser


def overview(shown: Drawing, up: tuple[float, float, float]) -> tuple[tuple, tuple]:
    """A browser camera (position, look-at) seeing the whole path and scene from above and to the side."""
    up_vector = np.asarray(up, dtype=np.float64)
    points = np.concatenate([shown.path, shown.keys])
    centre = points.min(axis=0) / 2 + points.max(axis=0) / 2
    side = unit_perpendicular(up_vector)
    position = centre + shown.size * (0.55 * up_vector + 0.75 * side)
    return tuple(float(c) for c in position), tuple(float(c) for c in centre)


class Editor:
    """The viser scene and GUI of one session; every handler takes the lock, edits the session, redraws."""

    def __init__(self, session: EditSession, server: object, *, say: Callable[[str], None] = print) -> None:
        self.session = session
        self.server = server
        self.say = say
        self.lock = threading.RLock()
        self.clients: set[int] = set()
        self.shown: Drawing | None = None
        self.frame = 0
        self._gizmos: list[object] = []
        self._layout: tuple | None = None
        self._bounds: np.ndarray | None = None
        self.checks: SceneChecks | None = None

    # -- building ----------------------------------------------------------------------------------------------

    def build(self) -> None:
        shot = self.session.shot()
        scene = self.server.scene
        scene.set_up_direction(tuple(float(c) for c in shot.scene.up))
        source = shot.scene.mesh if shot.scene.mesh is not None else shot.scene.builtin
        pieces = display_meshes(source)
        for piece in pieces:
            if piece.points is not None:
                scene.add_point_cloud(f"/scene/{piece.name}", points=piece.points, colors=piece.colour,
                                      point_size=0.005)
            elif piece.mesh is not None:
                scene.add_mesh_trimesh(f"/scene/{piece.name}", piece.mesh)
            else:
                scene.add_mesh_simple(f"/scene/{piece.name}", piece.vertices, piece.faces, color=piece.colour)
        from flythrough.scene.load import scene_bounds

        self._bounds = scene_bounds(source)
        self.checks = SceneChecks(source)
        triangles = sum(p.triangles for p in pieces)
        self.say(f"scene: {len(pieces)} meshes, {triangles} triangles drawn (budget {TRIANGLE_BUDGET})")
        self._build_gui()
        self.redraw()
        self.server.initial_camera.position, self.server.initial_camera.look_at = overview(self.shown, shot.scene.up)
        self.server.on_client_connect(self._connected)
        self.server.on_client_disconnect(lambda client: self.clients.discard(client.client_id))

    def _connected(self, client: object) -> None:
        self.clients.add(client.client_id)
        self.say(f"client {client.client_id} connected")
        with self.lock:  # a new browser starts at the overview, unless it is to look through the rig's camera
            if self.shown is not None and self.follow.value:
                self._view_from_rig(client, self.frame)

    def _build_gui(self) -> None:
        gui = self.server.gui
        data = self.session.data()
        path = data.get("path", {})
        gui.add_markdown(f"**{self.session.path.name}**")
        with gui.add_folder("Timeline"):
            self.slider = gui.add_slider("frame", min=0, max=1, step=1, initial_value=0)
            self.play = gui.add_checkbox("play", initial_value=False)
            self.follow = gui.add_checkbox("view through the camera", initial_value=False)
            self.clock = gui.add_markdown("")
        with gui.add_folder("Keys"):
            self.selected = gui.add_dropdown("selected key", options=("0",), initial_value="0")
            add_after = gui.add_button("Add key at view (after selected)")
            append = gui.add_button("Append key at view")
            delete = gui.add_button("Delete selected key")
            go = gui.add_button("View from selected key")
        with gui.add_folder("Path"):
            kind = path.get("position", {}).get("kind", "catmull-rom")
            self.family = gui.add_dropdown("curve family", options=FAMILIES, initial_value=kind)
            timing = path.get("timing", "constant")
            # a timing the list lacks (distance-time keys, a cubic-bezier) stays choosable as the spec gives it
            self._timings = {name: name for name in TIMINGS}
            self._timings.setdefault(str(timing), timing)
            self.timing = gui.add_dropdown("timing", options=tuple(self._timings), initial_value=str(timing))
            self.closed = gui.add_checkbox("closed", initial_value=bool(path.get("closed", False)))
        with gui.add_folder("Checks"):
            self.status = gui.add_markdown("")
            self.report = gui.add_markdown("")
        save = gui.add_button("Save", color="green")

        self.slider.on_update(lambda event: self._at_frame(int(self.slider.value)))
        self.follow.on_update(lambda event: self._at_frame(self.frame))
        add_after.on_click(lambda event: self._add(event.client, int(self.selected.value) + 1))
        append.on_click(lambda event: self._add(event.client, None))
        delete.on_click(lambda event: self._edit(lambda: self.session.delete_key("position",
                                                                                   int(self.selected.value))))
        go.on_click(lambda event: self._go_to_key(event.client, int(self.selected.value)))
        self.family.on_update(lambda event: self._edit(
            lambda: self.session.set_option("path.position.kind", self.family.value)))
        self.timing.on_update(lambda event: self._edit(
            lambda: self.session.set_option("path.timing", self._timings[self.timing.value])))
        self.closed.on_update(lambda event: self._edit(
            lambda: self.session.set_option("path.closed", bool(self.closed.value))))
        save.on_click(lambda event: self._save(event.client, overwrite=False))

    # -- drawing -----------------------------------------------------------------------------------------------

    def redraw(self) -> None:
        """Recompute the drawing from the session; an invalid spec keeps the last drawing and says why."""
        with self.lock:
            problems = self.session.problems()
            if problems:
                self.status.content = "**Not valid, cannot save:**\n\n" + "\n".join(f"- {p}" for p in problems)
                return
            shot = self.session.shot()
            self.shown = shown = drawing(shot, bounds=self._bounds)
            scene = self.server.scene
            width = 0.004 * shown.size
            scene.add_line_segments("/path/camera", segments(shown.path), _PATH, thickness=width)
            if shown.look_path is not None:
                scene.add_line_segments("/path/look_at", segments(shown.look_path), _LOOK, thickness=0.7 * width)
            else:
                scene.remove_by_name("/path/look_at")
            self._draw_frusta(shown)
            layout = (len(shown.keys), None if shown.look_keys is None else len(shown.look_keys),
                      shown.target is not None)
            if layout != self._layout:
                self._rebuild_gizmos(shown)
                self._layout = layout
            count = len(shown.frames)
            self.slider.max = max(count - 1, 1)
            self.frame = min(self.frame, count - 1)
            options = tuple(str(i) for i in range(len(shown.keys)))
            if tuple(self.selected.options) != options:
                chosen = self.selected.value if self.selected.value in options else options[-1]
                self.selected.options = options
                self.selected.value = chosen
            out = shot.output
            edited = " · unsaved edits" if self.session.modified else ""
            self.status.content = (f"valid · {len(shown.keys)} keys · {out.frames} frames · {out.duration:g} s "
                                   f"at {out.fps:g} fps{edited}")
            self.report.content = self.checks.report(shot, shown.frames)
            self._at_frame(self.frame)

    def _draw_frusta(self, shown: Drawing) -> None:
        import viser.transforms as tf

        scene = self.server.scene
        scale = 0.03 * shown.size
        poses = shown.key_poses
        count = 0 if poses is None else len(poses)
        for i in range(count):
            scene.add_camera_frustum(f"/frusta/key_{i}", fov=math.radians(float(poses.fov[i])), aspect=shown.aspect,
                                     scale=scale, thickness=0.003 * shown.size, color=_KEY_FRUSTUM,
                                     wxyz=tf.SO3.from_matrix(opencv_rotation(poses.camera_to_world[i])).wxyz,
                                     position=poses.position[i])
        for i in range(count, count + 64):
            scene.remove_by_name(f"/frusta/key_{i}")

    def _rebuild_gizmos(self, shown: Drawing) -> None:
        for gizmo in self._gizmos:
            gizmo.remove()
        self._gizmos = []
        scale = 0.06 * shown.size
        channels = [("position", shown.keys)]
        if shown.look_keys is not None:
            channels.append(("look_at", shown.look_keys))
        for channel, keys in channels:
            for i, key in enumerate(keys):
                self._gizmo(f"/keys/{channel}_{i}", key, scale, channel, i)
        if shown.target is not None:
            self._gizmo("/keys/target", shown.target, scale, "target", 0)

    def _gizmo(self, name: str, point: np.ndarray, scale: float, channel: str, index: int) -> None:
        scene = self.server.scene
        gizmo = scene.add_transform_controls(name, scale=scale, disable_rotations=True, position=tuple(point))
        label = "target" if channel == "target" else f"{'look ' if channel == 'look_at' else ''}{index}"
        scene.add_label(f"{name}/label", label, depth_test=False)

        def moved(event: object) -> None:
            position = [float(c) for c in gizmo.position]
            if channel == "target":
                self._edit(lambda: self.session.set_option("path.target", position), rebuild=False)
            else:
                self._edit(lambda: self.session.move_key(channel, index, position), rebuild=False)

        gizmo.on_update(moved)
        self._gizmos.append(gizmo)

    # -- timeline ----------------------------------------------------------------------------------------------

    def _at_frame(self, frame: int) -> None:
        with self.lock:
            if self.shown is None:
                return
            frames = self.shown.frames
            self.frame = int(np.clip(frame, 0, len(frames) - 1))
            import viser.transforms as tf

            pose = frames.camera_to_world[self.frame]
            self.server.scene.add_camera_frustum(
                "/now", fov=math.radians(float(frames.fov[self.frame])), aspect=self.shown.aspect,
                scale=0.07 * self.shown.size, thickness=0.004 * self.shown.size, color=_NOW,
                wxyz=tf.SO3.from_matrix(opencv_rotation(pose)).wxyz, position=frames.position[self.frame])
            self.clock.content = f"frame {self.frame} of {len(frames)} · {frames.time[self.frame]:.3f} s"
            following = bool(self.follow.value)
            for gizmo in self._gizmos:  # a key's gizmo around the lens would fill the view
                near = np.linalg.norm(np.asarray(gizmo.position) - frames.position[self.frame]) < 0.08 * self.shown.size
                gizmo.visible = not (following and near)
            if following:
                for client in self.server.get_clients().values():
                    self._view_from_rig(client, self.frame)

    def _view_from_rig(self, client: object, frame: int) -> None:
        """Put a browser's camera where the rig's camera is at a frame, with its vertical fov."""
        frames = self.shown.frames
        pose = frames.camera_to_world[frame]
        position = pose[:3, 3]
        with client.atomic():
            client.camera.up_direction = tuple(pose[:3, 1])
            client.camera.position = tuple(position)
            client.camera.look_at = tuple(position - pose[:3, 2] * max(0.25 * self.shown.size, 1e-3))
            client.camera.fov = math.radians(float(frames.fov[frame]))

    def tick(self, seconds: float) -> None:
        """Advance the timeline while play is on (called by the main loop)."""
        if self.shown is None or not self.play.value:
            return
        steps = max(1, round(seconds * float(self.session.shot().output.fps)))
        self.slider.value = (int(self.slider.value) + steps) % len(self.shown.frames)

    # -- edits -------------------------------------------------------------------------------------------------

    def _edit(self, change: Callable[[], object], *, rebuild: bool = True) -> None:
        with self.lock:
            try:
                change()
            except InputError as error:
                self._notify(None, "Cannot do that", str(error), error=True)
                return
            if rebuild:
                self._layout = None
            self.redraw()

    def _add(self, client: object, index: int | None) -> None:
        camera = client.camera
        view = self.session.shot().path.view
        look = None if view == "target" else [float(c) for c in camera.look_at]
        self._edit(lambda: self.session.add_key([float(c) for c in camera.position], look, index))
        added = (len(self.shown.keys) - 1) if index is None else index
        self.selected.value = str(min(added, len(self.shown.keys) - 1))

    def _go_to_key(self, client: object, index: int) -> None:
        with self.lock:
            poses = self.shown.key_poses if self.shown is not None else None
            if poses is None or index >= len(poses):
                return
            frame = int(np.argmin(np.abs(self.shown.frames.time - poses.time[index])))
            self.follow.value = True
            self.slider.value = frame

    def _save(self, client: object, *, overwrite: bool) -> None:
        with self.lock:
            try:
                written = self.session.save(overwrite=overwrite)
            except SpecError as error:
                self._notify(client, "Not saved: the spec would not be valid", "\n".join(error.problems), error=True)
                return
            except InputError as error:
                if "exists" in str(error) and not overwrite:
                    self._ask_overwrite(client)
                    return
                self._notify(client, "Not saved", str(error), error=True)
                return
            except FlythroughError as error:
                self._notify(client, "Not saved", str(error), error=True)
                return
            self.say(f"saved {written}")
            self._notify(client, "Saved", str(written))
            self.redraw()

    def _ask_overwrite(self, client: object) -> None:
        with client.gui.add_modal(f"{self.session.path.name} exists") as modal:
            client.gui.add_markdown(f"`{self.session.path}` already exists. Replace it?")
            replace = client.gui.add_button("Replace", color="red")
            cancel = client.gui.add_button("Cancel")

        def confirm(event: object) -> None:
            modal.close()
            self._save(client, overwrite=True)

        replace.on_click(confirm)
        cancel.on_click(lambda event: modal.close())

    def _notify(self, client: object | None, title: str, body: str, *, error: bool = False) -> None:
        targets = [client] if client is not None else list(self.server.get_clients().values())
        for target in targets:
            target.add_notification(title, body, color="red" if error else "green", auto_close_seconds=6.0)


def run_editor(session: EditSession, *, host: str = "127.0.0.1", port: int = 8080, open_browser: bool = True,
               say: Callable[[str], None] | None = None) -> int:
    """Serve the editor until Ctrl-C (or SIGTERM); 0 when nothing is left unsaved, 130 with unsaved edits."""
    viser = _import_viser()
    say = say or (lambda message: print(message, flush=True))
    server, token = serve(viser, host, port)
    url = f"http://{'localhost' if host in LOOPBACK else host}:{server.get_port()}/?token={token}"
    previous = {name: signal.getsignal(name) for name in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGINT, signal.default_int_handler)  # even where the parent ignores Ctrl-C
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        editor = Editor(session, server, say=say)
        editor.build()
        say(f"editing {session.path} at {url} (Ctrl-C stops)")
        if host not in LOOPBACK:
            say(f"warning: listening on {host}: anyone who can reach this machine on port {server.get_port()} "
                "can see the scene and save over the spec")
        if open_browser:
            webbrowser.open(url)
        last = time.monotonic()
        while True:
            time.sleep(0.05)
            now = time.monotonic()
            editor.tick(now - last)
            last = now
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
        for name, handler in previous.items():
            signal.signal(name, handler)
    if session.modified:
        print(f"flythrough edit: stopped with unsaved edits; {session.path} was not written"
              + (" (it is unchanged)" if session.path.exists() else ""), file=sys.stderr)
        return 130
    say("stopped; every edit is saved")
    return 0
