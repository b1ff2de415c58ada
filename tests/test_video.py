"""Videos and contact sheets read back: frame counts, sizes, rates, pixels, and every kind of bad input."""

from __future__ import annotations

import json
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image, ImageSequence

from flythrough.cli import main
from flythrough.errors import InputError, VideoError
from flythrough.output.video import contact_sheet, encode_video, find_frames, prefetch, sheet_grid, sheet_picks


def frame_image(index: int, width: int, height: int) -> np.ndarray:
    """(height, width, 3) uint8 like a render: fine detail (a 12 px wave) in brightness, colour varying slowly
    (yuv420p keeps colour at half resolution), all drifting with the index so frames differ."""
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    light = 60 * np.sin(2 * np.pi * (x + 2 * index) / 12) + 40 * np.cos(2 * np.pi * (y - index) / 14)
    tint = np.stack([x / width, y / height, np.full_like(x, (index % 10) / 10)], axis=-1)
    return (110 + 60 * tint + light[..., None]).clip(0, 255).round().astype(np.uint8)


def write_frames(folder: Path, count: int, size: tuple[int, int] = (64, 48), *, manifest: dict | None = None,
                 pattern: str = "frame_{index:06d}.png", skip: tuple[int, ...] = ()) -> list[np.ndarray]:
    """Write ``count`` frames (minus ``skip``) into ``folder``; with ``manifest`` also a manifest.json."""
    folder.mkdir(parents=True, exist_ok=True)
    images = [frame_image(i, *size) for i in range(count)]
    for i, image in enumerate(images):
        if i not in skip:
            Image.fromarray(image).save(folder / pattern.format(index=i))
    if manifest is not None:
        fields = {"width": size[0], "height": size[1], "frame_count": count, "frame_pattern": pattern}
        (folder / "manifest.json").write_text(json.dumps({**fields, **manifest}))
    return images


def read_video(path: Path) -> tuple[list[np.ndarray], float]:
    with imageio.get_reader(path, "ffmpeg") as reader:
        return [np.asarray(frame) for frame in reader], reader.get_meta_data()["fps"]


def read_gif(path: Path) -> tuple[list[np.ndarray], list[int], dict]:
    with Image.open(path) as gif:
        frames = [(np.asarray(f.convert("RGB")), f.info["duration"]) for f in ImageSequence.Iterator(gif)]
        info = dict(gif.info)
    return [f for f, _ in frames], [d for _, d in frames], info


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    error = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float("inf") if error == 0 else 10 * np.log10(255.0**2 / error)


# --- mp4 / webm -------------------------------------------------------------------------------------------


def test_mp4_has_the_frames_count_size_rate_and_pixels(tmp_path):
    images = write_frames(tmp_path / "f", 20, manifest={"fps": 12.5})
    out = encode_video(tmp_path / "f", tmp_path / "shot.mp4")
    assert out == tmp_path / "shot.mp4"
    frames, fps = read_video(out)
    assert len(frames) == 20
    assert frames[0].shape == (48, 64, 3)
    assert fps == pytest.approx(12.5)
    assert psnr(frames[0], images[0]) >= 35
    assert psnr(frames[-1], images[-1]) >= 35
    assert psnr(frames[-1], images[0]) < 30  # the frames really differ, so the check above means something


def test_fps_argument_beats_the_manifest_and_30_without_either(tmp_path):
    write_frames(tmp_path / "m", 6, manifest={"fps": 12})
    write_frames(tmp_path / "bare", 6)
    frames, fps = read_video(encode_video(tmp_path / "m", tmp_path / "a.mp4", fps=24))
    assert (len(frames), fps) == (12, pytest.approx(24))  # the render's 0.5 s kept: each frame held twice
    assert read_video(encode_video(tmp_path / "bare", tmp_path / "b.mp4"))[1] == pytest.approx(30)
    assert len(read_video(encode_video(tmp_path / "bare", tmp_path / "c.mp4", fps=10))[0]) == 6  # no rate to keep


