"""The command line in a fresh interpreter, as a user runs it: ``python -m flythrough ...`` with this interpreter.

:func:`run_cli` runs a command to its end, its output captured as text, always with a timeout (a hung command
fails its test instead of stalling the suite); :func:`cli_command` is the same command for a test that starts
it with ``subprocess.Popen`` to signal, race or watch it; :func:`reference_frames` is a whole render other
renders of the same shot are compared with, byte for byte (:func:`frame_bytes`).
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path

#: Seconds a command may run before its test fails; renders of many frames pass more.
TIMEOUT = 120.0


def cli_command(*args: object) -> list[str]:
    """The argument vector of ``python -m flythrough ARGS``, every argument as text."""
    return [sys.executable, "-m", "flythrough", *map(str, args)]


def run_cli(*args: object, cwd: Path | None = None, env: Mapping[str, str] | None = None,
            timeout: float = TIMEOUT, check: bool = False) -> subprocess.CompletedProcess:
    """Run ``flythrough ARGS`` in a fresh interpreter and wait for it, capturing stdout and stderr as text;
    ``env`` (when given) replaces the environment, ``check`` raises on a non-zero exit status."""
    return subprocess.run(cli_command(*args), capture_output=True, text=True, timeout=timeout, cwd=cwd, env=env,
                          check=check)


def frame_bytes(out_dir: Path) -> dict[str, bytes]:
    """Every frame file's bytes by name: what a byte-for-byte comparison of two renders compares."""
    return {p.name: p.read_bytes() for p in sorted(Path(out_dir).glob("frame_*.png"))}


def reference_frames(args: list[str], out_dir: Path, *, count: int, timeout: float = 300.0
                     ) -> tuple[subprocess.CompletedProcess, dict[str, bytes]]:
    """``flythrough ARGS`` rendering ``count`` frames into ``out_dir`` in one go, checked whole: the command's
    outcome and its frames, the reference a test's other renders must equal."""
    done = run_cli(*args, timeout=timeout)
    assert done.returncode == 0, done.stderr
    frames = frame_bytes(out_dir)
    assert len(frames) == count, f"{len(frames)} of {count} frames in {out_dir}"
    return done, frames
