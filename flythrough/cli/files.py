"""File writing shared by the subcommands that write one file (poses, init, import)."""

from __future__ import annotations

from pathlib import Path

from flythrough.errors import FlythroughError
from flythrough.safeio import check_output, write_atomic


def write_text(path: Path, text: str, *, overwrite: bool) -> None:
    """Write ``text`` (UTF-8, ending in a newline) to ``path`` as :func:`write_bytes` does."""
    write_bytes(path, (text if text.endswith("\n") else text + "\n").encode("utf-8"), overwrite=overwrite)


def write_bytes(path: Path, data: bytes, *, overwrite: bool) -> None:
    """Write ``data`` to ``path`` (creating its folder) through the safe writer; an existing file needs
    ``overwrite``, and a symlink at ``path`` is refused, never written through."""
    check_output(path, overwrite=overwrite)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise FlythroughError(f"cannot write {path}: {error.strerror or error}") from None
    write_atomic(path, data, overwrite=overwrite)
