"""``flythrough --help`` and ``flythrough CMD --help`` import none of the heavy libraries (issue 22): the
command list comes from a table, and each command imports its part of the library only when it runs."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from cli_helpers import run_cli

from flythrough.cli import COMMANDS

HEAVY = ("numpy", "scipy", "matplotlib", "trimesh", "pyrender", "OpenGL", "pydantic", "ray", "viser")

_PROBE = """
import contextlib, io, json, sys
from flythrough.cli import main
with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):
    main(sys.argv[1:])
print(json.dumps(sorted({name.split(".")[0] for name in sys.modules})))
"""


@pytest.mark.parametrize("words", [[], *([name] for name in COMMANDS)], ids=lambda w: " ".join(w) or "top")
def test_help_imports_no_heavy_library(words):
    done = subprocess.run([sys.executable, "-c", _PROBE, *words, "--help"], capture_output=True, text=True,
                          timeout=120, check=True)
    loaded = set(json.loads(done.stdout.strip().splitlines()[-1]))
    assert not loaded & set(HEAVY), f"flythrough {' '.join(words)} --help imported {sorted(loaded & set(HEAVY))}"


def test_every_command_is_listed_with_its_own_help_line():
    done = run_cli("--help", check=True)
    listed = " ".join(done.stdout.split())  # argparse wraps long lines
    for name, (_, summary) in COMMANDS.items():
        assert f"{name} {summary}" in listed


def test_the_plot_size_default_is_the_previews():
    from flythrough.cli.plots import DEFAULT_PLOT_SIZE
    from flythrough.preview.figure import DEFAULT_SIZE

    assert "{}x{}".format(*DEFAULT_SIZE) == DEFAULT_PLOT_SIZE
