"""The look's post pass on the GPU: a rendered view's colour (float; 8-bit for eye-dome alone) and depth -> the
frame's sRGB bytes.

One full-screen triangle (``shaders/post.*``) per frame does, per pixel, what the CPU did on the read-back
image at ~40 ms a 1280x720 frame: eye-dome lighting from the depth texture (:class:`Finish`'s ``eye_dome``),
the environment map behind the view along each pixel's ray, composited in linear light, exposure and the tone
curve (three.js's ACES and AgX, Khronos PBR Neutral, constant for constant), the sRGB encoding; then only
8-bit bytes are read back. A frame of K samples (motion blur, supersampling, depth of field) adds each eye-domed
view into a float32 texture by additive blending (the same float32 sums in the same order as on the CPU), and
the pass runs once on the sum's mean: the tone curve after the average, never per sample.

The rules are those of the CPU references in the tests (``tests/look_reference.py``): eye-dome per pixel from
the log2 depths of 8 neighbours ``radius`` pixels away (every 45 degrees, rounded), ``exp(-SCALE * strength *
mean excess)``, the background and the border as far away; within a level in 255 of them (float32 on both
sides; llvmpipe's log2, pow and exp differ in the last bits).

Screen-space ambient occlusion (:class:`Finish`'s ``occlusion``), for scans too large to bake: each pixel's
view-space point from the depth map, its normal from the neighbouring points (on each axis the side whose depth
differs less, so a crease or a silhouette does not bend it), then 16 fixed cosine-weighted directions of the
hemisphere about it (a golden-angle spiral, the same at every pixel: no noise, no temporal accumulation, so
nothing crawls), each marched in 6 steps to ``distance`` (scene units); a ray that passes behind the depth map
(by less than ``distance``: a far background behind a silhouette is no occluder) at t occludes 1 - t / distance,
so the factor falls smoothly toward a crease instead of in 16 steps. The view's linear light is multiplied by
``1 - strength * mean occlusion``: all its light, not only an ambient term (the usual approximation); the
background is untouched. It sees only what is on screen: an occluder off the frame or hidden occludes nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flythrough.errors import RenderError

#: Eye-dome response (mean log2 depth excess) to darkening: a pixel one in 20 deeper than three of its 8
#: neighbours (a 5 % step, log2 1.05 = 0.07) has a response of 0.026, and at strength 1 keeps exp(-1.3) = 27 %.
DOME_SCALE = 50.0
#: The tone curves by name, as the shader numbers them.
TONE_CURVES = {"none": 0, "aces": 1, "agx": 2, "neutral": 3}
_SHADERS = Path(__file__).with_name("shaders")


@dataclass(frozen=True, eq=False)
class Finish:
    """What the post pass does to a frame: ``tone_mapping`` (a :data:`TONE_CURVES` name) after ``exposure``
    stops, ``eye_dome`` (strength, radius in pixels) or None, ``environment`` behind the scene: (radiance (h + 2,
    w + 2, 3) float32 equirectangular, padded by a row above and below and a wrapped column either side, as
    :func:`flythrough.scene.environment.padded`; to_world (3, 3) the map's axes in world coordinates) or None,
    ``occlusion`` (distance in scene units, strength) of the screen-space ambient occlusion or None."""

    tone_mapping: str = "none"
    exposure: float = 0.0
    eye_dome: tuple[float, float] | None = None
    environment: tuple[np.ndarray, np.ndarray] | None = None
    occlusion: tuple[float, float] | None = None

    @property
    def reads_depth(self) -> bool:
        """Whether the pass needs the view's depth (eye-dome or screen-space occlusion)."""
        return self.eye_dome is not None or self.occlusion is not None


@dataclass(frozen=True)
class View:
    """What the pass needs of the camera that drew a view: clip planes, whether orthographic, and the world ray
    through NDC (0, 0) with its steps per unit of NDC x and of -y (rows (3, 3); see :func:`view_rays`), and its
    (4, 4) projection (view space to clip space)."""

    near: float
    far: float
    orthographic: bool
    rays: np.ndarray
    projection: np.ndarray


def view_rays(projection: np.ndarray, camera_to_world: np.ndarray) -> np.ndarray:
    """(3, 3) float32 rows: the world direction (not unit) through NDC (0, 0), and its change per unit of NDC x
    and of NDC -y (image down), of a camera with this (4, 4) projection: inverted from the near plane to the far
    one, affine in the pixel for every projection whose depth does not vary across the image (perspective,
    off-axis lens samples, orthographic)."""
    inverse = np.linalg.inv(projection)
    ndc = np.array([[0.0, 0.0, 1.0, 1.0], [1.0, 0.0, 1.0, 1.0], [0.0, 1.0, 1.0, 1.0]])
    far, near = ndc @ inverse.T, (ndc * [1, 1, -1, 1]) @ inverse.T
    ray = (far[:, :3] / far[:, 3:] - near[:, :3] / near[:, 3:]) @ np.asarray(camera_to_world)[:3, :3].T
    return np.stack([ray[0], ray[1] - ray[0], ray[0] - ray[2]]).astype(np.float32)


def dome_offsets(radius: float) -> np.ndarray:
    """(8, 2) int (dx, dy) image offsets (rows down) of a pixel's eye-dome neighbours, every 45 degrees."""
    angles = np.arange(8) * (math.pi / 4)
    return np.array([(round(float(radius * math.cos(a))), round(float(radius * math.sin(a)))) for a in angles])


class Post:
    """The pass's GL objects in the current context: programs, the view's colour and depth textures (blitted
    into from pyrender's multisampled frame buffer), the float32 sum, the 8-bit target and the environment."""

    def __init__(self, finish: Finish, *, hdr: bool) -> None:
        self.finish, self.hdr = finish, hdr
        self._programs: dict[tuple, int] = {}
        self._targets: dict[str, tuple[int, int, tuple[int, int]]] = {}  # kind -> (frame buffer, texture, size)
        self._depth: int | None = None
        self._environment: int | None = None
        self._vao: int | None = None

    # --- frame buffers -------------------------------------------------------------------------------------

    def view_buffer(self, width: int, height: int) -> int:
        """The frame buffer a rendered view is resolved into (colour and depth textures) at this size."""
        from OpenGL import GL

        return self._target("view", width, height, GL.GL_RGBA16F if self.hdr else GL.GL_RGBA8)[0]

    def _target(self, kind: str, width: int, height: int, internal: int) -> tuple[int, int, tuple[int, int]]:
        """A frame buffer with one colour texture of ``internal`` format (and, for "view", a depth texture)."""
        from OpenGL import GL

        found = self._targets.get(kind)
        if found is not None and found[2] == (width, height):
            return found
        if found is not None:
            GL.glDeleteFramebuffers(1, [found[0]])
            GL.glDeleteTextures([found[1]] + ([self._depth] if kind == "view" else []))
        fb = int(GL.glGenFramebuffers(1))
        colour = _texture(width, height, internal, GL.GL_RGBA, GL.GL_FLOAT)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, fb)
        GL.glFramebufferTexture2D(GL.GL_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0, GL.GL_TEXTURE_2D, colour, 0)
        if kind == "view":
            self._depth = _texture(width, height, GL.GL_DEPTH_COMPONENT24, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT)
            GL.glFramebufferTexture2D(GL.GL_FRAMEBUFFER, GL.GL_DEPTH_ATTACHMENT, GL.GL_TEXTURE_2D, self._depth, 0)
        if GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER) != GL.GL_FRAMEBUFFER_COMPLETE:
            raise RenderError(f"OpenGL could not allocate the look's {width}x{height} {kind} buffer "
                              "(out of memory?); render smaller")
        self._targets[kind] = (fb, colour, (width, height))
        return self._targets[kind]

    # --- the passes ----------------------------------------------------------------------------------------

    def finish_view(self, view: View, *, background: np.ndarray, alpha: bool) -> np.ndarray:
        """The resolved view (:meth:`view_buffer`) finished: (h, w, 4) uint8 sRGB, rows top to bottom."""
        _, colour, size = self._targets["view"]
        environment = self.finish.environment is not None and not alpha
        return self._run(colour, size, view, scale=1.0, background=background, alpha=alpha,
                         srgb=not self.hdr, depth=True, environment=environment)

    def add_view(self, view: View, *, first: bool) -> None:
        """Add the resolved view, eye-domed, to the float32 sum of the frame's samples (``first``: start it)."""
        from OpenGL import GL

        if not self.hdr:
            raise RenderError("the post pass sums only float (HDR) views; an 8-bit view is finished on its own")
        _, colour, size = self._targets["view"]
        fb, _, _ = self._target("sum", *size, GL.GL_RGBA32F)
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, fb)
        if first:
            GL.glClearColor(0.0, 0.0, 0.0, 0.0)
            GL.glClear(GL.GL_COLOR_BUFFER_BIT)
        GL.glEnable(GL.GL_BLEND)
        GL.glBlendEquation(GL.GL_FUNC_ADD)
        GL.glBlendFunc(GL.GL_ONE, GL.GL_ONE)
        try:
            self._draw(fb, colour, size, view, defines={"ADD": 1, **self._depth_defines(view)}, scale=1.0,
                       background=np.zeros(3))
        finally:
            GL.glDisable(GL.GL_BLEND)

    def finish_sum(self, count: int, view: View, *, background: np.ndarray, alpha: bool) -> np.ndarray:
        """The mean of the ``count`` views added (:meth:`add_view`) finished, as :meth:`finish_view`'s."""
        _, colour, size = self._targets["sum"]
        environment = self.finish.environment is not None and not alpha
        return self._run(colour, size, view, scale=float(np.float32(1.0 / count)), background=background,
                         alpha=alpha, srgb=False, depth=False, environment=environment)

    def finish_image(self, rgba: np.ndarray, *, background: np.ndarray, alpha: bool) -> np.ndarray:
        """An (h, w, 4) float32 image in linear light premultiplied (a resampled projection's) finished: tone
        curve and background only (its frames have no one depth map or view direction)."""
        from OpenGL import GL

        height, width = rgba.shape[:2]
        _, colour, size = self._target("sum", width, height, GL.GL_RGBA32F)
        GL.glBindTexture(GL.GL_TEXTURE_2D, colour)
        GL.glPixelStorei(GL.GL_UNPACK_ALIGNMENT, 1)
        GL.glTexSubImage2D(GL.GL_TEXTURE_2D, 0, 0, 0, width, height, GL.GL_RGBA, GL.GL_FLOAT,
                           np.ascontiguousarray(rgba[::-1], dtype=np.float32))
        GL.glBindTexture(GL.GL_TEXTURE_2D, 0)
        return self._run(colour, size, None, scale=1.0, background=background, alpha=alpha, srgb=False, depth=False,
                         environment=False)

    def _run(self, colour: int, size: tuple[int, int], view: View | None, *, scale: float, background: np.ndarray,
             alpha: bool, srgb: bool, depth: bool, environment: bool) -> np.ndarray:
        """Draw the finishing pass over ``colour`` into the 8-bit target and read its bytes back (``depth``: with
        the passes from the view's depth, eye-dome and occlusion, the finish has)."""
        from OpenGL import GL

        switches = {"SRGB_INPUT": srgb, "ENVIRONMENT": environment, "ALPHA": alpha}
        defines = {"TONE": TONE_CURVES[self.finish.tone_mapping], **{name: 1 for name, on in switches.items() if on},
                   **(self._depth_defines(view) if depth else {})}
        fb, _, _ = self._target("bytes", *size, GL.GL_RGBA8)
        self._draw(fb, colour, size, view, defines=defines, scale=scale, background=background)
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, fb)
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        raw = GL.glReadPixels(0, 0, size[0], size[1], GL.GL_RGBA, GL.GL_UNSIGNED_BYTE)
        return np.frombuffer(raw, dtype=np.uint8).reshape(size[1], size[0], 4)[::-1]

    def _depth_defines(self, view: View) -> dict[str, int]:
        """The shader switches of the finish's passes from a view's depth."""
        switches = {"EYE_DOME": self.finish.eye_dome is not None, "SSAO": self.finish.occlusion is not None}
        if any(switches.values()):
            switches["ORTHOGRAPHIC"] = view.orthographic
        return {name: 1 for name, on in switches.items() if on}

    def _draw(self, fb: int, colour: int, size: tuple[int, int], view: View | None, *, defines: dict, scale: float,
              background: np.ndarray) -> None:
        from OpenGL import GL

        program = self._program(defines)
        environment = self._environment_texture() if "ENVIRONMENT" in defines else 0  # made before any binding
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, fb)
        GL.glViewport(0, 0, *size)
        GL.glDisable(GL.GL_DEPTH_TEST)
        GL.glUseProgram(program)
        if self._vao is None:
            self._vao = int(GL.glGenVertexArrays(1))
        GL.glBindVertexArray(self._vao)
        uniform = lambda name: GL.glGetUniformLocation(program, name)  # noqa: E731
        _bind(0, colour)
        GL.glUniform1i(uniform("colour_map"), 0)
        GL.glUniform1f(uniform("colour_scale"), scale)
        GL.glUniform1f(uniform("exposure_scale"), float(np.float32(2.0 ** float(self.finish.exposure))))
        GL.glUniform3f(uniform("background"), *(float(v) for v in np.asarray(background, np.float32)[:3]))
        if "EYE_DOME" in defines or "SSAO" in defines:
            _bind(1, self._depth)
            GL.glUniform1i(uniform("depth_map"), 1)
        if "SSAO" in defines:
            projection = np.asarray(view.projection, dtype=np.float64)
            for name, matrix in (("projection", projection), ("unprojection", np.linalg.inv(projection))):
                GL.glUniformMatrix4fv(uniform(name), 1, GL.GL_TRUE, np.ascontiguousarray(matrix, dtype=np.float32))
            distance, strength = self.finish.occlusion
            GL.glUniform1f(uniform("ao_radius"), float(np.float32(distance)))
            GL.glUniform1f(uniform("ao_strength"), float(np.float32(strength)))
        if "EYE_DOME" in defines:
            strength, radius = self.finish.eye_dome
            GL.glUniform2f(uniform("clip_planes"), float(np.float32(view.near)), float(np.float32(view.far)))
            offsets = dome_offsets(radius) * [1, -1]  # GL rows go up
            GL.glUniform2iv(uniform("dome_offsets"), 8, offsets.astype(np.int32))
            GL.glUniform1f(uniform("dome_scale"), float(np.float32(-DOME_SCALE * strength / 8.0)))
        if "ENVIRONMENT" in defines:
            _bind(2, environment)
            GL.glUniform1i(uniform("environment_map"), 2)
            to_world = np.asarray(self.finish.environment[1], dtype=np.float32)
            GL.glUniformMatrix3fv(uniform("environment_from_world"), 1, GL.GL_TRUE, np.ascontiguousarray(to_world.T))
            for name, row in zip(("ray_centre", "ray_across", "ray_down"), view.rays, strict=True):
                GL.glUniform3f(uniform(name), *(float(v) for v in row))
        GL.glDrawArrays(GL.GL_TRIANGLES, 0, 3)
        GL.glBindVertexArray(0)
        GL.glUseProgram(0)
        for unit in (2, 1, 0):
            _bind(unit, 0)
        GL.glEnable(GL.GL_DEPTH_TEST)

    def _program(self, defines: dict) -> int:
        key = tuple(sorted(defines.items()))
        if key not in self._programs:
            head = "#version 330 core\n" + "".join(f"#define {name} {value}\n" for name, value in key)
            self._programs[key] = _compile(head + (_SHADERS / "post.vert").read_text(),
                                           head + (_SHADERS / "post.frag").read_text())
        return self._programs[key]

    def _environment_texture(self) -> int:
        """The (padded) environment map as an RGB float32 texture, bilinear (the padding: never past an edge);
        uploaded once."""
        if self._environment is None:
            from OpenGL import GL

            radiance = np.ascontiguousarray(self.finish.environment[0], dtype=np.float32)
            self._environment = _texture(radiance.shape[1], radiance.shape[0], GL.GL_RGB32F, GL.GL_RGB,
                                         GL.GL_FLOAT, data=radiance, linear=True)
        return self._environment

    def delete(self) -> None:
        """Free the pass's GL objects (its context current)."""
        from OpenGL import GL

        for program in self._programs.values():
            GL.glDeleteProgram(program)
        for fb, texture, _ in self._targets.values():
            GL.glDeleteFramebuffers(1, [fb])
            GL.glDeleteTextures([texture])
        textures = [t for t in (self._depth, self._environment) if t is not None]
        if textures:
            GL.glDeleteTextures(textures)
        if self._vao is not None:
            GL.glDeleteVertexArrays(1, [self._vao])
        self._programs, self._targets, self._depth, self._environment, self._vao = {}, {}, None, None, None


