"""Datasets on every executor: ``render --dataset`` split over two concurrent processes (``--shard I/N``,
``--shard-from-env``, ``--claim``) or rendered on Ray actors writes the same files, byte for byte, as one local
run (the whole tree but the processes' own logs in ``.flythrough/``), and ``transforms.json`` is rewritten under
the directory's lock, so a shard finishing late never drops the frames of one that finished meanwhile."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_helpers import cli_command, run_cli
from factory import write_spec
from render_helpers import needs_gl

pytestmark = needs_gl

SPEC = """
[scene]
builtin = "traffic"
[output]
width = 128
height = 72
fps = 4
duration = 2.0
[path]
target = "object:car"
[path.position]
keys = [[-6, 3, 7], [4, 3, 6]]
[[objects]]
name = "car"
forward_axis = "+x"
look = "ahead"
[objects.position]
kind = "linear"
keys = [[-6, 0, 0], [4, 0, 1]]
"""
COUNT = 8
DATASET = ("--quiet", "--dataset", "nerfstudio", "--masks", "--depth", "--normals", "npy", "--points", "500",
           "--split", "0.5,0.25,0.25")


def _tree(out_dir: Path) -> dict[str, bytes]:
    """Every file of a render directory by its relative name, but the per-process state in .flythrough/."""
    return {str(p.relative_to(out_dir)): p.read_bytes() for p in sorted(out_dir.rglob("*"))
            if p.is_file() and ".flythrough" not in p.relative_to(out_dir).parts}


def _together(commands: list[tuple[list[str], dict | None]], timeout: float = 300) -> None:
    """Start every (command, environment) at once and wait for all of them; each must succeed."""
    processes = [subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                 for command, env in commands]
    try:
        results = [p.communicate(timeout=timeout) for p in processes]
    finally:
        for p in processes:
            if p.poll() is None:
                p.kill()
    assert [p.returncode for p in processes] == [0] * len(processes), [err for _, err in results]


@pytest.fixture(scope="module")
def spec(tmp_path_factory) -> Path:
    return write_spec(tmp_path_factory.mktemp("spec"), SPEC)


@pytest.fixture(scope="module")
def reference(spec, tmp_path_factory) -> dict[str, bytes]:
    out_dir = tmp_path_factory.mktemp("local")
    done = run_cli("render", spec, "-o", out_dir, *DATASET, timeout=300)
    assert done.returncode == 0, done.stderr
    tree = _tree(out_dir)
    assert sum(name.startswith("masks/frame_") for name in tree) == COUNT
    assert {"transforms.json", "sparse_pc.ply", "masks/legend.json", "manifest.json"} <= set(tree)
    return tree


@pytest.mark.parametrize("how", ["shard", "shard-from-env", "claim"])
def test_two_processes_write_the_local_tree(spec, reference, tmp_path, how):
    out_dir = tmp_path / "out"
    commands = []
    for i in range(2):
        flags, env = {"shard": ([f"--shard={i}/2"], None), "claim": (["--claim"], None),
                      "shard-from-env": (["--shard-from-env"], {**os.environ, "FLYTHROUGH_SHARD": f"{i}/2"})}[how]
        commands.append((cli_command("render", spec, "-o", out_dir, *DATASET, *flags), env))
    _together(commands)
    assert _tree(out_dir) == reference
    if how == "claim":
        assert not list((out_dir / ".flythrough" / "dataset" / "claims").glob("*.claim"))  # every claim released


@pytest.mark.xdist_group("ray")  # one Ray instance at a time (tests/conftest.py)
def test_ray_writes_the_local_tree(spec, reference, tmp_path):
    pytest.importorskip("ray")
    env = {**os.environ, "RAY_AUTH_MODE": "disabled"}
    done = run_cli("render", spec, "-o", tmp_path / "out", *DATASET, "--executor", "ray", "--address", "auto",
                   "--workers", "2", env=env, timeout=600)
    assert done.returncode == 0, done.stderr
    assert _tree(tmp_path / "out") == reference


# Shard 0 of 2 with one step slowed: once it has listed its frames (under the directory's lock, in the new code)
# it says so in INSIDE and waits for GO before writing transforms.json.
_SLOW_SHARD = """
import sys, time
from pathlib import Path
import flythrough.run.dataset as dataset
inside, go = Path(sys.argv[1]), Path(sys.argv[2])
listed = dataset.transforms
def transforms(*args, **kwargs):
    inside.write_text("listed")
    deadline = time.monotonic() + 120
    while not go.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    return listed(*args, **kwargs)
dataset.transforms = transforms
from flythrough.cli import main
sys.exit(main(sys.argv[3:]))
"""


def test_a_shard_finishing_meanwhile_is_not_lost(spec, reference, tmp_path):
    """Shard 0 stops between listing its frames and writing transforms.json; shard 1 starts then. Without the
    lock shard 1 would write its listing first and shard 0's late write would drop shard 1's frames; with it
    shard 1 waits, then lists every frame on disk."""
    out_dir, inside, go = tmp_path / "out", tmp_path / "inside", tmp_path / "go"
    slow = subprocess.Popen([sys.executable, "-c", _SLOW_SHARD, str(inside), str(go), "render", str(spec), "-o",
                             str(out_dir), *DATASET, "--shard", "0/2"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    fast = None
    try:
        deadline = time.monotonic() + 120
        while not inside.exists() and slow.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert inside.exists(), slow.communicate(timeout=10)
        fast = subprocess.Popen(cli_command("render", spec, "-o", out_dir, *DATASET, "--shard", "1/2"),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        with pytest.raises(subprocess.TimeoutExpired):  # it waits for the lock (unlocked, it would be done)
            fast.wait(timeout=15)
        go.write_text("go")
        assert slow.wait(timeout=120) == 0, slow.communicate()
        assert fast.wait(timeout=120) == 0, fast.communicate()
    finally:
        go.write_text("go")
        for process in (slow, fast):
            if process is not None and process.poll() is None:
                process.kill()
                process.wait()
    assert _tree(out_dir) == reference


def test_the_passes_go_where_the_frames_went():
    """Ray's frames get Ray's passes (on pass actors, with the same options); every other render's are local."""
    from flythrough.run.dataset import LocalPasses, PassActor, pass_executor
    from flythrough.run.ray import RayExecutor, RayOptions

    options = RayOptions(address="ray://head:10001", workers=3)
    passes = pass_executor(RayExecutor(options, quiet=False))
    assert isinstance(passes, RayExecutor) and passes.actor is PassActor
    assert (passes.options, passes.quiet) == (options, False)
    assert isinstance(pass_executor(None), LocalPasses)
