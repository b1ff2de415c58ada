"""Hostile input, without OpenGL: frame patterns, planted manifests and symlinks, sizes without bounds, values
that used to end in tracebacks. Each test hashes the sandbox before and after: nothing outside the output
directory may be created, changed or deleted."""

from __future__ import annotations

import contextlib
import json
import os
import re
import stat
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import cli_command, run_cli
from factory import write_spec
from PIL import Image
from sandbox import clean_error, outside, peak_rss, snapshot

from flythrough.errors import InputError, RenderError, SceneError, SceneWarning, SpecError, quoted
from flythrough.limits import MAX_FRAMES, MAX_SPEC_BYTES
from flythrough.output.directory import RenderDirectory
from flythrough.output.manifest import make_manifest
from flythrough.pattern import check_pattern
from flythrough.safeio import atomic_output, confine, write_atomic
from flythrough.scene.load import scene_bounds
from flythrough.spec import load_spec

SPEC = """
[scene]
builtin = "shapes"
[output]
width = 32
height = 24
fps = 10
frames = 3
pattern = "frame_{index:06d}.png"
[path]
target = [0.0, 0.5, 0.0]
[path.position]
keys = [[0.0, 2.0, 8.0], [8.0, 2.0, 0.0], [0.0, 2.0, -8.0]]
"""


# --- 1. every frame name is a plain file name in the output directory --------------------------------------

HOSTILE_PATTERNS = {
    "index as a character (47 is '/')": "x{index:c}.png",
    "attribute access": "{index.real}.png",
    "fill and alignment, a huge width": "{index:>999999999}.png",
    "a width just too wide": "{index:>99999}.png",
    "a folder": "../frame_{index}.png",
    "an absolute path": "/tmp/frame_{index}.png",
    "a NUL byte": "frame_{index}\x00.png",
    "no index": "frame.png",
    "another field": "frame_{i}.png",
    "not a png": "frame_{index}.jpg",
    "a hidden name": ".frame_{index}.png",
    "too long": "f" * 250 + "{index}.png",
    "a conversion": "{index!r}.png",
}


@pytest.mark.parametrize("pattern", list(HOSTILE_PATTERNS.values()), ids=list(HOSTILE_PATTERNS))
def test_validate_and_render_refuse_the_same_patterns(tmp_path, pattern):
    """One check for the spec and the renderer: what validate accepts, render accepts, and vice versa."""
    escaped = json.dumps(pattern)
    spec = write_spec(tmp_path, SPEC, replace={'"frame_{index:06d}.png"': escaped})
    before = snapshot(tmp_path)
    with pytest.raises(SpecError, match=r"output\.pattern: expected"):
        load_spec(spec)
    with pytest.raises(InputError, match="frame pattern"):
        check_pattern(pattern, count=3)
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("pattern", ["frame_{index}.png", "f{index:06d}.png", "shot-{index:03}.PNG",
                                     "{index:020d}_{index}.png", "{{x}}_{index:d}.png"])
def test_plain_index_patterns_are_accepted_and_name_plain_files(pattern):
    assert check_pattern(pattern, count=MAX_FRAMES) == pattern
    for index in (0, 47, MAX_FRAMES - 1):
        name = pattern.format(index=index)
        assert "/" not in name and not name.startswith(".") and len(name.encode()) <= 255


def test_validate_cli_refuses_a_character_pattern_leaving_nothing(tmp_path):
    spec = write_spec(tmp_path, SPEC, replace={'"frame_{index:06d}.png"': '"x{index:c}.png"'})
    before = snapshot(tmp_path)
    result = run_cli("validate", spec)
    clean_error(result, 2, "output.pattern", "{index:c}")
    assert snapshot(tmp_path) == before


# --- 1. a manifest in the output directory is untrusted input ----------------------------------------------


def _planted(out_dir: Path, **fields: object) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest = {"hash": "0" * 64, "frame_count": 3, "frame_pattern": "frame_{index:06d}.png", "fps": 10} | fields
    (out_dir / "manifest.json").write_text(json.dumps(manifest))


