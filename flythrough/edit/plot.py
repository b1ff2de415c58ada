"""The editor's timing plot: speed, clearance and turn rate at every frame of the production, with the
timeline's cursor, as viser's uPlot chart takes them (the same quantities ``preview --timing`` draws)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flythrough.run.pipeline import Production


@dataclass(frozen=True)
class TimingSeries:
    """time (N,) seconds; speed (N,) scene units per second of the camera; clearance (N,) its distance to the
    scene (nan: not measured or no geometry); turn (N,) the view's turn rate, degrees per second (nan: none)."""

    time: np.ndarray
    speed: np.ndarray
    clearance: np.ndarray
    turn: np.ndarray


def timing_series(production: Production) -> TimingSeries:
    """The plot's series of a production (a one-frame shot has speed 0)."""
    poses = production.poses
    count = len(poses)
    speed = np.linalg.norm(np.gradient(poses.position, poses.time, axis=0), axis=1) if count > 1 else np.zeros(count)
    clearance = np.full(count, np.nan) if production.clearance is None else np.asarray(production.clearance, float)
    clearance = np.where(np.isfinite(clearance), clearance, np.nan)
    turns = production.turns
    turn = np.full(count, np.nan) if turns is None else np.asarray(turns.rate.rate, dtype=np.float64)
    return TimingSeries(time=np.asarray(poses.time, dtype=np.float64), speed=speed, clearance=clearance, turn=turn)


def uplot_data(series: TimingSeries, frame: int) -> tuple[np.ndarray, ...]:
    """(time, speed, clearance, turn, cursor): the cursor a dot on the speed curve at ``frame``, nan elsewhere."""
    cursor = np.full(len(series.time), np.nan)
    if len(cursor):
        cursor[int(np.clip(frame, 0, len(cursor) - 1))] = series.speed[int(np.clip(frame, 0, len(cursor) - 1))]
    return series.time, series.speed, series.clearance, series.turn, cursor
