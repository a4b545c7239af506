"""Atomic file creation shared by every writer: nothing half-written is ever left at the destination.

The temporary file is ``.<name>.<host>-<pid>.<random>.tmp`` beside the destination (``host``: 8 hex digits of the
host name's digest). A job killed by ``SIGKILL`` cannot remove it; the next write of the same destination does: it
removes every ``.<name>.*.tmp`` sibling whose writer is gone (same host, process no longer alive), was written on
another host more than :data:`FOREIGN_STALE_S` ago, or has no writer tag and predates this process. Snakemake gives
each output to one job at a time, so no live writer's file is ever touched.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import re
import socket
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from imod.io.errors import write_error

log = logging.getLogger(__name__)

#: seconds after which a temporary file written on another host is taken as abandoned
FOREIGN_STALE_S = 3600.0
_HOST = hashlib.sha256(socket.gethostname().encode()).hexdigest()[:8]
_STARTED = time.time()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def _stale(tmp: Path, name: str) -> bool:
    m = re.fullmatch(rf"\.{re.escape(name)}\.([0-9a-f]{{8}})-(\d+)\.[^.]+\.tmp", tmp.name)
    try:
        mtime = tmp.stat().st_mtime
    except OSError:
        return False
    if m is None:  # an untagged temporary file of mkstemp (older writer): stale if it predates this process
        return re.fullmatch(rf"\.{re.escape(name)}\.[a-z0-9_]+\.tmp", tmp.name) is not None and mtime < _STARTED
    host, pid = m.group(1), int(m.group(2))
    if host != _HOST:
        return time.time() - mtime > FOREIGN_STALE_S
    return pid != os.getpid() and not _alive(pid)


def remove_stale_temporaries(path: str | os.PathLike) -> list[Path]:
    """Remove the temporary files that killed writers of ``path`` left beside it.

    Parameters
    ----------
    path : str or path-like
        The destination file.

    Returns
    -------
    list of Path
        The files removed.
    """
    path = Path(path)
    if not path.parent.is_dir():
        return []
    removed = []
    prefix = f".{path.name}."
    for tmp in path.parent.iterdir():
        if tmp.name.startswith(prefix) and tmp.name.endswith(".tmp") and _stale(tmp, path.name):
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
                removed.append(tmp)
    if removed:
        log.info("removed %d temporary file(s) left by a killed writer of %s: %s", len(removed), path,
                 ", ".join(p.name for p in removed))
    return removed


def _translate(path: Path, exc: BaseException) -> None:
    err = write_error(path, exc)
    if err is not None:
        raise err from exc


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[str]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` only if the block succeeds.

    The directory is created if needed; the final file gets the usual permissions (0666 minus the umask),
    not the 0600 of ``mkstemp``. Temporary files left beside ``path`` by killed writers are removed first
    (:func:`remove_stale_temporaries`). On any exception the temporary file is removed and the exception re-raised;
    a full disk, an exceeded quota, a denied permission or a read-only file system is re-raised as an
    :class:`imod.io.errors.ArtefactWriteError` naming the destination and the cause.

    Parameters
    ----------
    path : str or path-like
        The destination file.

    Yields
    ------
    str
        Path of the (already created, empty) temporary file in the destination's directory, to write to.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(path)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{_HOST}-{os.getpid()}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
    except OSError as exc:
        _translate(path, exc)
        raise
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        _translate(path, exc)
        raise
