"""Atomic file writes: the final name holds the earlier file or the complete new one.

A file is written under a temporary name in the target's folder,
``.NAME.tmp-<pid>-<random hex>``, fsynced, renamed onto ``NAME`` with `os.replace`, and
the folder is fsynced so the rename itself is durable. If anything fails (or the process
is killed) before the rename, ``NAME`` keeps its previous content; on an exception the
temporary file is removed.

    with atomic_path(path) as tmp:   # write tmp with any library (h5py, matplotlib, ...)
        ...
    write_text(path, text)
    write_json(path, value)
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["atomic_path", "write_json", "write_text"]


def _temporary_name(path: Path) -> Path:
    """A fresh temporary name for `path` in its folder: ``.NAME.tmp-<pid>-<8 hex>``."""
    return path.parent / f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}"


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """The temporary path to write `path`'s new content to; it does not exist yet.

    The body writes the file there and closes it. On normal exit the file is fsynced and
    renamed onto `path`, then the folder is fsynced. On an exception the temporary file is
    removed and the exception propagates, leaving `path` untouched. The folder must exist.
    """
    path = Path(path)
    tmp = _temporary_name(path)
    try:
        yield tmp
        # The rename must not reach the disk before the data does, or a crash could leave
        # the final name pointing at a file with unwritten blocks.
        _fsync(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    _fsync_folder(path.parent)


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write `text` (UTF-8) to `path` atomically; returns the path."""
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "x", encoding="utf-8") as handle:
        handle.write(text)
    return path


def write_json(path: str | os.PathLike[str], value: Any, *, indent: int | None = 2) -> Path:
    """Write `value` as JSON text (no trailing newline) to `path` atomically; returns it.

    `value` must already be JSON-ready (`motionuq.output.report.to_jsonable` makes it so).
    """
    return write_text(path, json.dumps(value, indent=indent))


def _fsync(file: Path) -> None:
    fd = os.open(file, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_folder(folder: Path) -> None:
    """Make the rename durable; not every platform or file system allows it."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