@pytest.mark.parametrize(("fields", "message"), [
    ({"frame_pattern": "../victim_{index}.png"}, "without folders"),
    ({"frame_pattern": "/tmp/victim_{index}.png"}, "without folders"),
    ({"frame_pattern": "{index:c}.png"}, "only {index}"),
    ({"frame_pattern": "w{index:>99999999}.png"}, "only {index}"),
    ({"frame_pattern": "x" * 10_000 + "{index}.png"}, "at most 200 characters"),
    ({"frame_count": 10**9}, "'frame_count' must be an integer in"),
    ({"frame_count": True}, "'frame_count'"),
    ({"fps": float("nan")}, "'fps'"),
    ({"depth": {"format": "npy", "pattern": "../../{index}.npy"}}, "'depth'"),
    ({"frames": [{"index": 99}]}, "'frames'"),
])
def test_a_planted_manifest_is_validated_like_a_spec(tmp_path, fields, message):
    out_dir = tmp_path / "out"
    _planted(out_dir, **fields)
    with pytest.raises(InputError, match=message.replace("{", r"\{").replace("}", r"\}")) as error:
        RenderDirectory(out_dir).read_manifest()
    assert len(str(error.value)) < 600  # quotes a 10 000-character pattern in at most ~200


def test_video_and_sheet_refuse_a_manifest_pointing_outside(tmp_path):
    victim = tmp_path / "victim_0.png"
    Image.new("RGB", (8, 8)).save(victim)
    out_dir = tmp_path / "out"
    _planted(out_dir, frame_pattern="../victim_{index}.png", frame_count=1)
    before = snapshot(tmp_path)
    for command in (("video", out_dir, "-o", tmp_path / "v.mp4"), ("sheet", out_dir, "-o", tmp_path / "s.png")):
        clean_error(run_cli(*command), 2, "frame_pattern", "without folders")
    assert snapshot(tmp_path) == before


def test_overwrite_replaces_a_manifest_that_is_not_json_and_deletes_nothing(tmp_path):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    (out_dir / "manifest.json").write_text("{ not json")
    (out_dir / "notes.txt").write_text("mine")
    manifest = make_manifest(shot="a" * 64, description={"frame_count": 2, "frame_pattern": "f_{index}.png",
                                                         "width": 4, "height": 4, "depth": None}, fps=10.0)
    with pytest.raises(InputError, match=r"not valid JSON.*remove it or use --overwrite"), \
            RenderDirectory(out_dir).session(manifest):
        pass
    with RenderDirectory(out_dir).session(manifest, overwrite=True) as session:
        session.accept(0, {"color": b"png"})
    assert json.loads((out_dir / "manifest.json").read_text())["hash"] == "a" * 64
    assert (out_dir / "notes.txt").read_text() == "mine" and (out_dir / "f_0.png").read_bytes() == b"png"


# --- 2. symlinks -------------------------------------------------------------------------------------------


def _manifest(pattern: str = "f_{index}.png") -> dict:
    description = {"frame_count": 2, "frame_pattern": pattern, "width": 4, "height": 4, "depth": None}
    return make_manifest(shot="b" * 64, description=description, fps=10.0)


