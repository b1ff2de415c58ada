"""360° video metadata (flythrough.output.spherical) read back by ffmpeg's own mp4 reader and by ours: mono and
top-bottom panoramas marked, the video itself untouched (the demo rendered as a 360° video:
tests/test_projection_render.py)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
from test_video import read_video, write_frames

from flythrough.errors import InputError, VideoError
from flythrough.output.spherical import read_spherical, write_spherical
from flythrough.output.video import encode_video


def _ffmpeg_side_data(path: Path) -> str:
    """What ffmpeg reports of the video stream (its "Side data" lists the spherical and stereo boxes)."""
    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True,
                           text=True, timeout=60)
    return probe.stderr


def test_an_equirectangular_render_encodes_a_marked_mp4(tmp_path):
    """The manifest's lens says equirectangular: encode_video marks the mp4 (V1 and V2) and the frames survive."""
    images = write_frames(tmp_path / "frames", 6, (128, 64), manifest={"fps": 12.0,
                                                                        "lens": {"projection": "equirectangular"}})
    video = encode_video(tmp_path / "frames", tmp_path / "pano.mp4")
    found = read_spherical(video)
    assert found["v2"] == {"stereo": "mono", "projection": "equirectangular", "source": "flythrough"}
    assert found["v1"]["ProjectionType"] == "equirectangular" and found["v1"]["Spherical"] == "true"
    report = _ffmpeg_side_data(video)
    assert "Spherical Mapping: equirectangular" in report, report
    frames, fps = read_video(video)
    assert len(frames) == 6 and fps == 12.0 and frames[0].shape == images[0].shape


def test_marking_moves_no_sample(tmp_path):
    """The boxes go into moov before the media (faststart): every chunk offset is shifted by as much, so the
    marked file decodes to exactly the pixels of the unmarked one."""
    write_frames(tmp_path / "frames", 8, (96, 48))
    plain = encode_video(tmp_path / "frames", tmp_path / "plain.mp4")
    marked = encode_video(tmp_path / "frames", tmp_path / "marked.mp4", spherical=True)
    assert read_spherical(plain) == {"v1": None, "v2": None}
    assert read_spherical(marked)["v2"]["projection"] == "equirectangular"
    for a, b in zip(read_video(plain)[0], read_video(marked)[0], strict=True):
        np.testing.assert_array_equal(a, b)
    assert marked.stat().st_size > plain.stat().st_size


def test_top_bottom_stereo_is_read_back_as_top_and_bottom(tmp_path):
    write_frames(tmp_path / "frames", 4, (128, 128), manifest={"lens": {"projection": "equirectangular",
                                                                          "stereo": "top-bottom", "ipd": 0.064}})
    video = encode_video(tmp_path / "frames", tmp_path / "ods.mp4")
    assert read_spherical(video)["v2"]["stereo"] == "top-bottom"
    assert read_spherical(video)["v1"]["StereoMode"] == "top-bottom"
    report = _ffmpeg_side_data(video)
    assert "top and bottom" in report.lower(), report
    write_spherical(video, stereo="mono")  # marking again replaces the boxes, never stacks them
    assert read_spherical(video)["v2"]["stereo"] == "mono"
    assert _ffmpeg_side_data(video).count("Spherical Mapping") == 1


def test_what_cannot_be_marked_is_refused(tmp_path):
    write_frames(tmp_path / "frames", 3, (64, 32))
    with pytest.raises(InputError, match="spherical-video metadata is written into mp4 files only"):
        encode_video(tmp_path / "frames", tmp_path / "pano.webm", spherical=True)
    assert not (tmp_path / "pano.webm").exists()
    text = tmp_path / "not.mp4"
    text.write_bytes(b"\0\0\0\x10ftypisom\0\0\0\0")
    with pytest.raises(VideoError, match="has no moov box"):
        write_spherical(text)
    with pytest.raises(InputError, match="stereo='sideways'"):
        write_spherical(text, stereo="sideways")


def test_a_panorama_encoded_as_webm_or_gif_is_said_to_play_flat(tmp_path, capsys):
    """Only the mp4 writer marks a 360° video: `flythrough video` says so for the other formats, and encodes."""
    from flythrough.cli import main

    write_frames(tmp_path / "frames", 4, (64, 32), manifest={"fps": 8.0, "lens": {"projection": "equirectangular"}})
    for name in ("pano.webm", "pano.gif"):
        assert main(["video", str(tmp_path / "frames"), "-o", str(tmp_path / name), "--quiet"]) == 0
        err = capsys.readouterr().err
        assert "frames are 360° panoramas, but only an .mp4 gets the spherical-video metadata" in err
        assert (tmp_path / name).stat().st_size > 0
    assert main(["video", str(tmp_path / "frames"), "-o", str(tmp_path / "pano.mp4"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert read_spherical(tmp_path / "pano.mp4")["v2"]["projection"] == "equirectangular"