def _texture(width: int, height: int, internal: int, layout: int, kind: int, *, data: np.ndarray | None = None,
             linear: bool = False) -> int:
    from OpenGL import GL

    texture = int(GL.glGenTextures(1))
    GL.glBindTexture(GL.GL_TEXTURE_2D, texture)
    GL.glPixelStorei(GL.GL_UNPACK_ALIGNMENT, 1)
    GL.glTexImage2D(GL.GL_TEXTURE_2D, 0, internal, width, height, 0, layout, kind, data)
    filtering = GL.GL_LINEAR if linear else GL.GL_NEAREST
    GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER, filtering)
    GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MAG_FILTER, filtering)
    for axis in (GL.GL_TEXTURE_WRAP_S, GL.GL_TEXTURE_WRAP_T):
        GL.glTexParameteri(GL.GL_TEXTURE_2D, axis, GL.GL_CLAMP_TO_EDGE)
    GL.glBindTexture(GL.GL_TEXTURE_2D, 0)
    return texture


def _bind(unit: int, texture: int) -> None:
    from OpenGL import GL

    GL.glActiveTexture(GL.GL_TEXTURE0 + unit)
    GL.glBindTexture(GL.GL_TEXTURE_2D, texture)
    GL.glActiveTexture(GL.GL_TEXTURE0)


def _compile(vertex: str, fragment: str) -> int:
    """A linked GL program of these two shader texts; RenderError with the driver's log when they fail."""
    from OpenGL import GL

    program = GL.glCreateProgram()
    for kind, text in ((GL.GL_VERTEX_SHADER, vertex), (GL.GL_FRAGMENT_SHADER, fragment)):
        shader = GL.glCreateShader(kind)
        GL.glShaderSource(shader, text)
        GL.glCompileShader(shader)
        if not GL.glGetShaderiv(shader, GL.GL_COMPILE_STATUS):
            raise RenderError(f"the look's post shader did not compile: {GL.glGetShaderInfoLog(shader).decode()}")
        GL.glAttachShader(program, shader)
        GL.glDeleteShader(shader)
    GL.glLinkProgram(program)
    if not GL.glGetProgramiv(program, GL.GL_LINK_STATUS):
        raise RenderError(f"the look's post shader did not link: {GL.glGetProgramInfoLog(program).decode()}")
    return int(program)
