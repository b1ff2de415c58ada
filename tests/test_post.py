"""The look's post pass on the GPU (flythrough/gl/post.py) against the CPU references (tests/look_reference.py):
every curve and exposure on known linear patches, rendered frames (one view and K samples averaged before the
curve), eye-dome from a rendered depth step, the same bytes on every run and in another process."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from cli_helpers import run_cli
from look_reference import TONE_MAPPINGS, eye_domed, finish, tone_map
from render_helpers import look_at, needs_gl

from flythrough.gl.post import dome_offsets, view_rays
from flythrough.render.accumulate import DECODE, encode
from flythrough.spec.look import Look

pytestmark = needs_gl

#: Linear patches from deep shadow to eight stops over white, grey and saturated (as tests/test_look.py's).
PATCHES = [(v, v, v) for v in (0.0, 0.002, 0.01, 0.05, 0.18, 0.5, 0.8, 1.0, 2.0, 8.0, 64.0, 256.0)] + [
    (1.0, 0.1, 0.05), (0.05, 0.8, 0.2), (0.1, 0.2, 4.0), (3.0, 2.0, 0.5), (0.5, 0.02, 0.9), (12.0, 0.3, 0.3)]
EXPOSURES = (-3.0, -0.5, 0.0, 0.25, 2.0)
BACKGROUND = np.array([0.2, 0.4, 0.6])


def _patch_image() -> np.ndarray:
    """(E, P, 4) float32 premultiplied: each patch fully covered, at half and at a fifth coverage, and many finely
    spaced greys (every sRGB level's neighbourhood), one row per copy."""
    patches = np.array(PATCHES, dtype=np.float32)
    greys = np.repeat(np.geomspace(1e-4, 40.0, 600, dtype=np.float32)[:, None], 3, axis=1)
    rgb = np.concatenate([patches, greys])
    rows = [np.concatenate([rgb * cover, np.full((len(rgb), 1), cover, np.float32)], axis=1)
            for cover in (np.float32(1.0), np.float32(0.5), np.float32(0.2))]
    return np.stack(rows).astype(np.float32)


def _reference(rgba: np.ndarray, curve: str, exposure: float, *, alpha: bool) -> np.ndarray:
    coverage = rgba[..., 3:]
    colour = tone_map(rgba[..., :3] / np.maximum(coverage, np.float32(1e-6)), curve, exposure)
    if alpha:
        return np.concatenate([encode(colour), np.rint(coverage * np.float32(255.0)).astype(np.uint8)], axis=-1)
    behind = DECODE[np.rint(BACKGROUND * 255.0).astype(np.int64)]
    return encode(colour * coverage + behind * (np.float32(1.0) - coverage))


@pytest.mark.parametrize("curve", TONE_MAPPINGS)
def test_every_curve_and_exposure_is_the_cpu_formula_to_one_level(curve):
    from flythrough.gl.offscreen import Offscreen
    from flythrough.gl.post import Finish

    image = _patch_image()
    behind = DECODE[np.rint(BACKGROUND * 255.0).astype(np.int64)]
    worst = {}
    for exposure in EXPOSURES:
        with Offscreen(4, 4, msaa=0, hdr=True, finish=Finish(tone_mapping=curve, exposure=exposure)) as gl:
            for alpha in (False, True):
                got = gl.finish_image(image, background=behind, alpha=alpha)
                expected = _reference(image, curve, exposure, alpha=alpha)
                assert got.shape == expected.shape
                worst[(exposure, alpha)] = int(np.abs(got.astype(int) - expected.astype(int)).max())
    assert max(worst.values()) <= 1, worst


def _scene(tmp_path, look: Look):
    """The shapes scene with a look and a background colour, its camera set for a 96x72 frame."""
    from flythrough.scene.scene import load_scene

    scene = load_scene(None, "shapes", look=look, background=tuple(BACKGROUND))
    pose = look_at(np.array([3.0, 2.5, 4.0]), np.array([0.0, 0.4, 0.0]))
    return scene, pose


def _job(scene, pose: np.ndarray, *, ssaa: int = 1, alpha: bool = False):
    from flythrough.render.frame import prepare_scene
    from flythrough.render.job import RenderJob
    from flythrough.run.pipeline import Production

    production = Production.of_poses(pose[None], 50.0, width=96, height=72, ssaa=ssaa)
    job = RenderJob(scene=scene, poses=pose[None], fov=production.fov, near=np.full(1, 0.1), far=np.full(1, 50.0),
                    width=96, height=72, exposure=production.exposure, alpha=alpha, msaa=0)
    prepare_scene(job)
    return job


def _cpu_frame(gl, scene, job, *, alpha: bool) -> np.ndarray:
    """The frame as the renderer made it on the CPU: each sample's linear light read back (eye-domed from its own
    depth), summed in float32, the mean finished once."""
    from flythrough.animation.lens import projections

    exposure, look = job.exposure, scene.look
    matrices = projections(exposure.fov[0], width=96, height=72, near=0.1, far=50.0, lens=exposure.lens[0],
                           focus=exposure.focus[0], jitter=exposure.jitter)
    total = None
    for sample in range(exposure.samples):
        scene.set_camera(exposure.camera_to_world[0, sample], fov=exposure.fov[0, sample], near=0.1, far=50.0,
                         aspect=96 / 72, projection=None if exposure.samples == 1 else matrices[sample])
        frame = gl.render(scene.pyrender, alpha=alpha, depth=look.eye_dome)
        color = frame.color
        if look.eye_dome:
            color = eye_domed(color, frame.depth, strength=look.eye_dome_strength, radius=look.eye_dome_radius)
        total = color.copy() if total is None else total + color
    mean = total if exposure.samples == 1 else total * np.float32(1.0 / exposure.samples)
    return finish(mean, scene, alpha=alpha)


@pytest.mark.parametrize(("look", "ssaa", "alpha"), [
    (Look(tone_mapping="aces"), 1, False),
    (Look(tone_mapping="agx", exposure=1.5), 1, True),
    (Look(tone_mapping="neutral", exposure=0.25, eye_dome=True), 1, False),
    (Look(tone_mapping="aces", eye_dome=True, eye_dome_radius=3.0), 2, False),
    (Look(tone_mapping="neutral", exposure=-1.0), 2, True),
])
def test_a_rendered_frame_is_the_cpu_reference_to_one_level(tmp_path, look, ssaa, alpha):
    """One view and four jittered samples (the tone curve once, after their average in linear light)."""
    from flythrough.render.frame import offscreen, render_frame

    scene, pose = _scene(tmp_path, look)
    job = _job(scene, pose, ssaa=ssaa, alpha=alpha)
    with offscreen(job) as gl:
        got = render_frame(job, gl, 0).color
        again = render_frame(job, gl, 0).color
        expected = _cpu_frame(gl, scene, job, alpha=alpha)
    assert got.shape == expected.shape == (72, 96, 4 if alpha else 3)
    difference = np.abs(got.astype(int) - expected.astype(int))
    off = float((difference.max(axis=-1) > 0).mean())
    assert difference.max() <= 1 and off < 0.03, (difference.max(), off)  # measured: at most 1.14 % of them
    assert got.tobytes() == again.tobytes()  # the same bytes on every run
    if not alpha:
        assert (np.abs(got.astype(int) - np.rint(BACKGROUND * 255)).sum(axis=-1) > 30).mean() > 0.2  # a scene


def test_the_environment_behind_is_the_cpu_look_up_to_one_level(tmp_path):
    from flythrough.render.frame import offscreen, render_frame

    scene, pose = _scene(tmp_path, Look(environment="studio", background="environment", tone_mapping="aces"))
    for ssaa in (1, 2):
        job = _job(scene, pose, ssaa=ssaa)
        with offscreen(job) as gl:
            got = render_frame(job, gl, 0).color
            expected = _cpu_frame(gl, scene, job, alpha=False)
        difference = np.abs(got.astype(int) - expected.astype(int))
        assert difference.max() <= 1, difference.max()


def test_the_view_rays_pass_through_the_pixel_centres():
    """A 90-degree camera at the origin looking down -z: NDC (1, 0) looks along (1, 0, -1), NDC -y down the image."""
    from flythrough.gl.scenes import new_camera

    camera = new_camera(yfov=math.radians(90.0), znear=0.1, zfar=10.0)
    centre, across, down = view_rays(camera.get_projection_matrix(100, 100), np.eye(4)) / (10.0 - 0.1)
    assert np.allclose(centre, [0, 0, -1], atol=1e-6) and np.allclose(across, [1, 0, 0], atol=1e-6)
    assert np.allclose(down, [0, -1, 0], atol=1e-6)
    assert dome_offsets(1.5).tolist() == [[2, 0], [1, 1], [0, 2], [-1, 1], [-2, 0], [-1, -1], [0, -2], [1, -1]]


def test_the_eye_dome_of_a_point_cloud_step_is_the_cpu_reference(tmp_path):
    """Two planes of points with a half-unit step, seen from above, 8-bit colour: the GPU's eye-dome against the
    CPU's on the same view and depth (perspective at two strengths and radii, orthographic); the edge darkens, the
    flat planes keep their bytes."""
    from flythrough.animation.lens import orthographic_projections
    from flythrough.gl.offscreen import Offscreen
    from flythrough.gl.post import Finish
    from flythrough.render.accumulate import linear_background
    from flythrough.scene.scene import load_scene

    xs, zs = np.meshgrid(np.linspace(-2, 2, 161), np.linspace(-2, 2, 161))
    path = tmp_path / "step.ply"
    trimesh.PointCloud(np.column_stack([xs.ravel(), np.where(xs > 0, 0.5, 0.0).ravel(), zs.ravel()]),
                       colors=np.tile([200, 120, 60, 255], (xs.size, 1)).astype(np.uint8)).export(path)
    scene = load_scene(path, None, look=Look(eye_dome=True), point_size=8.0)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    pose[:3, 3] = (0.0, 5.0, 0.0)
    orthographic = orthographic_projections(np.array([2 * 4.5 * math.tan(math.radians(15.0))]), width=160,
                                            height=160, near=0.1, far=20.0)[0]  # the upper plane as wide
    for strength, radius, projection in ((1.0, 1.5, None), (0.5, 3.0, None), (1.0, 1.5, orthographic)):
        scene.set_camera(pose, fov=30.0, near=0.1, far=20.0, aspect=1.0, projection=projection)
        with Offscreen(160, 160, msaa=0, finish=Finish(eye_dome=(strength, radius))) as gl:
            raw = gl.render(scene.pyrender, depth=True)
            got = gl.render_finished(scene.pyrender, background=linear_background(scene.pyrender)).color
        expected = eye_domed(raw.color, raw.depth, strength=strength, radius=radius)
        assert np.abs(got.astype(int) - expected.astype(int)).max() <= 1
        darker = (raw.color.astype(int) - got.astype(int)).max(axis=-1)
        assert darker[40:120, 76:80].max() > 40  # the lower plane just left of the step
        assert np.array_equal(got[40:120, 10:70], raw.color[40:120, 10:70])  # flat: the bytes as drawn
        assert np.array_equal(got[40:120, 84:150], raw.color[40:120, 84:150])


def test_a_look_renders_the_same_bytes_in_another_process(tmp_path):
    spec = tmp_path / "look.toml"
    spec.write_text('[look]\npreset = "outdoor"\neye_dome = true\nenvironment = "studio"\n'
                    'background = "environment"\n\n[scene]\nbuiltin = "shapes"\n\n[output]\nwidth = 64\n'
                    'height = 48\nframes = 2\n\n[path]\ntarget = [0, 0.5, 0]\n\n[path.position]\n'
                    'keys = [[0, 2, 5], [1, 2, 5]]\n', encoding="utf-8")
    frames = []
    for run in ("a", "b"):
        result = run_cli("render", spec, "-o", tmp_path / run, "--quiet", "--ssaa", "2")
        assert result.returncode == 0, result.stderr
        frames.append([(tmp_path / run / f"frame_{i:06d}.png").read_bytes() for i in range(2)])
    assert frames[0] == frames[1]
