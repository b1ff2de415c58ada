"""Runs of True in a boolean mask over samples or frames: where a condition holds, as [start, stop) index pairs."""

from __future__ import annotations

import numpy as np


def true_runs(mask: np.ndarray, *, by: np.ndarray | None = None) -> list[tuple[int, int]]:
    """[start, stop) of each run of consecutive True in ``mask`` (N,), in order.

    by : (N,) values that also end a run where they change between two True neighbours (e.g. which mesh is hit)
    """
    mask = np.asarray(mask, dtype=bool)
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    if by is not None:
        by = np.asarray(by)
        change = np.flatnonzero(mask[1:] & mask[:-1] & (by[1:] != by[:-1])) + 1
        starts, stops = np.sort(np.concatenate([starts, change])), np.sort(np.concatenate([stops, change]))
    return list(zip(starts.tolist(), stops.tolist(), strict=True))