@pytest.mark.parametrize("plant", ["frame", "state dir", "dangling lock", "progress log", "manifest"])
def test_planted_symlinks_are_never_followed(tmp_path, plant):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    out_dir = tmp_path / "out"
    (out_dir / ".flythrough").mkdir(parents=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    links = {
        "frame": (out_dir / "f_0.png", victim),
        "state dir": (out_dir / ".flythrough", elsewhere),
        "dangling lock": (out_dir / ".flythrough" / "lock", tmp_path / "created-by-lock"),
        "progress log": (out_dir / ".flythrough" / "progress-all.jsonl", victim),
        "manifest": (out_dir / "manifest.json", victim),
    }
    link, target = links[plant]
    if plant == "state dir":
        link.rmdir()
    link.symlink_to(target)
    before = snapshot(tmp_path)
    with pytest.raises(InputError, match=r"symbolic link|not a regular|not a directory|follow"), \
            RenderDirectory(out_dir).session(_manifest(), overwrite=True) as session:
        session.accept(0, {"color": b"png"})
    changed = outside(before, snapshot(tmp_path), "out")
    assert changed == {}, changed
    assert victim.read_text() == "precious" and not (tmp_path / "created-by-lock").exists()
    assert list(elsewhere.iterdir()) == []


def test_write_atomic_uses_fresh_exclusive_names_and_refuses_a_symlink(tmp_path, monkeypatch):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    names = []
    real_open = os.open

    def spy(path, flags, *args):
        names.append(Path(path).name)
        assert flags & os.O_EXCL and flags & os.O_NOFOLLOW and flags & os.O_CREAT
        return real_open(path, flags, *args)

    monkeypatch.setattr("flythrough.safeio.os.open", spy)
    write_atomic(tmp_path / "a.txt", "one")
    write_atomic(tmp_path / "a.txt", b"two")
    assert len(set(names)) == 2 and (tmp_path / "a.txt").read_text() == "two"
    (tmp_path / "link.txt").symlink_to(victim)
    with pytest.raises(InputError, match="symbolic link"):
        write_atomic(tmp_path / "link.txt", "evil")
    with pytest.raises(InputError, match="exists"):
        write_atomic(tmp_path / "a.txt", "three", overwrite=False)
    assert victim.read_text() == "precious" and (tmp_path / "a.txt").read_text() == "two"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "link.txt", "victim"]


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o077])
def test_outputs_honour_the_umask(tmp_path, umask):
    previous = os.umask(umask)
    try:
        write_atomic(tmp_path / "text.json", "{}")
        with atomic_output(tmp_path / "video.mp4") as partial:
            partial.write_bytes(b"video")
    finally:
        os.umask(previous)
    for name in ("text.json", "video.mp4"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o666 & ~umask, name


@pytest.mark.parametrize("command", ["poses", "init"])
def test_text_outputs_refuse_a_symlink_even_with_overwrite(tmp_path, command):
    spec = write_spec(tmp_path, SPEC)
    dangling = tmp_path / "out.json"
    dangling.symlink_to(tmp_path / "would-be-created")
    before = snapshot(tmp_path)
    args = ("poses", spec, "-o", dangling) if command == "poses" else ("init", "shapes", "-o", dangling)
    clean_error(run_cli(*args, "--overwrite"), 2, "symbolic link")
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("name", ["../up.png", "/abs.png", "a/../../b.png", "", "a\x00.png", "x" * 300])
def test_confine_refuses_names_that_leave_the_directory(tmp_path, name):
    with pytest.raises(InputError):
        confine(tmp_path, name)


# --- 2./5. the directory lock is taken before the manifest is read ------------------------------------------


def test_a_running_render_of_another_shot_is_not_taken_over(tmp_path):
    """The race of two renders started at the same instant, made deterministic: while one session holds the
    directory (no frame written yet), a session of a different shot is refused, even with overwrite."""
    other = _manifest() | {"hash": "c" * 64}
    with RenderDirectory(tmp_path).session(_manifest()):
        for overwrite in (False, True):
            with pytest.raises(RenderError, match="being rendered by another process for a different shot"), \
                    RenderDirectory(tmp_path).session(other, overwrite=overwrite):
                pass
    assert json.loads((tmp_path / "manifest.json").read_text())["hash"] == "b" * 64
    with RenderDirectory(tmp_path).session(other):  # once it is done, an empty directory may be taken
        pass
    assert json.loads((tmp_path / "manifest.json").read_text())["hash"] == "c" * 64


# --- 3. bounded memory and time ---------------------------------------------------------------------------

HUGE = {
    "frames = 10**9": ({"frames = 3": "frames = 1000000000"}, "output.frames"),
    "duration = 1e12": ({"frames = 3": "duration = 1e12"}, "output.duration"),
    "a coordinate of 1e154": ({"[0.0, 2.0, 8.0]": "[1e154, 2.0, 8.0]"}, "path.position.keys[0]"),
    "a coordinate of 1e150": ({"[0.0, 2.0, 8.0]": "[1e150, 2.0, 8.0]"}, "path.position.keys[0]"),
    "a very wide pattern": ({'"frame_{index:06d}.png"': '"{index:>999999999}.png"'}, "output.pattern"),
}


@pytest.mark.parametrize("case", list(HUGE))
def test_huge_requests_are_refused_naming_the_field(tmp_path, case):
    replace, field = HUGE[case]
    spec = write_spec(tmp_path, SPEC, replace=replace)
    before = snapshot(tmp_path)
    with pytest.raises(SpecError, match=re.escape(field)):
        load_spec(spec)
    assert snapshot(tmp_path) == before


#: Peak memory of a command that refuses its input: the interpreter and the libraries it imports, no more.
SMALL_RSS = 400 * 2**20


@pytest.mark.parametrize("case", ["frames = 10**9", "a coordinate of 1e154", "a million keys", "manifest"])
def test_huge_requests_are_refused_in_bounded_memory(tmp_path, case):
    if case == "manifest":
        _planted(tmp_path / "out", frame_count=10**9)
        args = ("video", tmp_path / "out", "-o", tmp_path / "v.mp4")
        field = "'frame_count' must be an integer in [0, 100000]"
    elif case == "a million keys":
        keys = ", ".join(f"[{i}, 1, 2]" for i in range(1_300_000))
        args = ("validate", write_spec(tmp_path, SPEC,
                                       replace={"[[0.0, 2.0, 8.0], [8.0, 2.0, 0.0], [0.0, 2.0, -8.0]]": f"[{keys}]"}))
        field = "larger than"
    else:
        replace, field = HUGE[case]
        args = ("validate", write_spec(tmp_path, SPEC, replace=replace))
    before = snapshot(tmp_path)
    result, peak = peak_rss(*args, timeout=60)
    clean_error(result, 2, field)
    assert peak < SMALL_RSS, f"{peak / 2**20:.0f} MiB"
    assert snapshot(tmp_path) == before


def test_a_million_keys_are_refused_before_parsing(tmp_path):
    keys = ", ".join(f"[{i}, 1, 2]" for i in range(1_300_000))
    spec = write_spec(tmp_path, SPEC, replace={"[[0.0, 2.0, 8.0], [8.0, 2.0, 0.0], [0.0, 2.0, -8.0]]": f"[{keys}]"})
    assert spec.stat().st_size > MAX_SPEC_BYTES
    with pytest.raises(SpecError, match=f"larger than {MAX_SPEC_BYTES} bytes"):
        load_spec(spec)
    keys = ", ".join(f"[{i}, 1, 2]" for i in range(10_002))
    spec = write_spec(tmp_path, SPEC, replace={"[[0.0, 2.0, 8.0], [8.0, 2.0, 0.0], [0.0, 2.0, -8.0]]": f"[{keys}]"})
    with pytest.raises(SpecError, match=r"path.position.keys: 10002 entries; at most 10000 keys"):
        load_spec(spec)


def test_arc_length_stops_on_non_finite_speed_naming_channel_and_segment():
    from flythrough.animation.rig import Rig
    from flythrough.errors import TimingError
    from flythrough.spec import CameraPath, PointChannel

    keys = [(0.0, 0.0, 0.0), (1e200, 0.0, 0.0), (0.0, 1e200, 0.0)]  # past the spec's limit: a library caller
    position = PointChannel.model_construct(keys=keys, kind="catmull-rom", times=None, timing=None)
    path = CameraPath.model_construct(closed=False, timing=None, sync="keys", look=None, look_ahead=0.0,
                                      target=(0.0, 0.0, 0.0), position=position, look_at=None, up=None,
                                      roll=None, fov=None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        with pytest.raises(TimingError, match=r"path.position: the speed is not finite on segment \d \(from key"):
            Rig(path, duration=1.0)


# --- 4. no traceback where a clean error belongs -------------------------------------------------------------


def test_toml_nested_1000_deep_is_a_spec_error(tmp_path):
    spec = tmp_path / "deep.toml"
    spec.write_text(SPEC + "\n[extra]\nvalue = " + "[" * 1000 + "]" * 1000 + "\n")
    with pytest.raises(SpecError, match="nested deeper"):
        load_spec(spec)
    spec.write_text(SPEC + "\n[extra]\nvalue = " + "[" * 40 + "]" * 40 + "\n")
    with pytest.raises(SpecError, match="nested deeper than 16"):
        load_spec(spec)


@pytest.mark.parametrize("where", ["scene.mesh", "render MESH", "init MESH"])
def test_a_file_name_over_255_bytes_is_a_clean_error(tmp_path, where):
    name = "m" * 300 + ".ply"
    spec = write_spec(tmp_path, SPEC, replace={'builtin = "shapes"': f'mesh = "{name}"'})
    before = snapshot(tmp_path)
    args = {"scene.mesh": ("validate", spec), "render MESH": ("render", name),
            "init MESH": ("init", name, "-o", tmp_path / "x.toml")}[where]
    clean_error(run_cli(*args, cwd=tmp_path), 2, "304 bytes long")
    assert snapshot(tmp_path) == before


def test_error_messages_quote_at_most_about_200_characters(tmp_path):
    spec = write_spec(tmp_path, SPEC, replace={'[path.position]': f'[path.position]\nkind = "{"k" * 2_000_000}"',
                                               "frame_{index:06d}.png": "p" * 1_000_000 + "{index}.png",
                                               'builtin = "shapes"': f'builtin = "{"b" * 500_000}"'})
    with pytest.raises(SpecError) as error:
        load_spec(spec)
    message = str(error.value)
    assert "unknown curve kind" in message and "output.pattern" in message and "scene.builtin" in message
    assert len(message) < 1500, len(message)
    assert quoted("x" * 10**6).endswith("(1000000 long)") and len(quoted("x" * 10**6)) < 220


def _bomb(path: Path) -> None:
    """A small PNG whose header claims more pixels than Pillow decodes safely (a 1-bit 20000 x 10000)."""
    Image.new("1", (20_000, 10_000)).save(path)


@pytest.mark.parametrize("command", ["video", "sheet"])
def test_a_decompression_bomb_frame_is_a_clean_error(tmp_path, command):
    frames = tmp_path / "frames"
    frames.mkdir()
    Image.new("RGB", (16, 16)).save(frames / "frame_000000.png")
    _bomb(frames / "frame_000001.png")
    before = snapshot(tmp_path)
    output = tmp_path / ("v.mp4" if command == "video" else "s.png")
    clean_error(run_cli(command, frames, "-o", output), 2, "frame_000001.png", "too large to decode safely")
    assert snapshot(tmp_path) == before


# --- 5. signals: video stopped leaves no encoder and no partial behind ------------------------------------


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(p) for p in text.split()]


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


def _is_ffmpeg(pid: int) -> bool:
    """Whether process ``pid`` runs ffmpeg already (not Python between fork and exec)."""
    try:
        return "ffmpeg" in os.readlink(f"/proc/{pid}/exe")
    except OSError:
        return False


def _wait_for(condition, seconds: float, what: str) -> None:
    """Poll ``condition()`` until it holds; fail naming ``what`` after ``seconds``."""
    import time

    deadline = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < deadline, f"{what} (waited {seconds:g} s)"
        time.sleep(0.02)


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc to find ffmpeg")
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGKILL"])
def test_a_stopped_video_takes_ffmpeg_with_it_and_the_next_run_cleans_up(tmp_path, sig):
    """Waits for states, never for a time: the signal goes when ffmpeg runs (exec'd, not a forked Python) and
    has written to the partial, so frames are flowing; every wait is bounded and the process is killed if the
    test fails, so a stuck encode fails this test instead of hanging the suite."""
    import signal

    frames = tmp_path / "frames"
    frames.mkdir()
    noise = np.random.default_rng(0).integers(0, 256, (240, 320, 3), dtype=np.uint8)
    for i in range(8):
        Image.fromarray(np.roll(noise, 40 * i, axis=1)).save(frames / f"frame_{i:06d}.png")
    out = tmp_path / "out"
    process = subprocess.Popen(cli_command("video", frames, "-o", out / "v.mp4", "--repeat", "10000", "--quiet"),
                               stderr=subprocess.PIPE, text=True)
    encoder: list[int] = []
    try:
        def encoding() -> bool:  # ffmpeg runs and has written to the partial (80 000 frames to go)
            assert process.poll() is None, process.communicate()
            encoder[:] = [pid for pid in _children(process.pid) if _is_ffmpeg(pid)]
            return bool(encoder) and any(p.stat().st_size for p in out.glob(".v.mp4.*.tmp"))

        _wait_for(encoding, 120, "ffmpeg never started writing")
        process.send_signal(getattr(signal, sig))
        _, stderr = process.communicate(timeout=120)
        # the kernel delivers the parent-death signal as the parent exits
        _wait_for(lambda: not any(_alive(pid) for pid in encoder), 60, "ffmpeg outlived flythrough")
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate(timeout=60)
        for pid in encoder:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
    if sig == "SIGTERM":
        assert process.returncode == 143 and "interrupted (SIGTERM)" in stderr and "Traceback" not in stderr, stderr
        assert sorted(p.name for p in out.iterdir()) == []
    else:
        assert process.returncode == -signal.SIGKILL
        assert len(list(out.glob(".v.mp4.*.tmp"))) == 1  # the stale partial, until the next run
    done = run_cli("video", frames, "-o", out / "v.gif", "--quiet")
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in out.iterdir()) == ["v.gif"]  # stale partials and palettes removed


