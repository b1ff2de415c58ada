"""Which share of a shot this process renders, read from a batch system's environment (``--shard-from-env``).

A Slurm job array, a Kubernetes Indexed Job or any launcher that sets one variable tells each process its
index; this module turns that into the ``(I, N)`` of ``--shard I/N`` and says which variables it used, so a
log shows why a process rendered the frames it did. Looked for in this order:

- ``FLYTHROUGH_SHARD=I/N``: explicit, wins over everything else;
- Slurm: ``SLURM_ARRAY_TASK_ID`` with ``SLURM_ARRAY_TASK_COUNT``, and ``SLURM_ARRAY_TASK_MIN`` and
  ``SLURM_ARRAY_TASK_STEP`` when set (``--array=1-8`` numbers its tasks from 1, ``--array=0-15:4`` steps by 4):
  I = (ID - MIN) / STEP, N = COUNT;
- Kubernetes Indexed Jobs: ``JOB_COMPLETION_INDEX`` (0-based) with N from ``--shard-count`` (the job's
  ``completions``; Kubernetes does not put it in the environment).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

from flythrough.errors import InputError
from flythrough.output.files import parse_shard


@dataclass(frozen=True)
class EnvShard:
    """A shard found in the environment: ``(index, count)`` and the variables it came from."""

    index: int
    count: int
    source: str

    @property
    def shard(self) -> tuple[int, int]:
        return self.index, self.count

    def describe(self) -> str:
        return f"shard {self.index}/{self.count} from {self.source}"


def _integer(env: Mapping[str, str], name: str) -> int:
    text = env[name].strip()
    if not re.fullmatch(r"[0-9]{1,18}", text):  # not str.isdigit(): '²' passes it, and int() fails on it
        raise InputError(f"--shard-from-env: {name}={env[name]!r} is not a non-negative integer")
    return int(text)


def shard_from_env(env: Mapping[str, str], *, shard_count: int | None = None) -> EnvShard:
    """The shard this process renders according to `env` (see the module's docstring for the order).

    shard_count : N for a Kubernetes Indexed Job (its ``completions``); with Slurm it must agree with
    ``SLURM_ARRAY_TASK_COUNT`` when given.
    """
    if shard_count is not None and shard_count < 1:
        raise InputError(f"--shard-count {shard_count}: expected a positive integer")
    if "FLYTHROUGH_SHARD" in env:
        index, count = parse_shard(env["FLYTHROUGH_SHARD"])
        return EnvShard(index, count, f"FLYTHROUGH_SHARD={env['FLYTHROUGH_SHARD'].strip()}")
    if "SLURM_ARRAY_TASK_ID" in env:
        if "SLURM_ARRAY_TASK_COUNT" not in env:
            raise InputError("--shard-from-env: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not "
                             "(is this a job array? sbatch --array=0-7)")
        task, count = _integer(env, "SLURM_ARRAY_TASK_ID"), _integer(env, "SLURM_ARRAY_TASK_COUNT")
        first = _integer(env, "SLURM_ARRAY_TASK_MIN") if "SLURM_ARRAY_TASK_MIN" in env else 0
        step = _integer(env, "SLURM_ARRAY_TASK_STEP") if "SLURM_ARRAY_TASK_STEP" in env else 1
        if shard_count is not None and shard_count != count:
            raise InputError(f"--shard-count {shard_count} disagrees with SLURM_ARRAY_TASK_COUNT={count}")
        index, off_step = divmod(task - first, max(step, 1))
        if count < 1 or step < 1 or off_step or not 0 <= index < count:
            raise InputError(f"--shard-from-env: SLURM_ARRAY_TASK_ID={task} is not one of the array's {count} "
                             f"tasks from SLURM_ARRAY_TASK_MIN={first} in steps of {step}; use a plain array such "
                             "as --array=0-7, or set FLYTHROUGH_SHARD=I/N")
        source = f"SLURM_ARRAY_TASK_ID={task}, SLURM_ARRAY_TASK_COUNT={count}"
        source += f", SLURM_ARRAY_TASK_MIN={first}" if first else ""
        source += f", SLURM_ARRAY_TASK_STEP={step}" if step != 1 else ""
        return EnvShard(index, count, source)
    if "JOB_COMPLETION_INDEX" in env:
        index = _integer(env, "JOB_COMPLETION_INDEX")
        if shard_count is None:
            raise InputError("--shard-from-env: JOB_COMPLETION_INDEX (a Kubernetes Indexed Job) gives no count; "
                             "pass --shard-count N with the job's completions")
        if index >= shard_count:
            raise InputError(f"--shard-from-env: JOB_COMPLETION_INDEX={index} needs --shard-count > {index}, "
                             f"got {shard_count}")
        return EnvShard(index, shard_count, f"JOB_COMPLETION_INDEX={index}, --shard-count {shard_count}")
    raise InputError("--shard-from-env: none of FLYTHROUGH_SHARD, SLURM_ARRAY_TASK_ID (Slurm job array) or "
                     "JOB_COMPLETION_INDEX (Kubernetes Indexed Job) is set")
