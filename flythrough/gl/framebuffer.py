"""How large a frame this OpenGL can take: the GL's own limits and, rendering in software, the memory free.

Checked once before a render starts (:func:`check_frame_buffer`), so a frame too large for the driver is a
one-line error saying what fits instead of an OpenGL failure on the first frame.
"""

from __future__ import annotations

import functools

import numpy as np

from flythrough.errors import InputError
from flythrough.gl.offscreen import Offscreen
from flythrough.gl.platform import select_platform


@functools.cache
def framebuffer_limit(platform: str | None = None) -> tuple[int, int, bool]:
    """(width, height, software): the largest frame buffer this OpenGL takes, from ``GL_MAX_RENDERBUFFER_SIZE``
    and ``GL_MAX_VIEWPORT_DIMS``, and whether it renders in system memory (llvmpipe, softpipe); queried once
    per process on a 1x1 context."""
    from OpenGL import GL

    with Offscreen(1, 1, msaa=0, platform=platform):
        renderbuffer = int(GL.glGetIntegerv(GL.GL_MAX_RENDERBUFFER_SIZE))
        viewport = [int(v) for v in np.ravel(GL.glGetIntegerv(GL.GL_MAX_VIEWPORT_DIMS))]
        name = (GL.glGetString(GL.GL_RENDERER) or b"").decode(errors="replace").lower()
    return min(renderbuffer, viewport[0]), min(renderbuffer, viewport[1]), "pipe" in name or "soft" in name


def _available_memory() -> int | None:
    """Bytes of memory the kernel could give this process now (Linux ``MemAvailable``), None elsewhere."""
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_frame_buffer(width: int, height: int, *, msaa: int = 4, platform: str | None = None) -> None:
    """InputError, saying what fits, when frames of ``width`` x ``height`` exceed the GL limit (or, rendering in
    software, the memory available: colour and depth at every sample, and the read-back). The buffer is the
    frame's size at any ``--ssaa``: supersampling averages jittered frames in the accumulator."""
    limit_w, limit_h, software = framebuffer_limit(platform)
    if width > limit_w or height > limit_h:
        scale = min(limit_w / width, limit_h / height)
        raise InputError(f"frames of {width}x{height} need a frame buffer that large, but this OpenGL "
                         f"({select_platform(platform)}) takes at most {limit_w}x{limit_h} (GL_MAX_RENDERBUFFER_SIZE, "
                         f"GL_MAX_VIEWPORT_DIMS): use --size {max(1, int(width * scale))}x"
                         f"{max(1, int(height * scale))} or smaller")
    pixels = width * height
    needed = pixels * 8 * (1 + max(msaa, 1)) + pixels * 16
    available = _available_memory() if software else None
    if available is not None and needed > available:
        raise InputError(f"frames of {width}x{height} (msaa {msaa}) need about {needed / 2**30:.1f} GiB for the "
                         f"frame buffers, but only {available / 2**30:.1f} GiB of memory is available: render "
                         "smaller")
