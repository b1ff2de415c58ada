"""Shared pytest set-up: the ``--update-golden`` option, and hypothesis profiles.

``--update-golden`` rewrites the golden files (tests/golden.py) instead of comparing. Under CI (``CI`` set)
hypothesis runs derandomized, so a submission's verdict does not depend on the examples one run happened to
draw; locally it keeps exploring new examples (and replays failures from its database).
"""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")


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
