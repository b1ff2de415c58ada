"""The one offscreen renderer: pyrender's, wrapped once (the scenes and cameras it draws: :mod:`.scenes`).

:class:`Offscreen` wraps pyrender's renderer once: a context manager with an explicit platform
(:mod:`flythrough.gl.platform`), one frame type (:class:`Frame`), multisampling that can be switched off (for
pixel-exact golden images) and a depth read-back only when asked for (pyrender always reads depth, which costs
~10 ms a frame at 1280x720).

Point clouds (:func:`flythrough.gl.scenes.point_mesh`) are drawn by flythrough's own shader
(``shaders/points.*``): pyrender would light them like surfaces (a point coloured (230, 30, 30) came out
(177, 70, 70)) as square sprites of one size. Here each point is a disc of its file's colour, unlit, sized in
pixels or in scene units, depth-tested.

The look (:mod:`flythrough.gl.post`): :meth:`Offscreen.render_finished` resolves a view into textures and
finishes it on the GPU (eye-dome, the environment behind, exposure, tone curve, sRGB), reading back only bytes;
:meth:`Offscreen.add_sample` sums a frame's samples on the GPU for :meth:`Offscreen.finish_samples`.

Cameras: a projection matrix of its own (``camera.projection``: an off-axis lens sample, an orthographic frame,
a cube face), whose depth is read back linear either way; :meth:`Offscreen.stereo` draws meshes as one eye of
an omni-directional stereo pair sees them (``shaders/mesh_ods.vert``; point clouds are drawn from the centre).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType, TracebackType

import numpy as np

from flythrough.errors import RenderError
from flythrough.gl.look import directional_shadow_view, look_program_cache
from flythrough.gl.platform import load_pyrender, missing_message, select_platform
from flythrough.gl.post import Finish, Post, View, view_rays
from flythrough.gl.specular import SpecularLight, SpecularTextures

_SHADERS = Path(__file__).with_name("shaders")
# Vertex layout of a point primitive: positions (0) and colours only, then pyrender's instance matrices.
_POINT_DEFINES = {"COLOR_0_LOC": 1, "INST_M_LOC": 2}


@dataclass(frozen=True)
class Frame:
    """One rendered image.

    color : (h, w, 3) or (h, w, 4) uint8, rows top to bottom, RGB(A); from an ``hdr`` context (h, w, 4) float32
    linear light premultiplied by coverage (alpha), over nothing (the background is the caller's to composite)
    depth : (h, w) float32 distance along the view axis in scene units, 0 where nothing was hit; or None
    """

    color: np.ndarray
    depth: np.ndarray | None


@dataclass(frozen=True)
class Shadows:
    """Soft shadows of the scene's lights (those not marked ``casts_shadow = False``): directional lights
    see the sphere (``centre``, ``radius``) through one fixed box; ``spread`` is
    :func:`flythrough.gl.look.penumbra_spread` of the lights' apparent size."""

    centre: tuple[float, float, float]
    radius: float
    spread: float


def _renderer_class(pyrender: ModuleType) -> type:
    """pyrender's Renderer with a chosen MSAA sample count and read-back of only the buffers asked for."""
    from OpenGL import GL

    flags = pyrender.RenderFlags
    not_shaded = flags.DEPTH_ONLY | flags.SEG | flags.FLAT
    flags_shadows = flags.SHADOWS_DIRECTIONAL | flags.SHADOWS_SPOT
    material = pyrender.constants.ProgramFlags.USE_MATERIAL
    stereo_shader = str(_SHADERS / "mesh_ods.vert")

    class _StereoPrograms:
        """pyrender's program cache, with the stereo vertex shader in place of ``mesh.vert``."""

        def __init__(self, cache: object, made: set) -> None:
            self._cache, self._made = cache, made

        def get_program(self, vertex_shader: str, fragment_shader: str, geometry_shader: str | None = None,
                        defines: dict | None = None) -> object:
            stereo = vertex_shader == "mesh.vert"
            program = self._cache.get_program(stereo_shader if stereo else vertex_shader, fragment_shader,
                                              geometry_shader=geometry_shader, defines=defines)
            if stereo:
                self._made.add(program)
            return program

    class _Renderer(pyrender.Renderer):
        samples = 4
        read_depth = False
        _points = None  # flythrough's shader cache, made on first use
        _scene = None  # the scene being rendered (its camera pose), for the point shader's float64 MV
        hdr = False  # float colour buffers and linear, unclamped shading (the [look]'s tone mapping)
        shadows: Shadows | None = None
        irradiance: np.ndarray | None = None  # (3, 4, 4) the environment's diffuse light (flythrough.gl.look)
        specular: SpecularLight | None = None  # its reflections (flythrough.gl.specular)
        _specular_textures: SpecularTextures | None = None  # made on first use
        _look = None  # the look's shader cache (flythrough.gl.look), made on first use
        _casters = 0  # how many of the scene's directional lights (the first ones) cast shadows
        stereo_eye = None  # (centre (3,), up (3,), signed radius): meshes as that ODS eye sees them
        finish: Finish | None = None  # the look's post pass (flythrough.gl.post), None: the colour read back
        post_mode = None  # "view": the next render finished to bytes, "add": added to the frame's sum
        post_first = False  # the view added starts the sum
        post_background = np.zeros(3, dtype=np.float32)  # linear light behind partly covered pixels
        post_alpha = False  # the finished bytes keep the coverage as alpha
        _post = None  # the pass's GL objects, made on first use
        _stereo_programs: set = frozenset()

        def __init__(self, width: int, height: int) -> None:
            super().__init__(width, height)
            self._shadow_maps: dict = {}  # light node: what its map was drawn of (see _shadow_mapping_pass)

        def render(self, scene: object, flags: int, seg_node_map: dict | None = None) -> object:
            self._scene = scene
            casts = [getattr(node.light, "casts_shadow", True) for node in scene.directional_light_nodes]
            self._casters = casts.index(False) if False in casts else len(casts)  # the leading ones cast
            try:
                return super().render(scene, flags, seg_node_map)
            finally:
                self._scene = None

        def _get_primitive_program(self, primitive: object, flags: int, program_flags: int) -> object:
            if getattr(primitive, "point_style", None) is None or flags & not_shaded or not program_flags & material:
                look = self.hdr or self.shadows is not None or self.irradiance is not None
                stereo = self.stereo_eye is not None
                if flags & not_shaded or not (look or stereo):
                    return super()._get_primitive_program(primitive, flags, program_flags)
                own = cache = self._program_cache
                if look:
                    if self._look is None:
                        self._look = look_program_cache(pyrender, linear=self.hdr,
                                                        environment=self.irradiance is not None,
                                                        specular=self.specular is not None)
                    cache = self._look
                if stereo:
                    if not self._stereo_programs:
                        self._stereo_programs = set()
                    cache = _StereoPrograms(cache, self._stereo_programs)
                self._program_cache = cache
                try:
                    return super()._get_primitive_program(primitive, flags, program_flags)
                finally:
                    self._program_cache = own
            if self._points is None:
                self._points = pyrender.shader_program.ShaderProgramCache(shader_dir=str(_SHADERS))
            defines = {**_POINT_DEFINES, "LINEAR_OUTPUT": 1} if self.hdr else _POINT_DEFINES
            program = self._points.get_program("points.vert", "points.frag", defines=defines)
            if not program._in_context():
                program._add_to_context()
            return program

        def _bind_and_draw_primitive(self, primitive: object, pose: np.ndarray, program: object, flags: int) -> None:
            if self.stereo_eye is not None and program in self._stereo_programs:
                centre, up, radius = self.stereo_eye
                program.set_uniform("ods_centre", np.asarray(centre, dtype=np.float64))
                program.set_uniform("ods_up", np.asarray(up, dtype=np.float64))
                program.set_uniform("ods_radius", float(radius))
            style = getattr(primitive, "point_style", None)
            if style is not None and not flags & not_shaded:
                camera = self._scene.get_pose(self._scene.main_camera_node)
                program.set_uniform("MV", np.linalg.inv(camera) @ pose)  # float64 before the float32 upload
                program.set_uniform("point_pixels", float(style.pixels))
                program.set_uniform("point_world", float(style.world or 0.0))
                program.set_uniform("viewport_height", float(self.viewport_height))
            elif not flags & not_shaded and program.fragment_shader.endswith("mesh.frag"):
                if self.shadows is not None and flags & flags_shadows:
                    program.set_uniform("look_spread", float(self.shadows.spread))
                    program.set_uniform("look_casters", self._casters)
                if self.irradiance is not None:
                    for channel, matrix in zip("rgb", self.irradiance, strict=True):
                        program.set_uniform(f"look_irradiance_{channel}", matrix)
                if self.specular is not None:
                    if self._specular_textures is None:
                        self._specular_textures = SpecularTextures(self.specular)
                    units = (self._get_next_active_texture(), self._get_next_active_texture())
                    self._specular_textures.bind(program, units)
            super()._bind_and_draw_primitive(primitive, pose, program, flags)

        def _shadow_mapping_pass(self, scene: object, light_node: object, flags: int) -> None:
            if not getattr(light_node.light, "casts_shadow", True):  # the others' maps are never sampled
                return
            # pyrender draws every map again for every render; it depends only on the light's box and where the
            # meshes are, so it is drawn again only when one of them moved (an animated object, another scene)
            view, projection = self._get_light_cam_matrices(scene, light_node, flags)
            drawn = (scene, light_node.light.shadow_texture, view.tobytes(), projection.tobytes(),
                     *((node.mesh, node.mesh.is_visible, scene.get_pose(node).tobytes())
                       for node in scene.mesh_nodes))
            if self._shadow_maps.get(light_node) != drawn:
                super()._shadow_mapping_pass(scene, light_node, flags)
                self._shadow_maps[light_node] = drawn

        def _get_light_cam_matrices(self, scene: object, light_node: object, flags: int) -> tuple:
            if self.shadows is None or not isinstance(light_node.light, pyrender.DirectionalLight):
                return super()._get_light_cam_matrices(scene, light_node, flags)
            return directional_shadow_view(scene.get_pose(light_node), np.asarray(self.shadows.centre),
                                           self.shadows.radius)

        def delete(self) -> None:
            for cache in (self._points, self._look):
                if cache is not None:
                    cache.clear()
            if self._post is not None:
                self._post.delete()
            if self._specular_textures is not None:
                self._specular_textures.delete()
            super().delete()

        def _configure_main_framebuffer(self) -> None:
            dims = (self.viewport_width, self.viewport_height)
            if self._main_fb is not None and self._main_fb_dims != dims:
                self._delete_main_framebuffer()
            if self._main_fb is not None:
                return
            self._main_cb, self._main_db = GL.glGenRenderbuffers(2)
            self._main_cb_ms, self._main_db_ms = GL.glGenRenderbuffers(2)
            self._main_fb, self._main_fb_ms = GL.glGenFramebuffers(2)
            for fb, color, depth, samples in (
                (self._main_fb, self._main_cb, self._main_db, 0),
                (self._main_fb_ms, self._main_cb_ms, self._main_db_ms, self.samples),
            ):
                # HDR in half floats: 11 bits of mantissa are far finer than a level in 255, and llvmpipe moves
                # half the bytes (float32 buffers cost the frame 1.5x, these 1.0x)
                colour_kind = GL.GL_RGBA16F if self.hdr else GL.GL_RGBA
                for buffer, kind in ((color, colour_kind), (depth, GL.GL_DEPTH_COMPONENT24)):
                    GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, buffer)
                    GL.glRenderbufferStorageMultisample(GL.GL_RENDERBUFFER, samples, kind, *dims)
                GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, fb)
                GL.glFramebufferRenderbuffer(
                    GL.GL_DRAW_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0, GL.GL_RENDERBUFFER, color
                )
                GL.glFramebufferRenderbuffer(
                    GL.GL_DRAW_FRAMEBUFFER, GL.GL_DEPTH_ATTACHMENT, GL.GL_RENDERBUFFER, depth
                )
                if GL.glCheckFramebufferStatus(GL.GL_DRAW_FRAMEBUFFER) != GL.GL_FRAMEBUFFER_COMPLETE:
                    raise RenderError(f"OpenGL could not allocate a {dims[0]}x{dims[1]} frame buffer with "
                                      f"{samples} samples (out of memory?); render smaller, or with less "
                                      f"--ssaa or msaa")
            self._main_fb_dims = dims

        def post(self) -> Post:
            """The post pass of this renderer's context (made on first use)."""
            if self._post is None:
                self._post = Post(self.finish or Finish(), hdr=self.hdr)
            return self._post

        def view(self, scene: object) -> View:
            """The post pass's view of the scene's main camera."""
            node = scene.main_camera_node
            camera = node.camera
            projection = camera.get_projection_matrix(self.viewport_width, self.viewport_height)
            return View(near=float(camera.znear), far=float(camera.zfar), orthographic=_orthographic(camera),
                        rays=view_rays(projection, scene.get_pose(node)), projection=projection)

        def _read_main_framebuffer(self, scene: object, flags: int) -> tuple[np.ndarray | None, np.ndarray | None]:
            width, height = self._main_fb_dims
            mode = self.post_mode
            shades = mode is not None and self.finish is not None and self.finish.reads_depth
            bits = GL.GL_COLOR_BUFFER_BIT | (GL.GL_DEPTH_BUFFER_BIT if self.read_depth or shades else 0)
            target = self._main_fb if mode is None else self.post().view_buffer(width, height)
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._main_fb_ms)
            GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, target)
            GL.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, bits, GL.GL_NEAREST)
            color = None
            if mode == "view":
                color = self.post().finish_view(self.view(scene), background=self.post_background,
                                                alpha=self.post_alpha)
            elif mode == "add":
                self.post().add_view(self.view(scene), first=self.post_first)
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, target)
            GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
            if mode is None:
                kind = np.float32 if self.hdr else np.uint8
                raw = GL.glReadPixels(0, 0, width, height, GL.GL_RGBA,
                                      GL.GL_FLOAT if self.hdr else GL.GL_UNSIGNED_BYTE)
                color = np.frombuffer(raw, dtype=kind).reshape(height, width, 4)[::-1]
            if not self.read_depth:
                return color, None
            raw = GL.glReadPixels(0, 0, width, height, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT)
            z = np.frombuffer(raw, dtype=np.float32).reshape(height, width)[::-1]
            camera = scene.main_camera_node.camera
            near, far = np.float32(camera.znear), np.float32(camera.zfar)
            if _orthographic(camera):  # window depth is linear in the distance
                return color, np.where(z < 1.0, near + z * (far - near), np.float32(0.0)).astype(np.float32)
            ndc = np.float32(2.0) * z - np.float32(1.0)
            with np.errstate(divide="ignore", invalid="ignore"):
                linear = (2.0 * near * far) / (far + near - ndc * (far - near))
            return color, np.where(z < 1.0, linear, np.float32(0.0)).astype(np.float32)

    return _Renderer


