"""Rendering beyond one process: `--claim` with several processes on one directory, and `--shard-from-env`
(the Ray executor: tests/test_ray.py). Every result must equal one local render byte for byte."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_helpers import cli_command, frame_bytes, reference_frames, run_cli
from render_helpers import needs_gl

pytestmark = needs_gl
COUNT = 24
SIZE = (160, 120)


def _render_args(spec: Path, out_dir: Path, *extra: str) -> list[str]:
    """The arguments of the render every test here runs (after ``flythrough``)."""
    return ["render", str(spec), "-o", str(out_dir), "--size", f"{SIZE[0]}x{SIZE[1]}", "--frames", f"0:{COUNT}",
            *extra]


def _rendered(stdout: str) -> int:
    match = re.search(r"(\d+) frame\(s\) rendered", stdout)
    assert match, stdout
    return int(match[1])


@pytest.fixture(scope="module")
def reference(spec, tmp_path_factory) -> dict[str, bytes]:
    out_dir = tmp_path_factory.mktemp("reference")
    return reference_frames(_render_args(spec, out_dir), out_dir, count=COUNT)[1]


def test_three_claimants_render_every_frame_once(spec, reference, tmp_path):
    out_dir = tmp_path / "out"
    processes = [subprocess.Popen(cli_command(*_render_args(spec, out_dir, "--claim")), stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True) for _ in range(3)]
    results = [p.communicate(timeout=300) for p in processes]
    assert [p.returncode for p in processes] == [0, 0, 0], [err for _, err in results]
    counts = [_rendered(out) for out, _ in results]
    assert sum(counts) == COUNT, counts  # no frame rendered twice, none left out
    assert frame_bytes(out_dir) == reference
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
    assert frame_bytes(out_dir) == reference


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
    assert frame_bytes(out_dir) == reference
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
    assert frame_bytes(tmp_path / "out") == {name: reference[name] for name in names}
