"""``flythrough edit``: the browser keyframe editor, a viser server in front of an :class:`EditSession`.

viser (the library behind nerfstudio's viewer) serves a three.js client with transform gizmos and GUI panels;
this module only wires its events to the session and draws what :mod:`flythrough.edit.drawing` reads from the
pipeline, so the editor shows exactly what ``render`` renders. Every handler takes one lock, so two browsers
editing at once take turns (the last edit wins) and every browser sees the one shared scene and panel. viser is
imported here only, inside functions (``pip install 'flythrough[edit]'``).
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
from flythrough.edit.display import TRIANGLE_BUDGET, display_meshes
from flythrough.edit.drawing import Drawing, drawing, frame_pose, opencv_rotation, problem_segments, segments
from flythrough.edit.guard import serve
from flythrough.edit.panels import KeyPanel, Quiet, ShotPanel
from flythrough.edit.plot import timing_series, uplot_data
from flythrough.edit.report import check_report, refusal_text
from flythrough.edit.session import EditSession
from flythrough.edit.world import object_parts
from flythrough.errors import FlythroughError, InputError

LOOPBACK = ("127.0.0.1", "localhost", "::1")
CAMERA = "camera"
#: Longest side of "Render this frame" at draft size (the spec's own size is the other choice).
DRAFT_SIDE = 480
_PATH = (31, 95, 168)
_LOOK = (209, 73, 91)
_PROBLEM = (230, 20, 20)
_OBJECT = (40, 150, 60)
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


def draft_size(width: int, height: int, side: int = DRAFT_SIDE) -> tuple[int, int]:
    """The spec's frame size scaled so its longer side is ``side`` (never enlarged), both even."""
    scale = min(1.0, side / max(width, height))
    return max(2, round(width * scale / 2) * 2), max(2, round(height * scale / 2) * 2)


