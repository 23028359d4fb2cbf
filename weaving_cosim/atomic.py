"""Atomic file writes: the one place the package writes a file under its final name.

The content goes to a temporary file in the target folder (``.<name>.<random>.tmp``), is flushed and
fsync'ed, and is then renamed into place with ``os.replace``; a crash, SIGKILL or Ctrl-C leaves either the
old file or the new one under the final name, never a half-written one, and the temporary file is removed
on any exception.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

TMP_SUFFIX = ".tmp"
"""Suffix of in-flight temporary files (what a leftover-file check looks for)."""


def atomic_write(path: str | Path, write: Callable[[Path], None], mode: int = 0o644) -> Path:
    """Call ``write(tmp_path)`` to fill a temporary file beside ``path``, fsync it and rename it to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TMP_SUFFIX, dir=path.parent)
    os.close(fd)
    try:
        write(Path(tmp))
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_bytes(data))


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())


def atomic_write_json(path: str | Path, obj: Any, indent: int | None = 1) -> Path:
    """JSON with sorted keys (``default=str`` for paths and numpy scalars), newline-terminated."""
    return atomic_write_text(path, json.dumps(obj, indent=indent, sort_keys=True, default=str) + "\n")


def atomic_write_parquet(path: str | Path, df) -> Path:
    """A pandas DataFrame as parquet, without its index."""
    return atomic_write(path, lambda tmp: df.to_parquet(tmp, index=False))
