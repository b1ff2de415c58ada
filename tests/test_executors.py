"""Rendering beyond one process: `--claim` with several processes on one directory, `--shard-from-env`, and the
Ray executor on a real local Ray instance (skipped with a reason when Ray is not installed). Every result must
equal one local render byte for byte."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import cli_command, run_cli
from factory import init_spec
from PIL import Image
from render_helpers import needs_gl

from flythrough.errors import InputError, RenderError

pytestmark = needs_gl
COUNT = 24
SIZE = (160, 120)


def _render_args(spec: Path, out_dir: Path, *extra: str) -> list[str]:
    """The arguments of the render every test here runs (after ``flythrough``)."""
    return ["render", str(spec), "-o", str(out_dir), "--size", f"{SIZE[0]}x{SIZE[1]}", "--frames", f"0:{COUNT}",
            *extra]


def _frames(out_dir: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out_dir.glob("frame_*.png"))}


def _rendered(stdout: str) -> int:
    match = re.search(r"(\d+) frame\(s\) rendered", stdout)
    assert match, stdout
    return int(match[1])


@pytest.fixture(scope="module")
def spec(tmp_path_factory) -> Path:
    return init_spec(tmp_path_factory.mktemp("spec"))


@pytest.fixture(scope="module")
def reference(spec, tmp_path_factory) -> dict[str, bytes]:
    out_dir = tmp_path_factory.mktemp("reference")
    done = run_cli(*_render_args(spec, out_dir), timeout=300)
    assert done.returncode == 0, done.stderr
    frames = _frames(out_dir)
    assert len(frames) == COUNT
    return frames


def test_three_claimants_render_every_frame_once(spec, reference, tmp_path):
    out_dir = tmp_path / "out"
    processes = [subprocess.Popen(cli_command(*_render_args(spec, out_dir, "--claim")), stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True) for _ in range(3)]
    results = [p.communicate(timeout=300) for p in processes]
    assert [p.returncode for p in processes] == [0, 0, 0], [err for _, err in results]
    counts = [_rendered(out) for out, _ in results]
    assert sum(counts) == COUNT, counts  # no frame rendered twice, none left out
    assert _frames(out_dir) == reference
    assert not list((out_dir / ".flythrough" / "claims").glob("*.claim"))  # every claim released


def _claim_of(out_dir: Path, pid: int, timeout: float = 120.0) -> Path:
    """Wait for a claim file of process `pid` (a whole one: claims are linked into place when written)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for path in (out_dir / ".flythrough" / "claims").glob("*.claim"):
            try:
                if json.loads(path.read_text())["pid"] == pid:
                    return path
            except (OSError, ValueError, KeyError):
                continue
        time.sleep(0.005)
    raise AssertionError(f"process {pid} made no claim in {timeout} s")


