"""Runs of True in a mask (flythrough.animation.runs), against a plain loop."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from flythrough.animation.runs import true_runs


def runs_by_loop(mask: list[bool], by: list[int]) -> list[tuple[int, int]]:
    runs: list[list[int]] = []
    for i, value in enumerate(mask):
        if not value:
            continue
        if runs and runs[-1][1] == i and by[i] == by[i - 1]:
            runs[-1][1] = i + 1
        else:
            runs.append([i, i + 1])
    return [tuple(run) for run in runs]


def test_runs_are_start_stop_pairs():
    assert true_runs(np.array([0, 1, 1, 0, 1], dtype=bool)) == [(1, 3), (4, 5)]
    assert true_runs(np.array([True, True, True]), by=np.array([2, 2, 5])) == [(0, 2), (2, 3)]
    assert true_runs(np.zeros(0, dtype=bool)) == []


@given(st.lists(st.tuples(st.booleans(), st.integers(-1, 2)), max_size=40))
def test_runs_split_where_the_mask_or_the_value_changes(items):
    mask, by = [m for m, _ in items], [b for _, b in items]
    assert true_runs(np.array(mask, dtype=bool), by=np.array(by, dtype=int)) == runs_by_loop(mask, by)
    assert true_runs(np.array(mask, dtype=bool)) == runs_by_loop(mask, [0] * len(mask))
