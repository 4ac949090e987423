"""Atomic file writes: a temporary file in the same folder, fsync, then a rename.

Readers (and a resumed run) never see half a file: either the old content or the new one. Files get
the permissions of an ordinary ``open(path, "w")`` (0666 less the umask), not ``mkstemp``'s 0600.
"""

from __future__ import annotations

import json
import os
import secrets
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

__all__ = ["FolderInUse", "NotARunFolder", "atomic_write", "atomic_write_text", "atomic_write_bytes",
           "atomic_write_json"]


class FolderInUse(FileExistsError):
    """An output folder the user named holds something else (another run, another reproduction): their input to
    change, not a fault of the program."""


class NotARunFolder(FileNotFoundError):
    """A folder or file the user named as input lacks what the command reads (run.json, a checkpoint, a result)."""


def atomic_write(path: str | os.PathLike[str], writer: Callable[[IO[bytes]], None]) -> None:
    """Call ``writer`` on a binary temp file next to ``path`` and rename it over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _create_temp(path)
    try:
        with os.fdopen(fd, "wb") as fh:
            writer(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _create_temp(path: Path) -> tuple[int, str]:
    """A new, exclusively created temp file next to ``path``; mode 0666 lets the kernel apply the umask."""
    for _ in range(100):
        tmp = str(path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp")
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666), tmp
        except FileExistsError:  # a name another writer holds: draw again
            continue
    raise FileExistsError(f"no free temporary file name next to {str(path)!r}")


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    atomic_write(path, lambda fh: fh.write(data))


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike[str], obj: Any) -> None:
    """Write ``obj`` as indented JSON atomically (NaN/inf are rejected: results must be finite or null)."""
    atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False, sort_keys=False) + "\n")