def closest(frame: np.ndarray, images: list[np.ndarray]) -> int:
    """The index of the image `frame` was encoded from (highest PSNR)."""
    return int(np.argmax([psnr(frame, image) for image in images]))


def test_a_lower_fps_skips_frames_and_keeps_the_duration(tmp_path):
    images = write_frames(tmp_path / "f", 30, manifest={"fps": 30})
    frames, fps = read_video(encode_video(tmp_path / "f", tmp_path / "ten.mp4", fps=10))
    assert (len(frames), fps) == (10, pytest.approx(10))  # 1 s at 30 fps -> 1 s at 10 fps
    assert [closest(frame, images) for frame in frames] == list(range(0, 30, 3))
    gif, delays, _ = read_gif(encode_video(tmp_path / "f", tmp_path / "ten.gif", fps=10))
    assert (len(gif), set(delays)) == (10, {100})
    assert [closest(frame, images) for frame in gif] == list(range(0, 30, 3))


def test_scale_and_width_shrink_the_video_not_the_frames(tmp_path):
    images = write_frames(tmp_path / "f", 4, size=(64, 48), manifest={"fps": 10})
    frames, _ = read_video(encode_video(tmp_path / "f", tmp_path / "half.mp4", scale=0.5))
    assert frames[0].shape == (24, 32, 3)
    small = np.asarray(Image.fromarray(images[2]).resize((32, 24), Image.Resampling.LANCZOS))
    assert psnr(frames[2], small) >= 30
    gif, _, _ = read_gif(encode_video(tmp_path / "f", tmp_path / "w.gif", width=40))
    assert gif[0].shape == (30, 40, 3)  # GIF: the exact aspect, no even rounding
    odd, _ = read_video(encode_video(tmp_path / "f", tmp_path / "odd.webm", width=33))
    assert odd[0].shape[0] % 2 == 0 and odd[0].shape[1] % 2 == 0
    assert Image.open(tmp_path / "f" / "frame_000000.png").size == (64, 48)


def test_odd_size_is_padded_to_even_on_the_right_and_bottom_not_scaled(tmp_path):
    images = write_frames(tmp_path / "f", 4, size=(63, 45))
    frames, _ = read_video(encode_video(tmp_path / "f", tmp_path / "odd.mp4"))
    assert frames[0].shape == (46, 64, 3)
    assert psnr(frames[0][:45, :63], images[0]) >= 35
    # padding repeats the edge, so the extra column/row looks like the last real one
    assert psnr(frames[0][:45, 63], images[0][:, 62]) >= 30
    assert psnr(frames[0][45, :63], images[0][44]) >= 30
    # a 1-pixel stretch of this 12-pixel wave would be visible: scaling is not what happened
    stretched = np.asarray(Image.fromarray(images[0]).resize((64, 46), Image.Resampling.BICUBIC))
    assert psnr(frames[0], stretched) < psnr(frames[0][:45, :63], images[0]) - 5


def test_sizes_not_multiple_of_16_are_kept(tmp_path):
    write_frames(tmp_path / "f", 3, size=(70, 38))
    frames, _ = read_video(encode_video(tmp_path / "f", tmp_path / "v.mp4"))
    assert frames[0].shape == (38, 70, 3)


def test_webm_read_back(tmp_path):
    images = write_frames(tmp_path / "f", 10, manifest={"fps": 20})
    frames, fps = read_video(encode_video(tmp_path / "f", tmp_path / "shot.webm"))
    assert len(frames) == 10
    assert frames[0].shape == (48, 64, 3)
    assert fps == pytest.approx(20)
    assert psnr(frames[0], images[0]) >= 35
    assert psnr(frames[-1], images[-1]) >= 35


def test_repeat_plays_the_sequence_n_times(tmp_path):
    images = write_frames(tmp_path / "f", 5)
    frames, _ = read_video(encode_video(tmp_path / "f", tmp_path / "loop.mp4", repeat=3))
    assert len(frames) == 15
    for k in (0, 5, 10):
        assert psnr(frames[k], images[0]) >= 35
        assert psnr(frames[k + 4], images[4]) >= 35


