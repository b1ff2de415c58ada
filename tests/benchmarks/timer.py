"""Timing shared by the benchmarks: the best of several repeats, after one warm-up run."""

from __future__ import annotations

import time
from collections.abc import Callable


def best_time(function: Callable[[], object], repeats: int = 5) -> float:
    """Seconds of the fastest of ``repeats`` calls: the least disturbed by other load on a shared machine."""
    function()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)
