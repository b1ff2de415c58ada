"""A hostile user's view of the file system: hash every file (and symlink) under a folder before and after.

The hardening tests plant victims and symlinks in a sandbox, run flythrough, and assert that nothing outside
the output directory was created, changed or deleted (and inside it, only what the test expects).
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

from cli_helpers import cli_command


def snapshot(root: Path) -> dict[str, str]:
    """{relative path: content hash, or "link -> target", or "dir"} of everything under ``root``."""
    found = {}
    for folder, dirs, files in os.walk(root, followlinks=False):
        for name in dirs + files:
            path = Path(folder) / name
            key = str(path.relative_to(root))
            if path.is_symlink():
                found[key] = f"link -> {os.readlink(path)}"
            elif path.is_dir():
                found[key] = "dir"
            else:
                found[key] = hashlib.sha256(path.read_bytes()).hexdigest()
    return found


def outside(before: dict[str, str], after: dict[str, str], inside: str) -> dict[str, tuple]:
    """What changed between two snapshots outside the folder ``inside`` (relative): {path: (before, after)}."""
    def keep(key: str) -> bool:
        return key != inside and not key.startswith(inside.rstrip("/") + "/")

    keys = {k for k in before.keys() | after.keys() if keep(k)}
    return {k: (before.get(k), after.get(k)) for k in sorted(keys) if before.get(k) != after.get(k)}


def clean_error(result: subprocess.CompletedProcess, status: int, *fragments: str) -> None:
    """Exit ``status``, one short message naming every fragment, no traceback."""
    assert result.returncode == status, (result.returncode, result.stderr[-2000:])
    assert "Traceback" not in result.stderr, result.stderr[-2000:]
    for fragment in fragments:
        assert fragment in result.stderr, (fragment, result.stderr[-2000:])


def peak_rss(*args: str, cwd: Path | None = None, timeout: float = 120) -> tuple[subprocess.CompletedProcess, int]:
    """Run the command line and measure its peak resident memory in bytes, from a fresh parent process (the
    test process's own RUSAGE_CHILDREN holds the peak of every child it ever ran)."""
    probe = ("import json, resource, subprocess, sys; r = subprocess.run(sys.argv[1:], capture_output=True, "
             "text=True); print(json.dumps([r.returncode, r.stdout, r.stderr, "
             "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss]))")
    command = cli_command(*args)
    measured = subprocess.run([sys.executable, "-c", probe, *command], capture_output=True, text=True,
                              timeout=timeout, cwd=cwd, check=True)
    status, stdout, stderr, kilobytes = json.loads(measured.stdout)
    return subprocess.CompletedProcess(command, status, stdout, stderr), kilobytes * 1024  # Linux: kB