def test_lower_crf_gives_a_bigger_better_file(tmp_path):
    images = write_frames(tmp_path / "f", 4)
    fine = encode_video(tmp_path / "f", tmp_path / "fine.mp4", crf=10)
    coarse = encode_video(tmp_path / "f", tmp_path / "coarse.mp4", crf=40)
    assert fine.stat().st_size > coarse.stat().st_size
    assert psnr(read_video(fine)[0][0], images[0]) > psnr(read_video(coarse)[0][0], images[0])


# --- GIF ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("fps", "delay"), [(30, 3), (24, 4), (12.5, 8), (60, 2)])
def test_gif_delays_are_whole_hundredths(tmp_path, fps, delay):
    write_frames(tmp_path / "f", 6, manifest={"fps": fps})
    _, durations, info = read_gif(encode_video(tmp_path / "f", tmp_path / "shot.gif"))
    assert durations == [10 * delay] * 6  # Pillow reports the GIF's 1/100 s delays in milliseconds
    assert info["loop"] == 0  # loops forever


def test_gif_keeps_the_exact_odd_size_and_colours(tmp_path):
    # 8 frames x 32 flat colours: 256 colours, which a GIF palette holds exactly; tolerance 2 levels
    rng = np.random.default_rng(7)
    palette = rng.integers(0, 256, size=(8, 32, 3), dtype=np.uint8)
    (tmp_path / "f").mkdir()
    images = [np.repeat(np.repeat(palette[i][None], 45, axis=0), 2, axis=1)[:, :63] for i in range(8)]
    for i, image in enumerate(images):
        Image.fromarray(image).save(tmp_path / "f" / f"frame_{i:06d}.png")
    frames, _, _ = read_gif(encode_video(tmp_path / "f", tmp_path / "shot.gif"))
    assert len(frames) == 8
    assert frames[0].shape == (45, 63, 3)
    for k in (0, 7):
        assert np.abs(frames[k].astype(int) - images[k]).max() <= 2


def test_gif_keeps_repeated_frames_and_their_delays(tmp_path):
    # a hold in the camera move gives identical frames; a GIF writer that merges them (Pillow does) would
    # change the frame count and the per-frame delays
    (tmp_path / "f").mkdir()
    colours = [(200, 10, 30), (10, 200, 30), (10, 200, 30), (10, 200, 30), (200, 10, 30)]
    for i, colour in enumerate(colours):
        Image.new("RGB", (31, 17), colour).save(tmp_path / "f" / f"frame_{i:03d}.png")
    frames, durations, _ = read_gif(encode_video(tmp_path / "f", tmp_path / "hold.gif"))
    assert durations == [30] * 5
    assert [tuple(f[8, 15]) for f in frames] == colours


def test_gif_of_smooth_frames_is_close(tmp_path):
    images = write_frames(tmp_path / "f", 6)
    frames, _, _ = read_gif(encode_video(tmp_path / "f", tmp_path / "shot.gif"))
    assert len(frames) == 6
    # stated tolerance for dithered 256-colour frames of smooth content: 30 dB
    assert psnr(frames[0], images[0]) >= 30
    assert psnr(frames[-1], images[-1]) >= 30


def test_gif_fps_beyond_its_delay_unit_is_refused(tmp_path):
    write_frames(tmp_path / "f", 3)
    with pytest.raises(InputError, match="too high for GIF"):
        encode_video(tmp_path / "f", tmp_path / "x.gif", fps=240)


# --- which frames ------------------------------------------------------------------------------------------


def test_missing_frames_of_the_manifest_are_listed(tmp_path):
    write_frames(tmp_path / "f", 12, manifest={"fps": 30}, skip=(3, 7, 8, 9, 11))
    with pytest.raises(InputError, match=r"5 of 12 frames missing .*indices 3, 7-9, 11 "):
        encode_video(tmp_path / "f", tmp_path / "v.mp4")
    assert not (tmp_path / "v.mp4").exists()
    frames, _ = read_video(encode_video(tmp_path / "f", tmp_path / "v.mp4", allow_gaps=True))
    assert len(frames) == 7


