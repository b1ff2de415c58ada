"""Headless OpenGL: the platform choice (:mod:`.platform`), the offscreen renderer (:mod:`.offscreen`), the scenes
and cameras it draws (:mod:`.scenes`) and the largest frame it takes (:mod:`.framebuffer`)."""

from flythrough.gl.framebuffer import check_frame_buffer, framebuffer_limit
from flythrough.gl.offscreen import Frame, Offscreen
from flythrough.gl.platform import PLATFORMS, choose_egl_device, egl_device_for_gpu, load_pyrender, select_platform
from flythrough.gl.scenes import PointStyle, new_camera, new_scene, point_mesh

__all__ = [
    "PLATFORMS",
    "Frame",
    "Offscreen",
    "PointStyle",
    "check_frame_buffer",
    "choose_egl_device",
    "egl_device_for_gpu",
    "framebuffer_limit",
    "load_pyrender",
    "new_camera",
    "new_scene",
    "point_mesh",
    "select_platform",
]
