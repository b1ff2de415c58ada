"""The sample pattern, the thin lens, the linear-light average and a shot's exposure, without OpenGL: stratified
and deterministic samples, off-axis frusta that hold the focus plane, exact sRGB averages, sub-frame poses from
the exact curves."""

from __future__ import annotations

from pathlib import Path

import factory
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from flythrough.animation.camera import poses_at, shot_poses, shot_times
from flythrough.animation.exposure import shot_exposure, still_exposure
from flythrough.animation.lens import aperture_from_f_stop, circle_of_confusion, projections
from flythrough.animation.samples import sample_count, sample_pattern
from flythrough.errors import CameraError, SpecError
from flythrough.render.accumulate import DECODE, LinearAverage, encode
from flythrough.spec import parse_spec


def _srgb(linear: np.ndarray) -> np.ndarray:
    """The exact sRGB encoding (IEC 61966-2-1), rounded to bytes: an independent reference."""
    v = np.asarray(linear, dtype=np.float64)
    return np.rint(255.0 * np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)).astype(int)


# --- the pattern ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("count", [1, 2, 7, 8, 16, 64])
def test_each_dimension_is_stratified_exactly(count):
    pattern = sample_pattern(count)
    np.testing.assert_allclose(np.sort(pattern.time), (np.arange(count) + 0.5) / count - 0.5)
    radius = np.sort(np.hypot(*pattern.lens.T))
    np.testing.assert_allclose(radius, np.sqrt((np.arange(count) + 0.5) / count) if count > 1 else [0.0])
    assert (pattern.jitter == 0).all()


def test_one_sample_is_the_centre_sample():
    pattern = sample_pattern(1)
    assert (pattern.time == 0).all() and (pattern.lens == 0).all() and (pattern.jitter == 0).all()


