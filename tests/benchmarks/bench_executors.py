"""Rendering beyond one process, measured in the same run (this machine is shared and noisy):

1. Ray's overhead on one machine: the same 120 frames at 640x360 of the built-in gallery rendered by
   ``render_frames`` with the local executor and with ``RayExecutor(workers=2)`` on a local Ray instance that
   is already up; throughput ratio local time / Ray time (goal: at least 0.85), and the instance's start-up time.
2. Dynamic claiming against static shards when one machine is slow: two processes render one directory, one of
   them throttled to half speed (SIGSTOP/SIGCONT every 50 ms, like a machine shared with another job); wall time
   of ``--claim`` over that of ``--shard 0/2`` + ``--shard 1/2``.
Prints numbers only; timings are never asserted.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

FRAMES, SIZE = 120, (640, 360)


def _job_inputs():
    from flythrough.animation.camera import orbit_shot, shot_poses
    from flythrough.scene.load import scene_bounds
    from flythrough.scene.scene import load_scene

    shot = orbit_shot(scene_bounds("gallery"), source=Path.cwd() / "gallery.toml", scene={"builtin": "gallery"})
    poses = shot_poses(shot)
    return load_scene(None, "gallery"), poses


def _render(out_dir: Path, executor) -> float:
    from render_helpers import render_poses

    scene, poses = _job_inputs()
    start = time.perf_counter()
    render_poses(scene, poses.camera_to_world, poses.fov, width=SIZE[0], height=SIZE[1], out_dir=out_dir,
                  frames=f"0:{FRAMES}", quiet=True, executor=executor)
    return time.perf_counter() - start


def test_ray_overhead_on_one_machine(figures):
    os.environ.setdefault("RAY_AUTH_MODE", "disabled")
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'flythrough[ray]')")
    from flythrough.run.ray import RayExecutor, RayOptions
    from flythrough.run.ray_cluster import on_this_machine

    with tempfile.TemporaryDirectory() as folder:
        local = _render(Path(folder) / "local", None)
        start = time.perf_counter()
        with on_this_machine(ray):  # flythrough's loopback-only settings, as for the instance it starts itself
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
        startup = time.perf_counter() - start
        try:
            on_ray = _render(Path(folder) / "ray", RayExecutor(RayOptions(workers=2)))
        finally:
            ray.shutdown()
        same = all((Path(folder) / "local" / p.name).read_bytes() == p.read_bytes()
                   for p in (Path(folder) / "ray").glob("frame_*.png"))
    print(f"\n{FRAMES} frames {SIZE[0]}x{SIZE[1]}: local {local:.2f} s ({FRAMES / local:.1f} fps), Ray 2 workers "
          f"{on_ray:.2f} s ({FRAMES / on_ray:.1f} fps, actor start-up included); throughput ratio Ray/local "
          f"{local / on_ray:.2f} (goal >= 0.85); local Ray instance start-up {startup:.2f} s; byte-identical: {same}")
    figures.add("executors: Ray 2 workers / local throughput", local / on_ray, "x", goal=">= 0.85")


def _throttle(process: subprocess.Popen, stop: threading.Event, period: float = 0.05) -> None:
    """Run `process` at half speed: stopped for `period`, running for `period`, until it ends or `stop`."""
    while process.poll() is None and not stop.is_set():
        try:
            os.kill(process.pid, signal.SIGSTOP)
            time.sleep(period)
            os.kill(process.pid, signal.SIGCONT)
        except ProcessLookupError:
            return
        time.sleep(period)


def _pair(spec: Path, out_dir: Path, first: list[str], second: list[str]) -> float:
    """Wall time of two renders of `spec` into `out_dir` started together, the second throttled."""
    command = [sys.executable, "-m", "flythrough", "render", str(spec), "-o", str(out_dir), "--quiet", "--size",
               f"{SIZE[0]}x{SIZE[1]}", "--frames", f"0:{FRAMES}"]
    start = time.perf_counter()
    fast = subprocess.Popen([*command, *first])
    slow = subprocess.Popen([*command, *second])
    stop = threading.Event()
    throttler = threading.Thread(target=_throttle, args=(slow, stop))
    throttler.start()
    try:
        assert fast.wait(timeout=1200) == 0 and slow.wait(timeout=1200) == 0
    finally:
        stop.set()
        throttler.join()
        for process in (fast, slow):
            if process.poll() is None:  # never leave a process stopped
                os.kill(process.pid, signal.SIGCONT)
    return time.perf_counter() - start


def test_claims_against_static_shards_with_a_slow_process(figures):
    with tempfile.TemporaryDirectory() as folder:
        spec = Path(folder) / "gallery.toml"
        made = subprocess.run([sys.executable, "-m", "flythrough", "init", "gallery", "-o", str(spec)],
                              capture_output=True, text=True, timeout=120)
        assert made.returncode == 0, made.stderr
        static = _pair(spec, Path(folder) / "static", ["--shard", "0/2"], ["--shard", "1/2"])
        claimed = _pair(spec, Path(folder) / "claimed", ["--claim"], ["--claim"])
    print(f"\n2 processes, one at half speed, {FRAMES} frames {SIZE[0]}x{SIZE[1]}: static shards {static:.2f} s, "
          f"--claim {claimed:.2f} s; wall-time ratio claim/static {claimed / static:.2f} (lower is better; "
          f"ideal for speeds 1 and 0.5: 0.67)")
    figures.add("executors: --claim / static shards wall time, one process at half speed", claimed / static, "x",
                goal="~0.67")