def test_a_stop_while_ffmpeg_starts_still_ends_it(tmp_path, monkeypatch):
    """A SIGTERM taken while Popen is starting ffmpeg (the window the test above cannot aim at) is held until
    the encoder is known, then ends it like any other stop: no ffmpeg left, no partial."""
    import signal

    from flythrough.output import video
    from flythrough.stops import Terminated, clear, handle

    frames = tmp_path / "frames"
    frames.mkdir()
    for i in range(2):
        Image.new("RGB", (16, 16)).save(frames / f"frame_{i:06d}.png")
    started = []
    popen = subprocess.Popen

    def stopped_meanwhile(command, *args, **kwargs):
        child = popen(command, *args, **kwargs)
        if "rawvideo" in command:  # the encoder, not imageio-ffmpeg's probe of its binary
            started.append(child)
            signal.raise_signal(signal.SIGTERM)  # as if it came before Popen returned
        return child

    monkeypatch.setattr(video.subprocess, "Popen", stopped_meanwhile)
    previous = signal.signal(signal.SIGTERM, handle)
    try:
        with pytest.raises(Terminated):
            video.encode_video(frames, tmp_path / "out" / "v.mp4")
    finally:
        signal.signal(signal.SIGTERM, previous)
        clear()  # as the command line does when a command ends
    assert started and started[0].poll() is not None  # ended and reaped
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == []


