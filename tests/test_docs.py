"""The docs hold what the code does: the spec reference is the one the models write, and every example marked
``<!-- runnable -->`` runs (in a scratch folder with a copy of scenes/, each block bounded in time)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from render_helpers import needs_gl

from flythrough.spec.reference import spec_reference

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
_RUNNABLE = re.compile(r"^<!-- runnable -->\n```sh\n(.*?)^```", re.M | re.S)


def runnable_blocks() -> list[tuple[str, str]]:
    """(where, script) of every shell block marked runnable in the README and docs/."""
    return [(f"{path.relative_to(REPO)}#{i}", match[1]) for path in DOCS
            for i, match in enumerate(_RUNNABLE.finditer(path.read_text(encoding="utf-8")))]


def test_the_spec_reference_is_the_one_the_models_write():
    on_disk = (REPO / "docs" / "spec.md").read_text(encoding="utf-8")
    assert on_disk == spec_reference(), "docs/spec.md is out of date: run `make docs`"


def test_the_reference_documents_every_field():
    text = spec_reference()
    assert "|  |" not in text.replace("| — |", "")  # no field without its doc
    for field in ("`mesh`", "`fov`", "`timing`", "`relative_to`", "`forward_axis`", "`tension`", "`sampler`"):
        assert field in text
    assert text.count("| `target` |") == 2  # [path] and [[objects]], once each


def test_the_readme_fits_on_a_page_and_speaks_to_users():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 300
    for text in (readme, *(p.read_text(encoding="utf-8") for p in DOCS[1:])):
        for internal in ("the lecture", "the issue", "load average", "not met yet", "pip install 'flythrough"):
            assert internal not in text


def test_there_are_runnable_examples():
    assert len(runnable_blocks()) >= 3


@pytest.mark.parametrize(("where", "script"), [pytest.param(w, s, id=w, marks=needs_gl) for w, s in runnable_blocks()])
def test_a_runnable_example_runs(tmp_path, where, script):
    shutil.copytree(REPO / "scenes", tmp_path / "scenes")
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))}
    result = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=tmp_path, env=env, capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, f"{where} failed:\n{script}\n{result.stdout[-2000:]}\n{result.stderr[-2000:]}"
    assert "Traceback" not in result.stderr
