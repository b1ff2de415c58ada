"""Preview plots: files of the requested size, and the arrays drawn are the renderer's and the timing module's."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from factory import write_spec
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.path import Path as MplPath
from PIL import Image

from flythrough.animation.camera import shot_poses
from flythrough.cli import main
from flythrough.curves import BASIS_MATRICES, make_curve
from flythrough.errors import CurveError, InputError
from flythrough.preview import (
    basis_figure,
    families_figure,
    family_panels,
    load_points,
    parse_size,
    path_data,
    path_figure,
    save_figure,
    scene_box,
    timing_data,
    timing_figure,
)
from flythrough.preview.families import (
    best_projection,
    bspline_basis_function,
    convex_hull_2d,
    curve_parameters,
    segment_control_points,
)
from flythrough.preview.paths import world_views
from flythrough.spec import load_spec
from flythrough.timing import ArcLength, motion_curve

SMALL = (480, 320)
POINTS_2D = np.array([[0, 0], [1, 2], [3, 2.5], [4, 0.5], [6, 1], [7, 3], [9, 2]], dtype=np.float64)
LOOP = [[-4, 1.6, 4], [4, 1.8, 4], [5, 2.5, -3], [-3, 1.5, -4], [-6, 2, 0]]


def spec(tmp_path: Path, *, closed: bool = False, timing: str = "constant", kind: str = "catmull-rom",
         keys: list | None = None, look_at: str = "keys = [[0, 1, 0]]", extra: str = "", name: str = "shot") -> Path:
    """A spec file filming the built-in gallery."""
    keys = keys or LOOP
    text = f"""
[scene]
builtin = "gallery"

[output]
duration = 4
fps = 12
width = 320
height = 240

[path]
closed = {str(closed).lower()}
timing = "{timing}"
{extra}

[path.position]
kind = "{kind}"
keys = {json.dumps(keys)}