def _orthographic(camera: object) -> bool:
    """Whether a pyrender camera projects orthographically (its own class, or a projection matrix given)."""
    projection = getattr(camera, "projection", None)
    if projection is not None:
        return bool(projection[3, 3] == 1.0)
    return type(camera).__name__ == "OrthographicCamera"


class Offscreen:
    """An offscreen OpenGL context and renderer of a fixed size, reused for every frame of a process.

    width, height : int, pixels
    msaa : int, multisample count (0 or 1: off, for pixel-exact output; 4 is pyrender's default)
    platform : "egl", "osmesa" or None (see :func:`select_platform`)
    hdr : float colour buffers, linear unclamped light (see :class:`Frame`), for the look's tone mapping
    shadows : the lights' soft shadows (:class:`Shadows`), None: no shadows
    irradiance : (3, 4, 4) an environment's diffuse light, one quadratic form of the world normal per colour
    (:mod:`flythrough.gl.look`), None: none
    specular : an environment's reflections (:mod:`flythrough.gl.specular`; with ``irradiance``), None: none
    finish : the look's post pass (:mod:`flythrough.gl.post`: eye-dome, environment behind, tone curve, sRGB) for
    :meth:`render_finished`, :meth:`add_sample` and the ``finish_*`` methods; None: only :meth:`render`

    Use as a context manager; :meth:`render` returns a :class:`Frame` of the colour as drawn.
    """

    def __init__(self, width: int, height: int, *, msaa: int = 4, platform: str | None = None, hdr: bool = False,
                 shadows: Shadows | None = None, irradiance: np.ndarray | None = None,
                 specular: SpecularLight | None = None, finish: Finish | None = None) -> None:
        if width < 1 or height < 1:
            raise RenderError(f"image size {width}x{height} must be at least 1x1 pixels")
        if msaa not in (0, 1, 2, 4, 8):
            raise RenderError(f"msaa={msaa!r} is not supported; expected 0, 1, 2, 4 or 8 samples")
        self.width, self.height, self.msaa = int(width), int(height), int(msaa)
        self.hdr, self.shadows, self.finish = bool(hdr), shadows, finish
        self.irradiance = None if irradiance is None else np.asarray(irradiance, dtype=np.float64).reshape(3, 4, 4)
        self.specular = specular
        self.platform_name = select_platform(platform)
        self._pyrender = load_pyrender(self.platform_name)
        self._platform = None
        self._renderer = None

    def __enter__(self) -> Offscreen:
        self._platform = self._make_platform()
        try:
            self._platform.init_context()
            self._platform.make_current()
        except Exception as error:  # pyrender raises bare exceptions of several types here
            raise RenderError(missing_message(f"{self.platform_name} context failed: {error}")) from error
        self._renderer = _renderer_class(self._pyrender)(self.width, self.height)
        self._renderer.samples = 0 if self.msaa == 1 else self.msaa
        self._renderer.hdr, self._renderer.shadows = self.hdr, self.shadows
        self._renderer.irradiance, self._renderer.specular = self.irradiance, self.specular
        self._renderer.finish = self.finish
        return self

    def _make_platform(self) -> object:
        if self.platform_name == "egl":
            from pyrender.platforms import egl

            device = egl.get_device_by_index(int(os.environ.get("EGL_DEVICE_ID", "0")))
            return egl.EGLPlatform(self.width, self.height, device=device)
        from pyrender.platforms.osmesa import OSMesaPlatform

        return OSMesaPlatform(self.width, self.height)

    def __exit__(
        self, kind: type[BaseException] | None, value: BaseException | None, trace: TracebackType | None
    ) -> None:
        if self._platform is None:
            return
        self._platform.make_current()
        self._renderer.delete()
        if self.platform_name == "egl":
            # pyrender's delete_context also calls eglTerminate, which kills every other context of the process
            from OpenGL import EGL

            display = self._platform._egl_display
            EGL.eglMakeCurrent(display, EGL.EGL_NO_SURFACE, EGL.EGL_NO_SURFACE, EGL.EGL_NO_CONTEXT)
            EGL.eglDestroyContext(display, self._platform._egl_context)
            self._platform._egl_context = self._platform._egl_display = None
        else:
            self._platform.delete_context()
        self._renderer = self._platform = None

    def resize(self, width: int, height: int) -> None:
        """Render frames of ``width`` x ``height`` from now on (a resampled projection's views)."""
        if self._renderer is None:
            raise RenderError("Offscreen.resize called outside its `with` block")
        if (width, height) != (self.width, self.height):
            self.width, self.height = int(width), int(height)
            self._renderer.viewport_width, self._renderer.viewport_height = self.width, self.height

    def stereo(self, eye: tuple[np.ndarray, np.ndarray, float] | None) -> None:
        """Draw meshes as one eye of an omni-directional stereo pair sees them from now on: (centre (3,), up
        (3,), signed radius: half the eye distance, > 0 the right eye), world coordinates; None: the camera's own."""
        if self._renderer is None:
            raise RenderError("Offscreen.stereo called outside its `with` block")
        self._renderer.stereo_eye = eye

    def render(self, scene: object, *, alpha: bool = False, depth: bool = False, flags: int = 0) -> Frame:
        """Render a pyrender scene (with its main camera set) into a :class:`Frame`.

        alpha : keep the alpha channel (the background is transparent when its alpha is 0)
        depth : also read back the linear depth
        flags : extra pyrender ``RenderFlags`` (e.g. shadows, flat shading)
        """
        color, depth_image = self._draw(scene, depth=depth, flags=flags, mode=None)
        return Frame(color=color if alpha or self.hdr else color[..., :3], depth=depth_image)

    def render_finished(self, scene: object, *, background: np.ndarray, alpha: bool = False, depth: bool = False,
                        flags: int = 0) -> Frame:
        """Render one view and finish it by the post pass on the GPU: a :class:`Frame` of sRGB bytes, over
        ``background`` (3,) linear light (or its coverage as alpha), as :meth:`render`'s otherwise."""
        self._post_settings(background, alpha)
        color, depth_image = self._draw(scene, depth=depth, flags=flags, mode="view")
        return Frame(color=color if alpha else color[..., :3], depth=depth_image)

    def add_sample(self, scene: object, *, first: bool, flags: int = 0) -> None:
        """Render one sample view of a frame and add it (eye-domed) to the frame's sum on the GPU; ``first``
        starts a new sum. :meth:`finish_samples` finishes their mean."""
        self._require("add_sample")
        self._renderer.post_first = first
        self._draw(scene, depth=False, flags=flags, mode="add")

    def finish_samples(self, count: int, scene: object, *, background: np.ndarray, alpha: bool) -> np.ndarray:
        """(h, w, 3|4) uint8: the mean of the ``count`` samples added, finished as :meth:`render_finished`'s; the
        environment behind it as the scene's main camera sees it now."""
        self._require("finish_samples")
        renderer = self._renderer
        color = renderer.post().finish_sum(count, renderer.view(scene), background=background, alpha=alpha)
        return color if alpha else color[..., :3]

    def finish_image(self, rgba: np.ndarray, *, background: np.ndarray, alpha: bool) -> np.ndarray:
        """(h, w, 3|4) uint8 of an (h, w, 4) float32 image in linear light premultiplied by coverage: exposure and
        tone curve over ``background`` (a resampled projection's frame: no eye-dome, no environment behind)."""
        self._require("finish_image")
        color = self._renderer.post().finish_image(rgba, background=background, alpha=alpha)
        return color if alpha else color[..., :3]

    def _post_settings(self, background: np.ndarray, alpha: bool) -> None:
        self._require("render_finished")
        self._renderer.post_background = np.asarray(background, dtype=np.float32)[:3]
        self._renderer.post_alpha = alpha

    def _require(self, name: str) -> None:
        if self._renderer is None:
            raise RenderError(f"Offscreen.{name} called outside its `with` block")

    def _draw(self, scene: object, *, depth: bool, flags: int, mode: str | None) -> tuple:
        """(colour, depth) of one view drawn by pyrender, read back (``mode`` None) or through the post pass."""
        from OpenGL.error import GLError

        self._require("render")
        pyrender = self._pyrender
        self._renderer.read_depth, self._renderer.post_mode = depth, mode
        bits = flags | pyrender.RenderFlags.OFFSCREEN | pyrender.RenderFlags.RGBA
        shaded = not flags & (pyrender.RenderFlags.FLAT | pyrender.RenderFlags.SEG)
        if self.shadows is not None and shaded:
            bits |= pyrender.RenderFlags.SHADOWS_DIRECTIONAL | pyrender.RenderFlags.SHADOWS_SPOT
        background = scene.bg_color
        if self.hdr:
            scene.bg_color = np.zeros(4)  # coverage 0: the background is composited in linear light
        try:
            return self._renderer.render(scene, bits)
        except GLError as error:
            operation = getattr(error.baseOperation, "__name__", "a GL call")
            raise RenderError(f"OpenGL failed rendering a {self.width}x{self.height} frame: "
                              f"{error.description!r} in {operation} (out of memory?)") from None
        finally:
            scene.bg_color = background
            self._renderer.post_mode = None
