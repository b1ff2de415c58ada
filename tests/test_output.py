"""Frame selection (--frames, --shard), atomic writes, PNG checks and the manifest's progress logs (no OpenGL)."""

from __future__ import annotations

import errno

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flythrough.errors import InputError, RenderError
from flythrough.output.files import encode_png, parse_frames, parse_shard, png_complete, select_frames
from flythrough.output.manifest import ProgressLog, progress_path, recorded_checksums, shot_hash
from flythrough.pattern import check_pattern
from flythrough.safeio import remove_stale_temps, write_atomic


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("0:240:10", list(range(0, 240, 10))),
        ("5:9", [5, 6, 7, 8]),
        ("295:", [295, 296, 297, 298, 299]),
        (":3", [0, 1, 2]),
        ("::100", [0, 100, 200]),
        ("42", [42]),
        ("-1", [299]),
        ("-3:", [297, 298, 299]),
    ],
)
def test_frames_follow_python_slices(text, expected):
    assert list(parse_frames(text, 300)) == expected


@pytest.mark.parametrize(
    ("text", "match"),
    [("a:b", "expected START:STOP"), ("1:2:0", "step must be a positive"), ("1:2:-1", "step"), ("300", "outside"),
     ("", "expected"), ("1:2:3:4", "expected"), ("10:5", "selects no frame: the shot's frames are 0:300"),
     ("400:500", "selects no frame"), ("-1:-5", "selects no frame")],
)
def test_bad_frames_are_input_errors_that_quote_the_option(text, match):
    with pytest.raises(InputError, match=match):
        parse_frames(text, 300)


@pytest.mark.parametrize(("text", "match"), [("3/3", "0 <= I < N"), ("1", "expected I/N"), ("-1/2", "expected"),
                                             ("0/0", "0 <= I < N")])
def test_bad_shards_are_input_errors(text, match):
    with pytest.raises(InputError, match=match):
        parse_shard(text)


@settings(max_examples=80, deadline=None)
@given(
    count=st.integers(1, 400),
    start=st.integers(0, 50),
    step=st.integers(1, 7),
    shards=st.integers(1, 9),
)
def test_shards_are_disjoint_and_cover_the_selection(count, start, step, shards):
    start = min(start, count - 1)  # an empty selection is refused (test above)
    selection = select_frames(count, frames=f"{start}::{step}")
    parts = [select_frames(count, frames=f"{start}::{step}", shard=f"{i}/{shards}") for i in range(shards)]
    joined = np.concatenate(parts)
    assert len(joined) == len(set(joined.tolist()))  # disjoint
    assert sorted(joined.tolist()) == selection.tolist()  # union is the selection
    sizes = [len(p) for p in parts]
    assert max(sizes) - min(sizes) <= 1  # balanced


def test_shard_tuple_and_string_agree():
    assert select_frames(20, shard=(1, 3)).tolist() == select_frames(20, shard="1/3").tolist() == [1, 4, 7, 10, 13,
                                                                                                      16, 19]


@pytest.mark.parametrize("pattern", ["frame.png", "frame_{i}.png", "sub/frame_{index}.png", "frame_{index}.jpg"])
def test_bad_patterns_are_refused(pattern):
    with pytest.raises(InputError, match="pattern"):
        check_pattern(pattern)


def test_png_round_trip_is_lossless(tmp_path):
    rng = np.random.default_rng(0)
    from PIL import Image

    for image in (rng.integers(0, 256, (7, 9, 3), dtype=np.uint8), rng.integers(0, 256, (7, 9, 4), dtype=np.uint8),
                  rng.integers(0, 65536, (7, 9), dtype=np.uint16)):
        path = tmp_path / "x.png"
        write_atomic(path, encode_png(image))
        np.testing.assert_array_equal(np.asarray(Image.open(path)), image)


def test_png_complete_detects_truncation_and_wrong_size(tmp_path):
    path = tmp_path / "frame.png"
    image = np.random.default_rng(1).integers(0, 256, (30, 40, 3), dtype=np.uint8)
    data = encode_png(image)
    path.write_bytes(data)
    assert png_complete(path, 40, 30)
    assert not png_complete(path, 30, 40)
    for cut in (len(data) - 1, len(data) - 13, len(data) // 2, 20):
        path.write_bytes(data[:cut])
        assert not png_complete(path, 40, 30), cut
    path.write_bytes(b"")
    assert not png_complete(path, 40, 30)
    assert not png_complete(tmp_path / "missing.png", 40, 30)


def test_write_atomic_on_a_full_disk_leaves_nothing(tmp_path, monkeypatch):
    import os

    real_write = os.write

    def full_disk(fd, data):
        if fd > 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(fd, data)

    monkeypatch.setattr("flythrough.safeio.os.write", full_disk)
    with pytest.raises(RenderError, match=r"frame\.png.*the disk is full"):
        write_atomic(tmp_path / "frame.png", b"data")
    assert list(tmp_path.iterdir()) == []


def test_stale_temporary_files_of_dead_processes_are_removed(tmp_path):
    import os
    import socket
    import subprocess
    import sys

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    host = socket.gethostname().replace(".", "-")[:32]
    stale = tmp_path / f".frame_000001.png.{host}.{int(dead.stdout)}.0123456789abcdef.tmp"
    alive = tmp_path / f".frame_000002.png.{host}.{os.getpid()}.0123456789abcdef.tmp"
    other_host = tmp_path / f".frame_000003.png.elsewhere-{host}.{int(dead.stdout)}.0123456789abcdef.tmp"
    for path in (stale, alive, other_host):
        path.write_bytes(b"partial")
    remove_stale_temps(tmp_path)
    assert not stale.exists() and alive.exists() and other_host.exists()


def test_progress_logs_merge_and_ignore_other_shots_and_cut_lines(tmp_path):
    (tmp_path / ".flythrough").mkdir()
    with ProgressLog(progress_path(tmp_path, (0, 2)), "A") as log:
        log.record(0, {"color": "c0"})
        log.record(2, {"color": "c2"})
    with ProgressLog(progress_path(tmp_path, (1, 2)), "A") as log:
        log.record(1, {"color": "c1"})
    with ProgressLog(progress_path(tmp_path, None), "B") as log:
        log.record(3, {"color": "other shot"})
    with open(progress_path(tmp_path, (1, 2)), "a") as handle:
        handle.write('{"hash": "A", "index": 5, "sha')  # a kill mid-line
    assert recorded_checksums(tmp_path, "A") == {0: {"color": "c0"}, 1: {"color": "c1"}, 2: {"color": "c2"}}
    assert progress_path(tmp_path, (0, 2)) != progress_path(tmp_path, (1, 2)) != progress_path(tmp_path, None)


def test_shot_hash_sees_poses_at_float32_precision_only():
    poses = np.tile(np.eye(4), (3, 1, 1))
    fov, near, far = np.full(3, 50.0), np.full(3, 0.1), np.full(3, 10.0)
    base = shot_hash({"width": 64}, poses, fov, near, far)
    assert shot_hash({"width": 64}, poses * (1 + 1e-12), fov, near, far) == base  # last-bit noise: same shot
    moved = poses.copy()
    moved[1, 0, 3] = 1e-3
    assert shot_hash({"width": 64}, moved, fov, near, far) != base
    assert shot_hash({"width": 65}, poses, fov, near, far) != base
    assert shot_hash({"width": 64}, poses, fov + 1e-3, near, far) != base