def test_gap_without_manifest_counts_as_missing(tmp_path):
    write_frames(tmp_path / "f", 8, skip=(0, 4, 5))  # 0 is below the lowest: not a gap
    with pytest.raises(InputError, match=r"2 of 7 frames missing .*indices 4-5 "):
        find_frames(tmp_path / "f")
    assert list(find_frames(tmp_path / "f", allow_gaps=True).indices) == [1, 2, 3, 6, 7]


def test_manifest_pattern_and_fps_are_used(tmp_path):
    write_frames(tmp_path / "f", 4, manifest={"fps": 7.5}, pattern="shot-{index:03d}.png")
    Image.fromarray(frame_image(0, 64, 48)).save(tmp_path / "f" / "other_000009.png")  # not the shot's
    frames = find_frames(tmp_path / "f")
    assert [p.name for p in frames.paths] == [f"shot-{i:03d}.png" for i in range(4)]
    assert frames.fps == 7.5
    assert frames.size == (64, 48)


def test_frame_sequence_wins_over_other_png_series(tmp_path):
    write_frames(tmp_path / "f", 3)
    write_frames(tmp_path / "f", 5, pattern="depth_{index:06d}.png")
    assert [p.name for p in find_frames(tmp_path / "f").paths] == [f"frame_{i:06d}.png" for i in range(3)]


def test_two_series_without_a_frame_series_are_ambiguous(tmp_path):
    write_frames(tmp_path / "f", 3, pattern="a_{index:03d}.png")
    write_frames(tmp_path / "f", 3, pattern="b_{index:03d}.png")
    with pytest.raises(InputError, match=r"several frame sequences \(a, b\)"):
        find_frames(tmp_path / "f")


def test_same_number_twice_is_refused(tmp_path):
    write_frames(tmp_path / "f", 3)
    Image.fromarray(frame_image(1, 64, 48)).save(tmp_path / "f" / "frame_1.png")
    with pytest.raises(InputError, match="both have number 1"):
        find_frames(tmp_path / "f")


def test_frames_of_another_size_name_the_first_odd_one(tmp_path):
    write_frames(tmp_path / "f", 6)
    for i in (3, 5):
        Image.fromarray(frame_image(i, 32, 48)).save(tmp_path / "f" / f"frame_{i:06d}.png")
    with pytest.raises(InputError, match=r"frame_000003\.png' is 32x48, but 'frame_000000\.png'.* are 64x48"):
        encode_video(tmp_path / "f", tmp_path / "v.mp4")


def test_empty_or_absent_directory(tmp_path):
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "notes.txt").write_text("no frames here")
    with pytest.raises(InputError, match="no frames matching"):
        encode_video(tmp_path / "empty", tmp_path / "v.mp4")
    with pytest.raises(InputError, match="does not exist or is not a directory"):
        encode_video(tmp_path / "nowhere", tmp_path / "v.mp4")
    write_frames(tmp_path / "m", 3, manifest={}, skip=(0, 1, 2))
    with pytest.raises(InputError, match="no frames named by"):
        encode_video(tmp_path / "m", tmp_path / "v.mp4", allow_gaps=True)


@pytest.mark.parametrize(
    ("manifest", "message"),
    [("{not json", "not valid JSON"), ('{"frame_count": 3}', "'frame_pattern': expected a frame pattern string"),
     ('{"frame_count": -1, "frame_pattern": "f{index}.png"}', "'frame_count' must be an integer"),
     ('{"frame_count": 2, "frame_pattern": "f{i}.png"}', r"expected only \{index\}.*got '\{i\}'"),
     ('{"frame_count": 2, "frame_pattern": "f{index}.png", "fps": 0}', "'fps' must be a positive")],
)
def test_broken_manifest(tmp_path, manifest, message):
    (tmp_path / "manifest.json").write_text(manifest)
    with pytest.raises(InputError, match=message):
        find_frames(tmp_path)


