"""`flythrough render` as a user runs it: killed mid-render and resumed, interrupted with Ctrl-C or SIGTERM, and
split into concurrent shards; every result must equal one uninterrupted render, byte for byte. A stopped render
is held still at a known frame before the signal (no race with the render's speed, which made these tests flaky
under CPU load)."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_helpers import cli_command, frame_bytes, reference_frames, run_cli
from render_helpers import needs_gl

pytestmark = [*needs_gl, pytest.mark.slow]
FRAMES = "0:60"
COUNT = 60
SIZE = "320x180"


def _render_args(spec: Path, out_dir: Path, *extra: str) -> list[str]:
    """The arguments of the render every test here runs (after ``flythrough``)."""
    return ["render", str(spec), "-o", str(out_dir), "--size", SIZE, "--frames", FRAMES, *extra]


def _counts(stdout: str) -> tuple[int, int]:
    match = re.search(r"(\d+) frame\(s\) rendered, (\d+) already complete", stdout)
    assert match, stdout
    return int(match[1]), int(match[2])


@pytest.fixture(scope="module")
def reference(spec, tmp_path_factory) -> dict[str, bytes]:
    """The frames of one uninterrupted render."""
    out_dir = tmp_path_factory.mktemp("reference")
    done, frames = reference_frames(_render_args(spec, out_dir), out_dir, count=COUNT)
    assert _counts(done.stdout) == (COUNT, 0)
    return frames


#: The command line, run with its executor held still after a number of frames: the test waits for the file
#: that says so instead of racing the render (under CPU load, a render could finish between two polls).
_HOLD = """
import os, sys, time
from pathlib import Path
import flythrough.run.local
from flythrough.cli import main

flag, after = Path(sys.argv[1]), int(sys.argv[2])
frames = flythrough.run.local.LocalExecutor.frames

def held(self, job, indices):
    for done, frame in enumerate(frames(self, job, indices), start=1):
        yield frame
        if done == after:  # the driver has written and logged `after` frames; stop here until signalled
            flag.touch()
            while True:
                time.sleep(0.01)

flythrough.run.local.LocalExecutor.frames = held
sys.exit(main(sys.argv[3:]))
"""


def _default_sigint() -> None:
    """Give the child SIGINT's default action, as a shell gives its foreground job: a test suite started in the
    background (CI, `cmd &`) inherits SIGINT ignored, and Python then never raises KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_and_stop(spec: Path, out_dir: Path, sig: int, *, after: int = 8) -> subprocess.Popen:
    """Start a render, wait until exactly `after` frames are written and it is held still, then send `sig`."""
    flag = out_dir.parent / f"{out_dir.name}.held"
    command = [sys.executable, "-c", _HOLD, str(flag), str(after), *_render_args(spec, out_dir)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=_default_sigint)
    while not flag.exists():
        assert process.poll() is None, process.communicate()
        time.sleep(0.005)
    process.send_signal(sig)
    process.wait(timeout=120)
    return process


def test_killed_render_resumes_with_only_the_missing_frames(spec, reference, tmp_path):
    out_dir = tmp_path / "out"
    process = _start_and_stop(spec, out_dir, signal.SIGKILL)
    assert process.returncode == -signal.SIGKILL
    survivors = frame_bytes(out_dir)
    assert len(survivors) == 8
    assert all(reference[name] == data for name, data in survivors.items())  # no frame is truncated
    again = run_cli(*_render_args(spec, out_dir), timeout=300)
    assert again.returncode == 0, again.stderr
    assert _counts(again.stdout) == (COUNT - 8, 8)
    assert frame_bytes(out_dir) == reference
    assert not list(out_dir.glob(".*.tmp"))  # the killed process's temporary files are gone


@pytest.mark.parametrize(("sig", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_or_sigterm_exits_cleanly_and_the_rerun_resumes(spec, reference, tmp_path, sig, status):
    out_dir = tmp_path / "out"
    process = _start_and_stop(spec, out_dir, sig)
    _, stderr = process.communicate()
    assert process.returncode == status, stderr
    assert f"interrupted ({sig.name})" in stderr and "Traceback" not in stderr
    survivors = frame_bytes(out_dir)
    assert len(survivors) == 8 and all(reference[name] == data for name, data in survivors.items())
    assert not list(out_dir.glob(".*.tmp"))
    again = run_cli(*_render_args(spec, out_dir), timeout=300)
    assert _counts(again.stdout) == (COUNT - 8, 8)
    assert frame_bytes(out_dir) == reference


def test_concurrent_shards_fill_one_directory_without_overlap(spec, reference, tmp_path):
    shards = [subprocess.Popen(cli_command(*_render_args(spec, tmp_path, "--shard", f"{i}/3")),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in range(3)]
    outputs = [shard.communicate(timeout=300) for shard in shards]
    assert [shard.returncode for shard in shards] == [0, 0, 0], [err for _, err in outputs]
    counts = [_counts(out)[0] for out, _ in outputs]
    assert counts == [20, 20, 20]  # each rendered its own share, none rendered another's
    logs = sorted((tmp_path / ".flythrough").glob("progress-*.jsonl"))
    assert [log.name for log in logs] == [f"progress-{i}-of-3.jsonl" for i in range(3)]
    records = [[json.loads(line) for line in log.read_text().splitlines()] for log in logs]
    assert [r[0]["asked"] for r in records] == [list(range(i, COUNT, 3)) for i in range(3)]
    shares = [{r["index"] for r in log if "index" in r} for log in records]
    assert set.union(*shares) == set(range(COUNT)) and sum(map(len, shares)) == COUNT  # disjoint, complete
    assert frame_bytes(tmp_path) == reference


def test_partial_renders_and_a_missing_mesh_report_clearly(spec, tmp_path):
    missing = run_cli("render", tmp_path / "nope.glb", cwd=tmp_path)
    assert missing.returncode == 2
    assert "nope.glb" in missing.stderr and "Traceback" not in missing.stderr
    blocker = tmp_path / "file"
    blocker.write_text("")
    unwritable = run_cli(*_render_args(spec, blocker / "out"), timeout=300)
    assert unwritable.returncode == 1
    assert "cannot write to" in unwritable.stderr and "Traceback" not in unwritable.stderr
