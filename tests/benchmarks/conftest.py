"""`make bench`: every benchmark's figures into one JSON file, beside the last run's, so a change can be compared.

A benchmark takes the ``figures`` fixture and calls ``figures.add(name, value, unit, goal=...)`` for each number it
prints. At the end of the session every figure goes to ``--bench-json`` (default ``.bench/latest.json``; the file
it replaces is kept as ``previous.json`` beside it) and the terminal summary lists each figure with its change
since that previous run. The test suite's own wall time, written by the last whole ``make test``
(tests/conftest.py), is carried in as a figure of its own.
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_JSON = ROOT / ".bench" / "latest.json"
SUITE_JSON = ROOT / ".bench" / "test-suite.json"  # written by tests/conftest.py after a whole `make test`


class Figures:
    """The figures of one benchmark session, in the order they were added: name -> value, unit, goal."""

    def __init__(self) -> None:
        self.values: dict[str, dict] = {}

    def add(self, name: str, value: float, unit: str, *, goal: str | None = None) -> None:
        """Record one figure (a ratio's unit is "x"); a name given twice keeps the last value."""
        self.values[name] = {"value": round(float(value), 6), "unit": unit, **({"goal": goal} if goal else {})}


_FIGURES = pytest.StashKey[Figures]()


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--bench-json", type=Path, default=DEFAULT_JSON,
                     help=f"where `make bench` writes its figures (default {DEFAULT_JSON.relative_to(ROOT)})")


@pytest.fixture
def figures(request: pytest.FixtureRequest) -> Figures:
    """The session's figures, for a benchmark to add to."""
    return request.config.stash.setdefault(_FIGURES, Figures())


def _suite_figure(figures: Figures) -> None:
    try:
        suite = json.loads(SUITE_JSON.read_text())
        figures.add("test suite: make test wall time (last whole run)", float(suite["seconds"]), "s",
                    goal="< 300")
    except (OSError, ValueError, KeyError, TypeError):
        return


def pytest_terminal_summary(terminalreporter: object, config: pytest.Config) -> None:
    figures = config.stash.get(_FIGURES, None)
    if figures is None or not figures.values:
        return
    _suite_figure(figures)
    target: Path = config.getoption("--bench-json")
    previous: dict = {}
    if target.is_file():
        try:
            previous = json.loads(target.read_text()).get("figures", {})
        except (OSError, ValueError, AttributeError):
            previous = {}
        target.replace(target.with_name("previous.json"))
    target.parent.mkdir(parents=True, exist_ok=True)
    record = {"when": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "machine": platform.node(),
              "cpus": os.cpu_count(), "load": os.getloadavg(), "figures": figures.values}
    target.write_text(json.dumps(record, indent=1) + "\n")
    write = terminalreporter.write_line
    write(f"\nbenchmark figures -> {target}")
    for name, figure in figures.values.items():
        before = previous.get(name, {}).get("value") if isinstance(previous.get(name), dict) else None
        change = f"  (last run {before:g})" if isinstance(before, (int, float)) else ""
        goal = f"  goal {figure['goal']}" if "goal" in figure else ""
        write(f"  {name}: {figure['value']:g} {figure['unit']}{goal}{change}")
