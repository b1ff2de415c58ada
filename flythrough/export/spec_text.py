"""Spec data as TOML text: what ``flythrough init`` and ``flythrough import`` write."""

from __future__ import annotations

import math
import os
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from flythrough.errors import InputError
from flythrough.spec import Shot


def to_toml(data: Mapping[str, Any], *, comments: Mapping[str, str] | None = None, header: str = "") -> str:
    """TOML text of nested spec data: tables for mappings, arrays of tables for lists of mappings (``[[objects]]``),
    arrays for other sequences; ``comments`` by field path (``"path.position.keys"``) go above their line,
    ``header`` (lines) on top."""
    comments = comments or {}
    lines = [f"# {_escaped(line)}".rstrip() for line in header.splitlines()]

    def tables(value: Any) -> bool:
        return isinstance(value, list | tuple) and bool(value) and all(isinstance(v, Mapping) for v in value)

    def table(prefix: str, values: Mapping[str, Any], *, array: bool = False) -> None:
        scalars = {k: v for k, v in values.items() if not isinstance(v, Mapping) and not tables(v)}
        if prefix:
            if lines:
                lines.append("")
            lines.append(f"[[{prefix}]]" if array else f"[{prefix}]")
        for key, value in scalars.items():
            note = comments.get(f"{prefix}.{key}" if prefix else key)
            if note:
                lines.extend(f"# {_escaped(line)}" for line in note.splitlines())
            lines.append(f"{key} = {_value(value)}")
        for key, value in values.items():
            if isinstance(value, Mapping):
                table(f"{prefix}.{key}" if prefix else key, value)
            elif tables(value):
                for item in value:
                    table(f"{prefix}.{key}" if prefix else key, item, array=True)

    table("", data)
    return "\n".join(lines) + "\n"


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        if not math.isfinite(value):
            raise InputError(f"TOML cannot hold the number {value!r}")
        return repr(float(value))
    if isinstance(value, str):
        if any(0xD800 <= ord(char) < 0xE000 for char in value):  # a file name's undecodable bytes
            raise InputError(f"TOML cannot hold {value!r}: it is not valid UTF-8 text")
        return '"' + _escaped(value.replace("\\", "\\\\").replace('"', '\\"')) + '"'
    if isinstance(value, list | tuple | np.ndarray):
        if _is_table(value):
            return "[\n" + "".join(f"    {row},\n" for row in _aligned_rows(value)) + "]"
        items = [_value(v) for v in value]
        if any(isinstance(v, list | tuple | np.ndarray) for v in value):
            return "[\n" + "".join(f"    {item},\n" for item in items) + "]"
        if len(items) > 8:
            rows = [", ".join(items[i : i + 6]) for i in range(0, len(items), 6)]
            return "[\n" + "".join(f"    {row},\n" for row in rows) + "]"
        return "[" + ", ".join(items) + "]"
    raise InputError(f"cannot write {value!r} ({type(value).__name__}) to TOML")


def _escaped(text: str) -> str:
    """``text`` with every character TOML forbids raw in a string or a comment (control characters but tab,
    DEL, lone surrogates) as a ``\\uXXXX`` escape: a name from a user is data, it never ends a string or a line.
    (In a comment the escape is only shown, which is all a comment is for.)"""
    return "".join(f"\\u{ord(char):04x}" if (ord(char) < 0x20 and char != "\t") or 0x7F <= ord(char) < 0xA0
                   or 0xD800 <= ord(char) < 0xE000 else char for char in text)


def _is_table(value: Any) -> bool:
    """A list of equally long rows of numbers (keys, times): written one row a line, columns aligned."""
    rows = list(value)
    return len(rows) > 1 and all(isinstance(r, list | tuple | np.ndarray) and len(r) == len(rows[0]) and
                                 all(isinstance(v, int | float | np.number) and not isinstance(v, bool) for v in r)
                                 for r in rows)


def _aligned_rows(rows: Any) -> list[str]:
    cells = [[_value(v) for v in row] for row in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(cells[0]))]
    return ["[" + ", ".join(cell.rjust(width) for cell, width in zip(row, widths, strict=True)) + "]"
            for row in cells]


def shot_data(shot: Shot, *, folder: Path, keep: Collection[str] | None = None,
              precision: float | None = None) -> dict[str, Any]:
    """A shot as spec data for :func:`to_toml`: paths relative to ``folder`` (where the spec will live),
    the duration rather than the frame count, unset fields left out.

    keep : field paths written even at their default (the ones a starter spec explains); with it, every
        other field at its default is left out, so the file holds what matters. None: every field.
    precision : round numbers to this step (e.g. 1e-6 of the scene's size): 3.42952, not 3.429522346359251.
    """
    data = shot.model_dump(exclude_none=True, exclude={"source"})
    if keep is not None:
        data = _pruned(data, shot.model_dump(exclude_none=True, exclude_defaults=True, exclude={"source"}), keep)
    data["output"].pop("frames", None)
    if shot.path.view != "ahead":
        data["path"].pop("look_ahead", None)
    if precision is not None:
        data = _rounded(data, max(0, math.ceil(-math.log10(precision))))

    def plain(value: Any) -> Any:
        if isinstance(value, Path):
            return Path(os.path.relpath(value, folder)).as_posix()
        if isinstance(value, Mapping):
            return {k: plain(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [plain(v) for v in value]
        return value

    return plain(data)


def _pruned(full: Mapping[str, Any], changed: Mapping[str, Any], keep: Collection[str], prefix: str = "") -> dict:
    """``full`` with only the fields in ``changed`` (set away from their default) or named in ``keep``."""
    out: dict[str, Any] = {}
    for key, value in full.items():
        path = f"{prefix}.{key}" if prefix else key
        if isinstance(value, Mapping):
            inner = changed.get(key)
            sub = _pruned(value, inner if isinstance(inner, Mapping) else {}, keep, path)
            if sub:
                out[key] = sub
        elif key in changed or path in keep:
            out[key] = value
    return out


def _rounded(value: Any, decimals: int) -> Any:
    """Every float of nested data rounded to ``decimals`` places (and -0.0 written as 0.0)."""
    if isinstance(value, float):
        return round(value, decimals) + 0.0
    if isinstance(value, Mapping):
        return {k: _rounded(v, decimals) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_rounded(v, decimals) for v in value]
    return value
