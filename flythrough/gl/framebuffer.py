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


def check_frame_buffer(
    width: int, height: int, *, ssaa: int = 1, msaa: int = 4, platform: str | None = None
) -> None:
    """InputError, saying what fits, when frames of ``width`` x ``height`` at ``ssaa`` exceed the GL limit
    (or, rendering in software, the memory available: colour and depth at every sample, and the read-back)."""
    limit_w, limit_h, software = framebuffer_limit(platform)
    if width * ssaa > limit_w or height * ssaa > limit_h:
        fits = min(limit_w // width, limit_h // height)
        if fits >= 1:
            hint = f"use --ssaa {fits}" + (" or less" if fits > 1 else "")
        else:
            scale = min(limit_w / width, limit_h / height)
            hint = f"use --size {max(1, int(width * scale))}x{max(1, int(height * scale))} or smaller"
        raise InputError(f"frames of {width}x{height} with --ssaa {ssaa} need a {width * ssaa}x{height * ssaa} "
                         f"frame buffer, but this OpenGL ({select_platform(platform)}) takes at most "
                         f"{limit_w}x{limit_h} (GL_MAX_RENDERBUFFER_SIZE, GL_MAX_VIEWPORT_DIMS): {hint}")
    pixels = width * ssaa * height * ssaa
    needed = pixels * 8 * (1 + max(msaa, 1)) + pixels * 16
    available = _available_memory() if software else None
    if available is not None and needed > available:
        raise InputError(f"frames of {width}x{height} with --ssaa {ssaa} (msaa {msaa}) need about "
                         f"{needed / 2**30:.1f} GiB for the frame buffers, but only {available / 2**30:.1f} GiB "
                         f"of memory is available: render smaller, or with less --ssaa")
