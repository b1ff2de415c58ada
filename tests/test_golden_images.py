"""Golden images: small renders of the flat-shaded built-in ``shapes`` scene at fixed poses match committed PNGs
(tolerance and its measurements in tests/golden.py), and the comparison itself rejects the mistakes it must
catch: the camera one pixel off, a wrong fov, a missing light, a light a little brighter, swapped colour
channels."""

from __future__ import annotations

import golden
import numpy as np
import pytest
from golden import MAX_MEAN_DIFFERENCE, THRESHOLD, check_image, compare, diff_image, read_png
from render_helpers import look_at, needs_gl, render_poses

from flythrough.animation.exposure import Exposure
from flythrough.animation.samples import sample_pattern
from flythrough.scene.scene import load_scene

W, H = 160, 120

#: name -> (eye, target, vertical fov in degrees): four sides of the scene, each showing all four objects; the
#: low view sees the sides only the headlight reaches.
VIEWS = {
    "shapes-front": ((3.2, 3.0, 4.2), (0.0, 0.4, 0.0), 45.0),
    "shapes-back": ((-3.4, 3.6, -3.6), (0.0, 0.3, 0.3), 45.0),
    "shapes-top": ((0.6, 5.5, 1.8), (0.0, 0.3, 0.0), 50.0),
    "shapes-low": ((3.0, 0.35, 3.4), (0.0, 0.5, 0.0), 45.0),
}
#: The shapes scene's light nodes in the order load_scene adds them: the world-fixed rig, then the headlight.
LIGHTS = ("key", "fill", "back", "headlight")


def _pose(name: str, *, right: float = 0.0, up: float = 0.0, turn: float = 0.0) -> np.ndarray:
    """The (4, 4) pose of a view, its camera moved `right`/`up` and its target moved `turn` pixels' worth
    (one pixel at the target's distance)."""
    eye, target, fov = (np.asarray(v, dtype=np.float64) for v in VIEWS[name])
    pose = look_at(eye, target)
    pixel = 2.0 * np.linalg.norm(target - eye) * np.tan(np.radians(fov) / 2.0) / H
    shift = pixel * (right * pose[:3, 0] + up * pose[:3, 1])
    return look_at(eye + shift, target + shift + turn * pixel * pose[:3, 0])


def _render(scene: object, poses: list[np.ndarray], fovs: list[float], out_dir) -> list[np.ndarray]:
    """Render poses the way `flythrough render` does (MSAA and SSAA off) and read the PNG frames back."""
    render_poses(scene, np.stack(poses), np.asarray(fovs), width=W, height=H, out_dir=out_dir, quiet=True, msaa=0)
    return [read_png(out_dir / f"frame_{i:06d}.png") for i in range(len(poses))]


def _views_of(scene: object, out_dir, **move: float) -> dict[str, np.ndarray]:
    names = list(VIEWS)
    images = _render(scene, [_pose(n, **move) for n in names], [VIEWS[n][2] for n in names], out_dir)
    return dict(zip(names, images, strict=True))


@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> dict[str, np.ndarray]:
    return _views_of(load_scene(None, "shapes"), tmp_path_factory.mktemp("golden"))


def _image(value: int) -> np.ndarray:
    return np.full((12, 16, 3), value, dtype=np.uint8)


def test_comparison_counts_pixels_over_the_threshold_and_psnr():
    expected = _image(100)
    actual = expected.copy()
    actual[0, :5, 1] = 100 + THRESHOLD + 1  # five pixels over the threshold in one channel
    actual[1, :7] = 100 + THRESHOLD  # seven at it, not over
    result = compare(actual, expected)
    assert (result.pixels, result.over, result.max_difference) == (192, 5, THRESHOLD + 1)
    mse = (5 * (THRESHOLD + 1) ** 2 + 7 * 3 * THRESHOLD**2) / (192 * 3)
    assert result.psnr == pytest.approx(10 * np.log10(255**2 / mse))
    assert result.mean_difference == pytest.approx(7 * 3 * THRESHOLD / (187 * 3))  # the 187 pixels within it
    assert not result.ok  # 5 / 192 is far over 0.2%
    assert compare(expected, expected).ok and compare(expected, expected).psnr == np.inf


