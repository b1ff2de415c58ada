"""Start-up of the command (run by `make bench`): ``flythrough --help`` and ``flythrough CMD --help``.

Each is timed as a whole fresh process, best of REPEATS, beside a bare ``python -c pass`` measured in the same
run (the machine may be shared): the goal (issue 22) is under 0.3 s for every one, and the ratio to the bare
interpreter shows how much of it is flythrough's own.
"""

from __future__ import annotations

import subprocess
import sys
import time

from flythrough.cli import COMMANDS

REPEATS = 5
GOAL_SECONDS = 0.3


def _best(argv: list[str]) -> float:
    best = float("inf")
    for _ in range(REPEATS):
        start = time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, timeout=120)
        best = min(best, time.perf_counter() - start)
    return best


def test_help_starts_within_the_goal(figures):
    bare = _best([sys.executable, "-c", "pass"])
    print(f"\npython -c pass: {bare:.3f} s (baseline)")
    slowest = 0.0
    for words in ([], *([name] for name in COMMANDS)):
        seconds = _best([sys.executable, "-m", "flythrough", *words, "--help"])
        slowest = max(slowest, seconds)
        name = " ".join([*words, "--help"])
        print(f"flythrough {name}: {seconds:.3f} s ({seconds / bare:.1f}x the bare interpreter)")
        figures.add(f"startup: flythrough {name}", seconds, "s", goal=f"< {GOAL_SECONDS}")
    print(f"slowest: {slowest:.3f} s, goal < {GOAL_SECONDS} s")
    figures.add("startup: python -c pass (baseline)", bare, "s")
    figures.add("startup: slowest --help beyond the bare interpreter", slowest - bare, "s")
    assert slowest < GOAL_SECONDS
