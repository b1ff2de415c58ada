"""File writing shared by the subcommands that write one text file (poses, init, import)."""

from __future__ import annotations

from pathlib import Path

from flythrough.errors import FlythroughError, InputError


def write_text(path: Path, text: str, *, overwrite: bool) -> None:
    """Write ``text`` to ``path`` (creating its folder); an existing file needs ``overwrite``."""
    if path.exists() and not overwrite:
        raise InputError(f"{path} exists; pass --overwrite to replace it")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text if text.endswith("\n") else text + "\n", encoding="utf-8")
    except OSError as error:
        raise FlythroughError(f"cannot write {path}: {error}") from None


def write_bytes(path: Path, data: bytes, *, overwrite: bool) -> None:
    """Write ``data`` to ``path`` through a temporary file (creating its folder); an existing file needs
    ``overwrite``. Nothing is left under the final name if writing fails."""
    from flythrough.frames import write_atomic

    if path.exists() and not overwrite:
        raise InputError(f"{path} exists; pass --overwrite to replace it")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise FlythroughError(f"cannot write {path}: {error}") from None
    write_atomic(path, data)
