"""One frame of a render job: its scene prepared, its GL context, its samples averaged, its files encoded.

Shared by every executor (local, Ray): what a frame looks like never depends on where it was rendered.
"""

from __future__ import annotations

import numpy as np

from flythrough.gl.look import penumbra_spread
from flythrough.gl.offscreen import Frame, Offscreen, Shadows
from flythrough.gl.post import Finish
from flythrough.output.files import encode_npy, encode_png
from flythrough.render.accumulate import render_exposure
from flythrough.render.job import RenderJob
from flythrough.render.projection import render_resampled
from flythrough.scene.environment import padded
from flythrough.scene.reflections import specular_light
from flythrough.scene.scene import occlusion_reach

#: 16-bit depth PNGs: counts, 0 meaning nothing was hit.
DEPTH_COUNTS = 65535


def prepare_scene(job: RenderJob) -> None:
    """Set what a job changes in its scene before the first frame: the background's alpha."""
    scene = job.scene
    scene.pyrender.bg_color = np.append(np.asarray(scene.pyrender.bg_color)[:3], 0.0 if job.alpha else 1.0)


def offscreen(job: RenderJob) -> Offscreen:
    """The GL context a job renders with (the frame's size: supersampling is the accumulator's; a resampled
    projection's views are sized by its plan, :mod:`flythrough.render.projection`), HDR when its scene's look
    tone-maps, exposes or has an environment (lit by it, diffuse and reflected), with its shadows fitted to the
    scene's bounds (fixed in the world), and the look's post pass (:class:`Finish`: eye-dome, screen-space
    occlusion, tone curve) when it has one to do."""
    look, environment = job.scene.look, job.scene.environment
    hdr = look is not None and (look.tone_mapping != "none" or look.exposure != 0.0 or environment is not None)
    shadows = None
    if look is not None and look.shadows:
        bounds = job.scene.bounds
        radius = 0.5 * float(np.linalg.norm(bounds[1] - bounds[0]))
        shadows = Shadows(centre=tuple(bounds.mean(axis=0).tolist()), radius=radius,
                          spread=penumbra_spread(look.shadow_softness))
    finish = None
    screen = look is not None and look.ambient_occlusion == "screen"
    if hdr or screen or (look is not None and look.eye_dome):
        behind = look.background == "environment" and environment is not None
        dome = (float(look.eye_dome_strength), float(look.eye_dome_radius)) if look.eye_dome else None
        occlusion = (occlusion_reach(look, job.scene.bounds), float(look.ao_strength)) if screen else None
        finish = Finish(tone_mapping=look.tone_mapping, exposure=float(look.exposure), eye_dome=dome,
                        environment=(padded(environment.radiance), environment.to_world) if behind else None,
                        occlusion=occlusion)
    return Offscreen(job.width, job.height, msaa=job.msaa, platform=job.platform, hdr=hdr, shadows=shadows,
                     irradiance=None if environment is None else environment.irradiance,
                     specular=None if environment is None else specular_light(environment), finish=finish)


def render_frame(job: RenderJob, gl: Offscreen, index: int) -> Frame:
    """Frame ``index`` of a job as the context ``gl`` draws it: its exposure's samples averaged (not encoded)."""
    centre = (job.poses[index], job.fov[index])
    near, far, depth = job.near[index], job.far[index], job.depth is not None
    if job.lens.resampled:
        return render_resampled(gl, job.scene, job.exposure, index, lens=job.lens, width=job.width,
                                height=job.height, centre=centre, near=near, far=far, alpha=job.alpha, depth=depth)
    ortho = None if job.ortho_height is None else float(job.ortho_height[index])
    return render_exposure(gl, job.scene, job.exposure, index, centre=centre, near=near, far=far, alpha=job.alpha,
                           depth=depth, ortho_height=ortho)


def encode_frame(frame: Frame, job: RenderJob) -> dict[str, bytes]:
    """The bytes of each file of one frame."""
    data = {"color": encode_png(frame.color)}
    if job.depth is not None:
        depth = frame.depth
        if job.depth["format"] == "npy":
            data["depth"] = encode_npy(np.ascontiguousarray(depth, dtype=np.float32))
        else:
            counts = np.clip(np.rint(depth / job.depth["scale"]), 0, DEPTH_COUNTS).astype(np.uint16)
            data["depth"] = encode_png(counts)
    return data