@pytest.mark.parametrize("ssaa, count", [(2, 4), (2, 8), (3, 9), (4, 16), (4, 32)])
def test_sub_pixel_offsets_fill_the_grid_evenly(ssaa, count):
    jitter = sample_pattern(count, ssaa=ssaa).jitter
    centres = (np.arange(ssaa) + 0.5) / ssaa - 0.5
    cells, uses = np.unique(jitter, axis=0, return_counts=True)
    expected = np.array([[x, y] for x in centres for y in centres])
    np.testing.assert_allclose(cells, expected[np.lexsort(expected.T[::-1])])
    assert (uses == count // ssaa**2).all()


def test_dimensions_are_not_correlated():
    pattern = sample_pattern(64, ssaa=2)
    lens_x, lens_y = pattern.lens.T
    for a, b in [(pattern.time, lens_x), (pattern.time, lens_y), (pattern.time, pattern.jitter[:, 0]),
                 (lens_x, pattern.jitter[:, 1])]:
        assert abs(np.corrcoef(a, b)[0, 1]) < 0.25


def test_the_pattern_is_deterministic_and_depends_only_on_its_size():
    a, b = sample_pattern(16, ssaa=2), sample_pattern(16, ssaa=2)
    for name in ("jitter", "lens", "time"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes()


def test_sample_count_is_the_largest_demand_in_whole_grids():
    assert sample_count() == 1
    assert sample_count(ssaa=2) == 4
    assert sample_count(motion=8, lens=16) == 16
    assert sample_count(ssaa=3, motion=8) == 9
    assert sample_count(ssaa=2, motion=9) == 12
    with pytest.raises(ValueError, match="multiple of ssaa"):
        sample_pattern(6, ssaa=2)


# --- the lens ---------------------------------------------------------------------------------------------


def _pixel(matrix: np.ndarray, point_camera: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixel coordinates (x right, y down, pixel centres at .5) of a camera-space point under a projection."""
    clip = matrix @ np.append(point_camera, 1.0)
    ndc = clip[:2] / clip[3]
    return np.array([(ndc[0] + 1) / 2 * width, (1 - ndc[1]) / 2 * height])


def test_a_centred_lens_is_pyrenders_perspective_camera():
    from flythrough.gl.scenes import new_camera

    camera = new_camera(yfov=np.radians(47.0), znear=0.3, zfar=40.0)
    camera.aspectRatio = 160 / 90
    ours = projections(np.array([47.0]), width=160, height=90, near=0.3, far=40.0)[0]
    assert ours.tobytes() == camera.get_projection_matrix(160, 90).tobytes()


@given(lx=st.floats(-0.3, 0.3), ly=st.floats(-0.3, 0.3), x=st.floats(-1, 1), y=st.floats(-0.5, 0.5),
       focus=st.floats(0.5, 20.0))
def test_the_focus_plane_lands_on_the_same_pixel_from_every_point_of_the_lens(lx, ly, x, y, focus):
    width, height = 320, 180
    centre = projections(np.array([50.0]), width=width, height=height, near=0.1, far=100.0)[0]
    shifted = projections(np.array([50.0]), width=width, height=height, near=0.1, far=100.0,
                          lens=np.array([[lx, ly]]), focus=np.array([focus]))[0]
    point = np.array([x * focus, y * focus, -focus])  # on the focus plane, in the centre camera's frame
    seen = _pixel(shifted, point - np.array([lx, ly, 0.0]), width, height)  # from the camera moved by (lx, ly)
    np.testing.assert_allclose(seen, _pixel(centre, point, width, height), atol=1e-9)


def test_points_off_the_focus_plane_spread_over_the_circle_of_confusion():
    width, height, fov, focus, aperture, depth = 320, 180, 40.0, 3.0, 0.2, 12.0
    radius = aperture / 2
    offsets = np.array([[radius, 0.0], [-radius, 0.0]])
    matrices = projections(np.full(2, fov), width=width, height=height, near=0.1, far=100.0,
                           lens=offsets, focus=np.full(2, focus))
    point = np.array([0.0, 0.0, -depth])
    pixels = [_pixel(m, point - np.array([*o, 0.0]), width, height) for m, o in zip(matrices, offsets, strict=True)]
    spread = abs(pixels[0][0] - pixels[1][0])
    # by hand: the disc of diameter A seen from the focus plane scales by (d - F) / d, then F tan(fov/2) per half
    expected = aperture * (depth - focus) / depth * height / (2 * focus * np.tan(np.radians(fov) / 2))
    assert spread == pytest.approx(expected, rel=1e-9)
    assert circle_of_confusion(depth, aperture=aperture, focus=focus, fov=fov, height=height) == pytest.approx(expected)


def test_a_sub_pixel_offset_moves_what_the_pixel_centre_sees():
    width, height = 160, 90
    plain = projections(np.array([45.0]), width=width, height=height, near=0.1, far=50.0)[0]
    moved = projections(np.array([45.0]), width=width, height=height, near=0.1, far=50.0,
                        jitter=np.array([[0.25, -0.25]]))[0]
    point = np.array([0.3, 0.2, -4.0])
    # the point the pixel centre now samples was 0.25 px right and 0.25 px up: it appears shifted left, down
    np.testing.assert_allclose(_pixel(moved, point, width, height) - _pixel(plain, point, width, height),
                               [-0.25, 0.25], atol=1e-9)


def test_f_stop_gives_the_aperture_of_the_focal_length():
    # a 50 mm lens on a 24 mm tall sensor sees 2 atan(12 / 50) vertically; at f/2 its aperture is 25 mm
    fov = np.degrees(2 * np.arctan(12.0 / 50.0))
    assert aperture_from_f_stop(fov, 2.0, 24.0) == pytest.approx(0.025)


# --- the average ------------------------------------------------------------------------------------------


def test_decode_then_encode_is_the_identity_on_every_byte():
    assert (encode(DECODE) == np.arange(256)).all()


@given(st.floats(0.0, 1.0))
def test_encode_rounds_the_exact_srgb_curve(value):
    assert abs(int(encode(np.array([value], dtype=np.float32))[0]) - _srgb(value)) <= 1


def test_black_and_white_average_to_the_srgb_of_half_the_light():
    average = LinearAverage()
    average.add(np.zeros((2, 2, 3), dtype=np.uint8))
    average.add(np.full((2, 2, 3), 255, dtype=np.uint8))
    assert (average.mean() == _srgb(0.5)).all() and _srgb(0.5) == 188  # not 128: that would be sRGB bytes averaged


def test_one_image_passes_through_untouched():
    image = np.random.default_rng(1).integers(0, 256, (4, 5, 3), dtype=np.uint8)
    average = LinearAverage()
    average.add(image)
    assert average.mean() is image


def test_alpha_weights_colour_by_coverage():
    red = np.zeros((1, 1, 4), dtype=np.uint8)
    red[..., 0], red[..., 3] = 200, 255
    clear = np.zeros((1, 1, 4), dtype=np.uint8)  # transparent black must not darken the red
    average = LinearAverage()
    for image in (red, clear, clear, clear):
        average.add(image)
    assert average.mean()[0, 0].tolist() == [200, 0, 0, 64]


# --- a shot's exposure ------------------------------------------------------------------------------------

SHOT = {
    "scene": {"builtin": "shapes"},
    "output": {"width": 64, "height": 36, "fps": 10, "duration": 2.0},
    "path": {"timing": "ease-in-out", "position": {"keys": [[-4, 1, 5], [0, 2, 4], [4, 1, 5]]},
             "look_at": {"keys": [[0, 0.5, 0], [0, 0.5, 0], [1, 0.5, 0]]}},
}


def _shot(camera: dict | None = None, **path: object):
    """SHOT with this camera section and these path fields."""
    return factory.shot({**SHOT["path"], **path}, output=SHOT["output"], camera=camera or {})


def test_sub_frame_poses_come_from_the_exact_curves_at_times_centred_on_the_frame():
    shot = _shot({"shutter": 0.5, "motion_samples": 4})
    exposure = shot_exposure(shot)
    frames = shot_times(shot)
    k = exposure.samples
    assert k == 4
    offsets = np.sort(exposure.time[5] - frames[5])
    np.testing.assert_allclose(offsets, (np.arange(4) + 0.5) / 4 * 0.05 - 0.025)  # 0.5 of the 0.1 s frame interval
    exact = poses_at(shot, np.sort(exposure.time[5]))
    np.testing.assert_allclose(exposure.camera_to_world[5][np.argsort(exposure.time[5])], exact.camera_to_world,
                               atol=1e-12)
    assert exposure.time[0].min() == 0.0 and exposure.time[-1].max() == shot.output.duration  # clamped to the shot


def test_a_loop_wraps_its_shutter_round_the_seam():
    shot = parse_spec({**SHOT, "camera": {"shutter": 1.0, "motion_samples": 2},
                       "path": {"closed": True, "position": {"keys": [[-4, 1, 5], [0, 2, 4], [4, 1, 5]]},
                                "target": [0, 0, 0]}}, source=Path("/tmp/loop.toml"))
    times = shot_exposure(shot).time[0]
    np.testing.assert_allclose(np.sort(times), [0.025, shot.output.duration - 0.025])


def test_draft_and_the_plain_shot_are_the_frames_own_poses():
    shot = _shot({"shutter": 0.5, "aperture": 0.1})
    frames = shot_poses(shot)
    for exposure in (shot_exposure(shot, draft=True), shot_exposure(_shot())):
        assert exposure.samples == 1
        assert exposure.camera_to_world[:, 0].tobytes() == frames.camera_to_world.tobytes()
    assert shot_exposure(shot, ssaa=2, draft=True).samples == 1


def test_lens_samples_sit_on_the_aperture_disc_in_the_camera_plane():
    shot = _shot({"aperture": 0.4, "lens_samples": 8})
    exposure = shot_exposure(shot)
    frames = shot_poses(shot)
    moved = exposure.camera_to_world[:, :, :3, 3] - frames.position[:, None]
    assert np.allclose(exposure.camera_to_world[:, :, :3, :3], frames.camera_to_world[:, None, :3, :3])
    assert np.allclose(np.einsum("nkj,nj->nk", moved, -frames.camera_to_world[:, :3, 2]), 0.0)  # not along the view
    assert np.linalg.norm(moved, axis=-1).max() <= 0.2 + 1e-12
    np.testing.assert_allclose(np.linalg.norm(exposure.lens, axis=-1), np.linalg.norm(moved, axis=-1))


def test_focus_on_the_look_at_point_is_its_distance_along_the_view():
    shot = _shot({"aperture": 0.1})
    frames = shot_poses(shot)
    np.testing.assert_allclose(shot_exposure(shot).focus[:, 0], np.linalg.norm(frames.look_at - frames.position,
                                                                               axis=1))
    assert (shot_exposure(_shot({"aperture": 0.1, "focus": 2.5})).focus == 2.5).all()


def test_focus_keys_pass_their_value_at_each_position_key():
    shot = _shot({"aperture": 0.1}, focus={"kind": "linear", "keys": [3.0, 3.0, 12.0]}, timing="constant")
    exposure = shot_exposure(shot)
    assert exposure.focus[0, 0] == pytest.approx(3.0) and exposure.focus[-1, 0] == pytest.approx(12.0)
    assert np.all(np.diff(exposure.focus[:, 0]) >= -1e-12)


def test_a_still_exposure_supersamples_the_given_poses():
    poses = np.repeat(np.eye(4)[None], 3, axis=0)
    exposure = still_exposure(poses, np.full(3, 40.0), ssaa=3)
    assert exposure.samples == 9 and exposure.ssaa == 3 and (exposure.camera_to_world == np.eye(4)).all()


def test_an_exposure_digest_changes_with_the_shutter():
    assert shot_exposure(_shot({"shutter": 0.5})).digest() != shot_exposure(_shot({"shutter": 0.25})).digest()
    assert shot_exposure(_shot({"shutter": 0.5})).digest() == shot_exposure(_shot({"shutter": 0.5})).digest()


@pytest.mark.parametrize(
    "camera, path, message",
    [
        ({"shutter": 1.5}, {}, r"camera\.shutter: expected a number less than or equal to 1"),
        ({"motion_samples": 0}, {}, r"camera\.motion_samples: expected a number greater than or equal to 1"),
        ({"aperture": -0.1}, {}, r"camera\.aperture: expected a number greater than or equal to 0"),
        ({"aperture": 0.1, "f_stop": 2.8}, {}, r"camera\.f_stop: give aperture .* or f_stop, not both"),
        ({"focus": "far"}, {}, r"camera\.focus: expected \"look_at\" or a positive focus distance"),
        ({"focus": 2.0}, {"focus": {"keys": [3.0]}}, r"camera\.focus: give camera\.focus or \[path\.focus\]"),
        ({}, {"focus": {"keys": [3.0, -1.0, 4.0]}}, r"path\.focus\.keys\[1\]: expected a positive focus distance"),
    ],
)
def test_bad_lens_fields_name_the_field(camera, path, message):
    with pytest.raises(SpecError, match=message):
        _shot(camera, **path)


def test_focus_on_the_look_at_point_needs_one():
    data = {**SHOT, "camera": {"aperture": 0.1}, "path": {"position": SHOT["path"]["position"], "look": "ahead"}}
    with pytest.raises(SpecError, match=r"camera\.focus: focus = 'look_at' needs a point looked at"):
        parse_spec(data, source=Path("/tmp/shot.toml"))


def test_an_overshooting_focus_curve_is_refused_where_it_turns_negative():
    shot = _shot({"aperture": 0.1}, focus={"kind": "natural", "keys": [0.05, 0.05, 6.0]})
    with pytest.raises(CameraError, match=r"the focus curve gives .* expected a positive distance: path\.focus"):
        shot_exposure(shot)


def test_validate_reports_the_exposure_of_the_cinematic_shot(capsys):
    from flythrough.cli import main

    spec = Path(__file__).resolve().parents[1] / "scenes" / "cinematic" / "cinematic.toml"
    assert main(["validate", str(spec)]) == 0
    assert "exposure   16 sample(s) a frame; shutter 0.5 (180 degrees); aperture 0.05, focus keys" in (
        capsys.readouterr().out)


def test_an_f_stop_opens_the_aperture_of_each_frames_focal_length():
    shot = _shot({"f_stop": 2.0, "sensor_height": 24.0, "lens_samples": 4, "fov": 30.0})
    exposure = shot_exposure(shot)
    expected = aperture_from_f_stop(30.0, 2.0, 24.0)  # 44.8 mm focal length: a 22.4 mm (0.0224 unit) aperture
    assert expected == pytest.approx(12.0 / np.tan(np.radians(15.0)) / 2.0 / 1000.0)
    radius = np.linalg.norm(exposure.lens, axis=-1)
    assert radius.max() == pytest.approx(expected / 2 * np.sqrt(3.5 / 4))  # the Vogel spiral's outermost point