_BLOCKED_FEED = """
import os, signal, subprocess, sys, threading, time
from flythrough.output.video import _feed
helper = threading.Thread(target=time.sleep, args=(120,), daemon=True)
helper.start()  # takes SIGTERM: the main thread blocks it below, as when a library thread is handed the signal
child = subprocess.Popen(["sleep", "120"], stdin=subprocess.PIPE)  # an encoder that never reads
signal.signal(signal.SIGTERM, lambda *_: (child.kill(), child.wait(), sys.exit(143)))
signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
os.set_blocking(child.stdin.fileno(), False)
print("feeding", flush=True)
try:
    _feed(child, memoryview(bytes(1 << 20)), stall_after=%s)
except Exception as error:
    print(error, file=sys.stderr)
    sys.exit(1)
finally:
    child.kill()
    child.wait()
"""


def test_a_stop_handled_by_another_thread_ends_a_write_to_a_stuck_encoder():
    """The hang seen under load: the signal's C handler ran on another thread, so the main thread, blocked in a
    write to an ffmpeg that reads nothing, never returned to run the Python handler. The feed waits in slices
    of 0.1 s, so the pending handler runs and the process ends at once."""
    import signal
    import sys

    process = subprocess.Popen([sys.executable, "-c", _BLOCKED_FEED % "600"], stdout=subprocess.PIPE, text=True)
    try:
        assert process.stdout.readline().strip() == "feeding"
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=30) == 143
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=30)


