"""Headless OpenGL's platform: which one (EGL or OSMesa), whether its library loads, and the pyrender import.

PyOpenGL binds its platform (EGL, OSMesa, GLX) when ``OpenGL`` is first imported, read from the environment
variable ``PYOPENGL_PLATFORM``; pyrender also imports its on-screen viewer eagerly. So the choice happens in
one place, :func:`load_pyrender`, and every module that needs pyrender gets it from there. EGL (Mesa's
llvmpipe or a GPU) is the default, OSMesa the fallback when no EGL library is installed. Which EGL device
renders for a given CUDA GPU (:func:`egl_device_for_gpu`) is decided here too.
"""

from __future__ import annotations

import ctypes
import os
import sys
from types import ModuleType

import numpy as np

from flythrough.errors import RenderError

PLATFORMS = ("egl", "osmesa")

# The shared libraries each platform loads, and the Debian packages that provide them.
_LIBRARIES = {"egl": ("libEGL.so.1",), "osmesa": ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so")}
_PACKAGES = {"egl": "libegl1 libegl-mesa0 libgl1-mesa-dri", "osmesa": "libosmesa6"}


def _loadable(platform: str) -> bool:
    for name in _LIBRARIES[platform]:
        try:
            ctypes.CDLL(name)
        except OSError:
            continue
        return True
    return False


def missing_message(detail: str) -> str:
    """The error text for a platform that cannot render: `detail` and the Debian packages to install."""
    return (
        f"no headless OpenGL platform ({detail}); install the system packages for EGL: "
        f"sudo apt-get install {_PACKAGES['egl']} (or for OSMesa: sudo apt-get install {_PACKAGES['osmesa']})"
    )


def select_platform(platform: str | None = None) -> str:
    """Set ``PYOPENGL_PLATFORM`` once, before OpenGL is imported, and return the platform chosen.

    platform : "egl", "osmesa" or None. None keeps a ``PYOPENGL_PLATFORM`` the user set, else picks EGL when
    its library loads and OSMesa otherwise. Raises RenderError naming the missing Debian packages.
    """
    if platform is not None and platform not in PLATFORMS:
        raise RenderError(f"OpenGL platform {platform!r} is not supported; expected one of {PLATFORMS}")
    current = os.environ.get("PYOPENGL_PLATFORM")
    if "OpenGL" in sys.modules:
        if current not in PLATFORMS or (platform is not None and platform != current):
            raise RenderError(
                f"OpenGL was imported before flythrough chose its platform (PYOPENGL_PLATFORM={current!r});"
                f" import flythrough.gl.platform.load_pyrender() first"
            )
        return current
    if platform is None:
        if current:
            if current not in PLATFORMS:
                raise RenderError(f"PYOPENGL_PLATFORM={current!r} is not headless; expected one of {PLATFORMS}")
            platform = current
        else:
            platform = next((name for name in PLATFORMS if _loadable(name)), None)
            if platform is None:
                raise RenderError(missing_message("neither libEGL.so.1 nor libOSMesa.so loads"))
    if not _loadable(platform):
        raise RenderError(missing_message(f"{platform} was asked for but {_LIBRARIES[platform][0]} does not load"))
    os.environ["PYOPENGL_PLATFORM"] = platform
    return platform


def _numpy2_shim() -> None:
    """pyrender 0.1.45 uses ``np.infty``, removed in numpy 2.0, in ``Mesh.bounds``.

    Scene bounds, centroid and scale (and so directional-light shadow maps, which use them) go through that
    line; aliasing the old name to ``np.inf`` is the one documented fix until pyrender releases one.
    """
    if not hasattr(np, "infty"):
        np.infty = np.inf  # noqa: NPY201 (restores the removed alias on purpose)


def load_pyrender(platform: str | None = None) -> ModuleType:
    """pyrender, imported once the OpenGL platform is set and numpy is shimmed (see :func:`select_platform`)."""
    select_platform(platform)
    _numpy2_shim()
    import pyrender

    return pyrender


_EGL_CUDA_DEVICE_NV = 0x323A


def egl_device_for_gpu(gpu: int) -> int:
    """The EGL device index of CUDA GPU `gpu` (as Ray or a scheduler assigns it), for ``EGL_DEVICE_ID``.

    EGL enumerates devices in its own order and ignores ``CUDA_VISIBLE_DEVICES``; NVIDIA's EGL says each
    device's CUDA ordinal (``EGL_CUDA_DEVICE_NV``), which is matched here. Without that attribute (Mesa, or no
    NVIDIA driver) the GPU number is used as the index when such a device exists, else device 0.
    """
    load_pyrender("egl")
    from pyrender.platforms import egl

    try:
        devices = egl.query_devices()
    except Exception:  # no EGL device enumeration at all: the default device
        return 0
    query = egl._get_egl_func(
        "eglQueryDeviceAttribEXT", egl.egl.EGLBoolean, egl._EGLDeviceEXT, ctypes.c_int, ctypes.POINTER(ctypes.c_ssize_t)
    )
    return choose_egl_device([_cuda_ordinal(query, device) for device in devices], gpu)


def choose_egl_device(cuda_ordinals: list[int | None], gpu: int) -> int:
    """Index of the EGL device whose CUDA ordinal is `gpu`; else `gpu` itself if in range; else 0."""
    if gpu in cuda_ordinals:
        return cuda_ordinals.index(gpu)
    return gpu if 0 <= gpu < len(cuda_ordinals) else 0


def _cuda_ordinal(query: object, device: object) -> int | None:
    """EGL_CUDA_DEVICE_NV of one pyrender EGLDevice, None when the driver does not say (or has no query)."""
    if query is None or getattr(device, "_display", None) is None:
        return None
    value = ctypes.c_ssize_t(-1)
    try:
        ok = query(device._display, _EGL_CUDA_DEVICE_NV, ctypes.pointer(value))
    except Exception:  # ctypes refuses the call on an EGL without the extension
        return None
    return int(value.value) if ok and value.value >= 0 else None
