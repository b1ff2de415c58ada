"""The scene itself behind the path in the preview's top, front and side views: orthographic renders.

Each view is rendered headless (pyrender's orthographic camera, the shot's own lights) looking along the view's
depth axis, and placed on the plot with ``imshow(extent=...)`` in data coordinates, so a scene point lands
exactly on its plot coordinates whatever the axes' limits, inversion or aspect do later.
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes

from flythrough.errors import RenderError
from flythrough.spec import Shot

#: Pixels along each side of a view's render.
PIXELS = 720
#: The render covers this many times the plotted region's larger side (equal aspect may widen the axes).
COVER = 1.6
#: How opaque the scene is drawn under the path.
OPACITY = 0.8

View = tuple[tuple[int, int], tuple[int, int]]


def shot_scene(shot: Shot) -> object:
    """The shot's scene loaded for rendering, with its background, ambient light, lights and up."""
    from flythrough.scene.scene import load_scene

    scene = shot.scene
    return load_scene(scene.mesh, scene.builtin, background=scene.background, ambient=scene.ambient,
                      lights=scene.lights, up=scene.up,
                      crease_angle=scene.crease)


def view_camera(view: View, centre: np.ndarray, distance: float) -> np.ndarray:
    """The (4, 4) camera-to-world pose looking at ``centre`` as the plot shows the view: the screen's right is
    the horizontal axis times its sign, the screen's up the vertical axis times its sign."""
    (h, h_sign), (v, v_sign) = view
    right, up = np.eye(3)[h] * h_sign, np.eye(3)[v] * v_sign
    back = np.cross(right, up)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([right, up, back])
    pose[:3, 3] = np.asarray(centre, dtype=np.float64) + distance * back
    return pose


class SceneBackdrop:
    """Renders a shot's scene for the orthographic views; one GL context for all of them.

    Use as a context manager; :meth:`draw` puts the render under an axes' current limits. A machine without
    OpenGL gets no backdrop: ``failure`` then says why and :meth:`draw` does nothing.
    """

    def __init__(self, shot: Shot, *, pixels: int = PIXELS, platform: str | None = None) -> None:
        self.shot = shot
        self.pixels = int(pixels)
        self.platform = platform
        self.failure: str | None = None
        self.images: dict[str, np.ndarray] = {}
        self._scene = None
        self._gl = None

    def __enter__(self) -> SceneBackdrop:
        from flythrough.gl.offscreen import Offscreen

        try:
            self._scene = shot_scene(self.shot)
            self._gl = Offscreen(self.pixels, self.pixels, msaa=4, platform=self.platform).__enter__()
        except RenderError as error:
            self.failure = str(error).splitlines()[0]
            self._gl = None
        return self

    def __exit__(self, *exc_info: object) -> None:
        if self._gl is not None:
            self._gl.__exit__(None, None, None)
            self._gl = None

    def render(self, view: View, region: tuple[tuple[float, float], tuple[float, float]]) -> np.ndarray:
        """RGBA (pixels, pixels, 4) uint8 of a square region ((x0, x1), (y0, y1)) of the view's plot plane, rows
        and columns in data order (row 0 at y1, column 0 at x0), the background transparent."""
        (h, h_sign), (v, v_sign) = view
        (x0, x1), (y0, y1) = region
        bounds = self._scene.bounds
        depth_axis = 3 - h - v
        centre = np.empty(3)
        centre[h], centre[v], centre[depth_axis] = (x0 + x1) / 2, (y0 + y1) / 2, bounds.mean(axis=0)[depth_axis]
        radius = max(0.5 * float(np.linalg.norm(bounds[1] - bounds[0])), 1e-9)
        self._scene.set_orthographic(view_camera(view, centre, 2.0 * radius), xmag=(x1 - x0) / 2,
                                     ymag=(y1 - y0) / 2, near=0.5 * radius, far=3.5 * radius)
        self._scene.pyrender.bg_color = np.append(np.asarray(self._scene.pyrender.bg_color)[:3], 0.0)
        image = self._gl.render(self._scene.pyrender, alpha=True).color
        if h_sign < 0:
            image = image[:, ::-1]
        if v_sign < 0:
            image = image[::-1]
        return np.ascontiguousarray(image)

    def draw(self, ax: Axes, view: View, name: str) -> None:
        """Put the scene under what the axes show now, leaving their limits alone."""
        if self._gl is None:
            return
        (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
        side = COVER * max(x1 - x0, y1 - y0)
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        region = ((cx - side / 2, cx + side / 2), (cy - side / 2, cy + side / 2))
        image = self.render(view, region)
        self.images[name] = image
        faded = image.copy()
        faded[..., 3] = (faded[..., 3] * OPACITY).astype(np.uint8)
        # The image must not widen what the axes show: no autoscale to it, and the data limits as they were.
        limits, autoscale = ax.dataLim.frozen(), (ax.get_autoscalex_on(), ax.get_autoscaley_on())
        ax.set_autoscale_on(False)
        ax.imshow(faded, extent=(*region[0], *region[1]), origin="upper", zorder=0.5, interpolation="bilinear",
                  gid="scene")
        ax.dataLim.set(limits)
        ax.set_autoscalex_on(autoscale[0])
        ax.set_autoscaley_on(autoscale[1])