def test_a_killed_claimants_frames_are_redone(spec, reference, tmp_path):
    """The victim is killed as soon as it holds a claim, while the survivor is starting or running: the
    survivor takes the dead claimant's frames over (the victim starts first, so it always gets a claim)."""
    out_dir = tmp_path / "out"
    victim = subprocess.Popen(cli_command(*_render_args(spec, out_dir, "--claim")), stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE)
    _claim_of(out_dir, victim.pid, timeout=300)
    survivor = subprocess.Popen(cli_command(*_render_args(spec, out_dir, "--claim")), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
    victim.send_signal(signal.SIGKILL)
    victim.wait(timeout=60)
    _, err = survivor.communicate(timeout=300)
    assert survivor.returncode == 0, err
    assert _frames(out_dir) == reference


def test_a_claim_left_by_a_dead_process_is_recovered(spec, reference, tmp_path):
    """Deterministic twin of the test above: frame 5's claim belongs to a process that is gone, its frame was
    never written; a later claimant renders it too."""
    import socket

    out_dir = tmp_path / "out"
    first = run_cli(*_render_args(spec, out_dir, "--claim"), timeout=300)
    assert first.returncode == 0, first.stderr
    (out_dir / "frame_000005.png").unlink()
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    claim = out_dir / ".flythrough" / "claims" / "5.claim"
    claim.write_text(json.dumps({"host": socket.gethostname(), "pid": gone.pid, "time": 0}))
    again = run_cli(*_render_args(spec, out_dir, "--claim"), timeout=300)
    assert again.returncode == 0, again.stderr
    assert _rendered(again.stdout) == 1
    assert _frames(out_dir) == reference
    assert not claim.exists()


def test_claim_with_overwrite_is_refused(spec, tmp_path):
    done = run_cli(*_render_args(spec, tmp_path / "out", "--claim", "--overwrite"))
    assert done.returncode == 2
    assert "claim" in done.stderr and "Traceback" not in done.stderr


def test_shard_from_env_renders_that_share(spec, reference, tmp_path):
    env = {**os.environ, "SLURM_ARRAY_TASK_ID": "2", "SLURM_ARRAY_TASK_COUNT": "3", "SLURM_ARRAY_TASK_MIN": "1"}
    done = run_cli(*_render_args(spec, tmp_path / "out", "--shard-from-env"), timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    assert "shard 1/3 from SLURM_ARRAY_TASK_ID=2" in done.stderr
    names = sorted(reference)[1::3]
    assert _frames(tmp_path / "out") == {name: reference[name] for name in names}


def test_ray_flags_need_the_ray_executor(spec, tmp_path):
    done = run_cli(*_render_args(spec, tmp_path / "out", "--workers", "2"))
    assert done.returncode == 2
    assert "--workers only apply with --executor ray" in done.stderr


def test_missing_ray_says_how_to_install(monkeypatch):
    from flythrough.run.ray import import_ray

    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(InputError, match=r"pip install 'flythrough\[ray\]'"):
        import_ray()


# ---------------------------------------------------------------------------------------------------------------
# Ray: a real local instance, shared by the tests of this module


@pytest.fixture(scope="module")
def ray_instance():
    os.environ.setdefault("RAY_AUTH_MODE", "disabled")  # a throw-away local instance; Ray reads it on import
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'flythrough[ray]')")
    from ray import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the test's actor classes travel by value
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()


def _render_with(executor, out_dir: Path):
    from render_helpers import render_poses

    from flythrough.animation.camera import shot_poses
    from flythrough.scene.scene import load_scene
    from flythrough.spec import load_spec

    shot = load_spec(out_dir.parent / "shot.toml")
    poses = shot_poses(shot)
    scene = load_scene(shot.scene.mesh, shot.scene.builtin, background=shot.scene.background,
                       ambient=shot.scene.ambient, lights=shot.scene.lights, up=shot.scene.up)
    return render_poses(scene, poses.camera_to_world, poses.fov, width=SIZE[0], height=SIZE[1], out_dir=out_dir,
                         pattern=shot.output.pattern, fps=shot.output.fps, frames=f"0:{COUNT}", quiet=True,
                         executor=executor)


@pytest.fixture
def workdir(spec, tmp_path) -> Path:
    (tmp_path / "shot.toml").write_text(spec.read_text())
    return tmp_path


def test_ray_render_equals_a_local_render(ray_instance, workdir, reference):
    from flythrough.run.ray import RayExecutor, RayOptions

    result = _render_with(RayExecutor(RayOptions(workers=2)), workdir / "out")
    assert sorted(result.rendered) == list(range(COUNT))
    assert _frames(workdir / "out") == reference


@pytest.mark.parametrize("lens", ["equirectangular", "fisheye"])
def test_a_ray_render_of_a_panorama_equals_a_local_one(ray_instance, workdir, lens):
    """The lens travels with the job: each actor builds the frame's plan and resamples as this process does."""
    from render_helpers import render_poses

    from flythrough.animation.lens import Lens
    from flythrough.run.ray import RayExecutor, RayOptions
    from flythrough.scene.scene import load_scene

    scene = load_scene(None, "shapes")
    poses = np.repeat(np.eye(4)[None], 3, axis=0)
    poses[:, :3, 3] = [[0.0, 1.0, 4.0 + 0.5 * i] for i in range(3)]
    frames = {}
    for name, executor in (("local", None), ("ray", RayExecutor(RayOptions(workers=2)))):
        render_poses(scene, poses, 90.0, width=64, height=32, out_dir=workdir / name, quiet=True, lens=Lens(lens),
                     executor=executor)
        frames[name] = _frames(workdir / name)
    assert len(frames["local"]) == 3 and frames["ray"] == frames["local"]
    with Image.open(workdir / "ray" / "frame_000000.png") as image:
        assert np.asarray(image).std() > 10  # the shapes, not a blank frame


def _actor_classes():
    from flythrough.run.ray import FrameActor

    class DiesOnce(FrameActor):
        """Kills its own process (SIGKILL, its pid from itself) the first time it is handed frame 5."""

        marker: Path  # set by the test; travels with the class (pickled by value)

        def render(self, index):
            if index == 5 and not self.marker.exists():
                self.marker.write_text(str(os.getpid()))
                os.kill(os.getpid(), signal.SIGKILL)
            return super().render(index)

    class AlwaysFailsOn3(FrameActor):
        def render(self, index):
            if index == 3:
                raise ValueError("frame 3 cannot be drawn")
            return super().render(index)

    return DiesOnce, AlwaysFailsOn3


def test_a_killed_ray_actor_is_replaced(ray_instance, workdir, reference):
    from flythrough.run.ray import RayExecutor, RayOptions

    marker = workdir / "killed"
    dies_once, _ = _actor_classes()
    dies_once.marker = marker
    result = _render_with(RayExecutor(RayOptions(workers=2), actor=dies_once), workdir / "out")
    assert marker.exists()  # an actor really died
    assert sorted(result.rendered) == list(range(COUNT))  # every frame written exactly once
    assert _frames(workdir / "out") == reference


def test_a_frame_that_always_fails_is_reported_by_index(ray_instance, workdir, reference):
    from flythrough.run.ray import RayExecutor, RayOptions

    _, fails = _actor_classes()
    with pytest.raises(RenderError, match=r"1 frame\(s\) failed on 3 tries each: 3;"):
        _render_with(RayExecutor(RayOptions(workers=2), actor=fails), workdir / "out")
    written = _frames(workdir / "out")
    assert sorted(written) == sorted(name for name in reference if name != "frame_000003.png")
    assert all(written[name] == reference[name] for name in written)


def test_sigterm_stops_a_ray_render_cleanly(ray_instance, spec, tmp_path):
    """Ray's driver-side SIGTERM handler would kill the process on the spot; flythrough's own stops it like
    Ctrl-C: exit 143 with a message, the frames written so far whole, the next run resumes."""
    from flythrough.output.files import png_complete

    out_dir = tmp_path / "out"
    command = cli_command(*_render_args(spec, out_dir, "--executor", "ray", "--workers", "2", "--quiet"))
    command[command.index("--frames") + 1] = "0:180"
    command[command.index("--size") + 1] = "640x480"
    child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while len(list(out_dir.glob("frame_*.png"))) < 3 and child.poll() is None:
        assert time.monotonic() < deadline, "no frame written in 300 s"
        time.sleep(0.05)
    child.send_signal(signal.SIGTERM)
    _, err = child.communicate(timeout=120)
    assert child.returncode == 143, err
    assert "interrupted (SIGTERM)" in err and "Traceback" not in err
    frames = sorted(out_dir.glob("frame_*.png"))
    assert 3 <= len(frames) < 180
    assert all(png_complete(path, 640, 480) for path in frames)