def test_rgba_and_16_bit_frames_are_encoded(tmp_path):
    (tmp_path / "f").mkdir()
    rgb = frame_image(0, 64, 48)
    Image.fromarray(np.dstack([rgb, np.full((48, 64), 90, np.uint8)])).save(tmp_path / "f" / "frame_000000.png")
    grey = (np.linspace(0, 65535, 64)[None].repeat(48, 0)).astype(np.uint16)
    Image.fromarray(grey).save(tmp_path / "f" / "frame_000001.png")
    frames, _ = read_video(encode_video(tmp_path / "f", tmp_path / "v.mp4"))
    assert psnr(frames[0], rgb) >= 35  # alpha dropped, colour kept
    assert psnr(frames[1], np.repeat((grey >> 8).astype(np.uint8)[..., None], 3, axis=2)) >= 35


# --- output files ------------------------------------------------------------------------------------------


def test_existing_output_needs_overwrite(tmp_path):
    write_frames(tmp_path / "f", 3)
    (tmp_path / "v.mp4").write_bytes(b"old")
    with pytest.raises(InputError, match=r"v\.mp4' exists.*--overwrite"):
        encode_video(tmp_path / "f", tmp_path / "v.mp4")
    assert (tmp_path / "v.mp4").read_bytes() == b"old"
    encode_video(tmp_path / "f", tmp_path / "v.mp4", overwrite=True)
    assert len(read_video(tmp_path / "v.mp4")[0]) == 3


def test_failed_encode_leaves_no_partial_video_and_keeps_the_old_one(tmp_path):
    write_frames(tmp_path / "f", 8)
    broken = tmp_path / "f" / "frame_000005.png"
    broken.write_bytes(broken.read_bytes()[:-200])  # the header is fine, the pixels are cut off
    out = tmp_path / "out"
    out.mkdir()
    (out / "v.mp4").write_bytes(b"old")
    for name in ("v.mp4", "new.mp4", "new.gif"):
        with pytest.raises(VideoError, match=r"frame_000005\.png"):
            encode_video(tmp_path / "f", out / name, overwrite=True)
    assert sorted(p.name for p in out.iterdir()) == ["v.mp4"]
    assert (out / "v.mp4").read_bytes() == b"old"


def test_ffmpeg_failure_reports_its_log_and_leaves_nothing(tmp_path, monkeypatch):
    write_frames(tmp_path / "f", 30)
    fake = tmp_path / "ffmpeg"
    fake.write_text("#!/bin/sh\nhead -c 1000 >/dev/null\necho 'Conversion failed: disk on fire' >&2\nexit 3\n")
    fake.chmod(0o755)
    monkeypatch.setattr("imageio_ffmpeg.get_ffmpeg_exe", lambda: str(fake))
    (tmp_path / "out").mkdir()
    with pytest.raises(VideoError, match=r"ffmpeg failed \(exit status 3\).*\n.*disk on fire"):
        encode_video(tmp_path / "f", tmp_path / "out" / "v.mp4")
    assert list((tmp_path / "out").iterdir()) == []


def test_output_folder_is_created(tmp_path):
    write_frames(tmp_path / "f", 2)
    assert encode_video(tmp_path / "f", tmp_path / "a" / "b" / "v.mp4").is_file()


@pytest.mark.parametrize(
    ("options", "message"),
    [({"fps": 0}, "fps must be a positive number, got 0"), ({"fps": float("nan")}, "fps must be a positive"),
     ({"crf": 52}, r"crf must be an integer in 0\.\.51 for \.mp4, got 52"), ({"crf": 1.5}, "crf must be"),
     ({"repeat": 0}, "repeat must be an integer >= 1, got 0"), ({"scale": 0}, r"scale must be a number in \(0, 8\]"),
     ({"width": 1}, r"width must be an integer number of pixels in \[2, 16384\], got 1"),
     ({"scale": 0.5, "width": 32}, "give scale or width, not both")],
)
def test_bad_options(tmp_path, options, message):
    write_frames(tmp_path / "f", 2)
    with pytest.raises(InputError, match=message):
        encode_video(tmp_path / "f", tmp_path / "v.mp4", **options)


