"""Shared pytest options: ``--update-golden`` rewrites the golden files (tests/golden.py) instead of comparing."""

from __future__ import annotations

import pytest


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