class Editor:
    """The viser scene and GUI of one session; every handler takes the lock, edits the session, redraws."""

    def __init__(self, session: EditSession, server: object, *, say: Callable[[str], None] = print) -> None:
        self.session = session
        self.server = server
        self.say = say
        self.lock = threading.RLock()
        self.quiet = Quiet()
        self.clients: set[int] = set()
        self.shown: Drawing | None = None
        self.frame = 0
        self._gizmos: list[object] = []
        self._layout: tuple | None = None
        self._bounds: np.ndarray | None = None
        self._series = None
        self._fps = 30.0
        self._rendering = threading.Lock()

    # -- building ----------------------------------------------------------------------------------------------

    def build(self) -> None:
        shot = self.session.shot()
        scene = self.server.scene
        scene.set_up_direction(tuple(float(c) for c in shot.scene.up))
        world = self.session.world
        pieces = display_meshes(world.static)
        for piece in pieces:
            if piece.points is not None:
                scene.add_point_cloud(f"/scene/{piece.name}", points=piece.points, colors=piece.colour,
                                      point_size=0.005)
            elif piece.mesh is not None:
                scene.add_mesh_trimesh(f"/scene/{piece.name}", piece.mesh)
            else:
                scene.add_mesh_simple(f"/scene/{piece.name}", piece.vertices, piece.faces, color=piece.colour)
        for name, meshes in object_parts(world).items():  # each object in its own frame, moved per frame
            scene.add_frame(f"/objects/{name}", show_axes=False)
            for number, mesh in enumerate(meshes):
                scene.add_mesh_trimesh(f"/objects/{name}/part_{number}", mesh)
        self._bounds = np.asarray(world.static.bounds, dtype=np.float64) if len(world.static.geometry) else None
        triangles = sum(p.triangles for p in pieces)
        self.say(f"scene: {len(pieces)} meshes, {triangles} triangles drawn (budget {TRIANGLE_BUDGET}), "
                 f"{len(world.moving)} moving object(s)")
        self._build_gui()
        self.redraw()
        self.server.initial_camera.position, self.server.initial_camera.look_at = overview(self.shown, shot.scene.up)
        self.server.on_client_connect(self._connected)
        self.server.on_client_disconnect(lambda client: self.clients.discard(client.client_id))
        scene.on_click()(self._clicked)

    def _connected(self, client: object) -> None:
        self.clients.add(client.client_id)
        self.say(f"client {client.client_id} connected")
        with self.lock:  # a new browser starts at the overview, unless it is to look through the rig's camera
            if self.shown is not None and self.follow.value:
                self._view_from_rig(client, self.frame)

    def _build_gui(self) -> None:
        import viser.uplot as uplot

        gui = self.server.gui
        guard = self.quiet.guard
        gui.add_markdown(f"**{self.session.path.name}**")
        self.status = gui.add_markdown("")
        self.refused = gui.add_markdown("")
        with gui.add_folder("Edit"):
            undo, redo = gui.add_button("Undo"), gui.add_button("Redo")
            save = gui.add_button("Save", color="green")
        with gui.add_folder("Timeline"):
            self.slider = gui.add_slider("frame", min=0, max=1, step=1, initial_value=0)
            self.play = gui.add_checkbox("play", initial_value=False)
            self.follow = gui.add_checkbox("view through the camera", initial_value=False)
            self.clock = gui.add_markdown("")
            self.plot = gui.add_uplot(
                (np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.full(2, np.nan)),
                (uplot.Series(label="time (s)"),
                 uplot.Series(label="speed", stroke="#1f5fa8", width=2, scale="y"),
                 uplot.Series(label="clearance", stroke="#2a9646", width=1.5, scale="y"),
                 uplot.Series(label="turn (deg/s)", stroke="#d1495b", width=1, scale="deg"),
                 uplot.Series(label="now", stroke="#faa014", width=0,
                              points={"show": True, "size": 9, "fill": "#faa014"})),
                scales={"x": {"time": False}}, aspect=1.6,
                axes=({}, {"scale": "y"}, {"scale": "deg", "side": 1, "grid": {"show": False}}),
            )  # fmt: skip
        with gui.add_folder("Keys"):
            owners = (CAMERA, *(item.name for item in self.session.shot().objects))
            self.owner = gui.add_dropdown("keys of", options=owners, initial_value=CAMERA)
            self.selected = gui.add_dropdown("selected key", options=("0",), initial_value="0")
            add_after = gui.add_button("Add key at view (after selected)")
            append = gui.add_button("Append key at view")
            delete = gui.add_button("Delete selected key")
            go = gui.add_button("View from selected key")
            self.place = gui.add_checkbox("click on the mesh sets the look-at", initial_value=False,
                                          hint="a click on a surface moves the selected key's look-at point there")
            self.keys = KeyPanel(gui, self.session, self._edit, self._selection, self.quiet)
        with gui.add_folder("Shot"):
            self.shot_panel = ShotPanel(gui, self.session, self._edit, self.quiet)
        with gui.add_folder("Render"):
            self.render_size = gui.add_dropdown("size", options=("draft", "spec"), initial_value="draft")
            render = gui.add_button("Render this frame")
            video = gui.add_button("Render a draft video")
            self.progress = gui.add_markdown("")
            self.image = gui.add_image(np.zeros((9, 16, 3), dtype=np.uint8), label="flythrough's frame",
                                       visible=False)
        with gui.add_folder("Checks"):
            self.report = gui.add_markdown("")

        self.slider.on_update(lambda event: self._at_frame(int(self.slider.value)))
        self.follow.on_update(lambda event: self._at_frame(self.frame))
        self.owner.on_update(guard(lambda event: self.redraw()))
        self.selected.on_update(guard(lambda event: self._show_panels()))
        add_after.on_click(lambda event: self._add(event.client, int(self.selected.value) + 1))
        append.on_click(lambda event: self._add(event.client, None))
        delete.on_click(lambda event: self._delete())
        go.on_click(lambda event: self._go_to_key(event.client, int(self.selected.value)))
        undo.on_click(lambda event: self._undo(self.session.undo, event.client, "undo"))
        redo.on_click(lambda event: self._undo(self.session.redo, event.client, "redo"))
        save.on_click(lambda event: self._save(event.client, overwrite=False))
        render.on_click(lambda event: self._background(event.client, self._render_frame))
        video.on_click(lambda event: self._background(event.client, self._draft_video))

    def _selection(self) -> tuple[str | None, int]:
        owner = None if self.owner.value == CAMERA else str(self.owner.value)
        return owner, int(self.selected.value)

    # -- drawing -----------------------------------------------------------------------------------------------

    def redraw(self, *, moved: bool = False) -> None:
        """Recompute the drawing from the pipeline; an invalid spec keeps the last drawing and says why.
        ``moved``: a gizmo was dragged (its gizmos stay where the hand put them)."""
        with self.lock:
            refusals = self.session.refusals()
            self.refused.content = refusal_text(refusals)
            problems = self.session.problems()
            edited = " · unsaved edits" if self.session.modified else "" if self.session.on_disk else " · not saved yet"
            if problems:
                self.status.content = f"**not a valid spec**{edited}"
                return
            production = self.session.production()
            self.shown = shown = drawing(production, rests=self.session.world.rests, bounds=self._bounds)
            self._draw_paths(shown)
            self._draw_frusta(shown)
            layout = (self.owner.value, len(shown.keys), None if shown.look_keys is None else len(shown.look_keys),
                      shown.target is not None, tuple(len(k) for k in shown.object_keys.values()))
            if layout != self._layout:
                self._rebuild_gizmos(shown)
                self._layout = layout
            elif not moved:
                self._place_gizmos(shown)
            count = len(shown.frames)
            self.slider.max = max(count - 1, 1)
            self.frame = min(self.frame, count - 1)
            owner, _ = self._selection()
            keys = shown.keys if owner is None else shown.object_keys[owner]
            options = tuple(str(i) for i in range(len(keys)))
            if tuple(self.selected.options) != options:
                chosen = self.selected.value if self.selected.value in options else options[-1]
                self.selected.options = options
                self.selected.value = chosen
            out = production.shot.output
            self._fps = float(production.fps)
            self.status.content = (f"valid · {len(shown.keys)} keys · {out.frames} frames · {out.duration:g} s "
                                   f"at {out.fps:g} fps{edited}")
            self.report.content = check_report(production.shot, production.check)
            self._series = timing_series(production)
            self._show_panels()
            self._at_frame(self.frame)

    def _show_panels(self) -> None:
        with self.lock:
            if self.shown is None:
                return
            key_times = None if self.shown.key_poses is None else self.shown.key_poses.time.tolist()
            owner, _ = self._selection()
            self.keys.show(key_times if owner is None else None)
            self.shot_panel.show()

    def _draw_paths(self, shown: Drawing) -> None:
        scene = self.server.scene
        width = 0.004 * shown.size
        scene.add_line_segments("/path/camera", segments(shown.path), _PATH, thickness=width)
        bad = problem_segments(shown)
        if len(bad):  # the checks' problem intervals, red on the path
            scene.add_line_segments("/path/problems", bad, _PROBLEM, thickness=2.5 * width)
        else:
            scene.remove_by_name("/path/problems")
        if shown.look_path is not None:
            scene.add_line_segments("/path/look_at", segments(shown.look_path), _LOOK, thickness=0.7 * width)
        else:
            scene.remove_by_name("/path/look_at")
        for name, points in shown.object_paths.items():
            scene.add_line_segments(f"/path/objects/{name}", segments(points), _OBJECT, thickness=0.8 * width)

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

    def _gizmo_points(self, shown: Drawing) -> list[tuple[str, str | None, str, int, np.ndarray]]:
        """(node name, owner, channel, index, point) of every draggable key of the selected owner."""
        owner, _ = self._selection()
        if owner is not None:
            return [(f"/keys/{owner}/position_{i}", owner, "position", i, key)
                    for i, key in enumerate(shown.object_keys[owner])]
        found = [(f"/keys/position_{i}", None, "position", i, key) for i, key in enumerate(shown.keys)]
        if shown.look_keys is not None:
            found += [(f"/keys/look_at_{i}", None, "look_at", i, key) for i, key in enumerate(shown.look_keys)]
        if shown.target is not None:
            found.append(("/keys/target", None, "target", 0, shown.target))
        return found

    def _rebuild_gizmos(self, shown: Drawing) -> None:
        for gizmo in self._gizmos:
            gizmo.remove()
        self._gizmos = []
        for name, owner, channel, index, point in self._gizmo_points(shown):
            self._gizmo(name, point, 0.06 * shown.size, owner, channel, index)

    def _place_gizmos(self, shown: Drawing) -> None:
        for gizmo, (*_, point) in zip(self._gizmos, self._gizmo_points(shown), strict=True):
            gizmo.position = tuple(float(c) for c in point)

    def _gizmo(self, name: str, point: np.ndarray, scale: float, owner: str | None, channel: str, index: int) -> None:
        scene = self.server.scene
        gizmo = scene.add_transform_controls(name, scale=scale, disable_rotations=True, position=tuple(point))
        label = "target" if channel == "target" else f"{'look ' if channel == 'look_at' else ''}{index}"
        scene.add_label(f"{name}/label", f"{owner} {label}" if owner else label, depth_test=False)

        def moved(event: object) -> None:
            position = [float(c) for c in gizmo.position]
            if channel == "target":
                self._edit(lambda: self.session.set_option("path.target", position), moved=True)
            else:
                self._edit(lambda: self.session.move_key(channel, index, position, owner=owner), moved=True)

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
            scene = self.server.scene
            scene.add_camera_frustum(
                "/now", fov=math.radians(float(frames.fov[self.frame])), aspect=self.shown.aspect,
                scale=0.07 * self.shown.size, thickness=0.004 * self.shown.size, color=_NOW,
                wxyz=tf.SO3.from_matrix(opencv_rotation(pose)).wxyz, position=frames.position[self.frame])
            for name, transform in self.shown.objects.items():  # each object where it is at this frame
                wxyz, position, scale = frame_pose(transform[self.frame])
                scene.add_frame(f"/objects/{name}", show_axes=False, wxyz=wxyz, position=position,
                                scale=tuple(float(s) for s in scale))
            self.clock.content = f"frame {self.frame} of {len(frames)} · {frames.time[self.frame]:.3f} s"
            if self._series is not None:
                self.plot.data = uplot_data(self._series, self.frame)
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
        steps = max(1, round(seconds * self._fps))
        self.slider.value = (int(self.slider.value) + steps) % len(self.shown.frames)

    # -- edits -------------------------------------------------------------------------------------------------

    def _edit(self, change: Callable[[], object], *, moved: bool = False, source: object = None) -> None:
        """Apply one edit and redraw; ``source``: the panel field it came from, not written back meanwhile (the
        browser may hold the next keystroke already)."""
        with self.lock:
            self.quiet.typing = source
            try:
                change()
            except InputError as error:
                self._notify(None, "Cannot do that", str(error), error=True)
                self._show_panels()  # the other fields show the values kept
            else:
                self.redraw(moved=moved)
            finally:
                self.quiet.typing = None

    def _undo(self, step: Callable[[], bool], client: object, word: str) -> None:
        with self.lock:
            if not step():
                self._notify(client, f"Nothing to {word}", "", error=True)
                return
            self.redraw()

    def _add(self, client: object, index: int | None) -> None:
        camera = client.camera
        owner, _ = self._selection()
        if owner is not None:  # an object's key goes where the browser looks
            point = [float(c) for c in camera.look_at]
            self._edit(lambda: self.session.add_object_key(owner, point, index))
        else:
            view = self.session.shot().path.view
            look = None if view == "target" else [float(c) for c in camera.look_at]
            self._edit(lambda: self.session.add_key([float(c) for c in camera.position], look, index))
        with self.lock:
            count = len(self.selected.options)
            self.selected.value = str(count - 1 if index is None else min(index, count - 1))
            self._show_panels()  # the new key's numbers (a server write calls no guarded callback)

    def _delete(self) -> None:
        owner, index = self._selection()
        self._edit(lambda: self.session.delete_key("position", index, owner=owner))

    def _clicked(self, event: object) -> None:
        """A click on the mesh: with "click on the mesh" on, the selected key's look-at point goes where the
        click's ray first meets a surface (the collider's ray query)."""
        if not self.place.value:
            return
        point = self.session.surface_point(event.ray_origin, event.ray_direction)
        if point is None:
            self._notify(event.client, "No surface there", "the click's ray meets no mesh", error=True)
            return
        owner, index = self._selection()
        if owner is not None:
            self._edit(lambda: self.session.move_key("position", index, point, owner=owner))
        elif self.session.shot().path.view == "target":
            self._edit(lambda: self.session.set_option("path.target", point))
        else:
            self._edit(lambda: self.session.set_value("look_at", index, point))

    def _go_to_key(self, client: object, index: int) -> None:
        with self.lock:
            poses = self.shown.key_poses if self.shown is not None else None
            if poses is None or index >= len(poses) or self._selection()[0] is not None:
                return
            frame = int(np.argmin(np.abs(self.shown.frames.time - poses.time[index])))
            self.follow.value = True
            self.slider.value = frame

    # -- rendering ---------------------------------------------------------------------------------------------

    def _background(self, client: object, job: Callable[[], str]) -> None:
        """Run a render off the event thread (one at a time), a progress line in the panel, never blocking."""
        if not self._rendering.acquire(blocking=False):
            self._notify(client, "Busy", "a render is already running", error=True)
            return

        def work() -> None:
            try:
                self.progress.content = job()
            except FlythroughError as error:
                self.progress.content = f"**not rendered:** {error}"
            finally:
                self._rendering.release()

        threading.Thread(target=work, name="flythrough-edit-render", daemon=True).start()

    def _size(self) -> tuple[int, int]:
        shot = self.session.shot()
        width, height = shot.output.width, shot.output.height
        return (width, height) if self.render_size.value == "spec" else draft_size(width, height)

    def _render_frame(self) -> str:
        with self.lock:
            size, frame = self._size(), self.frame
            self.progress.content = f"rendering frame {frame} at {size[0]}x{size[1]} ..."
        started = time.monotonic()
        image = self.session.render_frame(frame, size=size)
        self.image.image = image
        self.image.visible = True
        self.say(f"rendered frame {frame} at {size[0]}x{size[1]}")
        return f"frame {frame} at {size[0]}x{size[1]}, rendered in {time.monotonic() - started:.1f} s"

    def _draft_video(self) -> str:
        size = self._size()

        def progress(done: int, total: int) -> None:
            self.progress.content = f"draft video: {done} of {total} frames"

        path = self.session.draft_video(size=size, progress=progress)
        self.say(f"draft video {path}")
        return f"draft video written: `{path}`"

    # -- saving ------------------------------------------------------------------------------------------------

    def _save(self, client: object, *, overwrite: bool) -> None:
        with self.lock:
            try:
                written = self.session.save(overwrite=overwrite)
            except InputError as error:
                if "exists" in str(error) and not overwrite:
                    self._ask_overwrite(client)
                    return
                self._notify(client, "Not saved", str(error), error=True)
                return
            except FlythroughError as error:
                self._notify(client, "Not saved", str(error), error=True)
                return
            refusals = self.session.refusals()
            self.say(f"saved {written}" + (f" (validate and render will refuse it: {len(refusals)} problem(s))"
                                           if refusals else ""))
            if refusals:
                self._notify(client, "Saved, but validate and render will refuse it",
                             f"{written}\n" + "\n".join(refusals), error=True)
            else:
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
            target.add_notification(title, body, color="red" if error else "green", auto_close_seconds=8.0)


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
    if not session.on_disk:
        say(f"stopped; nothing was edited, nothing was saved ({session.path} was not written)")
        return 0
    say("stopped; every edit is saved")
    return 0