def test_webm_crf_range_is_vp9s(tmp_path):
    write_frames(tmp_path / "f", 2)
    assert encode_video(tmp_path / "f", tmp_path / "v.webm", crf=60).is_file()
    with pytest.raises(InputError, match=r"0\.\.63 for \.webm"):
        encode_video(tmp_path / "f", tmp_path / "w.webm", crf=64)


def test_unknown_format(tmp_path):
    write_frames(tmp_path / "f", 2)
    with pytest.raises(InputError, match=r"unknown video format '\.avi', expected one of \.mp4, \.webm, \.gif"):
        encode_video(tmp_path / "f", tmp_path / "v.avi")


# --- contact sheet ----------------------------------------------------------------------------------------


def flat_frames(folder: Path, count: int, size: tuple[int, int] = (64, 48), **manifest) -> list[tuple]:
    """Frames of one flat colour each, so a thumbnail's centre tells which frame it shows."""
    folder.mkdir()
    colours = [(20 * i % 256, 255 - 20 * i % 256, 128) for i in range(count)]
    for i, colour in enumerate(colours):
        Image.new("RGB", size, colour).save(folder / f"frame_{i:06d}.png")
    if manifest:
        (folder / "manifest.json").write_text(json.dumps(
            {"frame_count": count, "frame_pattern": "frame_{index:06d}.png", **manifest}))
    return colours


def test_sheet_size_follows_count_and_thumbnail(tmp_path):
    colours = flat_frames(tmp_path / "f", 12, fps=24)
    sheet = contact_sheet(tmp_path / "f", tmp_path / "sheet.png", count=5, thumb=40)
    image = np.asarray(Image.open(sheet).convert("RGB"))
    # 5 thumbnails: 3 columns x 2 rows; 40 x 30 each (64:48), 16 px label strips, 4 px gaps
    assert image.shape == (2 * (30 + 16 + 4) + 4, 3 * (40 + 4) + 4, 3)
    # evenly spaced with both ends: frames 0, 3, 6, 8, 11 (linspace 0..11 in 5, rounded)
    for cell, frame in enumerate((0, 3, 6, 8, 11)):
        x, y = 4 + (cell % 3) * 44 + 20, 4 + (cell // 3) * 50 + 15
        assert tuple(image[y, x]) == pytest.approx(colours[frame], abs=2)
    assert np.abs(image[4 + 50 + 15, 4 + 2 * 44 + 20].astype(int) - 24).max() <= 1  # 6th cell: empty


def test_sheet_every_kth_frame(tmp_path):
    colours = flat_frames(tmp_path / "f", 12)
    image = np.asarray(Image.open(contact_sheet(tmp_path / "f", tmp_path / "s.png", every=4, thumb=32)))
    assert image.shape[:2] == (2 * (24 + 16 + 4) + 4, 2 * (32 + 4) + 4)  # frames 0, 4, 8 in 2 x 2
    assert tuple(image[4 + 44 + 12, 4 + 16][:3]) == pytest.approx(colours[8], abs=2)


def test_sheet_default_and_short_sequences(tmp_path):
    flat_frames(tmp_path / "f", 40)
    image = Image.open(contact_sheet(tmp_path / "f", tmp_path / "s.png", thumb=20))
    assert image.size == (4 * 24 + 4, 4 * (15 + 16 + 4) + 4)  # 16 frames: 4 x 4
    flat_frames(tmp_path / "g", 2)
    image = Image.open(contact_sheet(tmp_path / "g", tmp_path / "t.png", count=9, thumb=20))
    assert image.size == (2 * 24 + 4, 1 * (15 + 16 + 4) + 4)  # never more thumbnails than frames


def test_sheet_bad_input(tmp_path):
    flat_frames(tmp_path / "f", 3)
    with pytest.raises(InputError, match="not both"):
        contact_sheet(tmp_path / "f", tmp_path / "s.png", every=2, count=2)
    with pytest.raises(InputError, match="every must be an integer >= 1, got 0"):
        contact_sheet(tmp_path / "f", tmp_path / "s.png", every=0)
    with pytest.raises(InputError, match="thumb must be"):
        contact_sheet(tmp_path / "f", tmp_path / "s.png", thumb=4)
    with pytest.raises(InputError, match=r"expected a \.png or \.jpg"):
        contact_sheet(tmp_path / "f", tmp_path / "s.gif")
    (tmp_path / "s.png").write_bytes(b"old")
    with pytest.raises(InputError, match="exists"):
        contact_sheet(tmp_path / "f", tmp_path / "s.png")


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 500), count=st.integers(1, 60))
def test_sheet_picks_are_evenly_spaced_with_both_ends(n, count):
    picks = sheet_picks(n, count=count)
    assert picks[0] == 0
    assert picks[-1] == (n - 1 if count > 1 else 0)
    assert picks.size == min(n, count)
    assert np.all(np.diff(picks) >= 1)
    if picks.size > 2:
        gaps = np.diff(picks)
        assert gaps.max() - gaps.min() <= 1
    columns, rows = sheet_grid(picks.size)
    assert columns * rows >= picks.size > columns * (rows - 1)


