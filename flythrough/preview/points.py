"""Key points for ``flythrough curves``: a spec's position keys, a CSV of 2 or 3 columns, or a JSON list."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flythrough.errors import CurveError

#: File extensions read as each format; anything else is an error naming them.
FORMATS = {".toml": "spec", ".csv": "csv", ".json": "json"}


@dataclass(frozen=True)
class KeyPoints:
    """Points to draw under every family.

    points : (n, 2) or (n, 3) float
    closed : bool, whether the points form a loop (a spec's ``path.closed``)
    kind : str or None, the family the spec chose (None for CSV and JSON)
    options : that family's options as the spec gives them
    """

    points: np.ndarray
    closed: bool = False
    kind: str | None = None
    options: dict[str, object] = field(default_factory=dict)


def load_points(path: str | Path) -> KeyPoints:
    """Read key points from a spec (``.toml``), a CSV (``.csv``, header optional) or a JSON list (``.json``)."""
    path = Path(path)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise CurveError(f"{path}: points must come from a {', '.join(FORMATS)} file, got {path.suffix or 'none'!r}")
    if fmt == "spec":
        from flythrough.spec import load_spec

        shot = load_spec(path)
        position = shot.path.position
        points = np.array(position.keys, dtype=np.float64)
        return KeyPoints(points, closed=shot.path.closed, kind=position.kind, options=position.options)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CurveError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as error:
        raise CurveError(f"{path}: cannot read the file: {error}") from None
    rows = _csv_rows(text) if fmt == "csv" else _json_rows(text, path)
    return KeyPoints(_checked(rows, path))


def _csv_rows(text: str) -> list[tuple[str, list[object]]]:
    """(where, values) per data row; blank and ``#`` lines are skipped, a first row of words is the header."""
    rows: list[tuple[str, list[object]]] = []
    header_allowed = True
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        values = [_number_or_text(field) for field in next(csv.reader([line]))]
        if not (header_allowed and not any(isinstance(v, float) for v in values)):
            rows.append((f"line {number}", values))
        header_allowed = False
    return rows


def _number_or_text(field: str) -> float | str:
    try:
        return float(field)
    except ValueError:
        return field.strip()


def _json_rows(text: str, path: Path) -> list[tuple[str, list[object]]]:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise CurveError(f"{path}: not valid JSON: {error}") from None
    if not isinstance(data, list):
        raise CurveError(f"{path}: expected a JSON list of points [[x, y], ...], got a {type(data).__name__}")
    return [(f"point {i}", row if isinstance(row, list) else [row]) for i, row in enumerate(data)]


def _checked(rows: list[tuple[str, list[object]]], path: Path) -> np.ndarray:
    """Rows as an ``(n, 2)`` or ``(n, 3)`` array of finite numbers, every row the same length, n >= 2."""
    for where, values in rows:
        numbers = [v for v in values if isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)]
        if len(numbers) != len(values) or len(values) not in (2, 3):
            raise CurveError(f"{path}: {where}: expected 2 or 3 finite numbers (x, y[, z]), got {values!r}")
        if len(values) != len(rows[0][1]):
            raise CurveError(
                f"{path}: {where}: expected {len(rows[0][1])} numbers like the first point, got {values!r}"
            )
    if len(rows) < 2:
        raise CurveError(f"{path}: expected at least 2 points, got {len(rows)}")
    return np.array([values for _, values in rows], dtype=np.float64)
