"""Scratch folders that say who made them, so that a later run can clean up after a killed one.

Datasets (synthetic caches, low-light copies) are built in a hidden sibling folder and renamed into
place when complete (``vergnet.io.publish_dir``): readers never see half a dataset. A process
killed hard (SIGKILL, power loss) cannot remove its scratch folder, so the name records its owner:

    .<final name>.tmp-<pid>@<host>.<random>     (a build in progress)
    .<final name>.old-<pid>@<host>.<random>     (a dataset being replaced, kept until the new one
                                                 is in place)

``remove_stale`` deletes the ones whose owner is gone: on this host, a pid that no longer runs; on
another host (a shared file system), a folder untouched for ``OTHER_HOST_STALE_S``. It logs what it
removes. A pid reused by an unrelated process only delays the clean-up: it never removes live work.
"""

from __future__ import annotations

import logging
import os
import re
import secrets
import shutil
import socket
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from vergnet.io import publish_dir

log = logging.getLogger(__name__)

OTHER_HOST_STALE_S = 24 * 3600
SCRATCH_NAME = re.compile(
    r"^\.(?P<name>.+)\.(?P<kind>tmp|old)-(?P<pid>\d+)@(?P<host>[A-Za-z0-9_-]*)\.[A-Za-z0-9_]+$"
)


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", socket.gethostname().split(".")[0])


def _owner(kind: str) -> str:
    return f"{kind}-{os.getpid()}@{_host()}."


def _pid_running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        return True
    return True


def is_stale(path: Path) -> bool:
    """Whether ``path`` is a scratch folder (named as above) whose owner has gone."""
    match = SCRATCH_NAME.match(path.name)
    if match is None:
        return False
    if match["host"] != _host():
        return time.time() - path.stat().st_mtime > OTHER_HOST_STALE_S
    pid = int(match["pid"])
    return pid != os.getpid() and not _pid_running(pid)


def remove_stale(folder: Path, what: str, legacy: re.Pattern | None = None) -> list[Path]:
    """Remove stale scratch folders in ``folder`` (and names matching ``legacy``: folders of an
    older version, which recorded no owner); a stale ``.old-`` folder is put back in place when
    the dataset it held is missing. Logs one line per folder; returns those removed."""
    removed = []
    if not folder.is_dir():
        return removed
    for path in sorted(folder.iterdir()):
        if not path.is_dir():
            continue
        match = SCRATCH_NAME.match(path.name)
        if not (is_stale(path) or (match is None and legacy and legacy.match(path.name))):
            continue
        if match is not None and match["kind"] == "old" and not (folder / match["name"]).exists():
            os.replace(path, folder / match["name"])
            log.warning("restored %s from %s, left by an interrupted %s", match["name"], path, what)
            continue
        shutil.rmtree(path, ignore_errors=True)
        owner = f"pid {match['pid']} on {match['host']}" if match else "an older version"
        log.warning("removed stale %s scratch folder %s (left by %s)", what, path, owner)
        removed.append(path)
    return removed


@contextmanager
def build_dir(final: Path) -> Iterator[Path]:
    """``publish_dir`` with an owner-named scratch folder: build in it, renamed to ``final``."""
    with publish_dir(final, prefix=f".{final.name}.{_owner('tmp')}") as scratch:
        yield scratch


def set_aside(path: Path) -> Path:
    """Rename an existing folder to an owner-named ``.old-`` sibling (to be replaced) -> new path."""
    aside = path.parent / f".{path.name}.{_owner('old')}{secrets.token_hex(4)}"
    os.replace(path, aside)
    return aside


def cached_build(
    final: Path,
    complete: str,
    build: Callable[[Path], None],
    what: str,
    legacy: re.Pattern | None = None,
) -> Path:
    """A dataset folder built once and reused: ``final`` when it holds ``complete`` (the file
    written last, e.g. manifest.json); else stale scratch folders beside it are removed
    (``remove_stale``), an incomplete ``final`` is replaced (logged) and ``build(scratch)`` fills
    an owner-named scratch folder that is renamed into place (``build_dir``). A process that
    loses a race to build the same folder returns the winner's."""
    final = Path(final)
    if (final / complete).is_file():
        return final
    final.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(final.parent, what, legacy=legacy)
    if final.exists():
        log.warning("replacing %s: no %s, an interrupted %s", final, complete, what)
        shutil.rmtree(final)
    try:
        with build_dir(final) as scratch:
            build(scratch)
    except OSError:
        if not (final / complete).is_file():
            raise
        # another process finished the same dataset first (build_dir removed our scratch)
    return final