def test_a_thin_shift_of_every_pixel_fails_on_the_mean_difference():
    expected = np.tile(np.arange(0, 240, 20, dtype=np.uint8)[:, None, None], (1, 16, 3))
    actual = expected.copy()
    actual[:, :, :][(np.arange(12)[:, None] + np.arange(16)) % 4 == 0] += 1  # a quarter of the pixels 1 level up
    result = compare(actual, expected)
    assert result.over == 0 and result.psnr > 50 and result.mean_difference == pytest.approx(0.25)
    assert not result.ok and MAX_MEAN_DIFFERENCE < 0.25
    actual = expected.copy()
    actual[0, 0] += 1  # one pixel: noise
    assert compare(actual, expected).ok


def test_diff_image_marks_pixels_over_the_threshold_red_and_amplifies_the_rest():
    expected = _image(90)
    actual = expected.copy()
    actual[0, 0] = 90 + THRESHOLD + 1
    actual[0, 1, 2] = 90 + 5
    diff = diff_image(actual, expected)
    assert tuple(diff[0, 0]) == (255, 0, 0)
    assert tuple(diff[0, 1]) == (40, 40, 30)  # 8 x 5 in yellow over the golden dimmed to grey (90 / 3)
    assert tuple(diff[5, 5]) == (30, 30, 30)


def test_a_mismatch_fails_and_writes_expected_actual_and_diff_to_the_folder_it_names(tmp_path, monkeypatch):
    monkeypatch.setattr(golden, "GOLDEN", tmp_path / "golden")
    monkeypatch.setattr(golden, "FAILURES", tmp_path / "failures")
    check_image("flat", _image(50), test_name="t", update=True)  # --update-golden writes the golden
    assert (read_png(tmp_path / "golden" / "flat.png") == 50).all()
    check_image("flat", _image(50), test_name="t", update=False)
    with pytest.raises(pytest.fail.Exception, match=r"flat differs .* 192 of 192 pixels .* written to (\S+)") as info:
        check_image("flat", _image(200), test_name="test_x[flat-1]", update=False)
    folder = tmp_path / "failures" / "test_x_flat-1"
    assert str(folder) in str(info.value)
    assert (read_png(folder / "actual.png") == 200).all() and (read_png(folder / "expected.png") == 50).all()
    assert (read_png(folder / "diff.png") == (255, 0, 0)).all()
    assert read_png(folder / "side_by_side.png").shape == (12, 3 * 16 + 8, 3)


def test_a_missing_golden_fails_and_says_how_to_create_it(tmp_path, monkeypatch):
    monkeypatch.setattr(golden, "GOLDEN", tmp_path)
    with pytest.raises(pytest.fail.Exception, match=r"missing: create it with pytest .*--update-golden"):
        check_image("absent", _image(0), test_name="t", update=False)
    assert not (tmp_path / "absent.png").exists()


def test_an_image_of_another_size_fails(tmp_path, monkeypatch):
    monkeypatch.setattr(golden, "GOLDEN", tmp_path / "golden")
    monkeypatch.setattr(golden, "FAILURES", tmp_path / "failures")
    check_image("small", _image(10), test_name="t", update=True)
    with pytest.raises(pytest.fail.Exception, match=r"shape \(24, 16, 3\), the golden has \(12, 16, 3\)"):
        check_image("small", np.zeros((24, 16, 3), dtype=np.uint8), test_name="t", update=False)


