"""Atomic file and folder writes: readers never see half a file or half a dataset.

A file is written to a hidden temporary name in its own folder and moved into place with
``os.replace`` (atomic on POSIX within one file system); an interrupted write leaves at most the
temporary file, which is removed on the way out. Folders are built in a temporary sibling
(``publish_dir``) and renamed into place when complete.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path


def atomic_write(path: str | Path, write: Callable[[str], None]) -> Path:
    """Call ``write(temp_path)`` and move the result to ``path``; nothing half-written stays."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(handle)
    try:
        write(temp)
        os.chmod(temp, 0o644)  # mkstemp makes it private; results are not
        os.replace(temp, path)
    except BaseException:
        Path(temp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write(path, lambda temp: Path(temp).write_text(text, encoding="utf-8"))


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return atomic_write(path, lambda temp: Path(temp).write_bytes(data))


@contextmanager
def publish_dir(final: str | Path, prefix: str | None = None) -> Iterator[Path]:
    """Build a folder in a temporary sibling, then rename it to ``final`` when the block ends.

    An exception (KeyboardInterrupt included) removes the temporary folder. ``final`` must not
    exist when the block ends: callers decide what replacing an existing folder means.
    """
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=prefix or f".{final.name}.tmp-", dir=final.parent))
    scratch.chmod(0o755)
    try:
        yield scratch
        os.replace(scratch, final)
    except BaseException:
        shutil.rmtree(scratch, ignore_errors=True)
        raise