def test_an_encoder_that_takes_nothing_is_a_clean_error():
    import sys

    result = subprocess.run([sys.executable, "-c", _BLOCKED_FEED % "0.5"], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 1 and "ffmpeg took no frame data for 0.5 s" in result.stderr, result.stderr


# --- 6. consistency: scene files -----------------------------------------------------------------------------


def test_gltf_that_is_not_json_or_has_a_short_buffer_says_so(tmp_path):
    (tmp_path / "model.gltf").write_text("this is not json")
    with pytest.raises(SceneError, match="not a glTF file, it is not valid JSON"):
        scene_bounds(tmp_path / "model.gltf")
    gltf = {"asset": {"version": "2.0"}, "buffers": [{"uri": "data.bin", "byteLength": 100}]}
    (tmp_path / "short.gltf").write_text(json.dumps(gltf))
    (tmp_path / "data.bin").write_bytes(b"123")
    with pytest.raises(SceneError, match=r"buffer 0 'data.bin' holds 3 bytes but the file declares 100"):
        scene_bounds(tmp_path / "short.gltf")


def test_a_ply_whose_faces_all_hold_nan_warns_naming_the_file(tmp_path):
    import trimesh

    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
    vertices[0] = np.nan
    trimesh.Trimesh(vertices, [[0, 1, 2], [0, 2, 3]], process=False).export(tmp_path / "nan.ply")
    with pytest.warns(SceneWarning, match=r"nan\.ply'?: every face has NaN"), pytest.raises(SceneError,
                                                                                         match="no triangles"):
        scene_bounds(tmp_path / "nan.ply")


def test_a_texture_too_large_to_load_warns_naming_the_mesh(tmp_path):
    import trimesh

    box = trimesh.creation.box()
    uv = np.random.default_rng(0).random((len(box.vertices), 2))
    box.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.new("RGB", (4, 4)))
    box.export(tmp_path / "box.obj", include_texture=True)
    texture = next(tmp_path.glob("*.png"))
    _bomb(texture)
    with pytest.warns(SceneWarning, match=r"box\.obj'?: failed to load image \(DecompressionBombError"):
        bounds = scene_bounds(tmp_path / "box.obj")
    np.testing.assert_allclose(bounds, [[-0.5] * 3, [0.5] * 3])

