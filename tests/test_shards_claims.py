"""Shards from a batch system's environment and frame claims: the pure parts, no OpenGL."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from flythrough.errors import InputError
from flythrough.gl.platform import choose_egl_device
from flythrough.run.claims import FrameClaims
from flythrough.run.shards import shard_from_env


@pytest.mark.parametrize(
    ("env", "count", "expected", "source"),
    [
        ({"FLYTHROUGH_SHARD": "2/5"}, None, (2, 5), "FLYTHROUGH_SHARD=2/5"),
        ({"FLYTHROUGH_SHARD": "1/4", "SLURM_ARRAY_TASK_ID": "3", "SLURM_ARRAY_TASK_COUNT": "8"}, None, (1, 4),
         "FLYTHROUGH_SHARD"),
        ({"SLURM_ARRAY_TASK_ID": "3", "SLURM_ARRAY_TASK_COUNT": "8"}, None, (3, 8), "SLURM_ARRAY_TASK_ID=3"),
        ({"SLURM_ARRAY_TASK_ID": "8", "SLURM_ARRAY_TASK_COUNT": "8", "SLURM_ARRAY_TASK_MIN": "1"}, None, (7, 8),
         "SLURM_ARRAY_TASK_MIN=1"),
        ({"SLURM_ARRAY_TASK_ID": "12", "SLURM_ARRAY_TASK_COUNT": "4", "SLURM_ARRAY_TASK_MIN": "0",
          "SLURM_ARRAY_TASK_STEP": "4"}, 4, (3, 4), "SLURM_ARRAY_TASK_STEP=4"),
        ({"JOB_COMPLETION_INDEX": "0"}, 3, (0, 3), "JOB_COMPLETION_INDEX=0, --shard-count 3"),
        ({"JOB_COMPLETION_INDEX": "2"}, 3, (2, 3), "JOB_COMPLETION_INDEX=2"),
    ],
)
def test_shard_from_each_variable(env, count, expected, source):
    found = shard_from_env(env, shard_count=count)
    assert found.shard == expected
    assert source in found.describe()


@pytest.mark.parametrize(
    ("env", "count", "message"),
    [
        ({}, None, "none of FLYTHROUGH_SHARD"),
        ({"FLYTHROUGH_SHARD": "4/4"}, None, "0 <= I < N"),
        ({"SLURM_ARRAY_TASK_ID": "3"}, None, "SLURM_ARRAY_TASK_COUNT is not"),
        ({"SLURM_ARRAY_TASK_ID": "x", "SLURM_ARRAY_TASK_COUNT": "8"}, None, "not a non-negative integer"),
        ({"SLURM_ARRAY_TASK_ID": "9", "SLURM_ARRAY_TASK_COUNT": "8"}, None, "not one of the array's 8 tasks"),
        ({"SLURM_ARRAY_TASK_ID": "2", "SLURM_ARRAY_TASK_COUNT": "8"}, 4, "disagrees"),
        ({"JOB_COMPLETION_INDEX": "1"}, None, "pass --shard-count"),
        ({"JOB_COMPLETION_INDEX": "3"}, 3, "needs --shard-count > 3"),
    ],
)
def test_shard_from_env_refuses(env, count, message):
    with pytest.raises(InputError, match=message):
        shard_from_env(env, shard_count=count)


def test_egl_device_matches_cuda_ordinal_then_index():
    assert choose_egl_device([2, 0, 1], 0) == 1  # NVIDIA EGL enumerates in its own order
    assert choose_egl_device([None, None], 1) == 1  # no CUDA attribute: the GPU number as the index
    assert choose_egl_device([None], 3) == 0  # a single (software) device


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_claims_are_exclusive_and_released(tmp_path):
    with FrameClaims(tmp_path) as mine:
        assert mine.acquire(3)
        assert not mine.acquire(3)  # the same process cannot take it twice either
        assert mine.owner(3) == (mine.host, os.getpid())
        mine.release(3)
        assert mine.owner(3) is None
        assert mine.acquire(4)
    assert not (tmp_path / "claims" / "4.claim").exists()  # left at exit: removed


def test_a_dead_local_claimant_is_taken_over(tmp_path):
    with FrameClaims(tmp_path) as claims:
        path = tmp_path / "claims" / "7.claim"
        path.write_text(json.dumps({"host": claims.host, "pid": _dead_pid(), "time": 0}))
        assert claims.stale(7)
        assert claims.acquire(7)
        assert claims.owner(7) == (claims.host, os.getpid())


def test_a_live_claim_of_another_host_ages_by_its_heartbeat(tmp_path):
    with FrameClaims(tmp_path, stale_after=30.0) as claims:
        path = tmp_path / "claims" / "1.claim"
        path.write_text(json.dumps({"host": "elsewhere", "pid": 1, "time": 0}))
        assert not claims.acquire(1)
        old = time.time() - 31.0
        os.utime(path, (old, old))
        assert claims.acquire(1)


def test_heartbeat_keeps_own_claims_fresh(tmp_path):
    with FrameClaims(tmp_path, heartbeat=0.05) as claims:
        assert claims.acquire(0)
        path = tmp_path / "claims" / "0.claim"
        os.utime(path, (0, 0))
        deadline = time.monotonic() + 10
        while path.stat().st_mtime == 0 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert path.stat().st_mtime > 0


def test_claims_refuse_a_symlinked_folder(tmp_path):
    target = tmp_path / "elsewhere"
    target.mkdir()
    (tmp_path / "state").mkdir()
    (tmp_path / "state" / "claims").symlink_to(target)

    with pytest.raises(InputError, match="symbolic link"), FrameClaims(tmp_path / "state"):
        pass
    assert list(target.iterdir()) == []
