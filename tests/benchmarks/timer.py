"""Timing shared by the benchmarks: the best of several repeats, after one warm-up run."""

from __future__ import annotations

import time
from collections.abc import Callable


def best_time(function: Callable[[], object], repeats: int = 5,
              clock: Callable[[], float] = time.perf_counter) -> float:
    """Seconds of the fastest of ``repeats`` calls: the least disturbed by other load on a shared machine.
    ``clock``: wall time by default; ``time.process_time`` counts the CPU seconds of every thread of this
    process instead, steadier when other processes share the cores."""
    function()
    times = []
    for _ in range(repeats):
        start = clock()
        function()
        times.append(clock() - start)
    return min(times)