class TestRenders:
    """Renders of the shapes scene against their goldens, and the variants the comparison must reject."""

    pytestmark = needs_gl

    @pytest.mark.parametrize("name", list(VIEWS))
    def test_render_matches_its_golden_image(self, name, rendered, request, update_golden):
        check_image(name, rendered[name], test_name=request.node.name, update=update_golden)

    def test_a_fresh_render_of_the_same_poses_passes(self, rendered, tmp_path):
        again = _views_of(load_scene(None, "shapes"), tmp_path)
        for name in VIEWS:
            result = compare(again[name], rendered[name])
            assert result.ok, f"{name}: {result}"

    def test_golden_views_show_every_object_near_the_centre(self, rendered):
        # the views are worth comparing: each shows all four coloured objects, around the middle of the frame
        for name, image in rendered.items():
            r, g, b = np.moveaxis(image.astype(float), -1, 0)
            masks = {
                "red cube": (r > 1.5 * g) & (r > 1.5 * b),
                "green sphere": (g > 1.5 * r) & (g > 1.5 * b),
                "blue cylinder": (b > 1.5 * r) & (b > 1.5 * g),
                "yellow cone": (r > 1.5 * b) & (g > 1.5 * b) & (np.abs(r - g) < 0.2 * r),
            }
            for thing, mask in masks.items():
                assert mask.mean() > 0.004, f"{name}: the {thing} covers {mask.mean():.2%} of the frame"
                rows, cols = np.nonzero(mask)
                assert 0.15 * W < cols.mean() < 0.85 * W and 0.15 * H < rows.mean() < 0.85 * H, (name, thing)

    def test_an_accumulated_render_matches_its_golden_image(self, rendered, request, update_golden, tmp_path):
        """shapes-front through a thin lens focused on the view's target (aperture 0.3, 16 samples on a 2 x 2
        sub-pixel grid): averaging, lens shear and jitter are deterministic, so they have a golden too."""
        eye, target, fov = (np.asarray(v, dtype=np.float64) for v in VIEWS["shapes-front"])
        pattern = sample_pattern(16, ssaa=2)
        pose = look_at(eye, target)
        lens = pattern.lens * 0.15
        poses = np.repeat(pose[None], 16, axis=0)
        poses[:, :3, 3] += lens @ pose[:3, :2].T
        exposure = Exposure(camera_to_world=poses[None], fov=np.full((1, 16), fov), lens=lens[None],
                            focus=np.full((1, 16), np.linalg.norm(target - eye)), jitter=pattern.jitter,
                            time=np.zeros((1, 16)), ssaa=2)
        render_poses(load_scene(None, "shapes"), pose[None], fov, width=W, height=H, out_dir=tmp_path, quiet=True,
                      msaa=0, exposure=exposure)
        image = read_png(tmp_path / "frame_000000.png")
        check_image("shapes-front-lens", image, test_name=request.node.name, update=update_golden)
        assert not compare(image, rendered["shapes-front"]).ok  # the lens shows: far and near parts blur

    @pytest.mark.parametrize(
        "move",
        [{"right": 1.0}, {"up": 1.0}, {"turn": 1.0}],
        ids=["camera-one-pixel-right", "camera-one-pixel-up", "camera-turned-one-pixel"],
    )
    def test_comparison_rejects_the_camera_one_pixel_off(self, move, rendered, tmp_path):
        moved = _views_of(load_scene(None, "shapes"), tmp_path, **move)
        for name in VIEWS:
            result = compare(moved[name], rendered[name])
            assert not result.ok, f"{name} moved by {move}: accepted with {result}"

    @pytest.mark.parametrize("error", [1.0, -1.0])
    def test_comparison_rejects_a_fov_one_degree_off(self, error, rendered, tmp_path):
        names = list(VIEWS)
        fovs = [VIEWS[n][2] + error for n in names]
        images = _render(load_scene(None, "shapes"), [_pose(n) for n in names], fovs, tmp_path)
        for name, image in zip(names, images, strict=True):
            result = compare(image, rendered[name])
            assert not result.ok, f"{name} with fov {error:+} degrees: accepted with {result}"

    @pytest.mark.parametrize("light", range(len(LIGHTS)), ids=LIGHTS)
    def test_comparison_rejects_a_missing_light(self, light, rendered, tmp_path):
        scene = load_scene(None, "shapes")
        nodes = scene.pyrender.light_nodes
        assert len(nodes) == len(LIGHTS)
        nodes[light].light.intensity = 0.0
        dark = _views_of(scene, tmp_path)
        results = {name: compare(dark[name], rendered[name]) for name in VIEWS}
        assert not all(result.ok for result in results.values()), f"without the {LIGHTS[light]} light: {results}"

    @pytest.mark.parametrize("light, factor", [("headlight", 1.12), ("key", 1.05)])
    def test_comparison_rejects_a_light_a_little_brighter(self, light, factor, rendered, tmp_path):
        scene = load_scene(None, "shapes")
        scene.pyrender.light_nodes[LIGHTS.index(light)].light.intensity *= factor
        bright = _views_of(scene, tmp_path)
        for name in VIEWS:
            result = compare(bright[name], rendered[name])
            assert result.over == 0, f"{name}: the change is thin, not over the threshold: {result}"
            assert not result.ok, f"{name} with the {light} light {factor}x: accepted with {result}"

    @pytest.mark.parametrize("order", [(2, 1, 0), (1, 0, 2)], ids=["red-blue", "red-green"])
    def test_comparison_rejects_swapped_colour_channels(self, order, rendered):
        for name, image in rendered.items():
            result = compare(np.ascontiguousarray(image[..., list(order)]), rendered[name])
            assert not result.ok, f"{name} with channels {order}: accepted with {result}"
