"""Shared pytest set-up: the ``--update-golden`` option, hypothesis profiles, a cache folder of its own, and the suite's
wall time.

``--update-golden`` rewrites the golden files (tests/golden.py) instead of comparing. Under CI (``CI`` set)
hypothesis runs derandomized, so a submission's verdict does not depend on the examples one run happened to
draw; locally it keeps exploring new examples (and replays failures from its database). The wall time of the run is
printed at its end; a whole run (``make test``: no paths, no selection) also writes it to .bench/test-suite.json,
which ``make bench`` reports beside its own figures (goal: under 5 minutes).

``make test`` runs the suite on every core (pytest-xdist, ``-n auto --dist loadgroup``): each module's tests stay
on one worker, so its module-scoped fixtures (reference renders, a Ray cluster) are made once, and the tests
marked ``xdist_group("ray")`` share one worker across modules, so at most one Ray instance runs at a time, as in
a serial run. Each worker imports this file itself: its own cache folder, its own tmp_path root.
"""

from __future__ import annotations

import atexit
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")

# The user's cache of scene-only results (flythrough.output.cache): a fresh folder for this run, never the user's.
_CACHE_HOME = tempfile.mkdtemp(prefix="flythrough-test-cache-")
os.environ["XDG_CACHE_HOME"] = _CACHE_HOME
atexit.register(shutil.rmtree, _CACHE_HOME, ignore_errors=True)

SUITE_JSON = Path(__file__).resolve().parents[1] / ".bench" / "test-suite.json"
SUITE_GOAL_SECONDS = 300
_STARTED = pytest.StashKey[float]()


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--update-golden",
        action="store_true",
        default=False,
        help="rewrite the golden images and pose tables in tests/golden/ from this run instead of comparing",
    )


@pytest.fixture(scope="session")
def update_golden(request: pytest.FixtureRequest) -> bool:
    """Whether this run regenerates the golden files (only when asked with --update-golden)."""
    return bool(request.config.getoption("--update-golden"))


def _group(item: pytest.Item) -> str:
    mark = item.get_closest_marker("xdist_group")
    return mark.args[0] if mark.args else mark.kwargs["name"]


@pytest.hookimpl(tryfirst=True)  # before xdist's own hook reads the groups
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """A test without an ``xdist_group`` of its own is in its module's group (see the module docstring). Spread
    over workers, the groups holding a ``slow`` test start first (xdist hands groups out in collection order), so
    the longest (the Ray tests, the browser's) never run alone at the end; a serial run keeps the order."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::", 1)[0]))
    if getattr(config, "workerinput", None) is not None:
        slow = {_group(item) for item in items if item.get_closest_marker("slow")}
        items.sort(key=lambda item: _group(item) not in slow)  # stable: the order within a group is kept


def pytest_sessionstart(session: pytest.Session) -> None:
    session.config.stash[_STARTED] = time.perf_counter()


def pytest_terminal_summary(terminalreporter: object, exitstatus: int, config: pytest.Config) -> None:
    """The run's wall time; a whole, passing run of the suite also keeps it for ``make bench``."""
    seconds = time.perf_counter() - config.stash[_STARTED]
    whole = (config.args_source == pytest.Config.ArgsSource.TESTPATHS and not config.getoption("keyword")
             and not config.getoption("markexpr"))
    terminalreporter.write_line(f"test suite wall time: {seconds:.1f} s"
                                + (f" (goal < {SUITE_GOAL_SECONDS} s)" if whole else ""))
    if whole and exitstatus == 0:
        SUITE_JSON.parent.mkdir(parents=True, exist_ok=True)
        SUITE_JSON.write_text(json.dumps({"seconds": round(seconds, 3), "when": time.strftime(
            "%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "cpus": os.cpu_count()}) + "\n")


@pytest.fixture(scope="module")
def spec(tmp_path_factory) -> Path:
    """The spec ``flythrough init`` writes for the shapes scene, once per module: the shot the executor, resume
    and Ray tests render (a module's own ``spec`` fixture takes its place)."""
    from factory import init_spec

    return init_spec(tmp_path_factory.mktemp("spec"))