[path.look_at]
{look_at}
"""
    return write_spec(tmp_path, text, name=f"{name}.toml")


def artist(ax, gid: str):
    """The one artist of an axes with this gid."""
    found = [a for a in ax.get_children() if a.get_gid() == gid]
    assert len(found) == 1, f"expected one artist {gid!r}, found {len(found)}"
    return found[0]


def gids(ax) -> set[str]:
    return {a.get_gid() for a in ax.get_children() if a.get_gid()}


# -- figure files ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("text", "size"), [("1600x1000", (1600, 1000)), (" 640 X 480 ", (640, 480))])
def test_parse_size(text, size):
    assert parse_size(text) == size


@pytest.mark.parametrize("text", ["1600", "0x100", "100x50000", "axb", "-5x100"])
def test_parse_size_refuses(text):
    with pytest.raises(InputError, match="--size"):
        parse_size(text)


def test_png_and_svg_have_the_requested_size(tmp_path):
    figure = basis_figure(size=(640, 400))
    png = save_figure(figure, tmp_path / "a" / "basis.png")
    with Image.open(png) as image:
        assert image.size == (640, 400)
    svg = save_figure(figure, tmp_path / "basis.svg").read_text(encoding="utf-8")
    assert 'width="640px" height="400px"' in svg


def test_unknown_extension_is_refused_before_plotting(tmp_path):
    with pytest.raises(InputError, match=r"\.png or \.svg"):
        save_figure(basis_figure(size=SMALL), tmp_path / "plot.jpg")
    assert not (tmp_path / "plot.jpg").exists()


# -- the families view ----------------------------------------------------------------------------------------


def test_every_family_gets_a_panel_and_bad_counts_say_why():
    panels = family_panels(POINTS_2D[:5])
    kinds = [p.kind for p in panels]
    assert kinds.count("catmull-rom") == 3 and kinds.count("bspline") == 2
    refused = {p.kind: p.message for p in panels if p.message}
    assert set(refused) == {"bezier", "piecewise-cubic"}
    assert all("3k + 1" in message for message in refused.values())


@pytest.mark.filterwarnings("ignore::flythrough.curves.CurveWarning")
def test_drawn_curve_is_the_family_curve():
    figure = families_figure(POINTS_2D, size=SMALL)
    panels = family_panels(POINTS_2D)
    for ax, panel in zip(figure.axes, panels, strict=False):
        if panel.message:
            continue
        expected = make_curve(POINTS_2D, panel.kind, **panel.options)
        u = curve_parameters(expected)
        assert (np.diff(u) > 0).all() and u[0] == 0.0 and u[-1] == 1.0
        assert set(np.arange(expected.segments + 1) / expected.segments) <= set(u)
        np.testing.assert_allclose(artist(ax, "curve").get_xydata(), expected(u), atol=1e-12)
    linear = artist(figure.axes[0], "curve").get_xydata()
    for key in POINTS_2D:  # the polyline's corners are drawn exactly
        assert np.min(np.linalg.norm(linear - key, axis=1)) < 1e-12


def test_interpolating_panels_pass_the_keys_and_keys_are_drawn():
    figure = families_figure(POINTS_2D, size=SMALL)
    for ax, panel in zip(figure.axes, family_panels(POINTS_2D), strict=False):
        np.testing.assert_array_equal(artist(ax, "keys").get_xydata(), POINTS_2D)
        if panel.curve is not None and panel.curve.key_parameters is not None:
            line = artist(ax, "curve").get_xydata()
            distance = np.linalg.norm(line[:, None] - POINTS_2D[None], axis=2).min(axis=0)
            assert distance.max() < 1e-9, panel.title


def test_bezier_control_points_are_groups_of_four_sharing_ends():
    points = np.random.default_rng(1).normal(size=(10, 2))
    groups = segment_control_points(make_curve(points, "bezier"))
    expected = np.stack([points[3 * k: 3 * k + 4] for k in range(3)])
    np.testing.assert_allclose(groups, expected, atol=1e-12)


@pytest.mark.parametrize(("ends", "closed"), [("free", False), ("clamped", False), ("free", True)])
def test_bspline_control_points_follow_the_lecture(ends, closed):
    points = np.random.default_rng(2).normal(size=(6, 2))
    groups = segment_control_points(make_curve(points, "bspline", ends=ends, closed=closed))
    if closed:
        used, starts = points, np.arange(6) - 1
    elif ends == "clamped":
        used = np.concatenate([points[:1], points[:1], points, points[-1:], points[-1:]])
        starts = np.arange(len(used) - 3)
    else:
        used, starts = points, np.arange(3)
    expected = used[(starts[:, None] + np.arange(4)) % len(used)]
    np.testing.assert_allclose(groups, expected, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10)), min_size=7, max_size=7),
       st.sampled_from(["bezier", "bspline"]))
def test_each_segment_lies_in_its_drawn_hull(raw, kind):
    points = np.array(raw, dtype=np.float64)
    if np.ptp(points, axis=0).min() < 1e-3:
        return
    curve = make_curve(points, kind)
    groups = segment_control_points(curve)
    t = np.linspace(0.0, 1.0, 41)
    for k, group in enumerate(groups):
        hull = convex_hull_2d(group)
        samples = curve((k + t) / curve.segments)
        if len(hull) < 3:  # collinear control points: the segment lies on their line segment
            continue
        inside = MplPath(hull).contains_points(samples, radius=1e-6 * (1 + np.abs(points).max()))
        inside |= MplPath(hull[::-1]).contains_points(samples, radius=1e-6 * (1 + np.abs(points).max()))
        assert inside.all()


def test_hull_panels_draw_one_hull_per_segment():
    figure = families_figure(POINTS_2D, size=SMALL)
    panels = family_panels(POINTS_2D)
    for ax, panel in zip(figure.axes, panels, strict=False):
        hulls = sorted(g for g in gids(ax) if g.startswith("hull-"))
        if panel.kind in ("bezier", "bspline"):
            assert len(hulls) == panel.curve.segments
            first = artist(ax, "hull-0").get_xy()
            corners = convex_hull_2d(panel.control_points[0])
            assert {tuple(np.round(c, 9)) for c in first} == {tuple(np.round(c, 9)) for c in corners}
        else:
            assert not hulls


def test_degenerate_hull_is_the_segment_between_the_extremes():
    hull = convex_hull_2d(np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0], [3.0, 3.0]]))
    assert {tuple(c) for c in hull} == {(0.0, 0.0), (3.0, 3.0)}


def test_closed_points_draw_closed_and_unclosable_families_say_so():
    figure = families_figure(POINTS_2D[:6], closed=True, size=SMALL)
    panels = family_panels(POINTS_2D[:6], closed=True)
    for ax, panel in zip(figure.axes, panels, strict=False):
        polygon = artist(ax, "control-polygon").get_xydata()
        np.testing.assert_array_equal(polygon[0], polygon[-1])
        if panel.message is None:
            line = artist(ax, "curve").get_xydata()
            np.testing.assert_allclose(line[0], line[-1], atol=1e-12)
        else:
            assert "message" in gids(ax)
    refused = {p.kind for p in panels if p.message}
    assert refused == {"polynomial", "piecewise-cubic", "bezier", "bspline", "least-squares"}


def test_the_specs_family_is_highlighted_or_added():
    chordal = family_panels(POINTS_2D, spec_kind="catmull-rom", spec_options={"alpha": 1.0})
    assert [p.title for p in chordal if p.highlight] == ["Catmull-Rom α = 1"]
    assert len(chordal) == len(family_panels(POINTS_2D))
    own = family_panels(POINTS_2D, spec_kind="kochanek-bartels", spec_options={"bias": 0.3})
    assert [p.highlight for p in own].count(True) == 1 and own[-1].highlight
    expected = make_curve(POINTS_2D, "kochanek-bartels", bias=0.3)
    np.testing.assert_allclose(own[-1].samples, expected(curve_parameters(expected)))


def test_3d_points_use_the_projection_that_spreads_them():
    flat_in_y = np.column_stack([POINTS_2D[:, 0], np.full(7, 2.0), POINTS_2D[:, 1]])
    assert best_projection(flat_in_y) == (0, 2)
    figure = families_figure(flat_in_y, size=SMALL)
    np.testing.assert_array_equal(artist(figure.axes[0], "keys").get_xydata(), POINTS_2D)
    assert best_projection(POINTS_2D) == (0, 1)


def test_blending_functions_drawn_are_the_basis_matrices():
    figure = basis_figure(size=SMALL)
    assert len(figure.axes) == len(BASIS_MATRICES) + 1
    bezier = next(ax for ax in figure.axes if ax.get_title().startswith("Bézier"))
    t = artist(bezier, "blend-0").get_xdata()
    bernstein = [(1 - t) ** 3, 3 * t * (1 - t) ** 2, 3 * t**2 * (1 - t), t**3]
    for k, expected in enumerate(bernstein):
        np.testing.assert_allclose(artist(bezier, f"blend-{k}").get_ydata(), expected, atol=1e-12)
    bspline = next(ax for ax in figure.axes if "M_S" in ax.get_title())
    np.testing.assert_allclose(artist(bspline, "blend-1").get_ydata(), (4 - 6 * t**2 + 3 * t**3) / 6, atol=1e-12)
    np.testing.assert_allclose(artist(bspline, "sum").get_ydata(), 1.0, atol=1e-12)


def test_bspline_basis_function_is_the_lectures():
    x = np.linspace(0.0, 4.0, 401)
    expected = np.select(
        [x < 1, x < 2, x < 3],
        [x**3 / 6, (-3 * (x - 1) ** 3 + 3 * (x - 1) ** 2 + 3 * (x - 1) + 1) / 6,
         (3 * (x - 2) ** 3 - 6 * (x - 2) ** 2 + 4) / 6],
        (4 - x) ** 3 / 6,
    )
    np.testing.assert_allclose(bspline_basis_function(x), expected, atol=1e-12)
    assert bspline_basis_function(np.array([-0.5, 4.5])).tolist() == [0.0, 0.0]
    inner = np.linspace(3.0, 5.0, 21)
    total = sum(bspline_basis_function(inner - shift) for shift in range(5))
    np.testing.assert_allclose(total, 1.0, atol=1e-12)


# -- reading points -------------------------------------------------------------------------------------------


def test_points_from_csv_with_and_without_header_and_json(tmp_path):
    (tmp_path / "a.csv").write_text("x,y,z\n0,0,0\n1, 2, 3\n\n# note\n4,5,6\n", encoding="utf-8")
    (tmp_path / "b.csv").write_text("0,0\n1,2\n", encoding="utf-8")
    (tmp_path / "c.json").write_text("[[0, 0], [1, 2], [3, 1]]", encoding="utf-8")
    np.testing.assert_array_equal(load_points(tmp_path / "a.csv").points, [[0, 0, 0], [1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(load_points(tmp_path / "b.csv").points, [[0, 0], [1, 2]])
    np.testing.assert_array_equal(load_points(tmp_path / "c.json").points, [[0, 0], [1, 2], [3, 1]])


def test_points_from_a_spec_keep_its_loop_and_family(tmp_path):
    keys = load_points(spec(tmp_path, closed=True, kind="natural"))
    np.testing.assert_array_equal(keys.points, LOOP)
    assert keys.closed and keys.kind == "natural"


@pytest.mark.parametrize(("name", "text", "match"), [
    ("a.csv", "x,y\n0,0\n1\n", "line 3: expected 2 or 3"),
    ("b.csv", "0,0\n1,2,3\n", "line 2: expected 2 numbers like the first"),
    ("c.csv", "0,0\n1,nan\n", "line 2"),
    ("d.json", '{"points": []}', "JSON list"),
    ("e.json", "[[0, 0]]", "at least 2 points"),
    ("f.json", "[[0, 0], [1, true]]", "point 1"),
    ("g.txt", "0,0\n1,1\n", "toml, .csv, .json"),
])
def test_bad_points_files_say_where(tmp_path, name, text, match):
    (tmp_path / name).write_text(text, encoding="utf-8")
    with pytest.raises(CurveError, match=match):
        load_points(tmp_path / name)


# -- preview SPEC: the path -----------------------------------------------------------------------------------


def test_world_views_are_right_handed_for_y_and_z_up():
    assert world_views([0, 1, 0]) == {"top": ((0, 1), (2, -1)), "front": ((0, 1), (1, 1)), "side": ((2, -1), (1, 1))}
    assert world_views([0, 0, 1]) == {"top": ((0, 1), (1, 1)), "front": ((0, 1), (2, 1)), "side": ((1, 1), (2, 1))}


def test_path_figure_draws_the_renderers_poses(tmp_path):
    shot = load_spec(spec(tmp_path))
    poses = shot_poses(shot)
    bounds = scene_box(shot)
    figure = path_figure(shot, size=(800, 600), bounds=bounds)
    top = figure.axes[0]
    np.testing.assert_allclose(artist(top, "frames").get_offsets(), poses.position[:, [0, 2]])
    np.testing.assert_allclose(artist(top, "keys").get_xydata(), np.array(LOOP)[:, [0, 2]])
    path = artist(top, "path").get_xydata()
    np.testing.assert_allclose(path[[0, -1]], poses.position[[0, -1]][:, [0, 2]], atol=1e-9)
    rectangle = artist(top, "bounds")
    np.testing.assert_allclose(rectangle.get_xy(), bounds[0, [0, 2]])
    np.testing.assert_allclose([rectangle.get_width(), rectangle.get_height()], np.ptp(bounds, axis=0)[[0, 2]])
    assert "control-polygon" not in gids(top)  # catmull-rom passes its keys


def test_frusta_point_where_the_camera_looks(tmp_path):
    shot = load_spec(spec(tmp_path))
    data = path_data(shot)
    poses = shot_poses(shot)
    view = data.corners.mean(axis=1) - poses.position[data.frusta]
    towards = poses.look_at[data.frusta] - poses.position[data.frusta]
    cosine = np.sum(view * towards, axis=1) / np.linalg.norm(view, axis=1) / np.linalg.norm(towards, axis=1)
    np.testing.assert_allclose(cosine, 1.0, atol=1e-12)
    assert 8 <= len(data.frusta) <= 14 and data.frusta[0] == 0
    # The far rectangle's height over its depth is the vertical fov.
    height = np.linalg.norm(data.corners[:, 3] - data.corners[:, 0], axis=1)
    depth = np.linalg.norm(view, axis=1)
    np.testing.assert_allclose(height / depth, 2 * np.tan(np.radians(poses.fov[data.frusta]) / 2))


def test_closed_path_draws_closed(tmp_path):
    shot = load_spec(spec(tmp_path, closed=True))
    path = artist(path_figure(shot, size=(800, 600)).axes[0], "path").get_xydata()
    np.testing.assert_allclose(path[0], path[-1], atol=1e-9)
    np.testing.assert_allclose(path[0], np.array(LOOP[0])[[0, 2]], atol=1e-9)


def test_approximating_path_draws_its_control_polygon_and_moving_look_at(tmp_path):
    look = "keys = [[0, 1, 0], [1, 1, 0], [2, 1, 1]]"
    shot = load_spec(spec(tmp_path, kind="bspline", look_at=look, extra='sync = "independent"'))
    figure = path_figure(shot, size=(800, 600))
    front = figure.axes[1]
    np.testing.assert_allclose(artist(front, "control-polygon").get_xydata(), np.array(LOOP)[:, [0, 1]])
    look_path = artist(front, "look-path").get_xydata()
    np.testing.assert_allclose(look_path[[0, -1]], [[0, 1], [2, 1]], atol=1e-9)


def test_looking_ahead_draws_no_look_at_path(tmp_path):
    path = spec(tmp_path, look_at="", extra='look = "ahead"')
    path.write_text(path.read_text(encoding="utf-8").replace("[path.look_at]", ""), encoding="utf-8")
    shot = load_spec(path)
    data = path_data(shot)
    assert data.look_path is None and data.look_keys is None
    assert "look-path" not in gids(path_figure(shot, size=(800, 600)).axes[0])
    poses = shot_poses(shot)
    tangent = make_curve(LOOP, "catmull-rom").derivative(np.array([0.0]))[0]
    view = data.corners[0].mean(axis=0) - poses.position[0]
    np.testing.assert_allclose(view / np.linalg.norm(view), tangent / np.linalg.norm(tangent), atol=1e-9)


def test_unloadable_scene_draws_without_bounds(tmp_path, monkeypatch):
    import flythrough.scene.load
    from flythrough.errors import SceneError

    def broken(_source):
        raise SceneError("cannot read")

    monkeypatch.setattr(flythrough.scene.load, "scene_bounds", broken)
    shot = load_spec(spec(tmp_path))
    assert scene_box(shot) is None
    figure = path_figure(shot, size=(800, 600), bounds=None)
    assert "bounds" not in gids(figure.axes[0])
    assert "unavailable" in figure.get_suptitle()


# -- preview SPEC --timing ------------------------------------------------------------------------------------


@pytest.mark.parametrize("timing", ["constant", "ease-in-out"])
def test_timing_speed_is_the_motion_curves(tmp_path, timing):
    shot = load_spec(spec(tmp_path, timing=timing))
    length = ArcLength(make_curve(LOOP, "catmull-rom")).length
    duration = 4.0
    motion = motion_curve("linear" if timing == "constant" else timing)
    figure = timing_figure(shot, size=(800, 600))
    speed_ax, _, distance_ax, parameter_ax = figure.axes
    mid = artist(speed_ax, "speed").get_xdata()
    expected = motion.derivative(mid / duration) * length / duration
    np.testing.assert_allclose(artist(speed_ax, "speed").get_ydata(), expected, rtol=1e-4, atol=1e-4 * length)
    time = artist(distance_ax, "distance").get_xdata()
    np.testing.assert_allclose(artist(distance_ax, "distance").get_ydata(), motion(time / duration) * length,
                               rtol=1e-9, atol=1e-9 * length)
    raw = ArcLength(make_curve(LOOP, "catmull-rom")).speed(time / duration) / duration
    np.testing.assert_allclose(artist(speed_ax, "raw-speed").get_ydata(), raw, rtol=1e-12)
    # The keys sit on the distance-time curve at the arc length of each key.
    keys = artist(distance_ax, "keys").get_xydata()
    np.testing.assert_allclose(keys[:, 1], ArcLength(make_curve(LOOP, "catmull-rom")).key_lengths, rtol=1e-9)
    np.testing.assert_allclose(motion(keys[:, 0] / duration) * length, keys[:, 1], rtol=1e-7, atol=1e-9)
    u = artist(parameter_ax, "parameter").get_ydata()
    np.testing.assert_allclose(ArcLength(make_curve(LOOP, "catmull-rom")).s(u), motion(time / duration) * length,
                               rtol=1e-8, atol=1e-8 * length)


def test_timing_with_key_times_passes_the_keys_on_time(tmp_path):
    path = spec(tmp_path)
    times = 'kind = "catmull-rom"\ntimes = [0, 0.5, 1, 3, 4]'
    text = path.read_text(encoding="utf-8").replace('kind = "catmull-rom"', times)
    path.write_text(text, encoding="utf-8")
    data = timing_data(load_spec(path))
    np.testing.assert_array_equal(data.key_time, [0, 0.5, 1, 3, 4])
    passing = np.interp(data.key_time, data.time, data.distance)
    np.testing.assert_allclose(passing, ArcLength(make_curve(LOOP, "catmull-rom")).key_lengths, rtol=1e-4,
                               atol=1e-6)


def test_look_at_speed_comes_from_the_poses(tmp_path):
    look = "keys = [[0, 1, 0], [1, 1, 0], [2, 1, 1], [2, 2, 2], [3, 2, 2]]"
    shot = load_spec(spec(tmp_path, look_at=look))
    data = timing_data(shot)
    poses = shot_poses(shot)
    frame_speed = np.linalg.norm(np.diff(poses.position, axis=0), axis=1) / np.diff(poses.time)
    np.testing.assert_allclose(data.frame_speed, frame_speed)
    assert data.look_speed is not None and data.look_speed.max() > 0
    figure = timing_figure(shot, size=(800, 600))
    np.testing.assert_allclose(artist(figure.axes[1], "look-speed").get_ydata(), data.look_speed)
    held = timing_figure(load_spec(spec(tmp_path, name="held")), size=(800, 600))
    assert "held" in artist(held.axes[1], "message").get_text()


# -- the commands ---------------------------------------------------------------------------------------------


def png_size(path: Path) -> tuple[int, int]:
    with Image.open(path) as image:
        return image.size


def test_preview_and_timing_commands_write_the_requested_size(tmp_path, capsys):
    shot = spec(tmp_path)
    assert main(["preview", str(shot), "-o", str(tmp_path / "p.png"), "--size", "640x400"]) == 0
    assert png_size(tmp_path / "p.png") == (640, 400)
    assert main(["preview", str(shot), "--timing", "-o", str(tmp_path / "t.png"), "--size", "500x300"]) == 0
    assert png_size(tmp_path / "t.png") == (500, 300)
    assert main(["preview", str(shot), "-o", str(tmp_path / "p.png")]) == 2
    assert "--overwrite" in capsys.readouterr().err


def test_curves_command_writes_families_and_basis(tmp_path):
    (tmp_path / "k.json").write_text(json.dumps(POINTS_2D.tolist()), encoding="utf-8")
    assert main(["curves", str(tmp_path / "k.json"), "-o", str(tmp_path / "f.png"), "--size", "600x400"]) == 0
    assert png_size(tmp_path / "f.png") == (600, 400)
    assert main(["curves", "--basis", "-o", str(tmp_path / "b.svg")]) == 0
    assert 'width="1600px" height="1000px"' in (tmp_path / "b.svg").read_text(encoding="utf-8")
    assert main(["curves", str(spec(tmp_path)), "--closed", "-o", str(tmp_path / "s.png"), "--size", "600x400"]) == 0


def test_curves_command_needs_points_or_basis(tmp_path, capsys):
    assert main(["curves", "-o", str(tmp_path / "f.png")]) == 2
    assert "POINTS" in capsys.readouterr().err
    assert main(["curves", "--basis", str(tmp_path / "k.json"), "-o", str(tmp_path / "f.png")]) == 2


def test_bad_spec_gives_the_same_error_as_validate(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[scene]\nbuiltin = "gallery"\n[path.position]\nkeys = [[0, 0, 0]]\nknid = "linear"\n',
                   encoding="utf-8")
    assert main(["validate", str(bad)]) == 2
    expected = capsys.readouterr().err.removeprefix("flythrough validate: ")
    for command in (["preview", str(bad)], ["preview", str(bad), "--timing"], ["curves", str(bad)]):
        assert main([*command, "-o", str(tmp_path / "x.png")]) == 2
        assert capsys.readouterr().err.removeprefix(f"flythrough {command[0]}: ") == expected
    assert not (tmp_path / "x.png").exists()