# --- pipeline and CLI --------------------------------------------------------------------------------------


@settings(max_examples=25, deadline=None)
@given(items=st.lists(st.integers(), max_size=30), depth=st.integers(1, 6))
def test_prefetch_keeps_order(items, depth):
    assert list(prefetch(lambda v: v * 3 + 1, items, depth=depth)) == [v * 3 + 1 for v in items]


def test_prefetch_passes_errors_on():
    def fail_on_five(value):
        if value == 5:
            raise ValueError("five")
        return value

    seen = []
    with pytest.raises(ValueError, match="five"):
        seen.extend(prefetch(fail_on_five, range(10), depth=2))
    assert seen == [0, 1, 2, 3, 4]


def test_cli_video_and_sheet(tmp_path, capsys):
    write_frames(tmp_path / "f", 4, manifest={"fps": 10})
    assert main(["video", str(tmp_path / "f"), "-o", str(tmp_path / "v.gif"), "--repeat", "2", "--quiet"]) == 0
    assert len(read_gif(tmp_path / "v.gif")[0]) == 8
    assert main(["video", str(tmp_path / "f"), "-o", str(tmp_path / "v.gif")]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["video", str(tmp_path / "f"), "-o", str(tmp_path / "v.mp4"), "--fps", "5", "--crf", "23"]) == 0
    assert read_video(tmp_path / "v.mp4")[1] == pytest.approx(5)
    out = capsys.readouterr()
    assert out.out == f"video: {tmp_path / 'v.mp4'} ({(tmp_path / 'v.mp4').stat().st_size / 1000:.1f} kB)\n"
    assert "frame/s" not in out.err and "\r" not in out.err  # no progress bar into a log (stderr not a terminal)
    with pytest.raises(SystemExit, match="2"):
        main(["video", str(tmp_path / "f"), "-o", str(tmp_path / "x.mp4"), "--scale", "0.5", "--width", "9"])
    assert "not allowed with argument" in capsys.readouterr().err
    assert main(["sheet", str(tmp_path / "f"), "-o", str(tmp_path / "s.png"), "--count", "4", "--thumb", "32"]) == 0
    assert Image.open(tmp_path / "s.png").size == (2 * 36 + 4, 2 * (24 + 16 + 4) + 4)
    (tmp_path / "f" / "frame_000002.png").unlink()
    assert main(["video", str(tmp_path / "f"), "-o", str(tmp_path / "w.mp4")]) == 2
    assert "indices 2 " in capsys.readouterr().err
    assert main(["video", str(tmp_path / "f"), "-o", str(tmp_path / "w.mp4"), "--allow-gaps", "--quiet"]) == 0
