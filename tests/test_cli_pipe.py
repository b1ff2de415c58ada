"""A reader that goes away (``flythrough validate --json | head -1``) stops the command quietly: no traceback."""

from __future__ import annotations

import subprocess
from pathlib import Path

from cli_helpers import cli_command

DEMO = Path(__file__).resolve().parents[1] / "scenes" / "demo" / "demo.toml"


def test_a_closed_pipe_ends_quietly_with_sigpipes_status():
    child = subprocess.Popen(cli_command("validate", DEMO, "--json"), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    child.stdout.close()  # the reader leaves before the summary is written
    _, err = child.communicate(timeout=300)
    assert child.returncode == 141, err
    assert b"Traceback" not in err and b"BrokenPipe" not in err
